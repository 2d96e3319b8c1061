"""Exhaustive reference solver: every lasso within explicit bounds, the opacity conditions (docs/semantics.md) checked directly.

It is the arbiter for the other solvers, so it is written to be obviously right
rather than fast: it enumerates every run (each exactly once, as its canonical
lasso), computes the costs with :mod:`milp_opacity.runs.semantics` and decides
satisfaction with Spot.  The only shortcuts are provably safe ones:

* a run whose loop never visits ``π`` (or ``γ``) cannot satisfy ``GF π``
  (``GF γ``), so Spot is not asked;
* a decoy candidate whose ratio ``J_ξ(π)/J_ξ(γ)`` is not an integer ``≥ 1`` is
  discarded before Spot is asked;
* Spot is asked about *label words* in canonical form (primitive loop, shortest
  prefix), so runs with the same trace share one (cached) call;
* loops are enumerated only from states ``q0`` reaches in at most
  ``max_prefix_steps`` transitions, the only places a run within the bounds
  can enter its loop;
* candidate runs ``ρ`` are examined in objective order and the first opaque one
  is returned: everything after it is no better.  (So a time-out never has an
  incumbent, only the lower bound ``J`` of the candidate being examined.)

Bounds: a run is within ``(max_prefix_steps, max_loop_steps)`` iff its
canonical lasso (shortest prefix, primitive loop) has at most that many prefix
and loop states; the answer is optimal (or the instance infeasible) among those
runs and the bounds travel in ``Result.bounds``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Hashable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import networkx as nx

from milp_opacity import limits
from milp_opacity.buchi.translate import accepts_lasso
from milp_opacity.errors import OptionError
from milp_opacity.limits import Deadline, TimeLimitReached
from milp_opacity.runs.lasso import Lasso, primitive_root_length
from milp_opacity.runs.semantics import (
    ObsWord,
    canonical_word,
    observation,
    period,
    prefix_cost,
    surveillance_cost,
)
from milp_opacity.solvers.options import TIME_LIMIT, VERBOSE, OptionSpec, declare_options
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance

_log = logging.getLogger("milp_opacity.reference")

METHOD = "reference"


class _RunBudget(Exception):  # noqa: N818 - a signal, not an error
    """Raised internally when ``max_runs`` runs are held."""


@dataclass
class _Run:
    """One run with the numbers every opacity condition needs (Spot answers are computed lazily)."""

    lasso: Lasso
    j_pi: float
    period: int
    prefix_cost: int
    observation: frozenset[str] | ObsWord
    word: ObsWord  # the canonical label word (what Spot reads), shared by runs with the same trace

    @property
    def order(self) -> tuple[float, int, int, int, tuple[str, ...], tuple[str, ...]]:
        """The objective (J, period, prefix cost; docs/semantics.md), then a deterministic tie-break (shorter, then by names)."""
        lasso = self.lasso
        return (self.j_pi, self.period, self.prefix_cost, len(lasso.prefix) + len(lasso.loop), lasso.prefix,
                lasso.loop)


def _no_tick(kept: int) -> None:
    return None


def primitive_loops(inst: Instance, max_loop_steps: int, tick: Callable[[int], None] = _no_tick,
                    starts: Iterable[str] | None = None) -> dict[str, list[tuple[str, ...]]]:
    """For every state ``s`` of ``starts`` (default: every state): the primitive closed walks
    ``(s, y1, …, y_{l-1})`` with ``l ≤ max_loop_steps``.

    ``tick(kept)`` is called every 1024 walks with the loops kept since its last call
    (the caller's time and memory limits).
    """
    succ = inst.successors
    wanted = None if starts is None else set(starts)
    firsts = [q for q in inst.states if wanted is None or q in wanted]
    out: dict[str, list[tuple[str, ...]]] = {s: [] for s in firsts}
    steps = kept = 0
    for s in firsts:
        stack: list[tuple[str, ...]] = [(s,)]
        while stack:
            walk = stack.pop()
            steps += 1
            if steps % 1024 == 0:
                tick(kept)
                kept = 0
            if (walk[-1], s) in inst.edges and primitive_root_length(walk) == len(walk):  # type: ignore[operator]
                out[s].append(walk)
                kept += 1
            if len(walk) < max_loop_steps:
                stack.extend(walk + (t,) for t in succ[walk[-1]])
        out[s].sort()
    return out


def prefix_walks(inst: Instance, max_prefix_steps: int) -> Iterator[tuple[str, ...]]:
    """Every walk from ``q0`` with 1..max_prefix_steps states (the empty prefix is handled by the caller)."""
    if max_prefix_steps < 1:
        return
    stack: list[tuple[str, ...]] = [(inst.initial,)]
    while stack:
        walk = stack.pop()
        yield walk
        if len(walk) < max_prefix_steps:
            stack.extend(walk + (t,) for t in inst.successors[walk[-1]])


def enumerate_runs(inst: Instance, max_prefix_steps: int, max_loop_steps: int,
                   tick: Callable[[int], None] = _no_tick) -> Iterator[Lasso]:
    """Every run within the bounds exactly once, as its canonical lasso.

    A lasso is canonical iff its loop is primitive and the prefix cannot be
    shortened (empty, or its last state differs from the loop's last state);
    see :func:`milp_opacity.runs.lasso.canonical`.
    """
    # a canonical loop starts where a prefix of at most max_prefix_steps states leads: only those starts
    # (on a map, loops far from q0 are most of them, and none of them can be a run's loop within the bounds)
    loops = primitive_loops(inst, max_loop_steps, tick, _within_steps(inst, max_prefix_steps))
    for loop in loops[inst.initial]:
        yield Lasso((), loop)
    for pre in prefix_walks(inst, max_prefix_steps):
        last = pre[-1]
        for s in inst.successors[last]:
            for loop in loops[s]:
                if loop[-1] != last:
                    yield Lasso(pre, loop)


def _within_steps(inst: Instance, steps: int) -> set[str]:
    """The states ``q0`` reaches in at most ``steps`` transitions (where a loop after such a prefix can start)."""
    return set(nx.single_source_shortest_path_length(inst.graph(), inst.initial, cutoff=steps))


def _label_word(inst: Instance, lasso: Lasso) -> ObsWord:
    return canonical_word([inst.label(q) for q in lasso.prefix], [inst.label(q) for q in lasso.loop])


class _Search:
    """The state of one reference search: runs, lazily computed Spot answers, statistics."""

    def __init__(self, inst: Instance, deadline: Deadline, max_runs: int | None) -> None:
        self.inst = inst
        self.deadline = deadline
        self.max_runs = max_runs
        self.held = 0  # loops and runs kept in memory, against max_runs
        self.spot_calls = 0
        self._sat: dict[tuple[str, ObsWord], bool] = {}

    def tick(self) -> None:
        self.deadline.check("reference search")

    def hold(self, n: int = 1) -> None:
        self.held += n
        if self.max_runs is not None and self.held > self.max_runs:
            raise _RunBudget

    def satisfies(self, formula: str, run: _Run) -> bool:
        key = (formula, run.word)
        got = self._sat.get(key)
        if got is None:
            self.tick()
            self.spot_calls += 1
            got = accepts_lasso(formula, run.word.prefix, run.word.loop)
            self._sat[key] = got
        return got


@dataclass
class _Witness:
    gamma: str
    xi: _Run
    k: int


def _harmonic_k(j_pi: float, j_gamma: float) -> int | None:
    """``k`` with ``J_ξ(π) = k·J_ξ(γ)``, ``k ≥ 1`` integer, or None."""
    if math.isinf(j_pi) or math.isinf(j_gamma) or j_pi % j_gamma != 0:
        return None
    k = int(j_pi // j_gamma)
    return k if k >= 1 else None


@declare_options(
    max_prefix_steps=OptionSpec(int, "longest canonical prefix enumerated, in states", min=0),
    max_loop_steps=OptionSpec(int, "longest canonical loop enumerated, in states; none: 8, raised (10, 12, …) "
                              "while the time limit allows", min=1, none_ok=True),
    time_limit=TIME_LIMIT,
    max_runs=OptionSpec(int, "loops and runs held in memory (about 1 kB each); none: no cap", min=1, none_ok=True),
    verbose=VERBOSE,
)
def solve_reference(
    instance: Instance,
    *,
    max_prefix_steps: int = 4,
    max_loop_steps: int | None = None,
    time_limit: float | None = None,
    max_runs: int | None = 1_000_000,
    verbose: bool = False,
) -> Result:
    """Optimal opaque run among all runs whose canonical lasso fits the bounds (docs/semantics.md, checked directly).

    ``max_runs`` caps the loops and runs held in memory (``None``: no cap); reaching it,
    like the time limit, ends the search with ``unknown``, never ``infeasible``.  Without
    ``max_loop_steps`` the loop bound starts at 8 and, with a time limit, is raised by 2 while
    time allows: the answer is that of the last bound searched completely (its bounds say which).
    """
    if max_loop_steps is not None:
        return _solve_within(instance, max_prefix_steps, max_loop_steps, time_limit, max_runs, verbose)
    t0 = time.perf_counter()
    best = _solve_within(instance, max_prefix_steps, DEFAULT_LOOP_STEPS, time_limit, max_runs, verbose)
    steps = DEFAULT_LOOP_STEPS
    while time_limit is not None and best.termination == Termination.COMPLETED and steps < MAX_ADAPTIVE_LOOP_STEPS:
        left = time_limit - (time.perf_counter() - t0)
        if left <= 0.05:
            break
        steps += 2
        nxt = _solve_within(instance, max_prefix_steps, steps, left, max_runs, verbose)
        if nxt.termination != Termination.COMPLETED:
            best.termination = Termination.TIME_LIMIT
            best.message += (("; " if best.message else "") + f"loop bound raised to {steps - 2} states; "
                             f"{steps} did not finish within the time limit")
            break
        best = nxt
    best.stats["loop_bound_searched"] = best.bounds.get("max_loop_steps", steps)
    best.wall_time = time.perf_counter() - t0
    return best


DEFAULT_LOOP_STEPS = 8
MAX_ADAPTIVE_LOOP_STEPS = 40


def _solve_within(instance: Instance, max_prefix_steps: int, max_loop_steps: int, time_limit: float | None,
                  max_runs: int | None, verbose: bool) -> Result:
    """One exhaustive search with fixed bounds."""
    for name, value, low in (("max_prefix_steps", max_prefix_steps, 0), ("max_loop_steps", max_loop_steps, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise OptionError(f"{name} must be an integer >= {low}, got {value!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0):
        raise OptionError(f"time_limit must be a positive number of seconds or None, got {time_limit!r}")
    deadline = limits.current().earliest(Deadline.after(time_limit))  # solve()'s, if sooner
    out = _Report({"max_prefix_steps": max_prefix_steps, "max_loop_steps": max_loop_steps}, verbose)
    search = _Search(instance, deadline, max_runs)
    cands = _Candidates(instance, search)
    try:
        cands.collect(max_prefix_steps, max_loop_steps, out)  # 1. every run once, with its cheap numbers
        found = cands.first_opaque(out)  # 2. candidates in objective order; the first opaque one is optimal
        if found is not None:
            plan = build_plan(instance, found[0].lasso, found[1].xi.lasso, found[1].gamma)
            out.say(f"optimal: rho = {plan.rho}, J = {plan.J_rho}, P = {plan.period}; gamma = {found[1].gamma}, "
                    f"xi = {plan.xi}, k = {plan.k}")
            return out.result(cands, Status.OPTIMAL, Termination.COMPLETED, plan)
        why = cands.why_infeasible()  # 3. infeasible within the bounds: say which condition fails first
        out.say("infeasible: " + why)
        return out.result(cands, Status.INFEASIBLE, Termination.COMPLETED, None, why + " (bounds: " +
                          ", ".join(f"{k}={v}" for k, v in out.bounds.items()) + ")")
    except (TimeLimitReached, _RunBudget) as exc:
        # Nothing to offer but a bound: the first opaque candidate found is already optimal, so a search
        # that stops early has none.  Candidates before the current one are proven not opaque.
        known = f"; J_rho >= {cands.lower[-1]} is proven (within the bounds)" if cands.lower else ""
        if isinstance(exc, _RunBudget):
            out.stats["stopped_in"] = "reference search"
            return out.result(cands, Status.UNKNOWN, Termination.BUDGET_LIMIT, None,
                              f"max_runs={max_runs} loops and runs held after {out.stats['runs_enumerated']} runs; "
                              f"no plan found{known}; raise max_runs or lower max_loop_steps/max_prefix_steps")
        out.stats["stopped_in"] = exc.phase
        return out.result(cands, Status.UNKNOWN, Termination.TIME_LIMIT, None,
                          f"time limit reached ({exc.phase}) after {out.stats['runs_enumerated']} runs; "
                          f"no plan found{known}")


class _Report:
    """What one bounded search says: its log, statistics and the :class:`Result` it ends with."""

    def __init__(self, bounds: dict[str, int], verbose: bool) -> None:
        self.bounds, self.verbose = bounds, verbose
        self.t0 = time.perf_counter()
        self.stats: dict[str, Any] = {"runs_enumerated": 0}
        self.log: list[str] = []

    def say(self, msg: str) -> None:
        self.log.append(msg)
        _log.log(logging.INFO if self.verbose else logging.DEBUG, "%s", msg)

    def result(self, cands: _Candidates, status: Status, termination: Termination, plan: Plan | None = None,
               message: str = "") -> Result:
        stats = self.stats
        stats["spot_calls"] = cands.search.spot_calls
        stats["rho_candidates"] = len(cands.rho_candidates)
        stats["decoy_candidates"] = sum(len(g) for g in cands.decoy_groups.values())
        stats["witness_keys_checked"] = len(cands.witness_cache)
        elapsed = time.perf_counter() - self.t0
        if cands.lower:  # J of the candidate under examination: a lower bound, but only among runs inside the bounds
            stats["lower_bound_within_bounds"] = plan.J_rho if plan is not None else cands.lower[-1]
        return Result(
            method=METHOD, status=status, termination=termination, plan=plan,
            objective=None if plan is None else plan.J_rho, bound=None,  # nothing global: solve() fills in J*
            bounds=dict(self.bounds) if status in (Status.OPTIMAL, Status.INFEASIBLE) else {}, wall_time=elapsed,
            solve_time=elapsed, stats=dict(stats), message=message, log="\n".join(self.log),
        ).settle_scope()


class _Candidates:
    """The runs of one bounded search: candidates ρ in objective order, decoys by what the intruder sees."""

    def __init__(self, inst: Instance, search: _Search) -> None:
        self.inst, self.search = inst, search
        self.decoys = list(inst.decoys)  # type: ignore[arg-type]
        # decoy candidates grouped by what the intruder sees: (observation, period) -> [(order, gamma, run, k)]
        self.decoy_groups: dict[tuple[Hashable, int], list[tuple[tuple, int, str, _Run, int]]] = {}
        self.rho_candidates: list[_Run] = []
        self.decoy_with_gamma_visits = 0  # runs visiting π and some γ in the loop (ratio ignored)
        self.witness_cache: dict[tuple[Hashable, int], _Witness | None] = {}
        self.lower: list[float] = []  # J of the candidate under examination: a proven lower bound on J_rho

    def collect(self, max_prefix_steps: int, max_loop_steps: int, out: _Report) -> None:
        """Enumerate every run within the bounds once; keep those visiting π, and the harmonic decoys."""
        inst, search, pi = self.inst, self.search, self.inst.optimize

        def tick(kept: int) -> None:
            search.tick()
            search.hold(kept)

        for lasso in enumerate_runs(inst, max_prefix_steps, max_loop_steps, tick):
            out.stats["runs_enumerated"] += 1
            if out.stats["runs_enumerated"] % 1024 == 0:
                search.tick()
            j_pi = surveillance_cost(inst, lasso, pi)
            if math.isinf(j_pi):  # GF π fails: neither ρ nor ξ
                continue
            run = _Run(lasso, j_pi, period(inst, lasso), prefix_cost(inst, lasso), observation(inst, lasso),
                       _label_word(inst, lasso))
            self.rho_candidates.append(run)
            search.hold()
            key = (run.observation, run.period)
            for gi, gamma in enumerate(self.decoys):
                j_gamma = surveillance_cost(inst, lasso, gamma)
                if math.isinf(j_gamma):
                    continue
                self.decoy_with_gamma_visits += 1
                k = _harmonic_k(j_pi, j_gamma)
                if k is not None:
                    self.decoy_groups.setdefault(key, []).append((run.order[2:], gi, gamma, run, k))
        for group in self.decoy_groups.values():
            group.sort(key=lambda item: (item[0], item[1]))
        self.rho_candidates.sort(key=lambda r: r.order)
        out.say(f"{out.stats['runs_enumerated']} runs within bounds {out.bounds}; {len(self.rho_candidates)} visit "
                f"{pi!r} in the loop; {sum(len(g) for g in self.decoy_groups.values())} harmonic decoy candidates in "
                f"{len(self.decoy_groups)} (observation, period) classes")

    def witness(self, key: tuple[Hashable, int]) -> _Witness | None:
        """The preferred verified decoy for this (observation, period), checking Spot in preference order."""
        if key in self.witness_cache:
            return self.witness_cache[key]
        best = None
        for _, _, gamma, xi, k in self.decoy_groups.get(key, []):
            self.search.tick()
            if self.search.satisfies(self.inst.decoy_mission(gamma), xi):
                best = _Witness(gamma, xi, k)
                break
        self.witness_cache[key] = best
        return best

    def first_opaque(self, out: _Report) -> tuple[_Run, _Witness] | None:
        """The first candidate ρ (objective order) satisfying the mission with a verified decoy."""
        examined = 0
        for run in self.rho_candidates:
            self.lower[:] = [run.j_pi]  # every earlier candidate is proven not opaque
            self.search.tick()
            key = (run.observation, run.period)
            if key not in self.decoy_groups:
                continue
            examined += 1
            if not self.search.satisfies(self.inst.mission, run):
                continue
            w = self.witness(key)
            if w is None:
                continue
            out.stats["rho_examined"] = examined
            return run, w
        out.stats["rho_examined"] = examined
        self.lower.clear()
        return None

    def why_infeasible(self) -> str:
        """The first opacity condition no run within the bounds meets."""
        inst, search, decoys, mission = self.inst, self.search, self.decoys, self.inst.mission
        if not any(search.satisfies(mission, r) for r in self.rho_candidates):
            return f"no run satisfies φ ∧ GF π = {mission} within the bounds"
        if self.decoy_with_gamma_visits == 0:
            return (f"no run satisfies φ ∧ GF π ∧ GF γ for any γ in {decoys}: no run satisfying GF π visits a decoy "
                    "proposition in its loop within the bounds")
        if not any(
            search.satisfies(inst.decoy_mission(g), r)
            for r in self.rho_candidates for g in decoys if not math.isinf(surveillance_cost(inst, r.lasso, g))
        ):
            return f"no run satisfies φ ∧ GF π ∧ GF γ for any γ in {decoys} within the bounds"
        if not self.decoy_groups or all(self.witness(key) is None for key in self.decoy_groups):
            return ("decoy runs satisfy φ ∧ GF π ∧ GF γ, but none has J_ξ(π) = k·J_ξ(γ) for an integer k ≥ 1 "
                    "within the bounds")
        # unreachable: a verified decoy ξ is itself an opaque ρ (with witness ξ)
        return "decoys exist but none matches the observation and period of any ρ"
