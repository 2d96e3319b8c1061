"""The station engine's lexicographic search: levels ``λ`` of ``J_ρ`` upwards, each level's candidate periods
upwards, one search horizon at a time (docs/stations.md).  A level is a set of candidate ``(E, P)`` pairs from the
ρ-loop period sets and the decoy oracle's upper sets; each candidate is decided by building ρ (cheap) and then asking
the oracle for a decoy."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from milp_opacity import progress
from milp_opacity.engines.stations.milp import cheapest_by_milp
from milp_opacity.engines.stations.oracle import Answer
from milp_opacity.engines.stations.run import Level, StationRun
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.segments import RhoLoops, SegmentGraph
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.plan import Plan
from milp_opacity.solvers.plan_builder import build_plan, plan_key


def scan_periods(sets: dict[int, UPSet], lo: int, hi: float) -> Any:
    """Periods ``lo ≤ P ≤ hi`` in the union of ``sets``, ascending, with the observations holding them."""
    p = lo
    while True:
        nxt = [(s.min_geq(p), e) for e, s in sets.items()]
        nxt = [(q, e) for q, e in nxt if q is not None and q <= hi]
        if not nxt:
            return
        q = min(x for x, _ in nxt)
        yield q, [e for x, e in nxt if x == q]
        p = q + 1


def more_beyond(sets: dict[int, UPSet], hi: float) -> bool:
    return any(s.min_geq(int(hi) + 1) is not None for s in sets.values()) if not math.isinf(hi) else False


@dataclass
class LevelSearch:
    """A level's candidate sets and where its scan stands (levels are resumed when the horizon grows)."""

    level: Level
    loops: RhoLoops
    sets: dict[int, UPSet]
    next_p: int = 1
    first_open: int | None = None
    done: bool = False  # every candidate decided (or a plan found)


def lexicographic_search(run: StationRun, segs: SegmentGraph, prefixes: Any, observations: list[int],
                          j_star: int, decide: Callable[[StationRun, LevelSearch], None] | None = None) -> None:
    """Walk ``λ`` (candidate values of ``J_ρ``) upwards and, at each, its candidate periods upwards, one search
    horizon at a time: every level below the incumbent's ``J`` is scanned up to the horizon before the
    horizon grows, so a time limit always leaves the largest bounded claim the time allowed.

    ``decide(run, ls)`` scans one level up to the horizon (default :func:`search_level`, candidate by
    candidate; ``formulation="synthesizer"`` passes one MILP per level, engines/stations/synthesizer_milp.py)."""
    decide = search_level if decide is None else decide
    lam_values = segs.all_weights()
    obs_set = set(observations)
    searches: dict[int, LevelSearch] = {}
    while run.incumbent is not None:
        lam = lam_values.min_geq(j_star)
        open_below = open_infinite = False
        while lam is not None and run.incumbent is not None and lam <= run.incumbent.J_rho:
            if run.out_of_time():
                return
            ls = searches.get(lam)
            if ls is None:
                rl = RhoLoops(segs, prefixes, lam)
                sets = {e: rl.periods(e) & run.oracle.upper_set(e) for e in rl.observations() & obs_set}
                sets = {e: st for e, st in sets.items() if st}
                level = Level(lam, sets={str(sorted(run.oracle.names_of(e))): str(st) for e, st in sets.items()},
                              observations=sets)
                run.levels.append(level)
                ls = searches[lam] = LevelSearch(level, rl, sets)
            if not ls.done:
                progress.report("stations", best=run.incumbent.J_rho, bound=lam, level=run.horizon)
                decide(run, ls)
                if run.stopped is not None:
                    return
                open_below = open_below or not ls.done
                open_infinite = open_infinite or (not ls.done and lam < run.incumbent.J_rho
                                                  and any(not st.is_finite() for st in ls.sets.values()))
            if ls.level.plan_period is not None:
                break  # a plan at this λ: larger λ cannot do better
            lam = lam_values.min_geq(lam + 1)
        inc = run.incumbent
        if inc is not None and inc.J_rho in searches:
            run.incumbent_level_exact = searches[inc.J_rho].level.upto >= inc.period - 1
        if not open_below or (run.global_only and open_infinite) or not run.widen():
            return  # (global_only: such a level is never done, so no answer here can be global)


