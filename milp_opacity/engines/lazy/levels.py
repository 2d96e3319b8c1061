"""The lazy engine's period levels: the ladder of period bounds, one level's masters (per ``J_rho`` bound and
multiplicity) with their cut loop, and the raise of the bound while time allows (docs/formulation.md)."""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import pyomo.environ as pyo

from milp_opacity import progress
from milp_opacity.engines.lazy.cuts import apply_cut
from milp_opacity.engines.lazy.engine import Engine, Search
from milp_opacity.engines.lazy.floor_cuts import floor_cuts, station_floor_cuts
from milp_opacity.engines.lazy.loop import cut_loop, out_of_time
from milp_opacity.engines.lazy.state import edge_keys
from milp_opacity.formulation import build_budget
from milp_opacity.formulation.export import model_size
from milp_opacity.formulation.lifted import LoopGraph, lifted_loop_graph
from milp_opacity.formulation.milp_model import (
    ModelBounds,
    add_key_floor,
    add_multiplicity_layers,
    add_observation_period_nogood,
    add_period_nogood,
    add_proportional_counts_nogood,
    build_model,
    gap_above_terms,
)
from milp_opacity.limits import TimeLimitReached, stop_termination
from milp_opacity.product.product import build_product
from milp_opacity.solvers.result import Plan, Result, Termination

log = logging.getLogger("milp_opacity.milp")

RAISE_CAP = 16
"""With a time limit and no max_period, the period bound is doubled while time allows, up to this factor."""


def search_levels(eng: Engine, result: Result, adaptive: bool, max_gap: int | None,
                   seed: Plan | None = None, seed_from: str = "") -> Search:
    """Period levels in turn (raised while time allows when ``adaptive``); a stop keeps the incumbent.

    ``seed``: a certified plan to start from (the sequence model's relaxation: an own-decoy run, or a relaxation's
    plan with a decoy showing its word). Levels then search
    ``J_rho ≤ J_seed`` until one reaches the seed's period (a plan with its ``J`` and a smaller period
    beats it), ``J_rho < J_seed`` after: the seed is optimal within every level completed past its period."""
    instance, prod, xi_graph, j_star, pmax = eng.instance, eng.prod, eng.xi_graph, eng.j_star, eng.pmax
    formulation, bounds_base = eng.formulation, eng.bounds_base
    srch = Search()
    if seed is not None:
        srch.offer(seed, "optimal")
        result.stats["seed"] = {"J_rho": seed.J_rho, "period": seed.period, "from": seed_from or "given"}
    floors_done = 0
    base = int(result.J_star) if result.J_star is not None and not math.isinf(result.J_star) else int(j_star)
    levels = _period_ladder(base, int(j_star), pmax, None if seed is None else seed.period)
    while levels:
        plevel = levels.pop(0)
        progress.report("milp", best=srch.incumbent.J_rho if srch.incumbent else None, bound=j_star, level=plevel,
                        cuts=sum(len(c) for c in eng.st.cuts) + eng.st.other_cuts)
        try:
            if formulation != "monolithic":
                if eng.station_oracle is not None:  # the relaxation's station decoy sets: exact, and far cheaper
                    added = station_floor_cuts(instance, eng.station_oracle, floors_done, plevel, eng.st)
                else:
                    added = floor_cuts(instance, prod, xi_graph, bounds_base["max_multiplicity"], floors_done,
                                        plevel, eng.st)
                result.stats["floor_cuts"] = result.stats.get("floor_cuts", 0) + added
                floors_done = plevel
            _solve_level(eng, srch, plevel)
        except (TimeLimitReached, KeyboardInterrupt) as stop:  # keep the incumbent: report what is proven
            srch.stop = True
            srch.termination = Termination(stop_termination(stop)) if isinstance(stop, TimeLimitReached) \
                else Termination.INTERRUPTED  # budget_limit: a model its build budget refused
            if isinstance(stop, TimeLimitReached):
                result.stats["stopped_in"] = stop.phase  # e.g. a model build that would not end in time
            break
        if not srch.stop:
            srch.proven_level = plevel  # every plan with P <= plevel has been accounted for
        srch.prev_level = plevel
        if srch.stop or (srch.incumbent is not None and srch.incumbent.J_rho == j_star
                         and srch.incumbent.period <= plevel):
            break
        if not levels and adaptive and eng.pmax < RAISE_CAP * pmax and _time_left(eng) > 0:
            eng.pmax = 2 * eng.pmax  # the bound was searched in full: search twice as far (a user's is hard)
            eng.gap_cap = min(eng.pmax, max_gap) if max_gap is not None else eng.pmax
            levels.append(eng.pmax)
            srch.raised = True
            log.info("no global answer within max_period = %d: raising it to %d", plevel, eng.pmax)
    return srch


