"""``formulation="stations"`` (the default of ``method="milp"``): the station engine.

The map is compressed to its stations with every achievable travel time between them
(:mod:`milp_opacity.reduce.stations`); on that small graph the periods ρ can have with ``J_ρ ≤ λ`` and
observation ``E`` (:class:`~milp_opacity.reduce.segments.RhoLoops`) and the periods a decoy can have
(:class:`~milp_opacity.reduce.decoys.DecoySets`) are *ultimately periodic sets*, exact for every period.
Their intersection lists, for each threshold ``λ``, the only periods at which an opaque plan with
``J_ρ ≤ λ`` can exist; the engine walks ``(λ, P)`` in lexicographic order and decides each candidate
exactly — the decoy by the oracle (:mod:`milp_opacity.engines.stations.oracle`: single-visit witness,
else the exact decoy MILP), ρ by decoding a loop of the candidate's weight and checking it is primitive.
A ``λ`` whose candidate set is empty is refuted for *every* period; a finite candidate set is refuted by
refuting each member; an infinite one only up to the search horizon, which the result then reports as a
bound (docs/formulation.md, "Station engine", has the theorem and its proof).  Every plan is certified.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

from milp_opacity import limits
from milp_opacity.buchi.translate import buchi
from milp_opacity.engines.stations.levels import lexicographic_search, more_beyond, scan_periods
from milp_opacity.engines.stations.milp import backend_failure, final_level_by_milp, prefix_claim
from milp_opacity.engines.stations.oracle import DecoyOracle, ExactFallback
from milp_opacity.engines.stations.prefix_bound import prefix_pass
from milp_opacity.engines.stations.run import StationRun
from milp_opacity.limits import TimeLimitReached, stop_termination
from milp_opacity.reduce.decoys import DecoySets
from milp_opacity.reduce.event_search import EventGraph
from milp_opacity.reduce.prefixes import StationPrefixes, station_prefixes
from milp_opacity.reduce.segments import SegmentGraph
from milp_opacity.reduce.stations import StationGraph, build_station_graph
from milp_opacity.runs.plan import Plan
from milp_opacity.runs.semantics import observed_set
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Result, Status, Termination
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.stations")


def station_horizon(sg: StationGraph, j_star: int) -> int:
    """A first period bound from the stations: twice the weight of the longest simple station cycle that
    uses each station's dearest cheapest stretch (the station analogue of ``2·Σ_q max out-weight``)."""
    total = 0
    for s in range(len(sg.stations)):
        mins = [sg.arcs[a].weights.min() for a in sg.out_arcs[s]]
        total += max((m for m in mins if m is not None), default=0)
    return max(2 * total, 2 * j_star, 8)


