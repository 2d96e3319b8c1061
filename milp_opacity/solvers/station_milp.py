"""The station engine's MILP step: the cheapest-prefix loop of a proven level (formulation/station_model.py).

Kept apart from the search (:mod:`milp_opacity.solvers.stations`): it runs once a level has a plan, within
:data:`MILP_BUDGET`, on the backend the user chose (HiGHS, CBC, GLPK, ...), and is what ``write_model`` exports.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from milp_opacity.formulation.export import model_size
from milp_opacity.reduce.segments import RhoLoops, SegmentGraph
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import observed_set
from milp_opacity.solvers.plan_builder import build_plan

if TYPE_CHECKING:
    from milp_opacity.solvers.stations import _Run

MILP_BUDGET = 4.0
"""Seconds the station MILP may spend on the prefix tie-break of one level, all entries together (the
plan already found stands when it runs out; the result then says the tie-break is not proven)."""


def cheapest_by_milp(run: _Run, rl: RhoLoops, e: int, p: int) -> Lasso | None:
    """The cheapest-prefix loop of the proven level by the station MILP (formulation/station_model.py),
    over every entry π-station, within :data:`MILP_BUDGET`; None if it could not tell (the decoded loop
    stands).  ``run.milp["complete"]`` says whether every entry's model was solved to optimality."""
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

    best: tuple[float, Lasso] | None = None
    t_end = time.perf_counter() + MILP_BUDGET
    complete = True
    for s in rl.graphs:
        if not loop_model_ends(rl, s, e, p):
            continue  # no loop of this weight enters here: no model
        if not _affordable(run, loop_model_arcs(rl, s, p), t_end):
            complete = False
            continue
        tb = time.perf_counter()
        built = build_loop_model(rl, s, e, p)
        run.milp["build_time"] += time.perf_counter() - tb
        if built is not None:
            build_budget.record("station", built[1].stats["arcs"], time.perf_counter() - tb)
        if built is None:
            continue
        model, mmap = built
        run.milp["model"] = model_size(model) | mmap.stats
        solved = False
        for _ in range(20):  # supports that are proper powers are cut (rare)
            left = run.left()
            budget = t_end - time.perf_counter() if left is None else min(left, t_end - time.perf_counter())
            if budget <= 0.05 or run.out_of_time():
                break
            ts = time.perf_counter()
            out = run_solver(run.backend(), run.solver, model, verbose=run.verbose, time_limit=budget)
            run.milp["solve_time"] += time.perf_counter() - ts
            run.milp["solves"] += 1
            if out.status != "optimal":
                break
            end, steps = solution_walk(model, mmap)
            loop_end, row = mmap.ends[end]
            lasso = rl._lasso(loop_end, row, [(rl.graphs[s][0].base_arc[i], w, False) for i, w in steps], check=True)
            if lasso is None:
                cut_support(model, mmap)
                continue
            cost = pyo.value(model.objective)
            if best is None or cost < best[0]:
                best = (cost, lasso)
                if run.write_model:  # the model whose optimum is the best answer so far
                    _write(model, run.write_model, run, e, p, rl.lam, mmap.weight_of_J)
                    run.milp["exported_objective"] = cost
            solved = True
            break
        complete = complete and solved
    run.milp["complete"] = complete
    return None if best is None else best[1]


def _affordable(run: _Run, arcs: int, t_end: float) -> bool:
    """Whether a model of ``arcs`` arcs can be built and handed to the solver with
    :data:`~milp_opacity.formulation.build_budget.SOLVE_SHARE` of this step's time left for its solve (neither
    phase can be interrupted: on a road network of 2,945 junctions an 18,789-arc model took 7 s of a 4-s
    budget before its solve began, and the solve then had none).  A refused model is counted in
    ``run.milp["refused"]``."""
    from milp_opacity.formulation import build_budget

    left = run.left()
    budget = t_end - time.perf_counter() if left is None else min(left, t_end - time.perf_counter())
    cost = build_budget.rate("station").projected(arcs)
    if cost <= (1.0 - build_budget.SOLVE_SHARE) * budget:
        return True
    run.milp["refused"] = run.milp.get("refused", 0) + 1
    run.milp["refused_arcs"] = max(arcs, run.milp.get("refused_arcs", 0))
    return False


def final_level_by_milp(run: _Run, segs: SegmentGraph, prefixes: Any) -> None:
    """The incumbent came from a cheap plan (not from a level's scan): let the station MILP pick the
    cheapest-prefix loop of its own level ``(J, P, E)`` as well (same decoy)."""
    inc = run.incumbent
    assert inc is not None and inc.xi is not None and inc.gamma is not None
    rl = RhoLoops(segs, prefixes, int(inc.J_rho))
    e = run.bits(observed_set(run.instance, inc.rho, loop_only=run.prefix_hidden))
    loop = cheapest_by_milp(run, rl, e, inc.period)
    if loop is not None:
        run.offer(build_plan(run.instance, loop, inc.xi, inc.gamma), "station MILP at the incumbent's level")


def _write(model: Any, path: str, run: _Run, e: int, p: int, lam: int, k: int) -> None:
    """Export the proven level's model (see docs/stations.md: its optimum is the answer at that level)."""
    from milp_opacity.formulation.export import write_model_file

    write_model_file(model, path, header=(
        f"milp_opacity station loop model of {run.instance.name}: rho's loop at the proven level "
        f"J_rho <= {lam}, period P = {p}, observation E = {sorted(run.oracle.names_of(e))}; "
        f"objective = {k}*J + prefix cost (K = {k}: one more than any prefix cost), so its optimum gives J_rho = "
        f"floor(obj / {k}) = {lam} and, as obj mod {k}, the cheapest prefix of an optimal plan entering at this "
        "pi-station"))
    run.milp["written"] = path
