"""The station engine's run state, shared by its phases (levels, station MILP, prefix bound, synthesizer MILP),
and the records it keeps per level: a module below all of them, so that their imports point down to it and
:mod:`milp_opacity.engines.stations.solve`, the entry, imports them."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

from milp_opacity import limits, progress
from milp_opacity.certify.checker import certify, certify_loop_counted
from milp_opacity.engines.stations.oracle import DecoyOracle
from milp_opacity.reduce.periods import UPSet
from milp_opacity.runs.plan import Plan
from milp_opacity.solvers.plan_builder import plan_key
from milp_opacity.solvers.result import Termination
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.stations")

HORIZON_GROWTH = 4
"""Without a time limit, the search horizon may grow to this many times its first value."""


@dataclass
class Level:
    """One value ``λ`` of ``J_ρ`` searched: how far its candidate periods were decided."""

    lam: int
    upto: float = 0.0  # every candidate period ≤ upto was decided "no plan" (inf: every period)
    plan_period: int | None = None
    checked: int = 0
    sets: dict[str, str] = field(default_factory=dict)
    observations: dict[int, UPSet] = field(default_factory=dict)  # ρ's candidate periods per observation (bits)
    plan_observations: list[int] = field(default_factory=list)  # at plan_period: the observations not refuted

    def to_dict(self) -> dict[str, Any]:
        return {"lambda": self.lam, "refuted_up_to": "every period" if math.isinf(self.upto) else self.upto,
                "plan_period": self.plan_period, "checked": self.checked, "candidate_sets": self.sets}


@dataclass
class LevelMilp:
    """The station MILP's work at one level ``(J, P)``: one budget for all its calls, and what they proved."""

    lam: int
    period: int
    deadline: float
    complete: bool = True  # every entry model of every call solved to optimality
    calls: int = 0
    entry_cost: int | None = None  # least prefix cost to a π-station entry found (proven when complete)
    refused: int = 0  # models not built: projected past the budget
    timed_out: int = 0  # models whose solve stopped before optimality (time, budget, backend failure)
    backend_loop: bool = False  # the loop is the backend's own point (no canonical decoding found one)
    model: dict[str, int] = field(default_factory=dict)  # size of the model that gave entry_cost
    by_observation: dict[int, float] = field(default_factory=dict)  # E -> proven least entry cost (inf: no loop)

    def to_dict(self) -> dict[str, Any]:
        return {"J_rho": self.lam, "period": self.period, "complete": self.complete, "calls": self.calls,
                "entry_cost": self.entry_cost, "refused": self.refused, "unfinished": self.timed_out,
                "backend_loop": self.backend_loop}


@dataclass
class PrefixBound:
    """What :func:`~milp_opacity.engines.stations.prefix_bound.prefix_pass` proved: ``lower_bound`` on every run's prefix cost at the level."""

    lower_bound: float
    observations: int
    entry_bounds: int  # observations whose station-MILP entry cost entered the bound
    improved_from: int | None = None
    notes: list[str] = field(default_factory=list)

    def tie_breaks(self, prefix_cost: int) -> dict[str, Any]:
        proven = prefix_cost == 0 or (not math.isinf(self.lower_bound) and prefix_cost <= self.lower_bound)
        lb = 0 if math.isinf(self.lower_bound) else int(self.lower_bound)
        return {"prefix_proven": bool(proven), "prefix_lower_bound": prefix_cost if proven else lb,
                "prefix_margin": 0 if proven else prefix_cost - lb,
                "prefix_bound_how": {"observations": self.observations, "entry_costs_used": self.entry_bounds,
                                     "improved_from": self.improved_from}}