def solve_stations(instance: Instance, *, solver: str = "highs", time_limit: float | None = None,
                   max_period: int | None = None, verbose: bool = False, max_iterations: int = 500,
                   decode_budget: int = 200_000, threads: int | None = None,
                   write_model: str | None = None, collect: dict[str, Any] | None = None,
                   prefix_hidden: frozenset[str] = frozenset(), global_only: bool = False,
                   prefix_milp: bool = True, level_search: Callable[..., None] | None = None,
                   formulation: str = "stations") -> Result:
    """The station engine (module docstring); raises UnsupportedError when the map cannot be compressed.

    ``collect`` (a dict) receives ``own_decoys``: the decoys offered as plans by themselves (ρ = ξ), filled
    as they are found, so a caller keeps them even when the solve stops (the sequence model reuses them:
    a run that is its own decoy shows its own word); and ``oracle``, the station decoy oracle (the sequence
    model asks it the ``set`` question "a decoy with this ``(E, P)``?" before its word question).

    ``prefix_hidden``: observable propositions the intruder counts only where a run shows them infinitely
    often (on its loop), for the letter-history relaxation of the sequence model
    (:mod:`milp_opacity.reduce.letter_history`).  The prefix table then leaves them out of its shown sets,
    every plan is checked in that semantics, and the exact decoy MILP (whole-run semantics) is not
    consulted: where the station sets cannot decide, the answer stays undecided.

    ``global_only``: stop widening the horizon once a level below the incumbent's ``J`` has infinitely many
    candidate periods left (it can never be done, so no answer can be global): for callers that want a
    global answer or nothing, quickly (the sequence model's relaxations).

    ``prefix_milp=False``: no station MILP for the cheapest prefix (the prefix-cost tie-break is then not
    proven; for the bigram lift, whose prefix costs do not transfer, and whose MILPs can be large).

    ``level_search(run, ls)``: how one level is scanned (default: candidate by candidate); ``formulation``
    names the engine in ``stats`` (``"synthesizer"``: one MILP per level, engines/stations/synthesizer_milp.py)."""
    from milp_opacity.engines.unconstrained import solve_unconstrained

    t0 = time.perf_counter()
    base = solve_unconstrained(instance)
    j_star = base.objective
    result = Result(method="milp", status=Status.UNKNOWN, termination=Termination.COMPLETED, solver=solver,
                    J_star=j_star)
    result.stats["formulation"] = formulation
    if base.status == Status.INFEASIBLE or j_star is None or math.isinf(j_star):
        result.status = Status.INFEASIBLE
        result.message = "no run satisfies φ ∧ GF π at all (" + (base.message or "unconstrained planner") + ")"
        result.wall_time = time.perf_counter() - t0
        return result
    tb = time.perf_counter()
    sg, names, obs_bits, prefixes, decoys, segs = _reduce(instance, prefix_hidden)
    result.build_time = time.perf_counter() - tb
    horizon = station_horizon(sg, int(j_star))
    if max_period is not None:
        horizon = min(horizon, max_period)
    exact = None if prefix_hidden else ExactFallback(instance, solver, time_limit, t0, verbose, max_iterations,
                                                     decode_budget)
    oracle = DecoyOracle(decoys, names, exact, EventGraph(sg, obs_bits, list(instance.decoys)), prefixes)  # type: ignore[arg-type]
    run = StationRun(instance, t0, time_limit, max_period, horizon, oracle, names, first_horizon=horizon,
               solver=solver, threads=threads, verbose=verbose, write_model=write_model, prefix_hidden=prefix_hidden,
               global_only=global_only, prefix_milp=prefix_milp)
    if collect is not None:
        collect["own_decoys"] = run.own_decoys
        collect["oracle"] = oracle  # its cached answers are exact set-model facts a caller may reuse
    result.stats["stations"] = sg.sizes() | {"segments": len(segs.segments), "decoy_loop_ends": len(decoys.ends),
                                             "first_horizon": horizon}
    log.info("stations: %s", result.stats["stations"])
    observations = sorted(decoys.observations())
    if not any(run.oracle.upper_set(e) for e in observations):
        result.status = Status.INFEASIBLE
        result.message = ("no decoy run exists at all: no closed walk through π and a decoy candidate is accepted "
                          "by φ ∧ GF π with a prefix (exact, for every period)")
        return _finish(result, run, t0)
    why = _gaps_rule_out_decoys(sg, obs_bits, segs, list(instance.decoys))  # type: ignore[arg-type]
    if why:
        result.status = Status.INFEASIBLE
        result.message = why
        return _finish(result, run, t0)
    _search(run, result, base.plan, segs, prefixes, observations, int(j_star), level_search)
    _report(result, run, j_star)
    backend_failure(result, run)
    return _finish(result, run, t0)


