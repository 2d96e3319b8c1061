"""The decoy oracle of the lazy formulation: is there a decoy with this ``(E, P)``?

Exact and cached; cheap answers first (path floor, relaxed model, single-visit
witness: :func:`_decoy_quick`), then the exact clock model (:func:`decoy_exact`)
with ``E`` free, then fixed (docs/formulation.md, "lazy").
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import pyomo.environ as pyo

from milp_opacity import progress
from milp_opacity.engines.decoy_search import (
    BitsetTooLarge,
    admissible_decoy_periods,
    least_admissible,
    single_visit_decoy,
)
from milp_opacity.engines.lazy.cuts import admissible_periods
from milp_opacity.engines.lazy.loop import cut_loop, solve_by_multiplicity
from milp_opacity.engines.lazy.state import OracleAnswer, State
from milp_opacity.formulation.lifted import LoopGraph, lifted_loop_graph, plain_loop_graph
from milp_opacity.formulation.milp_model import (
    ModelBounds,
    add_multiplicity_layers,
    add_period_nogood,
    build_model,
)
from milp_opacity.limits import TimeLimitReached
from milp_opacity.product.product import Product
from milp_opacity.reduce.periods import MAX_BITS
from milp_opacity.runs.semantics import observed_set
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def decoy_oracle(inst: Instance, prod: Product, ts_prod: Product, xi_graph: LoopGraph, bounds_base: dict[str, Any],
                  observed: frozenset[str], period: int, top: int, opt: Any, solver: str, st: State, verbose: bool,
                  t_start: float, time_limit: float | None, max_iterations: int, decode_budget: int) -> OracleAnswer:
    """Is there a decoy xi with ``E(xi) = observed`` and ``P(xi) = period``?  Exact, cached.

    A "none" may cover a whole interval ``period ≤ P ≤ upto`` (``upto ≤ top``, the
    master's period bound), and with ``any_observation`` every ``E``, not only this one.

    Steps (docs/formulation.md, "lazy"): the relaxed and single-visit checks of
    :func:`_decoy_quick`; then the exact model (ratio condition (5) on clock copies,
    clock bound ``top``) minimising ``P`` over ``[period, top]``, first with ``E`` free,
    then, only if that found a decoy at ``period`` with another ``E``, with ``E`` fixed.
    Each is solved by the same decode-certify-cut loop; a decoy found is certified as
    the plan (xi, xi) and cached for its own ``(E, P)``.
    """
    key = (observed, period)
    if key in st.decoys:
        hit = st.decoys[key]
        return OracleAnswer("none") if hit is None else OracleAnswer("found", hit[0], hit[1])
    for e, lo, hi in st.ep_cuts:
        if e in (observed, None) and lo <= period <= hi:
            return OracleAnswer("none", upto=hi, any_observation=e is None)
    if time_limit is not None and time.perf_counter() - t_start >= time_limit:
        return OracleAnswer("time_limit")  # no model is built after the deadline
    t0 = time.perf_counter()
    st.oracle_calls += 1
    sub, known = oracle_state(st)
    try:
        admissible: int | None = admissible_periods(inst, prod, xi_graph, bounds_base["max_multiplicity"], observed, top, st)
    except BitsetTooLarge as exc:
        admissible = None
        sub.log.append(f"path floor skipped: {exc}")
    except TimeLimitReached:
        return OracleAnswer("time_limit")
    answer = _decoy_quick(inst, prod, xi_graph, bounds_base, observed, period, top, admissible, opt, solver, sub,
                          verbose, t_start, time_limit)
    st.log.append(f"  decoy oracle (E = {{{', '.join(sorted(observed))}}}, P = {period}): quick checks say "
                  f"{answer.outcome if answer else 'nothing'}")
    if answer is None:
        # first without fixing E: the least decoy period >= `period` over every observation
        # refutes the interval below it for all E at once (decoys are rare where this step is reached)
        answer = decoy_exact(inst, prod, ts_prod, xi_graph, bounds_base, None, period, top, opt, solver, sub,
                              verbose, t_start, time_limit, max_iterations, decode_budget)
        if answer.outcome == "found":
            assert answer.decoy is not None and answer.gamma is not None
            seen = observed_set(inst, answer.decoy)
            at = period if answer.upto is None else answer.upto + 1
            st.decoys[(seen, at)] = (answer.decoy, answer.gamma)
            if at > period:
                answer = OracleAnswer("none", upto=at - 1, any_observation=True)
            elif seen == observed:
                answer = OracleAnswer("found", answer.decoy, answer.gamma)
            else:
                answer = None  # a decoy at this period, but with another E: ask for this E
        elif answer.outcome == "none":
            answer = OracleAnswer("none", upto=answer.upto, any_observation=True)
    if answer is None:
        answer = decoy_exact(inst, prod, ts_prod, xi_graph, bounds_base, observed, period, top, opt, solver, sub,
                              verbose, t_start, time_limit, max_iterations, decode_budget)
        if answer.outcome == "found" and answer.upto is not None:
            # the least decoy period above `period`: a decoy for (E, upto + 1), none below it
            assert answer.decoy is not None and answer.gamma is not None
            st.decoys[(observed, answer.upto + 1)] = (answer.decoy, answer.gamma)
            answer = OracleAnswer("none", upto=answer.upto)
    merge_sub(st, sub, known, t0, f"decoy oracle (E = {{{', '.join(sorted(observed))}}}, P = {period}): "
               f"{answer.outcome}" + (f" up to P = {answer.upto}" if answer.upto is not None else ""))
    if answer.outcome == "found":
        assert answer.decoy is not None and answer.gamma is not None
        st.decoys[key] = (answer.decoy, answer.gamma)
    elif answer.outcome == "none" and answer.upto is None and not answer.any_observation:
        st.decoys[key] = None
    return answer


def oracle_state(st: State) -> tuple[State, int]:
    """A fresh state for one oracle call, seeded with the decoy's TS period-vector cuts (valid everywhere)."""
    sub = State(period_cuts=[c for c in st.period_cuts if c[0] == "xi"])
    return sub, len(sub.period_cuts)


def merge_sub(st: State, sub: State, known: int, t0: float, what: str) -> None:
    """Fold one oracle call's counters, new period cuts and log into the solve's state."""
    st.iterations += sub.iterations
    st.period_cuts.extend(sub.period_cuts[known:])
    st.other_cuts += sum(len(c) for c in sub.cuts) + sub.other_cuts
    st.undecided += sub.undecided
    st.decode_steps += sub.decode_steps
    st.mip_nodes += sub.mip_nodes
    st.solve_time += sub.solve_time
    st.build_time += sub.build_time
    st.oracle_time += time.perf_counter() - t0
    st.log.append(f"  {what} ({time.perf_counter() - t0:.2f} s)")
    log.info(st.log[-1])
    st.log.extend("    " + line for line in sub.log)


def fixed_decoy_model(inst: Instance, prod: Product, graphs: dict[str, LoopGraph], bounds_base: dict[str, Any],
                       observed: frozenset[str] | None, period: int,
                       upto: int | None = None) -> tuple[pyo.ConcreteModel, Any]:
    """The decoy-only model with ``E`` fixed (free if ``observed`` is None) and ``P = period``
    (feasibility objective), or, with ``upto``, ``period ≤ P ≤ upto`` minimising ``P``."""
    top = period if upto is None else upto
    model, mmap = build_model(inst, prod, graphs, ModelBounds(max_period=top, max_gap=top, **bounds_base))
    add_multiplicity_layers(model, "xi", prod)  # decoy existence only: safe here (see its docstring)
    if upto is None:
        model.period.fix(period)
    else:
        model.period.setlb(period)
    for a in model.observed:
        if observed is not None:
            model.observed[a].fix(1 if a in observed else 0)
    model.objective.deactivate()
    model.decoy_feasibility = pyo.Objective(expr=model.xi.prefix_cost if upto is None else model.period,
                                            sense=pyo.minimize)
    return model, mmap


def _decoy_quick(inst: Instance, prod: Product, xi_graph: LoopGraph, bounds_base: dict[str, Any],
                 observed: frozenset[str] | None, period: int, top: int, admissible: int | None, opt: Any, solver: str,
                 sub: State, verbose: bool, t_start: float, time_limit: float | None) -> OracleAnswer | None:
    """Cheap answers first: no clocks at all.

    1. Path floor (``admissible``: :func:`admissible_decoy_periods` up to ``top``): the
       least ``P₀ ≥ P`` with a closed TS walk and a closed product walk of the right weights
       through π, γ and acceptance, showing ``E``; no decoy has this ``E`` and a period in
       ``[P, P₀ - 1]`` (all of ``[P, top]`` if there is none).
    2. Without condition (5) the model is a relaxation: its least period ``P₁ ≥ P`` (E fixed)
       refutes ``[P, P₁ - 1]`` the same way.
    3. With one π-position and one γ-position per period, ``J_xi(π) = J_xi(γ) = P`` (k = 1):
       :func:`single_visit_decoy` searches that class exhaustively (exact "found").
    Otherwise (``None``) the exact clock model decides.
    """
    decoys = list(inst.decoys)  # type: ignore[arg-type]
    floor = period if admissible is None else least_admissible(admissible, period, top)
    if floor is None:
        sub.log.append(f"path floor: no closed walk for a decoy with {period} ≤ P ≤ {top}")
        return OracleAnswer("none", upto=top)
    if floor > period:
        sub.log.append(f"path floor: no closed walk for a decoy with {period} ≤ P < {floor}")
        return OracleAnswer("none", upto=floor - 1)
    tb = time.perf_counter()
    model, _ = fixed_decoy_model(inst, prod, {"xi": xi_graph}, bounds_base, observed, period, upto=top)
    sub.build_time += time.perf_counter() - tb
    left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
    ts = time.perf_counter()
    out = solve_by_multiplicity(opt, solver, model, verbose, left)
    sub.solve_time += time.perf_counter() - ts
    sub.iterations += 1
    if out.status == "infeasible":
        sub.log.append(f"relaxed decoy (no ratio): none with {period} ≤ P ≤ {top}")
        return OracleAnswer("none", upto=top)
    if out.status != "optimal":
        return OracleAnswer("time_limit" if "time_limit" in out.status else "error")
    least = int(round(pyo.value(model.period)))
    sub.log.append(f"relaxed decoy (no ratio): least period ≥ {period} is {least}")
    if least > period:
        return OracleAnswer("none", upto=least - 1)
    try:
        found = single_visit_decoy(prod, xi_graph, observed, period, decoys)
    except BitsetTooLarge as exc:
        found = None
        sub.log.append(f"single-visit decoy skipped: {exc}")
    except TimeLimitReached:
        return OracleAnswer("time_limit")
    sub.log.append(f"single-visit decoy (k = 1, m = 1): {'found' if found else 'none'}")
    if found is not None:
        return OracleAnswer("found", found[0], found[1])
    return None


def decoy_exact(inst: Instance, prod: Product, ts_prod: Product, xi_graph: LoopGraph, bounds_base: dict[str, Any],
                 observed: frozenset[str] | None, period: int, top: int, opt: Any, solver: str, sub: State, verbose: bool,
                 t_start: float, time_limit: float | None, max_iterations: int, decode_budget: int,
                 extra: Callable[[pyo.ConcreteModel], None] | None = None) -> OracleAnswer:
    """The exact decoy model: condition (5) on clock copies of one period, ``period ≤ P ≤ top``, least P.

    The clock bound is ``top`` (a decoy's gaps never exceed its period), so nothing is lost;
    the least period ``P₂`` found refutes the whole interval ``[period, P₂ - 1]`` in one
    solve.  Returns "found" (``upto = None`` when ``P₂ = period``, else ``upto = P₂ - 1``
    and the decoy is the one of period ``P₂``) or "none" for all of ``[period, top]``.
    With ``observed=None`` the observation is free: the least period over every ``E``.
    ``extra`` adds constraints (e.g. the sequence oracle's letter counts).
    """
    if time_limit is not None and time.perf_counter() - t_start >= time_limit:
        return OracleAnswer("time_limit")  # the clock model is the largest: not built after the deadline
    if top > MAX_BITS:  # one binary per gap value 1..top: weights of 10^7 and more exhausted memory here
        sub.log.append(f"exact decoy model not built: its clock would need {top} gap values, above the cap "
                       f"{MAX_BITS} (divide every weight by a common factor)")
        return OracleAnswer("error")
    tb = time.perf_counter()
    graphs: dict[str, LoopGraph] = {"xi": xi_graph, "xi_pi": lifted_loop_graph(ts_prod, top)}
    for gam in inst.decoys:  # type: ignore[union-attr]
        graphs[f"xi_gamma:{gam}"] = lifted_loop_graph(ts_prod, top, ap=gam)
    model, mmap = fixed_decoy_model(inst, prod, graphs, bounds_base, observed, period,
                                     upto=top if top > period else None)
    if extra is not None:
        extra(model)
    for run, p_z, z in sub.period_cuts:
        if run == "xi" and period <= p_z <= top:
            add_period_nogood(model, run, z)
    sub.build_time += time.perf_counter() - tb
    with progress.quiet():  # a sub-problem's iterations are not the engine's (they would reset its counters)
        outcome, plan = cut_loop(inst, prod, model, mmap, graphs, opt, solver, sub, verbose, t_start, time_limit,
                                  max_iterations, decode_budget, split=True)
    if plan is not None and outcome != "optimal" and plan.period != period:
        outcome, plan = "time_limit", None  # a decoy, but not proven least: nothing below it is refuted
    scope = "E free" if observed is None else "E fixed"
    sub.log.append(f"exact decoy model (clock copies, {scope}, {period} ≤ P ≤ {top}): {outcome}"
                   + (f", least decoy period {plan.period}" if plan is not None else ""))
    if plan is not None:
        assert plan.xi is not None and plan.gamma is not None
        return OracleAnswer("found", plan.xi, plan.gamma, upto=None if plan.period == period else plan.period - 1)
    if outcome == "infeasible":
        return OracleAnswer("none", upto=top)
    return OracleAnswer(outcome)


def decoy_at_period(inst: Instance, xp: Product, ts_prod: Product, period: int, opt: Any, solver: str, sub: State, *,
                    connectivity: str, verbose: bool, t_start: float, time_limit: float | None, max_iterations: int,
                    decode_budget: int, graph: LoopGraph | None = None) -> OracleAnswer:
    """A decoy with period exactly ``period`` on ``xp`` (a word product: every loop of it shows one word), any
    observation: the quick checks, then the exact clock model.  One place for the sequence oracle's question and
    the relaxation's "does the set optimum's rho show a decoy's word" (``engines/sequence/relaxation.py``).
    ``graph``: ``xp``'s plain loop graph, if the caller has it already."""
    graph = plain_loop_graph(xp) if graph is None else graph
    if graph.num_nodes == 0:
        return OracleAnswer("none")
    decoys = list(inst.decoys)  # type: ignore[arg-type]
    bb = {"max_multiplicity": max(1, xp.automaton.num_states), "connectivity": connectivity}
    admissible = admissible_decoy_periods(xp, graph, None, period, decoys, bb["max_multiplicity"])
    ans = _decoy_quick(inst, xp, graph, bb, None, period, period, admissible, opt, solver, sub, verbose, t_start,
                       time_limit)
    if ans is None:
        ans = decoy_exact(inst, xp, ts_prod, graph, bb, None, period, period, opt, solver, sub, verbose, t_start,
                           time_limit, max_iterations, decode_budget)
    return ans
