"""The station engine's MILP step: the cheapest-prefix loop of a proven level (formulation/station_model.py).

Kept apart from the search (:mod:`milp_opacity.engines.stations.solve`): it runs once a level has a plan, within
:data:`MILP_BUDGET` for that level ``(J, P)`` (every observation's call together), on the backend the user chose
(HiGHS, CBC, GLPK, ...), and is what ``write_model`` exports.

What it proves (:class:`LevelMilp`): the least cost of a prefix that enters a loop of the level at a π-station,
``entry_cost`` — exact only when every model of every call at the level was solved to optimality
(``complete``).  The loop returned is not the backend's own optimal point (backends break ties differently):
it is decoded canonically from the proven cost (:func:`canonical_loop`), so every backend returns the same
plan at equal ``(J, P, entry cost)``.
"""

from __future__ import annotations

import math
import time
from typing import Any

from milp_opacity.engines.stations.run import LevelMilp, StationRun
from milp_opacity.formulation.export import model_size
from milp_opacity.reduce.segments import RhoLoops, SegmentGraph
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import observed_set, run_prefix_cost
from milp_opacity.solvers.plan_builder import build_plan

MILP_BUDGET = 4.0
"""Seconds the station MILP may spend on the prefix tie-break of one level ``(J, P)``, every call and entry
together (the plan already found stands when it runs out; the result then says the tie-break is not proven)."""


def level_record(run: StationRun, lam: int, period: int) -> LevelMilp:
    """The level's record, created (and its budget started) at its first call."""
    key = (int(lam), int(period))
    rec = run.milp_levels.get(key)
    if rec is None:
        rec = run.milp_levels[key] = LevelMilp(key[0], key[1], time.perf_counter() + MILP_BUDGET)
    return rec


def cheapest_by_milp(run: StationRun, rl: RhoLoops, e: int, p: int) -> Lasso | None:
    """The cheapest-entry loop of the proven level by the station MILP (formulation/station_model.py), over
    every entry π-station, within the level's :data:`MILP_BUDGET`; None if it could not tell (the decoded loop
    stands).  The level's :class:`LevelMilp` records whether every model was solved to optimality."""
    rec = level_record(run, rl.lam, p)
    rec.calls += 1
    failures = (rec.refused, rec.timed_out)
    best: tuple[int, Lasso, dict[str, int]] | None = None
    for s in rl.graphs:
        found = _solve_entry(run, rl, rec, s, e, p)
        if found is not None and (best is None or found[0] < best[0]):
            best = found
    if (rec.refused, rec.timed_out) == failures and not run.out_of_time():  # every entry's model solved: proven
        rec.by_observation[e] = min(rec.by_observation.get(e, math.inf), math.inf if best is None else best[0])
    if best is None:
        return None
    cost, backend_lasso, size = best
    if rec.entry_cost is None or cost < rec.entry_cost:
        rec.entry_cost, rec.model = cost, size
        run.milp["model"] = size
    loop = canonical_loop(rl, e, p, cost)
    if loop is None:
        rec.backend_loop = True
        return backend_lasso
    return loop