def _time_left(eng: Engine) -> float:
    assert eng.time_limit is not None
    return eng.time_limit - (time.perf_counter() - eng.t_start)


def _level_tasks(eng: Engine, srch: Search, plevel: int) -> list[int | None]:
    """rho's clock bounds to try at this period level (``None``: the decoy-only model first)."""
    j_star = int(eng.j_star)
    if eng.formulation != "monolithic" and srch.incumbent is None:
        # no decoy-only model: rho's master proposes (E, P), the decoy oracle answers (lazily)
        return list(_gap_levels(j_star, min(eng.gap_cap, plevel)))
    if srch.incumbent is not None:
        # decoys exist here: skip the decoy-only model and look directly for a better plan with the
        # full model: a strictly better J once a completed level covers the incumbent's period (found
        # in a level, it does); the same J too before that (a seed from outside the levels), since a
        # plan with that J and a smaller period would beat it
        covered = srch.prev_level is not None and srch.incumbent.period <= srch.prev_level
        hi_later = min(eng.gap_cap, plevel, int(srch.incumbent.J_rho) - (1 if covered else 0))
        if not covered:  # as without an incumbent: the cheap J <= J* clock first, then up to the seed's J
            return list(_gap_levels(j_star, hi_later)) if hi_later >= j_star else []
        return [hi_later] if hi_later >= j_star else []
    # 1. decoy-only model: is there a decoy at all with P <= plevel?  Its best one is an
    #    opaque plan by itself (rho = xi), hence an upper bound on J_rho.
    return [None]


def _solve_level(eng: Engine, srch: Search, plevel: int) -> None:
    """Every model of one period level, in turn, until the level has its best plan (or a stop)."""
    st = eng.st
    tasks = _level_tasks(eng, srch, plevel)
    for jmax in tasks:  # the decoy-only model may append rho's clock levels
        if out_of_time(eng.t_start, eng.time_limit):  # its build, transfer and solve would end past the limit
            srch.termination, srch.stop = Termination.TIME_LIMIT, True
            break
        built = _level_model(eng, plevel, jmax)
        if built is None:
            st.levels.append({"max_period": plevel, "max_gap": jmax, "outcome": "empty graph"})
            continue
        model, mmap, graphs = built
        outcome, plan = cut_loop(eng.instance, eng.prod, model, mmap, graphs, eng.opt, eng.solver, st, eng.verbose,
                                  eng.t_start, eng.time_limit, eng.max_iterations, eng.decode_budget, eng.oracle,
                                  split=eng.formulation == "lazy" and eng.split_multiplicity)
        if eng.write_model and outcome == "optimal" and plan is not None and jmax is not None:
            _export(eng, model, mmap, plevel, jmax)  # the model that proved this plan, with all its cuts
            srch.written = True
        st.levels.append({"max_period": plevel, "max_gap": jmax if jmax is not None else "decoy only",
                          "outcome": outcome})
        if jmax is None:
            if outcome == "infeasible":
                break  # no decoy with P <= plevel: no opaque plan either
            _offer(srch, st, plan, outcome)
            if outcome not in ("optimal", "feasible"):
                srch.termination, srch.stop = _termination(outcome), True
                break
            tasks.extend(_gap_levels(int(eng.j_star), _after_decoy_only(eng, srch, plevel)))
            continue
        if outcome == "infeasible":
            continue
        _offer(srch, st, plan, outcome)
        if outcome != "optimal":
            srch.termination, srch.stop = _termination(outcome), True
        break  # a level with a plan: larger clocks at this period bound cannot do better


def _offer(srch: Search, st: Any, plan: Any, outcome: str) -> None:
    """Offer a level's plan; if it becomes the incumbent, its model's size is the one the result reports."""
    srch.offer(plan, outcome)
    if plan is not None and srch.incumbent is plan:
        st.deciding_model = dict(st.model_stats)


def _after_decoy_only(eng: Engine, srch: Search, plevel: int) -> int:
    """rho's clock bound after the decoy-only model found its best decoy (an incumbent)."""
    best_j = int(srch.incumbent.J_rho) if srch.incumbent is not None else None
    # a plan found at this level (e.g. rho = xi just now) may still lose on P or the
    # prefix to another rho with the same J: search J <= best there; at later levels
    # only a strictly smaller J can win (same J with P <= an earlier level was seen)
    fresh = srch.incumbent is not None and srch.incumbent.period <= plevel and \
        (srch.prev_level is None or srch.incumbent.period > srch.prev_level)
    return min(eng.gap_cap, plevel, (best_j if fresh else best_j - 1) if best_j is not None else eng.gap_cap)