def _search(run: StationRun, result: Result, seed: Plan | None, segs: SegmentGraph, prefixes: StationPrefixes,
            observations: list[int], j_star: int, level_search: Callable[..., None] | None) -> None:
    """Cheap plans, the level-by-level search, the prefix MILP and bound: a stop keeps the incumbent."""
    try:
        _cheap_plans(run, seed, observations)
        if run.incumbent is None:
            _decoy_existence(run, observations)
        if run.incumbent is not None and run.stopped is None:
            lexicographic_search(run, segs, prefixes, observations, j_star, level_search)
        inc = run.incumbent
        if inc is not None and run.prefix_milp and (int(inc.J_rho), inc.period) not in run.milp_levels \
                and not run.out_of_time():
            final_level_by_milp(run, segs, prefixes)
        if inc is not None and run.stopped is None:
            run.prefix_bound = prefix_pass(run, observations)
    except (TimeLimitReached, KeyboardInterrupt) as stop:  # keep the incumbent; report what is proven
        run.stopped = Termination(stop_termination(stop)) if isinstance(stop, TimeLimitReached) \
            else Termination.INTERRUPTED
        result.stats["stopped_in"] = stop.phase if isinstance(stop, TimeLimitReached) else "interrupt"


def _reduce(instance: Instance, prefix_hidden: frozenset[str]) -> tuple[StationGraph, list[str], list[int],
                                                                      StationPrefixes, DecoySets, SegmentGraph]:
    """The map compressed to its stations: the station graph, what each station shows (bits over ``names``), the
    prefix table, the decoys' period sets and the π-segment sets; every phase checks the active deadline."""
    deadline = limits.current()
    aut = buchi(instance.mission)
    deadline.check("automaton")
    sg = build_station_graph(instance, aut)
    deadline.check("station reduction")
    names = sorted(instance.observable)  # type: ignore[arg-type]
    obs_bits = [sum(1 << names.index(a) for a in instance.observed(q)) for q in sg.stations]
    hidden_bits = sum(1 << names.index(a) for a in prefix_hidden)
    prefixes = station_prefixes(sg, [b & ~hidden_bits for b in obs_bits])
    pis = [i for i, q in enumerate(sg.stations) if instance.optimize in instance.label(q)]
    decoys = DecoySets(sg, prefixes, obs_bits, pis, list(instance.decoys))  # type: ignore[arg-type]
    deadline.check("decoy period sets")
    segs = SegmentGraph(sg, obs_bits, pis)
    deadline.check("segment sets")
    return sg, names, obs_bits, prefixes, decoys, segs


def _gaps_rule_out_decoys(sg: StationGraph, obs_bits: list[int], segs: SegmentGraph, decoys: list[str]) -> str:
    """A global refutation from gap sizes alone: a decoy needs ``J_ξ(γ) ≤ J_ξ(π)`` (``k ≥ 1``).  If every π-free
    stretch between π-positions is shorter than every γ-free stretch between γ-positions, for every ``γ``,
    no loop can be a decoy, whatever its period."""
    pi_gaps = segs.all_weights()
    if not pi_gaps.is_finite():
        return ""
    longest = pi_gaps.max() or 0
    for g in decoys:
        holders = [i for i, q in enumerate(sg.stations) if g in sg.instance.label(q)]
        shortest = SegmentGraph(sg, obs_bits, holders).all_weights().min() if holders else None
        if shortest is not None and shortest <= longest:
            return ""
    return (f"no decoy exists for any period: every gap between π-positions is at most {longest}, shorter than every "
            "gap between positions of any decoy candidate, so J_ξ(π) = k·J_ξ(γ) with k ≥ 1 is impossible (exact)")