@dataclass
class StationRun:
    """One solve's shared state."""

    instance: Instance
    t_start: float
    time_limit: float | None
    max_period: int | None
    horizon: int
    oracle: DecoyOracle
    names: list[str]
    first_horizon: int = 0
    incumbent: Plan | None = None
    incumbent_level_exact: bool = False  # the incumbent's own λ had every smaller period decided
    decoy_upto: float = 0.0  # decoy existence: no decoy with a period ≤ this (when no plan was found)
    undecided: list[str] = field(default_factory=list)
    stopped: Termination | None = None
    levels: list[Level] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    cert_failed: bool = False  # a plan failed its certificate: no proof of anything is claimed
    own_decoys: list[Plan] = field(default_factory=list)  # decoys offered as their own plans (rho = xi)
    prefix_hidden: frozenset[str] = frozenset()  # observables the intruder counts on the loop only (see solve_stations)
    global_only: bool = False  # stop once a level below the incumbent has infinitely many open candidate periods
    prefix_milp: bool = True  # the station MILP for the cheapest prefix (the third criterion)
    solver: str = "highs"
    threads: int | None = None
    verbose: bool = False
    write_model: str | None = None
    milp: dict[str, Any] = field(default_factory=lambda: {"solves": 0, "solve_time": 0.0, "build_time": 0.0})
    milp_levels: dict[tuple[int, int], LevelMilp] = field(default_factory=dict)  # the station MILP per (J, P)
    synthesizer: dict[str, Any] = field(default_factory=dict)  # formulation="synthesizer": its level MILPs
    prefix_bound: PrefixBound | None = None  # the prefix tie-break's lower bound (engines/stations/prefix_bound.py)
    _opt: Any = None

    def backend(self) -> Any:
        if self._opt is None:
            from milp_opacity.solvers.backends import make_solver

            self._opt = make_solver(self.solver, time_limit=self.time_limit, mip_gap=0.0, threads=self.threads or 1,
                                    verbose=self.verbose)
            if self.solver == "highs":
                # HiGHS's presolve substitutes the station loop model's flow rows into dense ones (roadmap_far
                # 500: 25,630 -> 300,951 nonzeros, 7 s, without checking its time limit); without it the model
                # solves as it is: roadmap_far 500 15.7 -> 5.3 s, gridmap_spur 50 3.2 -> 0.7 s (docs/stations.md)
                self._opt.highs_options = {**self._opt.highs_options, "presolve": "off"}
        return self._opt

    def left(self) -> float | None:
        return None if self.time_limit is None else max(0.01, self.time_limit - (time.perf_counter() - self.t_start))

    def out_of_time(self) -> bool:
        limits.stop_if_interrupted()  # a SIGINT (or the watchdog) ends the search with what it has
        if self.time_limit is not None and time.perf_counter() - self.t_start >= self.time_limit:
            self.stopped = Termination.TIME_LIMIT
            return True
        return False

    def offer(self, plan: Plan, how: str) -> bool:
        if self.incumbent is None or plan_key(self.instance, plan) < plan_key(self.instance, self.incumbent):
            cert = certify(self.instance, plan) if not self.prefix_hidden else \
                certify_loop_counted(self.instance, plan, self.prefix_hidden)
            if not cert.ok:  # would be a bug in a reduction's inverse map: then nothing is claimed proven
                self.log.append(f"plan from {how} FAILED certification ({cert.failed_conditions}); dropped")
                self.undecided.append(f"{how}: certificate failed")
                self.cert_failed = True
                return False
            self.incumbent = plan
            self.log.append(f"plan J = {plan.J_rho}, P = {plan.period}, prefix {plan.prefix_cost} ({how})")
            log.info(self.log[-1])
            progress.report("stations", best=plan.J_rho, level=self.horizon, period=plan.period)
            return True
        return False

    def further(self) -> str:
        """How to search further than this run did: never "give a time limit" to a user who gave one."""
        if self.max_period is not None and self.horizon >= self.max_period:
            return f"raise max_period (the search reached its limit {self.max_period})"
        if self.time_limit is None:
            return (f"give a time limit (without one the search horizon grows to {HORIZON_GROWTH} times its first "
                    "value) or a larger max_period")
        return f"raise the time limit to let the search horizon grow (it reached P ≤ {self.horizon})"

    def bits(self, observed: frozenset[str]) -> int:
        return sum(1 << i for i, a in enumerate(self.names) if a in observed)

    def widen(self) -> bool:
        """Raise the search horizon while time allows (a user's max_period is a hard limit; without a time
        limit the horizon grows to :data:`HORIZON_GROWTH` times its first value)."""
        if self.max_period is not None and self.horizon >= self.max_period:
            return False
        if self.time_limit is None and self.horizon >= HORIZON_GROWTH * self.first_horizon:
            return False
        if self.out_of_time():
            return False
        self.horizon = 2 * self.horizon if self.max_period is None else min(2 * self.horizon, self.max_period)
        self.log.append(f"search horizon raised to P ≤ {self.horizon}")
        log.info(self.log[-1])
        progress.report("stations", best=None if self.incumbent is None else self.incumbent.J_rho, level=self.horizon)
        return True
