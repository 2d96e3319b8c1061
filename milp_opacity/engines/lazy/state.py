"""What one MILP solve carries between its models: cuts, counters, the oracle's answers.

Shared by the period-level loop (``engines/milp.py``), the solve-decode-certify-cut
loop (``engines/lazy/loop.py``), the cut helpers (``engines/lazy/cuts.py``) and the
decoy oracle (``engines/lazy/oracle.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.runs.lasso import Lasso


@dataclass
class Cut:
    run: str
    counts: dict[tuple[Any, Any], int]  # edge key (node key, node key) -> count
    mult: int


@dataclass
class State:
    cuts: list[list[Cut]] = field(default_factory=list)
    undecided: int = 0  # cuts made when a circuit search ran out of budget (proof lost)
    iterations: int = 0
    decode_steps: int = 0
    mip_nodes: int = 0
    build_time: float = 0.0
    solve_time: float = 0.0
    model_stats: dict[str, Any] = field(default_factory=dict)
    deciding_model: dict[str, Any] = field(default_factory=dict)  # size of the model whose plan is the incumbent
    levels: list[dict[str, Any]] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    # lazy / decomposed formulations: (E, P) pairs proven to have no decoy, and the oracle's answers
    # (E, P_lo, P_hi); E = None: no decoy with any observation has such a period
    ep_cuts: list[tuple[frozenset[str] | None, int, int]] = field(default_factory=list)
    decoys: dict[tuple[frozenset[str], int], tuple[Lasso, str] | None] = field(default_factory=dict)
    oracle_calls: int = 0
    station_answers: int = 0  # (E, P) questions the set relaxation's station oracle answered (sequence model)
    other_cuts: int = 0  # cuts not kept in ``cuts``: the oracle's own, (E, P) and rho-for-(E, P) cuts
    oracle_time: float = 0.0
    # TS period vectors with no valid ordering, (run, P, z): a property of z alone, so every later
    # model of that run gets the cut again (a master at the next clock or period level would
    # otherwise propose the same vectors anew)
    period_cuts: list[tuple[str, int, dict[tuple[str, str], int]]] = field(default_factory=list)
    # E -> (hi, bitset of the periods ≤ hi passing the decoy path conditions): shared by the
    # master-level floor cuts and the oracle's floor step (both ask at the level's period bound)
    admissible: dict[frozenset[str], tuple[int, int]] = field(default_factory=dict)
    # sequence model: rho's TS period vectors none of whose orderings with J ≤ j (any J: None) is opaque, (P, z, j)
    rho_word_cuts: list[tuple[int, dict[tuple[str, str], int], int | None]] = field(default_factory=list)
    # sequence model: (P_lo, P_hi, primitive letter counts) no decoy with a period in [P_lo, P_hi] has counts ∝ to
    rho_count_cuts: list[tuple[int, int, dict[frozenset[str], int]]] = field(default_factory=list)


@dataclass
class OracleAnswer:
    """What the decoy oracle says about one ``(E, P)``: a decoy, none, or why it could not tell.

    The ``sequence`` oracle may also answer "no_support": no run of rho's loop support (any
    ordering, any prefix) has a decoy, so that support is cut (``undecided``: the orderings
    were not all enumerated, the cut is not proven safe); with ``period_vector`` the claim
    covers every run whose TS loop is an ordering of that vector with ``J ≤ max_gap``, so
    the vector is cut for those ``J`` (all product and clock lifts at once).
    """

    outcome: str  # "found" | "none" | "no_support" | "time_limit" | "iterations" | "error"
    decoy: Lasso | None = None
    gamma: str | None = None
    upto: int | None = None  # "none": no decoy with this E and any period in [P, upto]
    any_observation: bool = False  # "none" holds for every E, not only the one asked about
    rho: Lasso | None = None  # "found" (sequence): the run of rho's support the decoy serves, if not rho itself
    undecided: bool = False  # "no_support" after a circuit enumeration that hit its budget
    period_vector: dict[tuple[str, str], int] | None = None  # "no_support": cut this TS vector of rho's, ...
    max_gap: int | None = None  # ... for J_rho ≤ max_gap (None: for every J)
    letter_counts: dict[frozenset[str], int] | None = None  # "no_support": cut every rho of P in [P, upto] with counts ∝ these


@dataclass
class Proposal:
    """What the master proposes to the oracle: its ``(E, P)``, the period bound, and rho as decoded."""

    observed: frozenset[str]
    period: int
    top: int  # the model's period bound: a "none" may cover [period, top]
    rho: Lasso | None = None
    graph: LoopGraph | None = None  # rho's loop graph, with the support below
    counts: dict[int, int] = field(default_factory=dict)
    mult: int = 1
    max_gap: int | None = None  # the model's J_rho (≥ rho's own J: the model may overstate it)


def edge_keys(g: LoopGraph) -> list[tuple[Any, Any]]:
    return [(g.nodes[a], g.nodes[b]) for a, b in g.edges]

