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
from milp_opacity.decode.prefix import cheapest_prefix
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
from milp_opacity.solvers.backends import make_solver, run_solver
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Plan, Result, Status, Termination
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
    decoy_clocks: bool = True,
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

    from milp_opacity.solvers.unconstrained import solve_unconstrained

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
    st = _State()
    xi_graph = plain_loop_graph(prod)
    result.stats["product"] = prod.sizes()
    result.stats["xi_graph"] = {"nodes": xi_graph.num_nodes, "edges": xi_graph.num_edges}
    incumbent: Plan | None = None
    incumbent_exact = True  # the incumbent's level was solved to optimality
    termination = Termination.COMPLETED
    written = False
    stop = False
    proven_level = 0
    prev_level: int | None = None
    for plevel in _period_levels(int(j_star), pmax):
        # 1. decoy-only model: is there a decoy at all with P <= plevel?  Its best one is an
        #    opaque plan by itself (rho = xi), hence an upper bound on J_rho.
        best_j = int(incumbent.J_rho) if incumbent is not None else None
        tasks: list[int | None] = [None]
        if incumbent is not None:
            # decoys exist here (the incumbent's has a smaller period): skip the decoy-only model and
            # look directly for a strictly better J with the full model
            hi_later = min(gap_cap, plevel, int(incumbent.J_rho) - 1)
            tasks = [hi_later] if hi_later >= j_star else []
        outcome_decoy = None
        for jmax in tasks:
            left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
            if left is not None and left <= 0:
                termination, stop = Termination.TIME_LIMIT, True
                break
            tb = time.perf_counter()
            graphs: dict[str, LoopGraph] = {"xi": xi_graph}
            if jmax is not None:
                graphs["rho"] = lifted_loop_graph(prod, jmax)
                if graphs["rho"].num_nodes == 0:
                    st.levels.append({"max_period": plevel, "max_gap": jmax, "outcome": "empty graph"})
                    continue
            if decoy_clocks:  # one period of xi's TS loop, lifted by a π-clock and by each γ-clock
                ts_prod = build_product(instance, "true")
                graphs["xi_pi"] = lifted_loop_graph(ts_prod, plevel)
                for gam in instance.decoys:  # type: ignore[union-attr]
                    graphs[f"xi_gamma:{gam}"] = lifted_loop_graph(ts_prod, plevel, ap=gam)
            bounds = ModelBounds(max_period=plevel, max_gap=jmax or plevel, **bounds_base)
            model, mmap = build_model(instance, prod, graphs, bounds)
            keys = {r: {k: e for e, k in enumerate(_edge_keys(g))} for r, g in graphs.items()}
            for cut in st.cuts:
                _apply_cut(model, graphs, keys, cut)
            st.build_time += time.perf_counter() - tb
            st.model_stats = _model_stats(model) | {
                "rho_lifted_nodes": graphs["rho"].num_nodes if "rho" in graphs else 0,
                "rho_lifted_edges": graphs["rho"].num_edges if "rho" in graphs else 0,
                "xi_lifted_edges": sum(g.num_edges for k, g in graphs.items() if k.startswith("xi_"))}
            log.info("max_period=%d max_gap=%s: %s", plevel, jmax, st.model_stats)
            if write_model and not written and jmax is not None:
                model.write(str(Path(write_model)), io_options={"symbolic_solver_labels": True})
                written = True
            outcome, plan = _cut_loop(instance, prod, model, mmap, graphs, opt, solver, st, verbose, t_start,
                                      time_limit, max_iterations, decode_budget)
            st.levels.append({"max_period": plevel, "max_gap": jmax if jmax is not None else "decoy only",
                              "outcome": outcome})
            if jmax is None:
                outcome_decoy = outcome
                if outcome == "infeasible":
                    break  # no decoy with P <= plevel: no opaque plan either
                if plan is not None and (incumbent is None or _key(plan) < _key(incumbent)):
                    incumbent, incumbent_exact = plan, outcome == "optimal"
                if outcome not in ("optimal", "feasible"):
                    termination, stop = _termination(outcome), True
                    break
                best_j = int(incumbent.J_rho) if incumbent is not None else None
                # a plan found at this level (e.g. rho = xi just now) may still lose on P or the
                # prefix to another rho with the same J: search J <= best there; at later levels
                # only a strictly smaller J can win (same J with P <= an earlier level was seen)
                fresh = incumbent is not None and incumbent.period <= plevel and \
                    (prev_level is None or incumbent.period > prev_level)
                hi = min(gap_cap, plevel, (best_j if fresh else best_j - 1) if best_j is not None else gap_cap)
                tasks.extend(_gap_levels(int(j_star), hi))
                continue
            if outcome == "infeasible":
                continue
            if plan is not None and (incumbent is None or _key(plan) < _key(incumbent)):
                incumbent, incumbent_exact = plan, outcome == "optimal"
            if outcome != "optimal":
                termination, stop = _termination(outcome), True
            break  # a level with a plan: larger clocks at this period bound cannot do better
        del outcome_decoy
        if not stop:
            proven_level = plevel  # every plan with P <= plevel has been accounted for
        prev_level = plevel
        if stop or (incumbent is not None and incumbent.J_rho == j_star):
            break
    # On a stop, the claim shrinks to the last period level that was completed (reported in bounds).
    claim_period = pmax if termination == Termination.COMPLETED else proven_level
    if incumbent is None:
        # an early stop proves only "nothing with P <= claim_period": that is not "infeasible"
        status = Status.INFEASIBLE if termination == Termination.COMPLETED else Status.UNKNOWN
    elif claim_period >= incumbent.period and incumbent_exact and st.undecided == 0 and mip_gap == 0:
        status = Status.OPTIMAL
    else:
        status = Status.FEASIBLE
    if incumbent is not None:
        incumbent = _polish_prefix(instance, prod, incumbent, st)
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
        result.bounds = {"max_period": claim_period or pmax}
        if max_gap is not None and max_gap < pmax:
            result.bounds["max_gap"] = max_gap
    if incumbent is None and claim_period:
        result.message = (f"no opaque plan with period ≤ {claim_period}"
                          + (f" and J_rho ≤ {max_gap}" if max_gap is not None and max_gap < pmax else "")
                          + " (every MILP level infeasible after safe cuts)")
    if termination != Termination.COMPLETED and claim_period < pmax:
        scope = (f"the claim holds for P ≤ {claim_period}" if claim_period else
                 "no period level was completed, so nothing is proven beyond the plan's certificate")
        result.message += (("; " if result.message else "") + f"stopped ({termination.value}) before periods up to "
                           f"{pmax} were searched: {scope}")
        if incumbent is not None and incumbent.J_rho == j_star:
            result.message += "; J_rho = J* is optimal, the period and prefix tie-breaks are not proven"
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