def _solve_entry(run: StationRun, rl: RhoLoops, rec: LevelMilp, s: int, e: int,
                 p: int) -> tuple[int, Lasso, dict[str, int]] | None:
    """One entry π-station's model solved within the level's budget: (entry cost, the backend's loop, model size),
    or None (no model here, or not solved to optimality: then ``rec.complete`` is cleared)."""
    import pyomo.environ as pyo

    from milp_opacity.formulation import build_budget
    from milp_opacity.formulation.station_model import (
        build_loop_model,
        cut_support,
        loop_model_arcs,
        loop_model_ends,
        solution_walk,
    )
    from milp_opacity.solvers.backends import run_solver

    if not loop_model_ends(rl, s, e, p):
        return None  # no loop of this weight enters here: no model
    if not _affordable(run, loop_model_arcs(rl, s, p), rec):
        rec.complete = False
        return None
    tb = time.perf_counter()
    built = build_loop_model(rl, s, e, p)
    run.milp["build_time"] += time.perf_counter() - tb
    if built is None:
        return None
    build_budget.record("station", built[1].stats["arcs"], time.perf_counter() - tb)
    model, mmap = built
    size = model_size(model) | mmap.stats
    for _ in range(20):  # supports that are proper powers are cut (rare)
        budget = _left(run, rec)
        if budget <= 0.05 or run.out_of_time():
            break
        ts = time.perf_counter()
        out = run_solver(run.backend(), run.solver, model, verbose=run.verbose, time_limit=budget)
        run.milp["solve_time"] += time.perf_counter() - ts
        run.milp["solves"] += 1
        if out.status == "infeasible":  # proven: no (primitive) loop of the level enters here
            return None
        if out.status != "optimal":
            run.milp.setdefault("failures", []).append(f"{out.status}: {out.log[:200]}".rstrip(": "))
            if out.status == "error":  # the backend failed (a crash, a size-limited licence): reported as a failure
                run.milp.setdefault("errors", []).append(out.log[:300] or f"{run.solver} failed")
            break
        end, steps = solution_walk(model, mmap)
        loop_end, row = mmap.ends[end]
        lasso = rl._lasso(loop_end, row, [(rl.graphs[s][0].base_arc[i], w, False) for i, w in steps], check=True)
        if lasso is None:
            cut_support(model, mmap)
            continue
        cost = int(row[2])
        if run.write_model and "decision_model" not in run.milp and (run.milp.get("exported_level") != [rec.lam, rec.period]
                                or cost < run.milp.get("exported_entry_cost", cost + 1)):
            _write(model, run.write_model, run, e, p, rl.lam, mmap.weight_of_J)  # the best model of the level
            run.milp.update(exported_objective=pyo.value(model.objective), exported_entry_cost=cost,
                            exported_level=[rec.lam, rec.period])
        return cost, lasso, size
    rec.complete = False
    rec.timed_out += 1
    return None


def canonical_loop(rl: RhoLoops, e: int, p: int, cost: int) -> Lasso | None:
    """A loop of the level entering at a π-station whose prefix row costs ``cost``, chosen independently of any
    backend: the ends of that cost in their fixed order (:meth:`RhoLoops.candidates`), each decoded by the
    deterministic walk (the one with the cheapest run prefix wins), else by the exact count's seeded draw."""
    ends = [(end, row) for c, end, row in rl.candidates(e, p) if c == cost]
    inst = rl.segs.sg.instance
    decoded = [lasso for end, row in ends if (lasso := rl.build(end, row, p)) is not None]
    if decoded:
        return min(decoded, key=lambda lasso: run_prefix_cost(inst, lasso))  # first of the cheapest: stable
    for end, _ in ends:
        outcome, lasso = rl._exact_at(end.station, {end.state: end}, e, p)
        if outcome == "found":
            return lasso
    return None


def _left(run: StationRun, rec: LevelMilp) -> float:
    left = run.left()
    until = rec.deadline - time.perf_counter()
    return until if left is None else min(left, until)


def _affordable(run: StationRun, arcs: int, rec: LevelMilp) -> bool:
    """Whether a model of ``arcs`` arcs can be built and handed to the solver with
    :data:`~milp_opacity.formulation.build_budget.SOLVE_SHARE` of the level's time left for its solve (neither
    phase can be interrupted: on a road network of 2,945 junctions an 18,789-arc model took 7 s of a 4-s
    budget before its solve began, and the solve then had none).  A refused model is counted in
    ``run.milp["refused"]`` and in the level's record."""
    from milp_opacity.formulation import build_budget

    cost = build_budget.rate("station").projected(arcs)
    if cost <= (1.0 - build_budget.SOLVE_SHARE) * _left(run, rec):
        return True
    rec.refused += 1
    run.milp["refused"] = run.milp.get("refused", 0) + 1
    run.milp["refused_arcs"] = max(arcs, run.milp.get("refused_arcs", 0))
    return False


