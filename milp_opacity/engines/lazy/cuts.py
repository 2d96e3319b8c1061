"""Safe cuts of the MILP engine: support no-goods, TS period-vector cuts, the decoy-period screen the path-floor cuts use
(the (E, P) floor cuts themselves are in ``engines/lazy/floor_cuts.py``).

Every cut removes only points that no valid ordering (or no decoy) can realise;
the checks that make each one safe live next to it (docs/formulation.md, "What is
order-dependent, and how it is made exact").
"""

from __future__ import annotations

import logging
import math
from typing import Any

import pyomo.environ as pyo

from milp_opacity.decode.euler import find_circuit
from milp_opacity.decode.runs import harmonic_decoy, search_loop, ts_vector_graph
from milp_opacity.engines.decoy_search import admissible_decoy_periods
from milp_opacity.engines.lazy.state import Cut, State
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.milp_model import add_nogood
from milp_opacity.product.product import Product
from milp_opacity.synthesizer.word import conjugacy_class, loop_future
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def apply_cut(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
               cut: list[Cut]) -> None:
    parts = []
    for c in cut:
        if c.run not in keys:
            return  # this model has no such run (decoy-only model): the cut does not apply
        idx = keys[c.run]
        if any(k not in idx for k in c.counts):
            return  # that support does not exist in this model: nothing to cut
        parts.append((c.run, graphs[c.run], {idx[k]: n for k, n in c.counts.items()}, c.mult))
    add_nogood(model, parts)


def unrealisable_period_vector(inst: Instance, model: pyo.ConcreteModel, run: str, period: int, budget: int,
                                st: State, word_class: tuple[frozenset[str], ...] | None = None
                                ) -> dict[tuple[str, str], int] | None:
    """The run's TS period vector ``z`` if no ordering of it gives a valid period (proven, budget
    not hit); else None.

    A product loop projecting onto ``m·z`` runs some ordering of ``z`` ``m`` times, so if no
    ordering of ``z`` alone is a primitive closed walk of weight ``period`` (and, for the
    decoy, has an integral ratio for some γ), no product lift of ``z`` is valid either: the
    whole vector can be cut (:func:`add_period_nogood`), not one product support at a time.
    With ``word_class`` (a decoy model on a word product) the ordering must also read a loop
    word of that conjugacy class: such a cut holds for that model only.
    """
    b = getattr(model, run)
    z = {te: int(round(pyo.value(b.period_count[te]))) for te in b.period_count}
    z = {te: c for te, c in z.items() if c > 0}
    if not z:
        return None
    nodes, edges, counts, weights = ts_vector_graph(inst, z)
    accept = None
    if run == "xi":
        def accept(loop_nodes: list[int]) -> bool:
            loop = [nodes[i] for i in loop_nodes]
            if word_class is not None and \
                    conjugacy_class(loop_future([inst.observed(q) for q in loop], 0))[0] != word_class:
                return False
            return harmonic_decoy(inst, loop, list(inst.decoys)) is not None  # type: ignore[arg-type]
    res = find_circuit(edges, counts, edges[0][0], lambda i: nodes[i], lambda e: weights[e], period, 1, accept, budget)
    st.decode_steps += res.steps
    return z if res.circuit is None and not res.exhausted else None


def failed_family(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                   run: str, max_mult: int, budget: int, st: State) -> list[tuple[dict[int, int], int]]:
    """(counts, mult) plus the scaled copies ``(i·x0, i·m0)`` that the circuit search also rejects.

    If ``(x, m)`` can be realised, so can ``(i·x, i·m)`` (go round i times); the converse
    need not hold, so each scaled copy is checked before it is cut — nothing unverified is removed.
    """
    d = mult
    for c in counts.values():
        d = math.gcd(d, c)
    base = {e: c // d for e, c in counts.items()}
    m0 = mult // d
    out = [(counts, mult)]
    for i in range(1, max_mult // m0 + 1):
        if i * m0 == mult:
            continue
        cand = {e: i * c for e, c in base.items()}
        if any(i * c * g.edge_weight[e] > max_mult * period for e, c in base.items()):
            continue
        circuit, _, exhausted, steps = search_loop(inst, prod, g, cand, i * m0, period, run, None, budget)
        st.decode_steps += steps
        if circuit is None and not exhausted:
            out.append((cand, i * m0))
    return out


def admissible_periods(inst: Instance, prod: Product, xi_graph: LoopGraph, mult: int, observed: frozenset[str], hi: int,
                st: State) -> int:
    """:func:`admissible_decoy_periods` for ``P ≤ hi``, cached per ``E`` (a larger ``hi`` answers a smaller one)."""
    known = st.admissible.get(observed)
    if known is None or known[0] < hi:
        known = (hi, admissible_decoy_periods(prod, xi_graph, observed, hi, list(inst.decoys), mult))  # type: ignore[arg-type]
        st.admissible[observed] = known
    return known[1] & ((1 << (hi + 1)) - 1)
