"""The station engine's decoy oracle: is there a decoy with observation ``E`` and period ``P``?

Three answers, in order of cost (docs/formulation.md, "Station engine"):

1. ``P`` outside the decoy *upper* set of ``E`` (:class:`~milp_opacity.reduce.decoys.DecoySets`): no —
   and no period up to the set's next element either (one answer refutes an interval).
2. ``P`` in the *single-visit* set: yes, with a witness built from the stations (certified later
   with the plan it serves).
3. In between, the exact decoy model of the lazy formulation (ratio condition on clock copies; a MILP
   on the product, :func:`milp_opacity.engines.lazy.oracle.decoy_oracle`), when the product is small
   enough to afford it; otherwise the answer is *undecided* and every claim that would need it is
   weakened accordingly (never a false "no").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from milp_opacity.reduce.decoys import DecoySets
from milp_opacity.reduce.event_search import EventGraph, find_decoy
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import StationPrefixes
from milp_opacity.runs.lasso import Lasso
from milp_opacity.ts.instance import Instance

EXACT_MODEL_CAP = 60_000
"""The exact fallback is tried when (TS states) × (period bound) stays below this (its clock copies' size)."""


@dataclass
class Answer:
    outcome: str  # "found" | "none" | "undecided"
    decoy: Lasso | None = None
    gamma: str | None = None
    upto: int | None = None  # "none": also for every period up to this one (None: this period only, or ∞ below)
    how: str = ""


@dataclass
class ExactFallback:
    """The lazy formulation's exact decoy model, on the product (built on first use)."""

    instance: Instance
    solver: str
    time_limit: float | None
    t_start: float
    verbose: bool = False
    max_iterations: int = 500
    decode_budget: int = 200_000
    _parts: dict[str, Any] = field(default_factory=dict)

    def affordable(self, top: int) -> bool:
        return len(self.instance.states) * top <= EXACT_MODEL_CAP

    def ask(self, observed: frozenset[str], period: int, top: int) -> Answer:
        from milp_opacity.engines.lazy.oracle import decoy_oracle
        from milp_opacity.engines.lazy.state import State
        from milp_opacity.formulation.lifted import plain_loop_graph
        from milp_opacity.product.product import build_product
        from milp_opacity.solvers.backends import make_solver

        inst = self.instance
        if not self._parts:
            prod = build_product(inst, inst.mission)
            self._parts = dict(prod=prod, ts_prod=build_product(inst, "true"), xi=plain_loop_graph(prod),
                               base=dict(max_multiplicity=max(1, prod.automaton.num_states)), st=State(),
                               opt=make_solver(self.solver, time_limit=self.time_limit, threads=None, mip_gap=0.0,
                                               verbose=self.verbose))
        p = self._parts
        ans = decoy_oracle(inst, p["prod"], p["ts_prod"], p["xi"], p["base"], observed, period, top, p["opt"],
                            self.solver, p["st"], self.verbose, self.t_start, self.time_limit, self.max_iterations,
                            self.decode_budget)
        if ans.outcome == "found":
            return Answer("found", ans.decoy, ans.gamma, how="exact decoy model")
        if ans.outcome == "none":
            return Answer("none", upto=ans.upto, how="exact decoy model")
        return Answer("undecided", how=f"exact decoy model stopped ({ans.outcome})")

    @property
    def stats(self) -> dict[str, Any]:
        st = self._parts.get("st")
        return {} if st is None else {"calls": st.oracle_calls, "iterations": st.iterations, "time": st.oracle_time,
                                      "solve_time": st.solve_time}

    @property
    def solve_time(self) -> float:
        """Seconds spent in the MILP backend by the exact decoy model."""
        st = self._parts.get("st")
        return 0.0 if st is None else float(st.solve_time)


@dataclass
class DecoyOracle:
    """Cached decoy answers per ``(E, P)`` (``E`` as observable bits; ``names`` maps bits to propositions)."""

    decoys: DecoySets
    names: list[str]
    exact: ExactFallback | None
    events: EventGraph | None = None
    prefixes: StationPrefixes | None = None
    budget: int = 300_000
    upper: dict[int, UPSet] = field(default_factory=dict)
    single: dict[int, UPSet] = field(default_factory=dict)
    cache: dict[tuple[int, int], Answer] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    time: float = 0.0

    def upper_set(self, observed: int) -> UPSet:
        if observed not in self.upper:
            self.upper[observed] = self.decoys.upper(observed)
        return self.upper[observed]

    def single_set(self, observed: int) -> UPSet:
        if observed not in self.single:
            self.single[observed] = self.decoys.single_visit(observed)
        return self.single[observed]

    def names_of(self, observed: int) -> frozenset[str]:
        return frozenset(a for i, a in enumerate(self.names) if (observed >> i) & 1)

    def bits_of(self, observed: frozenset[str]) -> int:
        """The inverse of :meth:`names_of` (every name must be one of ``names``)."""
        return sum(1 << self.names.index(a) for a in observed)

    def ask(self, observed: int, period: int, top: int) -> Answer:
        key = (observed, period)
        if key not in self.cache:
            t0 = time.perf_counter()
            self.cache[key] = self._ask(observed, period, top)
            self.time += time.perf_counter() - t0
            how = self.cache[key].how
            self.counts[how] = self.counts.get(how, 0) + 1
        return self.cache[key]

    def _ask(self, observed: int, period: int, top: int) -> Answer:
        up = self.upper_set(observed)
        if period not in up:
            nxt = up.min_geq(period)
            return Answer("none", upto=None if nxt is None else nxt - 1, how="upper set")
        if period in self.single_set(observed):
            hit = self.decoys.witness(observed, period)
            assert hit is not None
            return Answer("found", hit[0], hit[1], how="single-visit witness")
        if self.events is not None and self.prefixes is not None:
            outcome, hit = find_decoy(self.events, self.prefixes, observed, period, self.budget)
            if outcome == "found":
                assert hit is not None
                return Answer("found", hit.lasso, hit.gamma, how="event search")
            if outcome == "none":
                return Answer("none", how="event search")
        if self.exact is not None and self.exact.affordable(period):
            return self.exact.ask(self.names_of(observed), period, period)
        return Answer("undecided", how="event search over budget, no exact model affordable")