def _polish_prefix(inst: Instance, prod: Product, plan: Plan, st: _State) -> Plan:
    """Keep the loops, replace rho's prefix by the cheapest one with the same observations (if cheaper)."""
    assert plan.xi is not None and plan.gamma is not None
    obs = plan.observation if isinstance(plan.observation, frozenset) else frozenset()
    found = cheapest_prefix(prod, plan.rho.loop, obs)
    if found is None:
        return plan
    better = build_plan(inst, found[0], plan.xi, plan.gamma)
    if _key(better) < _key(plan) and certify(inst, better).ok:
        st.log.append(f"prefix polished: cost {plan.prefix_cost} -> {better.prefix_cost}")
        return better
    return plan


def _key(plan: Plan) -> tuple[float, int, int]:
    return (plan.J_rho, plan.period, plan.prefix_cost)


def _termination(outcome: str) -> Termination:
    return {"time_limit": Termination.TIME_LIMIT, "feasible": Termination.TIME_LIMIT,
            "iterations": Termination.BUDGET_LIMIT}.get(outcome, Termination.ERROR)


def _period_levels(j_star: int, pmax: int) -> list[int]:
    """Period bounds tried in turn: small first (cheap models), doubling up to ``pmax``."""
    levels, p = [], max(8, 2 * j_star)
    while p < pmax:
        levels.append(p)
        p *= 2
    return levels + [pmax]


def _gap_levels(j_star: int, hi: int) -> list[int]:
    """Clock bounds for rho: J* (often enough, and the cheapest model), then ``hi`` (empty if hi < J*)."""
    if hi < j_star:
        return []
    return sorted({j_star, hi})


def _apply_cut(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
               cut: list[_Cut]) -> None:
    parts = []
    for c in cut:
        if c.run not in keys:
            return  # this model has no such run (decoy-only model): the cut does not apply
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
        runs = [r for r in ("rho", "xi") if r in graphs]
        for run in runs:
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
        xi, gamma = decoded["xi"]  # type: ignore[misc]
        rho = decoded["rho"][0] if "rho" in decoded else xi  # type: ignore[index]
        plan = build_plan(inst, rho, xi, gamma)
        cert = certify(inst, plan)
        if not cert.ok:
            joint = []
            for run in runs:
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
