"""The ``set`` model as a relaxation of the ``sequence`` model (docs/formulation.md, "The sequence model").

Equal words show equal sets, so every run that is opaque to the ``sequence`` intruder is
opaque to the ``set`` one with the same ``(J_rho, P, prefix cost)``.  The station engine
answers the ``set`` model for every period, usually in a second even on maps, and each of its
global answers says something global about the ``sequence`` model:

* ``set`` infeasible for every period ⇒ ``sequence`` infeasible for every period;
* ``set`` optimum ``(J, P, c)`` ⇒ every ``sequence``-opaque run has a key ``≥ (J, P, c)``: ``J``
  is a global lower bound on ``J_rho``, and if the ``set`` optimum's own ``rho`` has a decoy
  with its word and period (its own decoy, the set decoy, a single-visit or exact decoy
  on rho's word product) it *is* the ``sequence`` optimum;
* a bounded ``set`` answer still gives its global lower bound on ``J_rho``.

Where the plain ``set`` model leaves the answer open (a global optimum whose rho shows no decoy's
word), the same is asked of the *bigram* ``set`` model (``reduce/letter_history.py``): an intruder
that also sees which letter pairs recur in the word, still a relaxation and stronger; its global
answers are used the same way (docs/formulation.md step 0 (e)).

Where a sequence-opaque plan is known (``seed``) above the floor, the letter-synchronised pairs
(``reduce/letter_sync.py``) may refute every ``J_rho`` below it for every period (docs/formulation.md
step 0 (g)); a plan whose ``J`` then equals the floor and whose period equals its ``J`` is the optimum.

Only global facts are used; nothing here is a heuristic.  The lazy sequence engine then runs
with the lower bound (or does not run, when the answer is already proven).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from milp_opacity import limits, progress
from milp_opacity.decode.runs import harmonic_decoy
from milp_opacity.engines.decoy_search import BitsetTooLarge
from milp_opacity.engines.sequence.decoys import best_own_decoy, certified_plan, prefix_claim, word_decoy
from milp_opacity.engines.stations.oracle import DecoyOracle
from milp_opacity.errors import PeriodSetTooLarge, UnsupportedError
from milp_opacity.limits import TimeLimitReached
from milp_opacity.reduce.letter_history import HistoryLift, lift_history, project
from milp_opacity.reduce.letter_sync import SyncRefutation, refute_level
from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers.plan_builder import build_plan, plan_key
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")

SHARE = 0.25
"""Share of a time limit the set relaxation may use (the lazy sequence engine gets the rest) ..."""
CAP = 3.0
"""... and at most this many seconds (also without a time limit): it is a shortcut, the proof is elsewhere.
The station engine proves most set instances in well under a second; one it cannot prove would otherwise keep
deciding candidate periods one at a time (seeds 1017, 1025, 1035 of the 200-seed differential test use any
budget they get: 3 s or 15 s, for nothing)."""
CAP_LARGE = 15.0
LARGE_STATES = 1_000
"""On maps of at least ``LARGE_STATES`` states the stage may use ``CAP_LARGE`` plus ``CAP_PER_STATE`` seconds per
state instead, and ``SHARE_LARGE`` of a limit: there the station reduction alone takes seconds (a road network of
2,945 junctions: 9.7 s to the set optimum, which has a decoy with its word, so that is the sequence answer for every
period; with 3 s the stage stopped in its decoy period sets and the lazy engine, on a 5,883-state product, ended at
the time limit with no plan)."""
CAP_PER_STATE = 1e-3
"""The reduction grows with the map, so a fixed cap only moves the cliff: ``case_chain_seq`` 16,384 (98,308
states) needs 50 s of stage and has its global optimum from it; with a fixed 15 s the lazy engine got a
1.2-million-row model and ended at any limit with no plan."""
SHARE_LARGE = 0.75
"""Share of a limit the stage may use on large maps: the lazy engine that gets the rest proves nothing at that
size (its largest global proofs in the benchmarks are on products of a few hundred states), so the stage, the only
engine that scales, gets most of it; a stage that ends early leaves the rest to the lazy engine as before."""
WORD_CAP = 3.0
"""Seconds a relaxation's optimum may spend looking for a decoy with its rho's word (within the stage's budget):
on 20×20 maps that search took 9–37 s when it had no cap of its own."""
LIFT_CAP = 8.0
"""Seconds the bigram lift may run after the plain stage without a time limit.  It runs only after a global plain
optimum that is not sequence-opaque (where the plain engine is bounded, the lift, with the same structure and more
states, is bounded too), and both stop as soon as a level below their incumbent has infinitely many open candidate
periods (``global_only``): only global answers are used, and such a level is never done.  Measured: ``grid_seq``
6 is settled in 1.7 s, the case study's lift stops after 0.8 s."""
LIFT_CAP_LIMITED = 15.0
"""Under a time limit, seconds from the start of the relaxation (the plain stage's time included) the lift may run
until, and at most ``SHARE`` of the limit: the lift settles most maps it can settle in 4–8 s (``gridmap_random``
50 s0: 3.3 s of plain stage, then 4.5 s of lift, proven 0.2 s before an 8-s cap, and lost to it with a second
solve on the machine), so a solve given a minute gives it room."""
LIFT_MAX_STATES = 100_000
"""The bigram lift is not built above this many states (it multiplies states by the letters seen before them)."""
SYNC_CAP = 3.0
"""Seconds the letter-synchronised check may take (it is linear in the map where it applies: 0.05 s on
``case_chain_seq`` 650, 3,904 states; where rho's walks are not fixed by their words it gives up early)."""
LINEAR_CAP_PER_STATE = 3e-5
"""Seconds per state added to ``WORD_CAP`` and ``SYNC_CAP``: both checks are linear in the map, so a fixed cap is a
size cliff (``case_chain_seq`` 65,536, 393,220 states: the letter-synchronised check needs about 4 s, and without
it the set optimum's lower bound is all step 0 proves)."""


def linear_cap(cap: float, num_states: int) -> float:
    """``cap`` plus :data:`LINEAR_CAP_PER_STATE` per state: the time a check linear in the map may take."""
    return cap + LINEAR_CAP_PER_STATE * num_states



@dataclass
class SetRelaxation:
    """What the ``set`` model proved for a ``sequence`` instance."""

    result: Result | None = None  # a final, global answer for the sequence instance
    floor: float | None = None  # a global lower bound on J_rho
    stats: dict[str, Any] = field(default_factory=dict)
    own_decoy: Plan | None = None  # the best run found that is its own decoy (rho = xi): sequence-opaque as it is
    seed: Plan | None = None  # the best sequence-opaque plan found: own_decoy, or a relaxation's plan with a word decoy
    seed_from: str = ""  # where ``seed`` came from, for the result's message
    key_floor: tuple[int, int] | None = None  # a global lower bound on (J_rho, P) of every sequence-opaque plan
    decoy_oracle: DecoyOracle | None = None  # the plain stage's station decoy oracle: exact set-model (E, P) answers
    j_star: float | None = None  # the unconstrained optimum (the set stage's)
    milp_solve_time: float = 0.0  # seconds its station engines spent in MILP backends (the answer's solve_time)


def stage_budget(num_states: int, time_limit: float | None) -> float:
    """Seconds the plain stage may use on a map of ``num_states`` states (see ``CAP``, ``CAP_LARGE``)."""
    if num_states < LARGE_STATES:
        cap, share = CAP, SHARE
    else:
        cap, share = CAP_LARGE + CAP_PER_STATE * num_states, SHARE_LARGE
    return cap if time_limit is None else min(cap, share * time_limit)


def set_relaxation(instance: Instance, *, solver: str, time_limit: float | None, threads: int | None,
                   verbose: bool, max_iterations: int, decode_budget: int) -> SetRelaxation:
    """Solve the ``set`` version with the station engine, then its bigram lift, and keep what holds here."""
    t0 = time.perf_counter()
    out = SetRelaxation()
    budget = stage_budget(instance.num_states, time_limit)
    kw = dict(solver=solver, threads=threads, verbose=verbose, max_iterations=max_iterations,
              decode_budget=decode_budget, time_limit=time_limit, t_all=t0)
    done = _stage(instance, out, None, budget, t0, **kw)
    out.stats.update(out.stats.pop("stage", {}))
    if not done and out.seed is not None and not _synced(out):  # cheap; settles what the lift cannot (case study)
        done = _letter_sync(instance, out, solver, time_limit, t0)
    if not done and out.stats.get("set_status") == Status.OPTIMAL.value:
        used = time.perf_counter() - t0
        budget2 = LIFT_CAP if time_limit is None else min(LIFT_CAP_LIMITED, SHARE * time_limit) - used
        lift = lift_history(instance, 2, max_states=LIFT_MAX_STATES) if budget2 > 0.2 else None
        if lift is None:
            out.stats["bigrams"] = {"outcome": "not run (" + ("no time left" if budget2 <= 0.2 else
                                                              f"lift above {LIFT_MAX_STATES} states") + ")"}
        else:
            _stage(instance, out, lift, budget2, time.perf_counter(), **kw)
            out.stats["bigrams"] = out.stats.pop("stage", {})
            if out.result is None and "outcome" in out.stats["bigrams"]:
                out.stats["outcome"] = out.stats["bigrams"]["outcome"]
    if out.result is None and out.seed is not None and not _synced(out):
        _letter_sync(instance, out, solver, time_limit, t0)  # the lift found a better seed
    if out.own_decoy is not None:
        out.stats["own_decoy"] = {"J_rho": out.own_decoy.J_rho, "period": out.own_decoy.period}
    out.stats["time"] = round(time.perf_counter() - t0, 3)
    log.info("set relaxation: %s (%.2f s)", out.stats.get("outcome"), out.stats["time"])
    if out.result is not None:
        if out.result.plan is not None:  # the relaxation's answer is a plan of this model
            progress.report("set relaxation", best=out.result.plan.J_rho, bound=out.result.bound)
        out.result.stats["set_relaxation"] = out.stats
        out.result.wall_time = time.perf_counter() - t0
        out.result.settle_scope()
    return out


def _synced(out: SetRelaxation) -> bool:
    """Has the letter-synchronised check already run for the current seed?"""
    return out.seed is not None and out.stats.get("letter_sync", {}).get("seed") == _key(out.seed)


def _stage(instance: Instance, out: SetRelaxation, lift: HistoryLift | None, budget: float, t0: float, *,
           solver: str, threads: int | None, verbose: bool, max_iterations: int,
           decode_budget: int, time_limit: float | None, t_all: float) -> bool:
    """One relaxation (the ``set`` model, or its bigram lift) on the station engine; True if it settled the answer.

    Writes its facts into ``out``: a global result, a higher floor, a better own-decoy run; its
    statistics into ``out.stats["stage"]``.
    """
    from milp_opacity.engines.stations.solve import solve_stations

    model = "set model" if lift is None else "bigram set model"
    target = instance.with_options(observation="set") if lift is None else lift.instance
    hidden = frozenset() if lift is None else lift.loop_only
    back: Callable[[Lasso], Lasso] = (lambda r: r) if lift is None else (lambda r: project(lift, r))
    collect: dict[str, Any] = {}
    stats: dict[str, Any] = {}
    out.stats["stage"] = stats
    if lift is not None:
        stats["lift"] = {"states": lift.instance.num_states, "edges": lift.instance.num_edges,
                         "grams": len(lift.grams)}
    te = time.perf_counter()
    try:  # the budget is a deadline for every phase (construction included), not only for the search
        with limits.active(limits.Deadline.after(max(0.0, budget))), progress.relaxation("set relaxation"):
            r = solve_stations(target, solver=solver, time_limit=budget, verbose=verbose,
                               max_iterations=max_iterations, decode_budget=decode_budget, threads=threads,
                               collect=collect, prefix_hidden=hidden,
                               global_only=True,  # only global answers are used: stop when none is in reach
                               prefix_milp=lift is None)  # the lift's prefix costs do not transfer
    except (UnsupportedError, PeriodSetTooLarge) as exc:
        stats.update(outcome=f"not applicable ({exc})", time=round(time.perf_counter() - t0, 3))
        return False
    except TimeLimitReached as exc:  # its budget ran out while building: nothing global from it
        stats.update(outcome=f"stopped by its budget ({budget:.1f} s) in {exc.phase}",
                     time=round(time.perf_counter() - t0, 3))
        _keep_own_decoys(instance, out, collect, back)
        return False
    stats["engine_time"] = round(time.perf_counter() - te, 3)
    out.milp_solve_time += r.solve_time
    if lift is None and isinstance(collect.get("oracle"), DecoyOracle):
        out.decoy_oracle = collect["oracle"]
        out.decoy_oracle.exact = None  # its exact model's deadline was this stage's; the lazy engine has its own
    out.j_star = r.J_star if out.j_star is None else out.j_star
    stats.update(set_status=r.status.value, set_J_rho=r.objective, set_period=r.plan.period if r.plan else None)
    _keep_own_decoys(instance, out, collect, back)
    if r.status is Status.INFEASIBLE:  # global: no decoy at all, whatever the intruder sees
        res = Result(method="milp", status=Status.INFEASIBLE, termination=Termination.COMPLETED, solver=solver,
                     J_star=r.J_star, bound=r.bound)
        res.message = (f"no opaque plan for any period: the {model} has none (proven for every period), and a run "
                       "opaque to the sequence intruder would be opaque to it" + (f" ({r.message})" if r.message else ""))
        out.result = res
        stats.update(outcome=f"infeasible for every period ({model})", time=round(time.perf_counter() - t0, 3))
        return True
    ctx = _StageContext(instance, out, model, lift, back, solver, threads, budget, t0, stats, time_limit, t_all)
    if r.status is Status.OPTIMAL and r.plan is not None:
        if _from_optimum(ctx, r):
            return True
    else:
        _from_bounded(ctx, r)
    stats["time"] = round(time.perf_counter() - t0, 3)
    return False


@dataclass
class _StageContext:
    """One stage's inputs, shared by the functions that read its station-engine result."""

    instance: Instance
    out: SetRelaxation
    model: str  # "set model" or "bigram set model", for messages
    lift: HistoryLift | None
    back: Callable[[Lasso], Lasso]  # a relaxation's run as a run of the instance
    solver: str
    threads: int | None
    budget: float
    t0: float
    stats: dict[str, Any]
    time_limit: float | None  # the whole solve's, and when the relaxation started (the letter-sync check's budget)
    t_all: float

    def word_decoy(self, r: Result) -> Plan | None:
        """The relaxation's plan, projected: sequence-opaque if its rho has a decoy showing its word, else None."""
        assert r.plan is not None and r.plan.xi is not None and r.plan.gamma is not None
        found = build_plan(self.instance, self.back(r.plan.rho), self.back(r.plan.xi), r.plan.gamma)
        return _sequence_opaque(self.instance, found, self.solver, self.threads,
                                min(self.budget, time.perf_counter() - self.t0
                                    + linear_cap(WORD_CAP, self.instance.num_states)), self.t0)


def _from_optimum(ctx: _StageContext, r: Result) -> bool:
    """A relaxation optimum: a floor (and a key floor if global); the answer if its rho has a word decoy."""
    out, lift, model = ctx.out, ctx.lift, ctx.model
    assert r.plan is not None
    out.floor = max(out.floor or 0, r.plan.J_rho)
    if not r.bounds:  # a global optimum: no opaque plan of the relaxation, hence of this model, has a smaller key
        key = (int(r.plan.J_rho), int(r.plan.period))
        out.key_floor = key if out.key_floor is None else max(out.key_floor, key)
    best = out.own_decoy
    if best is not None and (best.J_rho, best.period) == (r.plan.J_rho, r.plan.period):
        plan: Plan | None = best  # a run that is its own decoy with the relaxation's optimum key
    else:
        if out.seed is not None and out.seed.J_rho > r.plan.J_rho and not _synced(out):
            # the letter-synchronised check first: linear where it applies, and if it refutes every J_rho below
            # the seed's, the relaxation's rho (lighter) cannot have a decoy with its word: no search for one
            if _letter_sync(ctx.instance, out, ctx.solver, ctx.time_limit, ctx.t_all):
                return True
            if (out.floor or 0) > r.plan.J_rho:
                ctx.stats["outcome"] = out.stats.get("outcome", f"global lower bound J_rho ≥ {out.floor}")
                return False
        plan = ctx.word_decoy(r)
    if plan is None:
        ctx.stats["outcome"] = (f"global lower bound J_rho ≥ {out.floor} ({model} optimum; no decoy showing its "
                                "rho's word found)")
        return False
    res = Result(method="milp", status=Status.OPTIMAL, termination=Termination.COMPLETED, solver=ctx.solver,
                 J_star=r.J_star, plan=plan, objective=plan.J_rho, bound=plan.J_rho, gap=0.0)
    res.message = (f"the {model}'s optimum (proven for every period) has a decoy with its word: it is the "
                   "sequence optimum too (a sequence-opaque run is opaque to that model with the same key"
                   + ("" if lift is None else "; docs/formulation.md, step 0 (e)") + ")")
    tie = dict(r.stats.get("tie_breaks", {}))
    if tie:  # the relaxation's prefix claim covers this plan only if its prefix costs the same (or 0)
        if plan.prefix_cost != 0 and (tie.get("prefix_cost") != "proven" or lift is not None
                                      or plan.prefix_cost != r.plan.prefix_cost):
            tie["prefix_cost"] = ("the plan's own prefix; a cheaper prefix showing the same word may exist: "
                                  "not proven minimal (docs/semantics.md)")
        res.stats["tie_breaks"] = tie
    out.result = res
    ctx.stats.update(outcome="sequence optimum = " + ("set" if lift is None else "bigram set model") + " optimum",
                     time=round(time.perf_counter() - ctx.t0, 3))
    return True


def _from_bounded(ctx: _StageContext, r: Result) -> None:
    """A relaxation answer that is not a global optimum: its lower bound, and its plan as a seed if word-opaque."""
    out = ctx.out
    if r.bound is not None and r.bound > (out.floor or 0):
        out.floor = r.bound
    ctx.stats["outcome"] = f"{ctx.model} {r.status.value}: lower bound {out.floor}"
    if r.plan is not None and r.plan.xi is not None and r.plan.gamma is not None:
        # not a proof, but a plan: if its rho has a decoy with its word, it is a sequence-opaque plan to start from
        plan = ctx.word_decoy(r)
        if plan is not None and _offer_seed(ctx.instance, out, plan, f"the {ctx.model}'s plan, with a decoy showing "
                                                                     "its word"):
            ctx.stats["word_decoy_plan"] = {"J_rho": plan.J_rho, "period": plan.period}


def _key(plan: Plan) -> list[int]:
    return [int(plan.J_rho), int(plan.period)]


def _letter_sync(instance: Instance, out: SetRelaxation, solver: str, time_limit: float | None, t0: float) -> bool:
    """Refute ``J_rho < J_seed`` for every period with the letter-synchronised pairs; True if that settles the answer."""
    seed = out.seed
    assert seed is not None
    level = int(seed.J_rho) - 1
    if out.floor is not None and out.floor > level:  # the seed's J is the floor already
        return False
    # its own cap, not the stage's share: it is cheap where it applies and gives up early where it does not
    cap = linear_cap(SYNC_CAP, instance.num_states)
    budget = cap if time_limit is None else min(cap, max(0.0, 0.9 * time_limit - (time.perf_counter() - t0)))
    got = _refute(instance, level, budget)
    if got is None:
        out.stats["letter_sync"] = {"level": level, "seed": _key(seed),
                                    "outcome": f"stopped by its budget ({budget:.1f} s)"}
        return False
    out.stats["letter_sync"] = dict(got.summary(), seed=_key(seed))
    if not got.refuted:
        return False
    j = int(seed.J_rho)
    out.floor = j
    out.key_floor = (j, j) if out.key_floor is None else max(out.key_floor, (j, j))  # P >= J_rho always
    out.stats["outcome"] = f"global lower bound J_rho ≥ {j} (letter-synchronised pairs: {got.reason})"
    if seed.period != j:  # the lazy engine proves the period, with this floor
        return False
    res = Result(method="milp", status=Status.OPTIMAL, termination=Termination.COMPLETED, solver=solver,
                 J_star=out.j_star, plan=seed, objective=seed.J_rho, bound=seed.J_rho, gap=0.0)
    res.message = (f"{got.reason} (letter-synchronised pairs, docs/formulation.md step 0 (g)); this plan ({out.seed_from}) "
                   f"has J_rho = {j} and period {j}, the least period a run with that J_rho can have: it is the "
                   "sequence optimum for every period")
    res.stats["tie_breaks"] = {"J_rho": "proven", "period": "proven", "prefix_cost": prefix_claim(
        seed, "the plan's own prefix; a cheaper prefix showing the same word may exist")}
    out.result = res
    out.stats["outcome"] = f"sequence optimum = the seed, J_rho = P = {j} (letter-synchronised pairs)"
    return True


def _refute(instance: Instance, level: int, budget: float) -> SyncRefutation | None:
    """:func:`refute_level` within ``budget`` seconds; None if they ran out."""
    try:
        with limits.active(limits.Deadline.after(budget)):
            return refute_level(instance, level)
    except TimeLimitReached:
        return None


def _keep_own_decoys(instance: Instance, out: SetRelaxation, collect: dict[str, Any],
                     back: Callable[[Lasso], Lasso]) -> None:
    """The stage's runs that are their own decoys, mapped back and certified here; the best one overall is kept."""
    own = best_own_decoy(instance, [(back(p.rho), p.gamma) for p in collect.get("own_decoys", [])])
    if own is not None and (out.own_decoy is None or plan_key(instance, own) < plan_key(instance, out.own_decoy)):
        out.own_decoy = own
        _offer_seed(instance, out, own, "a run that is its own decoy (rho = xi, found by the set model's station engine)")


def _offer_seed(instance: Instance, out: SetRelaxation, plan: Plan, origin: str) -> bool:
    """Keep ``plan`` (certified, sequence-opaque) as the lazy engine's first incumbent if it beats the one kept."""
    if out.seed is not None and plan_key(instance, plan) >= plan_key(instance, out.seed):
        return False
    out.seed, out.seed_from = plan, origin
    progress.report("set relaxation", best=plan.J_rho, period=plan.period)  # a plan of this model: a "best"
    return True


def _sequence_opaque(inst: Instance, plan: Plan, solver: str, threads: int | None, cap: float,
                     t0: float) -> Plan | None:
    """The set optimum's rho with a decoy showing rho's word and period (certified), or None."""
    rho = plan.rho
    decoys = list(inst.decoys)
    candidates: list[tuple[Lasso, str]] = []
    if plan.xi is not None and plan.gamma is not None:
        candidates.append((plan.xi, plan.gamma))
    gamma = harmonic_decoy(inst, list(rho.loop), decoys)
    if gamma is not None:
        candidates.append((rho, gamma))
    for xi, gm in candidates:
        got = certified_plan(inst, rho, xi, gm)
        if got is not None:
            return got
    try:
        with limits.active(limits.Deadline.after(max(0.0, cap - (time.perf_counter() - t0)))):
            return word_decoy(inst, plan, solver, threads, cap, t0)
    except TimeLimitReached:  # the cap (or the solve's own limit): no shortcut, the lazy engine decides
        return None
    except (BitsetTooLarge, PeriodSetTooLarge) as exc:  # rho's word product too large for the exact decoy search
        log.info("no word decoy search for the relaxation's plan: %s", exc)
        return None


def letter_sync_after(instance: Instance, result: Result, t_start: float, time_limit: float | None) -> None:
    """A lazy plan above its lower bound: refute every lower J_rho for every period (step 0 (g)), if that applies."""
    plan = result.plan
    if plan is None or result.bound is None or result.bound >= plan.J_rho or (
            result.status is Status.OPTIMAL and not result.bounds):
        return
    left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
    cap = linear_cap(SYNC_CAP, instance.num_states)
    budget = cap if left is None else min(cap, left)
    got = _refute(instance, int(plan.J_rho) - 1, budget) if budget > 0 else None
    if got is None:
        return
    result.stats["letter_sync"] = got.summary()
    if not got.refuted:
        return
    result.bound, result.gap = plan.J_rho, 0.0
    if plan.period == plan.J_rho:  # P >= J_rho always: no plan with this J has a shorter period
        result.status, result.bounds = Status.OPTIMAL, {}
        tie = dict(result.stats.get("tie_breaks") or {})
        tie.update(J_rho="proven", period="proven")
        tie.setdefault("prefix_cost", prefix_claim(plan, "cheapest prefix for the loop found"))
        result.stats["tie_breaks"] = tie
        result.message = (f"{got.reason}, and this plan has P = J_rho = {plan.J_rho}: the optimum for every period "
                          "(letter-synchronised pairs, docs/formulation.md step 0 (g))"
                          + ("; the search: " + result.message if result.message else ""))
    else:
        result.message += (("; " if result.message else "") + f"J_rho = {plan.J_rho} is optimal for every period "
                           f"({got.reason}: letter-synchronised pairs, docs/formulation.md step 0 (g)); the period "
                           "is proven only as stated")