def final_level_by_milp(run: StationRun, segs: SegmentGraph, prefixes: Any) -> None:
    """The incumbent came from a cheap plan (not from a level's scan): let the station MILP pick the
    cheapest-entry loop of its own level ``(J, P, E)`` as well (same decoy)."""
    inc = run.incumbent
    assert inc is not None and inc.xi is not None and inc.gamma is not None
    rl = RhoLoops(segs, prefixes, int(inc.J_rho))
    e = run.bits(observed_set(run.instance, inc.rho, loop_only=run.prefix_hidden))
    loop = cheapest_by_milp(run, rl, e, inc.period)
    if loop is not None:
        run.offer(build_plan(run.instance, loop, inc.xi, inc.gamma), "station MILP at the incumbent's level")


def prefix_claim(run: StationRun, prefix_cost: int, lam: int, period: int, lower: int = 0) -> str:
    """What the result may say of the third criterion at the incumbent's level (``stats.tie_breaks.prefix_cost``)
    when it is not proven: what the station MILP proved there, and ``lower``, the lower bound on every run's
    prefix cost at the level (engines/stations/prefix_bound.py)."""
    if prefix_cost == 0 or prefix_cost <= lower:
        return "proven"
    return _milp_claim(run, prefix_cost, lam, period) + f"; every run of this (J, P) has prefix cost >= {lower}"


def _milp_claim(run: StationRun, prefix_cost: int, lam: int, period: int) -> str:
    rec = run.milp_levels.get((int(lam), int(period)))
    if rec is None or rec.entry_cost is None:
        why = ("was not run" if rec is None and not run.prefix_milp else
               "was not run: no time was left" if rec is None else
               "was not built: projected to outlast its budget" if rec.refused else
               "did not finish")
        return f"cheapest among the loops decoded (the station MILP {why}), not proven minimal"
    if not rec.complete:
        how = (f"{rec.refused} model(s) not built: projected to outlast its budget" if rec.refused else
               f"{rec.timed_out} model(s) not solved to optimality within its budget")
        return (f"not proven minimal: the station MILP did not finish at this level ({how}); its best entry "
                f"at a π-station costs {rec.entry_cost}")
    return (f"not proven minimal: the station MILP proved {rec.entry_cost} the least cost of a prefix entering a "
            "loop of this (J, P) at a π-station; the plan's own (shortest) prefix costs "
            f"{prefix_cost}, and a loop entered elsewhere may have a cheaper one")


def backend_failure(result: Any, run: StationRun) -> None:
    """A station MILP the backend failed on (not a time limit): the result is not ``optimal`` and ends in
    ``termination: error``, naming the backend and its message; the certified plan, if any, is kept."""
    from milp_opacity.solvers.result import Status, Termination

    errors = list(run.milp.get("errors", [])) + [u for u in run.undecided if "stopped (error)" in u]  # + exact decoy
    if not errors:
        return
    result.termination = Termination.ERROR
    if result.status not in (Status.INFEASIBLE, Status.INFEASIBLE_WITHIN_BOUNDS, Status.UNKNOWN):
        result.status = Status.FEASIBLE if result.plan is not None else Status.UNKNOWN
    result.stats.pop("tie_breaks", None)
    result.message = (f"MILP backend {run.solver!r} failed ({len(errors)} solve(s): {errors[0][:200]}); the plan is "
                      "certified, but the answer is not claimed optimal" + ("; " + result.message if result.message
                                                                            else ""))


def _write(model: Any, path: str, run: StationRun, e: int, p: int, lam: int, k: int) -> None:
    """Export the proven level's model (see docs/stations.md: its optimum is the answer's entry cost at that level)."""
    from milp_opacity.formulation.export import write_model_file

    write_model_file(model, path, header=(
        f"milp_opacity station loop model of {run.instance.name}: rho's loop at the proven level "
        f"J_rho <= {lam}, period P = {p}, observation E = {sorted(run.oracle.names_of(e))}; "
        f"objective = {k}*J + entry cost (K = {k}: one more than any entry cost), so its optimum gives J_rho = "
        f"floor(obj / {k}) = {lam} and, as obj mod {k}, the least cost of a prefix that reaches this pi-station "
        "and enters the loop there (stats.milp.entry_cost); the plan's prefix cost is that of its shortest "
        "prefix, which is lower when the loop ends with the prefix's last steps (they are then part of the loop)"))
    run.milp["written"] = path
