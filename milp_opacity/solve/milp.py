"""``method="milp"``: the main engine (docs/formulation.md).

Loop: build the model for a clock bound ``J_max`` (starting at the
unconstrained optimum ``J*``, a lower bound), solve, decode both loops by a
circuit search, certify, and on failure add a cut that removes only what no
ordering can realise; if the model is infeasible, raise ``J_max`` (doubling, up
to ``max_period``).  A plan with ``J_rho = J*`` is globally optimal; otherwise
optimality holds within ``max_period`` (reported in ``Result.bounds``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyomo.environ as pyo

from milp_opacity.certify.checker import certify
from milp_opacity.decode.euler import euler_trail, find_circuit
from milp_opacity.errors import OptionError, UnsupportedError
from milp_opacity.formulation.lifted import LoopGraph, lifted_loop_graph, plain_loop_graph
from milp_opacity.formulation.milp_model import (
    ModelBounds,
    add_nogood,
    build_model,
    loop_solution,
    prefix_solution,
)
from milp_opacity.product.product import Product, build_product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import surveillance_cost
from milp_opacity.solve.backends import make_solver, run_solver
from milp_opacity.solve.plan_builder import build_plan
from milp_opacity.solve.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def default_max_period(inst: Instance) -> int:
    """Twice the largest weight a simple TS cycle can have (Σ_q max outgoing weight)."""
    succ = inst.successors
    return 2 * sum(max((inst.weight(q, t) for t in succ[q]), default=0) for q in inst.states)


@dataclass
class _Cut:
    run: str
    counts: dict[tuple[Any, Any], int]  # edge key (node key, node key) -> count
    mult: int


@dataclass
class _State:
    cuts: list[list[_Cut]] = field(default_factory=list)
    undecided: int = 0  # cuts made when a circuit search ran out of budget (proof lost)
    iterations: int = 0
    decode_steps: int = 0
    mip_nodes: int = 0
    build_time: float = 0.0
    solve_time: float = 0.0
    model_stats: dict[str, Any] = field(default_factory=dict)
    levels: list[dict[str, Any]] = field(default_factory=list)
    log: list[str] = field(default_factory=list)


def _edge_keys(g: LoopGraph) -> list[tuple[Any, Any]]:
    return [(g.nodes[a], g.nodes[b]) for a, b in g.edges]


def _model_stats(m: pyo.ConcreteModel) -> dict[str, int]:
    nb = ni = nc = 0
    for v in m.component_data_objects(pyo.Var, active=True):
        if v.fixed:
            continue
        if v.is_binary():
            nb += 1
        elif v.is_integer():
            ni += 1
        else:
            nc += 1
    ncons = sum(1 for _ in m.component_data_objects(pyo.Constraint, active=True))
    return {"binary_vars": nb, "integer_vars": ni, "continuous_vars": nc, "constraints": ncons}


def solve_milp(
    instance: Instance,
    *,
    solver: str = "highs",
    time_limit: float | None = None,
    mip_gap: float = 0.0,
    threads: int | None = None,
    verbose: bool = False,
    max_period: int | None = None,
    max_gap: int | None = None,
    max_iterations: int = 500,
    decode_budget: int = 200_000,
    write_model: str | None = None,
) -> Result:
    """Opaque-optimal plan from the MILP; see the module docstring for the exactness contract."""
    t_start = time.perf_counter()
    if instance.observation != "set":
        raise UnsupportedError(
            f"method 'milp' encodes the 'set' observation model; this instance uses {instance.observation!r}: "
            "use method='reference' or method='enumeration' for it")
    for name, val in (("max_period", max_period), ("max_gap", max_gap)):
        if val is not None and (not isinstance(val, int) or val < 1):
            raise OptionError(f"{name} must be a positive integer, got {val!r}")
    if max_iterations < 1:
        raise OptionError(f"max_iterations must be >= 1, got {max_iterations!r}")
    opt = make_solver(solver, time_limit=time_limit, mip_gap=mip_gap, threads=threads, verbose=verbose)

    from milp_opacity.solve.unconstrained import solve_unconstrained

    base = solve_unconstrained(instance)
    j_star = base.objective
    result = Result(method="milp", status=Status.UNKNOWN, termination=Termination.COMPLETED, solver=solver,
                    J_star=j_star)
    if base.status == Status.INFEASIBLE or j_star is None or math.isinf(j_star):
        result.status = Status.INFEASIBLE
        result.message = "no run satisfies φ ∧ GF π at all (" + (base.message or "unconstrained planner") + ")"
        result.wall_time = time.perf_counter() - t_start
        return result
    pmax = max_period if max_period is not None else max(default_max_period(instance), int(j_star))
    prod = build_product(instance, instance.mission)
    bounds_base = dict(max_multiplicity=max(1, prod.automaton.num_states),
                       max_prefix_repeats=len(instance.observable) + 1)  # type: ignore[arg-type]
    gap_cap = min(pmax, max_gap) if max_gap is not None else pmax
    levels = []
    j = int(j_star)
    while j < gap_cap:
        levels.append(j)
        j *= 2
    levels.append(gap_cap)
    if j_star > gap_cap:
        levels = []
    st = _State()
    xi_graph = plain_loop_graph(prod)
    result.stats["product"] = prod.sizes()
    result.stats["xi_graph"] = {"nodes": xi_graph.num_nodes, "edges": xi_graph.num_edges}
    incumbent: Plan | None = None
    status = Status.INFEASIBLE
    termination = Termination.COMPLETED
    written = False
    for jmax in levels:
        left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
        if left is not None and left <= 0:
            termination, status = Termination.TIME_LIMIT, Status.UNKNOWN
            break
        tb = time.perf_counter()
        rho_graph = lifted_loop_graph(prod, jmax)
        if rho_graph.num_nodes == 0 or xi_graph.num_nodes == 0:
            st.levels.append({"max_gap": jmax, "outcome": "empty graph"})
            continue
        bounds = ModelBounds(max_period=pmax, max_gap=jmax, **bounds_base)
        graphs = {"rho": rho_graph, "xi": xi_graph}
        model, mmap = build_model(instance, prod, graphs, bounds)
        keys = {r: {k: e for e, k in enumerate(_edge_keys(g))} for r, g in graphs.items()}
        for cut in st.cuts:
            _apply_cut(model, graphs, keys, cut)
        st.build_time += time.perf_counter() - tb
        st.model_stats = _model_stats(model) | {"rho_lifted_nodes": rho_graph.num_nodes,
                                                "rho_lifted_edges": rho_graph.num_edges}
        log.info("max_gap=%d: %s", jmax, st.model_stats)
        if write_model and not written:
            model.write(str(Path(write_model)), io_options={"symbolic_solver_labels": True})
            written = True
        outcome, plan = _cut_loop(instance, prod, model, mmap, graphs, opt, solver, st, verbose, t_start,
                                  time_limit, max_iterations, decode_budget)
        st.levels.append({"max_gap": jmax, "outcome": outcome})
        if plan is not None:
            incumbent = plan
            if outcome == "optimal":
                status = Status.OPTIMAL if st.undecided == 0 and mip_gap == 0 else Status.FEASIBLE
            else:
                status = Status.FEASIBLE
                termination = Termination.TIME_LIMIT if outcome == "time_limit" else Termination.BUDGET_LIMIT
            break
        if outcome == "infeasible":
            continue
        status = Status.UNKNOWN
        termination = Termination.TIME_LIMIT if outcome == "time_limit" else (
            Termination.BUDGET_LIMIT if outcome == "iterations" else Termination.ERROR)
        break
    result.plan = incumbent
    result.status, result.termination = status, termination
    if incumbent is not None:
        result.objective = incumbent.J_rho
        result.bound = j_star if status != Status.OPTIMAL else incumbent.J_rho
        result.gap = (incumbent.J_rho - result.bound) / incumbent.J_rho if incumbent.J_rho else 0.0
    else:
        result.bound = j_star
    global_claim = incumbent is not None and status == Status.OPTIMAL and incumbent.J_rho == j_star
    if not global_claim:
        result.bounds = {"max_period": pmax}
        if max_gap is not None and max_gap < pmax:
            result.bounds["max_gap"] = max_gap
    if status == Status.INFEASIBLE:
        result.message = (f"no opaque plan with period ≤ {pmax}"
                          + (f" and J_rho ≤ {max_gap}" if max_gap is not None and max_gap < pmax else "")
                          + " (every MILP level infeasible after safe cuts)")
    if st.undecided:
        result.message += f"; {st.undecided} support(s) cut after the circuit search hit decode_budget: optimality not proven"
    result.build_time, result.solve_time = st.build_time, st.solve_time
    result.stats.update({
        "iterations": st.iterations, "cuts": sum(len(c) for c in st.cuts), "undecided_cuts": st.undecided,
        "mip_nodes": st.mip_nodes, "decode_steps": st.decode_steps, "model": st.model_stats, "levels": st.levels,
        "bounds_used": {"max_period": pmax, **bounds_base},
    })
    result.log = "\n".join(st.log)
    result.wall_time = time.perf_counter() - t_start
    return result


def _apply_cut(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
               cut: list[_Cut]) -> None:
    parts = []
    for c in cut:
        idx = keys[c.run]
        if any(k not in idx for k in c.counts):
            return  # that support does not exist in this model: nothing to cut
        parts.append((c.run, graphs[c.run], {idx[k]: n for k, n in c.counts.items()}, c.mult))
    add_nogood(model, parts)


def _cut_loop(inst: Instance, prod: Product, model: pyo.ConcreteModel, mmap: Any, graphs: dict[str, LoopGraph],
              opt: Any, solver: str, st: _State, verbose: bool, t_start: float, time_limit: float | None,
              max_iterations: int, decode_budget: int) -> tuple[str, Plan | None]:
    keys = {r: {k: e for e, k in enumerate(_edge_keys(g))} for r, g in graphs.items()}
    ekeys = {r: _edge_keys(g) for r, g in graphs.items()}
    while True:
        if st.iterations >= max_iterations:
            return "iterations", None
        left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
        if left is not None and left <= 0:
            return "time_limit", None
        st.iterations += 1
        ts = time.perf_counter()
        out = run_solver(opt, solver, model, verbose=verbose, time_limit=left)
        st.solve_time += time.perf_counter() - ts
        st.mip_nodes += out.nodes or 0
        st.log.append(f"iteration {st.iterations}: {out.status} objective={out.objective} bound={out.bound}")
        if out.log:
            st.log.append(out.log)
        log.info(st.log[-1] if not out.log else st.log[-2])
        if out.status == "infeasible":
            return "infeasible", None
        if out.status in ("time_limit",):
            return "time_limit", None
        if out.status == "error" or out.objective is None:
            return "error", None
        period = int(round(pyo.value(model.period)))
        decoded: dict[str, tuple[Lasso, str | None] | None] = {}
        cut_now: list[_Cut] = []
        for run in ("rho", "xi"):
            g = graphs[run]
            counts, mult = loop_solution(model, run, g)
            pcounts, start, entry = prefix_solution(model, run, prod)
            lasso, gamma, exhausted, steps = _decode_run(inst, prod, g, counts, mult, period, pcounts, start, entry,
                                                         run, model, decode_budget)
            st.decode_steps += steps
            if lasso is None:
                if exhausted:
                    st.undecided += 1
                    cut_now.append(_Cut(run, {ekeys[run][e]: c for e, c in counts.items()}, mult))
                else:
                    for cc, mm in _failed_family(inst, prod, g, counts, mult, period, run,
                                                 mmap.bounds.max_multiplicity, decode_budget, st):
                        cut_now.append(_Cut(run, {ekeys[run][e]: c for e, c in cc.items()}, mm))
            decoded[run] = None if lasso is None else (lasso, gamma)
        if cut_now:
            for c in cut_now:
                st.cuts.append([c])
                _apply_cut(model, graphs, keys, [c])
            st.log.append(f"  cut {[c.run for c in cut_now]}: no circuit realises the support with period {period}")
            continue
        (rho, _), (xi, gamma) = decoded["rho"], decoded["xi"]  # type: ignore[misc]
        plan = build_plan(inst, rho, xi, gamma)
        cert = certify(inst, plan)
        if not cert.ok:
            joint = []
            for run in ("rho", "xi"):
                counts, mult = loop_solution(model, run, graphs[run])
                joint.append(_Cut(run, {ekeys[run][e]: c for e, c in counts.items()}, mult))
            st.cuts.append(joint)
            _apply_cut(model, graphs, keys, joint)
            st.log.append(f"  certificate failed ({cert.failed_conditions}): joint cut, re-solve")
            continue
        if out.status == "optimal":
            return "optimal", plan
        return ("time_limit" if "time_limit" in out.status else "feasible"), plan


def _search_loop(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                 run: str, gamma_first: str | None, budget: int) -> tuple[list[int] | None, str | None, bool, int]:
    """A circuit of the loop support realising (period, multiplicity) — and for xi an integral ratio for some γ."""
    if not counts:
        return None, None, False, 0
    start = g.edges[next(iter(counts))][0]
    gamma_holder: list[str | None] = [None]
    accept = None
    if run == "xi":
        order = ([gamma_first] if gamma_first else []) + [gm for gm in inst.decoys if gm != gamma_first]  # type: ignore[union-attr]

        def accept(nodes: list[int]) -> bool:
            loop = [prod.ts_state(g.node_product(i)) for i in nodes]
            jp = surveillance_cost(inst, loop, inst.optimize)
            for gm in order:
                jg = surveillance_cost(inst, loop, gm)
                if not math.isinf(jg) and not math.isinf(jp) and jp % jg == 0:
                    gamma_holder[0] = gm
                    return True
            return False

    res = find_circuit(g.edges, counts, start, lambda i: prod.ts_state(g.node_product(i)),
                       lambda e: g.edge_weight[e], period, mult, accept, budget)
    return res.circuit, gamma_holder[0], res.exhausted, res.steps


def _decode_run(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                pcounts: dict[int, int], start: int, entry: int, run: str, model: pyo.ConcreteModel,
                budget: int) -> tuple[Lasso | None, str | None, bool, int]:
    """Loop circuit (searched) + prefix trail → a TS lasso, or None if no ordering works."""
    chosen = None
    if run == "xi":
        chosen = next(gm for gm in inst.decoys if pyo.value(model.decoy_choice[gm]) > 0.5)  # type: ignore[union-attr]
    circuit, gamma, exhausted, steps = _search_loop(inst, prod, g, counts, mult, period, run, chosen, budget)
    if circuit is None:
        return None, None, exhausted, steps
    # rotate the circuit to start where the prefix enters (rotation keeps period, primitivity, gaps)
    at = next((k for k, i in enumerate(circuit) if g.node_product(i) == entry), None)
    if at is None:
        return None, None, False, steps
    circuit = circuit[at:] + circuit[:at]
    trail = euler_trail(prod.edges(), pcounts, start, entry)
    prefix = [prod.ts_state(v) for v in trail[:-1]]
    loop = [prod.ts_state(g.node_product(i)) for i in circuit]
    return Lasso(prefix, loop), gamma, False, steps


def _failed_family(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                   run: str, max_mult: int, budget: int, st: _State) -> list[tuple[dict[int, int], int]]:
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
        circuit, _, exhausted, steps = _search_loop(inst, prod, g, cand, i * m0, period, run, None, budget)
        st.decode_steps += steps
        if circuit is None and not exhausted:
            out.append((cand, i * m0))
    return out