def search_level(run: StationRun, ls: LevelSearch) -> None:
    """Scan one level's candidates from where it stopped up to the horizon (and below the incumbent's period
    at the incumbent's own λ); the first period with a plan ends the level.  ``upto`` is kept as the largest
    period up to which every candidate was decided without a plan."""
    inst, level = run.instance, ls.level
    inc = run.incumbent
    cap = (inc.period - 1) if inc is not None and level.lam == inc.J_rho else math.inf
    hi = min(cap, run.horizon)
    for p, es in scan_periods(ls.sets, ls.next_p, hi):
        plans: list[Plan] = []
        alive: list[int] = []  # observations at p with a ρ and a decoy (or undecided): all an opaque plan can show
        for e in es:
            if run.out_of_time():
                level.upto = max(level.upto, p - 1) if ls.first_open is None else ls.first_open - 1
                return
            level.checked += 1
            rho = build_rho(run, ls.loops, e, p)  # ρ first: cheap, and a refuted ρ needs no decoy question
            if rho == "undecided" or rho is None:
                if rho == "undecided":
                    alive.append(e)
                    ls.first_open = p if ls.first_open is None else ls.first_open
                continue
            ans: Answer = run.oracle.ask(e, p, run.horizon)
            if ans.outcome != "none":
                alive.append(e)
            if ans.outcome == "undecided":
                run.undecided.append(f"decoy E={sorted(run.oracle.names_of(e))} P={p}: {ans.how}")
                ls.first_open = p if ls.first_open is None else ls.first_open
            elif ans.outcome == "found":
                assert ans.decoy is not None and ans.gamma is not None and isinstance(rho, Lasso)
                plans.append(build_plan(inst, rho, ans.decoy, ans.gamma))
                run.offer(plans[-1], f"λ = {level.lam}, P = {p} (decoded loop)")  # kept whatever the MILP does
                best_loop = cheapest_by_milp(run, ls.loops, e, p) if run.prefix_milp else None
                if best_loop is not None:
                    plans.append(build_plan(inst, best_loop, ans.decoy, ans.gamma))
        if plans:
            run.offer(min(plans, key=lambda pl: plan_key(inst, pl)), f"λ = {level.lam}, P = {p}")
            level.plan_period, level.plan_observations = p, alive
            level.upto = p - 1 if ls.first_open is None else ls.first_open - 1
            ls.done = True
            return
    finished = math.isinf(hi) or hi == cap or not more_beyond(ls.sets, hi)
    reached = math.inf if finished else hi
    level.upto = reached if ls.first_open is None else ls.first_open - 1
    ls.next_p = int(hi) + 1 if not math.isinf(hi) else ls.next_p
    ls.done = finished


def build_rho(run: StationRun, rl: RhoLoops, e: int, p: int) -> Lasso | str | None:
    """A primitive loop of weight ``p`` with every segment ≤ λ showing ``e``, with its cheapest fitting prefix
    (None: there is none; "undecided").  The cheapest loops decoded first; if none of them is primitive,
    the exact count (:meth:`RhoLoops.build_exact`) decides whether any loop of that weight is."""
    for _, end, row in rl.candidates(e, p):
        rho = rl.build(end, row, p)
        if rho is not None:
            return rho
    outcome, rho = rl.build_exact(e, p)
    if outcome == "undecided":
        run.undecided.append(f"rho E={sorted(run.oracle.names_of(e))} P={p}: primitive loops exist but none was drawn")
        return "undecided"
    return rho