def _level_model(eng: Engine, plevel: int,
                 jmax: int | None) -> tuple[pyo.ConcreteModel, Any, dict[str, LoopGraph]] | None:
    """The model of one (period level, rho clock bound) with every kept cut re-applied; None if rho has no graph."""
    st, instance, prod = eng.st, eng.instance, eng.prod
    tb = time.perf_counter()
    graphs: dict[str, LoopGraph] = {"xi": eng.xi_graph} if eng.formulation != "lazy" else {}
    if jmax is not None:
        graphs["rho"] = lifted_loop_graph(prod, jmax, max_edges=build_budget.affordable_edges("master"))
        if graphs["rho"].num_nodes == 0:
            return None
    if eng.decoy_clocks and eng.formulation == "monolithic":
        # one period of xi's TS loop, lifted by a π-clock and by each γ-clock
        ts_prod = build_product(instance, "true")
        graphs["xi_pi"] = lifted_loop_graph(ts_prod, plevel)
        for gam in instance.decoys:  # type: ignore[union-attr]
            graphs[f"xi_gamma:{gam}"] = lifted_loop_graph(ts_prod, plevel, ap=gam)
    bounds = ModelBounds(max_period=plevel, max_gap=jmax or plevel, **eng.bounds_kw)
    model, mmap = build_model(instance, prod, graphs, bounds)
    if eng.rho_layers and "rho" in graphs:
        # much faster on m-fold products; J and P stay exact (docs/formulation.md)
        add_multiplicity_layers(model, "rho", prod)
    keys = {r: {k: e for e, k in enumerate(edge_keys(g))} for r, g in graphs.items()}
    for cut in st.cuts:
        apply_cut(model, graphs, keys, cut)
    for run, p_z, z in st.period_cuts:
        if run in graphs and p_z <= plevel:
            add_period_nogood(model, run, z)
    for lo, hi, base in st.rho_count_cuts if "rho" in graphs else ():
        if lo <= plevel:
            add_proportional_counts_nogood(model, "rho", instance, base, lo, min(hi, plevel))
    for p_z, z, j in st.rho_word_cuts if "rho" in graphs else ():
        if p_z <= plevel:
            add_period_nogood(model, "rho", z, extra=None if j is None else gap_above_terms(model, j))
    for observed, lo, hi in st.ep_cuts:
        if lo <= plevel:
            add_observation_period_nogood(model, observed, lo, min(hi, plevel))
    if eng.key_floor is not None and "rho" in graphs:
        add_key_floor(model, *eng.key_floor)
    st.build_time += time.perf_counter() - tb
    st.model_stats = model_size(model) | {
        "rho_lifted_nodes": graphs["rho"].num_nodes if "rho" in graphs else 0,
        "rho_lifted_edges": graphs["rho"].num_edges if "rho" in graphs else 0,
        "xi_lifted_edges": sum(g.num_edges for k, g in graphs.items() if k.startswith("xi_"))}
    log.info("max_period=%d max_gap=%s: %s", plevel, jmax, st.model_stats)
    return model, mmap, graphs


def _export(eng: Engine, model: pyo.ConcreteModel, mmap: Any, plevel: int, jmax: int) -> None:
    """Write the master (with every cut added so far) whose optimum is the plan just proven (docs/formulation.md)."""
    from milp_opacity.formulation.export import write_model_file

    k_j, k_p = mmap.weights
    write_model_file(model, str(eng.write_model), header=(
        f"milp_opacity {eng.formulation} master of {eng.instance.name} at the period level P <= {plevel}, "
        f"J_rho <= {jmax}, with every cut of the solve; its optimum is the plan this level proved: "
        f"objective = {k_j}*J_rho + {k_p}*P + prefix cost (lexicographic), so J_rho = floor(obj / {k_j}), "
        f"P = floor((obj mod {k_j}) / {k_p}), prefix cost = obj mod {k_p}"))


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


def _period_ladder(j_base: int, floor: int, pmax: int, seed_period: int | None = None) -> list[int]:
    """The period levels of a search: doubling from the unconstrained ``J*`` (``j_base``), not from a raised
    global lower bound — a floor above ``J*`` (the sequence relaxations) only drops the levels below it
    (``P ≥ J ≥ floor``) and does not coarsen the ladder — plus the seed's period, the least level that can
    prove the seed optimal (within it)."""
    levels = [p for p in _period_levels(min(j_base, floor), pmax) if p >= floor]
    if seed_period is not None and floor <= seed_period < pmax:
        levels = sorted(set(levels) | {seed_period})
    return levels


def _gap_levels(j_star: int, hi: int) -> list[int]:
    """Clock bounds for rho: J* (often enough, and the cheapest model), then ``hi`` (empty if hi < J*)."""
    if hi < j_star:
        return []
    return sorted({j_star, hi})