def _cheap_plans(run: StationRun, rho_star: Plan | None, observations: list[int]) -> None:
    """Plans before any proof: each cheapest single-visit decoy is an opaque plan by itself (ρ = ξ), and the
    unconstrained optimum is opaque if a decoy shares its observation and period."""
    inst = run.instance
    for e in observations:
        sv = run.oracle.single_set(e)
        p = sv.min()
        if p is None or (run.max_period is not None and p > run.max_period):
            continue
        ans = run.oracle.ask(e, p, run.horizon)
        if ans.outcome == "found":
            assert ans.decoy is not None and ans.gamma is not None
            own = build_plan(inst, ans.decoy, ans.decoy, ans.gamma)
            run.own_decoys.append(own)
            run.offer(own, "single-visit decoy as its own plan")
    if rho_star is not None:
        e = run.bits(observed_set(inst, rho_star.rho, loop_only=run.prefix_hidden))
        if run.max_period is None or rho_star.period <= run.max_period:
            ans = run.oracle.ask(e, rho_star.period, run.horizon)
            if ans.outcome == "found":
                assert ans.decoy is not None and ans.gamma is not None
                run.offer(build_plan(inst, rho_star.rho, ans.decoy, ans.gamma), "unconstrained optimum with a decoy")


def _decoy_existence(run: StationRun, observations: list[int]) -> None:
    """No single-visit decoy: look for the least decoy of all, exactly, widening the horizon while time allows.

    Any decoy is an opaque plan by itself (ρ = ξ), so this also decides feasibility: ``decoy_upto`` says
    up to which period no decoy exists when none is found.
    """
    sets = {e: run.oracle.upper_set(e) for e in observations}
    lo, first_open = 1, None
    while True:
        for p, es in scan_periods(sets, lo, run.horizon):
            # every period below p is decided: a stop inside a phase (TimeLimitReached) keeps this proof
            run.decoy_upto = max(run.decoy_upto, p - 1 if first_open is None else first_open - 1)
            for e in es:
                if run.out_of_time():
                    return
                ans = run.oracle.ask(e, p, run.horizon)
                if ans.outcome == "found":
                    assert ans.decoy is not None and ans.gamma is not None
                    own = build_plan(run.instance, ans.decoy, ans.decoy, ans.gamma)
                    run.own_decoys.append(own)
                    run.offer(own, "least decoy as its own plan")
                elif ans.outcome == "undecided":
                    run.undecided.append(f"decoy E={sorted(run.oracle.names_of(e))} P={p}: {ans.how}")
                    first_open = p if first_open is None else first_open
            if run.incumbent is not None:
                return
        if not more_beyond(sets, run.horizon):
            run.decoy_upto = math.inf if first_open is None else first_open - 1
            return
        run.decoy_upto = run.horizon if first_open is None else first_open - 1
        lo = run.horizon + 1
        if not run.widen():
            return


def _report(result: Result, run: StationRun, j_star: float) -> None:
    """Status, bounds and the global lower bound from what each level proved (docs/semantics.md)."""
    inc = run.incumbent
    result.plan = inc
    if run.stopped is not None:
        result.termination = run.stopped
    if run.cert_failed:
        result.status = Status.FEASIBLE if inc is not None else Status.UNKNOWN
        result.objective = None if inc is None else inc.J_rho
        result.bound = j_star
        result.message = "a constructed plan failed its certificate (a bug; please report it): nothing is claimed proven"
        return
    if inc is None:
        if run.decoy_upto >= 1:
            result.status = Status.INFEASIBLE
            if not math.isinf(run.decoy_upto):
                result.bounds = {"max_period": int(run.decoy_upto)}
                result.message = (f"no opaque plan with period ≤ {int(run.decoy_upto)} (no decoy has such a period); "
                                  f"longer periods are not excluded: {run.further()}")
            else:
                result.message = "no decoy exists for any observation and period: no opaque plan (exact)"
        else:
            result.status = Status.UNKNOWN
            result.message = "; ".join(run.undecided[:3]) or "stopped before a decoy was found"
        result.bound = j_star
        return
    result.objective = inc.J_rho
    below = [lv for lv in run.levels if lv.lam < inc.J_rho]
    searched = {lv.lam for lv in run.levels}
    # the global lower bound: the least λ not refuted for every period (the levels run upwards from J*)
    open_levels = [lv.lam for lv in run.levels if not math.isinf(lv.upto) or lv.lam == inc.J_rho]
    floor = open_levels[0] if open_levels else (run.levels[-1].lam + 1 if run.levels else j_star)
    result.bound = max(j_star, min(floor, inc.J_rho))
    complete = run.incumbent_level_exact and inc.J_rho in searched
    bound = min((lv.upto for lv in below), default=math.inf)
    if complete and math.isinf(bound):
        result.status = Status.OPTIMAL
        result.bound = inc.J_rho
    elif complete and bound >= inc.period:
        result.status = Status.OPTIMAL
        result.bounds = {"max_period": int(bound)}
        result.message = (f"optimal among plans with period ≤ {int(bound)}; a plan with smaller J_rho and a longer "
                          f"period is not excluded: {run.further()}")
    else:
        result.status = Status.FEASIBLE
        why = "; ".join(run.undecided[:3]) if run.undecided else (
            f"stopped ({run.stopped.value})" if run.stopped else "a level could not be decided")
        result.message = f"optimality not proven ({why})"
    if result.status == Status.OPTIMAL:
        pb = run.prefix_bound
        extra = pb.tie_breaks(inc.prefix_cost) if pb is not None else {
            "prefix_proven": inc.prefix_cost == 0, "prefix_lower_bound": 0, "prefix_margin": inc.prefix_cost}
        prefix = "proven" if extra["prefix_proven"] else prefix_claim(run, inc.prefix_cost, int(inc.J_rho),
                                                                        inc.period, extra["prefix_lower_bound"])
        result.stats["tie_breaks"] = {"J_rho": "proven", "period": "proven", "prefix_cost": prefix} | extra
        if not run.prefix_hidden:  # whole-run observations: what the prefix lower bound may rely on
            result.stats["prefix_observations"] = _candidate_observations(run, inc)


def _candidate_observations(run: StationRun, inc: Plan) -> list[list[str]] | None:
    """The observations ``E`` an opaque plan with the incumbent's ``(J, P)`` can show: the candidates of its
    level at its period (a superset of the truth; None when the level was not scanned)."""
    level = next((lv for lv in run.levels if lv.lam == inc.J_rho and lv.observations), None)
    if level is None:
        return None
    if level.plan_period == inc.period:  # every candidate at this period was decided: the refuted ones drop out
        return sorted(sorted(run.oracle.names_of(e)) for e in level.plan_observations)
    return sorted(sorted(run.oracle.names_of(e)) for e, st in level.observations.items() if inc.period in st)


def _milp_stats(result: Result, run: StationRun) -> None:
    """The station MILP's numbers at the incumbent's level (the deciding one: its model size, whether every call
    there finished), every level's record, and ``solve_time``: seconds spent in MILP backends (station MILP and
    the exact decoy model together)."""
    inc = run.incumbent
    rec = None if inc is None else run.milp_levels.get((int(inc.J_rho), inc.period))
    run.milp["levels"] = [r.to_dict() for r in run.milp_levels.values()]
    run.milp["complete"] = bool(rec is not None and rec.complete and rec.entry_cost is not None)
    run.milp["entry_cost"] = None if rec is None else rec.entry_cost
    run.milp["model"] = {} if rec is None else rec.model
    exact = run.oracle.exact.solve_time if run.oracle.exact else 0.0
    result.solve_time = run.milp["solve_time"] + exact


def _finish(result: Result, run: StationRun | None, t0: float) -> Result:
    if run is not None:
        _milp_stats(result, run)
        result.stats.update(levels=[lv.to_dict() for lv in run.levels], oracle=dict(run.oracle.counts),
                            milp={k: v for k, v in run.milp.items() if k != "model"}, model=run.milp.get("model", {}),
                            undecided=len(run.undecided),
                            exact_decoy_model=run.oracle.exact.stats if run.oracle.exact else {},
                            final_horizon=run.horizon)
        if run.synthesizer:
            result.stats["synthesizer"] = run.synthesizer
        result.log = "\n".join(run.log)
    result.wall_time = time.perf_counter() - t0
    return result.settle_scope()
