"""``method="milp"``: the main engine (docs/formulation.md).

Default (``formulation="lazy"``): a master MILP over the plan rho alone (clock-lifted
loop, so ``J_rho`` is linear; prefix; observed set ``E``; period ``P``) proposes the
lexicographically best rho; rho's support is decoded by a circuit search; a decoy
*oracle* then decides exactly whether any decoy xi has rho's ``(E, P)`` (a path floor
and a single-visit witness search by weight-bitset reachability, solvers/decoy_search.py;
a relaxed model and an exact clock model, each a small MILP; the floor and both models
give the least admissible ``P`` in an interval, so one answer refutes a range of
periods, the exact model's for every ``E`` at once).  If none does, that ``(E, P)`` range is cut from
the master and it is re-solved.  The prefix is one row of a cheapest-prefix table
(formulation/prefix_table.py); m-fold loops are kept in layered form
(``add_multiplicity_layers``).  Period levels start small and double up to ``max_period``; rho's clock
bound starts at the unconstrained optimum ``J*`` (a lower bound).  A plan with
``J_rho = J*`` is globally optimal; otherwise optimality holds within ``max_period``
(reported in ``Result.bounds``).  Every plan is certified; one that fails is cut.
``formulation="decomposed"`` keeps a relaxed xi in the master; ``"monolithic"`` is
the one-model scheme with decoy clock copies (kept for comparisons).

The ``sequence`` observation model uses the same master and levels (lazy formulation
only) with the word oracle of ``solvers/milp_sequence.py``, which answers for rho's
whole loop support (every ordering, every prefix) and may cut that support.
"""


from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import pyomo.environ as pyo

from milp_opacity import progress
from milp_opacity.errors import OptionError, PeriodSetTooLarge, UnsupportedError
from milp_opacity.formulation import build_budget
from milp_opacity.formulation.export import check_model_path, model_size
from milp_opacity.formulation.lifted import LoopGraph, lifted_loop_graph, plain_loop_graph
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
from milp_opacity.limits import TimeLimitReached
from milp_opacity.product.product import build_product
from milp_opacity.solvers.backends import BACKENDS, make_solver, unknown_backend
from milp_opacity.solvers.milp_cuts import _apply_cut, _floor_cuts, _station_floor_cuts
from milp_opacity.solvers.milp_engine import _Engine, _Search
from milp_opacity.solvers.milp_loop import _cut_loop, out_of_time
from milp_opacity.solvers.milp_oracle import _decoy_oracle
from milp_opacity.solvers.milp_report import _report
from milp_opacity.solvers.milp_sequence import _SequenceOracle
from milp_opacity.solvers.milp_state import _edge_keys, _OracleAnswer, _State
from milp_opacity.solvers.options import TIME_LIMIT, VERBOSE, OptionSpec, declare_options
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.solvers.station_oracle import DecoyOracle
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def default_max_period(inst: Instance) -> int:
    """Twice the largest weight a simple TS cycle can have (Σ_q max outgoing weight)."""
    succ = inst.successors
    return 2 * sum(max((inst.weight(q, t) for t in succ[q]), default=0) for q in inst.states)


FORMULATIONS = ("stations", "lazy", "decomposed", "monolithic")
RAISE_CAP = 16
"""With a time limit and no max_period, the period bound is doubled while time allows, up to this factor."""
CONNECTIVITY = ("mixed", "cuts", "flow")  # mixed: flow for rho's loop, lazy cuts for the decoy's


@declare_options(
    solver=OptionSpec(str, f"MILP backend: {', '.join(BACKENDS)} (when installed)", check=unknown_backend),
    time_limit=TIME_LIMIT,
    mip_gap=OptionSpec(float, "relative MIP gap accepted by the backend; > 0 gives feasible, not optimal", min=0, below=1),
    threads=OptionSpec(int, "backend threads; none: the backend's default", min=1, max=64, none_ok=True),
    verbose=VERBOSE,
    max_period=OptionSpec(int, "largest period searched, in the instance's time unit; none: 2·Σ_q max out-weight",
                          min=1, none_ok=True, unit="time"),
    max_gap=OptionSpec(int, "largest J_rho searched, in the instance's time unit; none: max_period", min=1,
                       none_ok=True, unit="time"),
    max_iterations=OptionSpec(int, "MILP solves before stopping (then unknown or feasible, never infeasible)", min=1),
    decode_budget=OptionSpec(int, "steps per circuit search; when one runs out nothing is claimed optimal or "
                             "infeasible", min=1),
    write_model=OptionSpec(str, "write the model whose optimum is the answer to this file (.lp or .mps; "
                           "stations: the loop model of the proven level; lazy: the final master with its cuts)",
                           none_ok=True,
                           check=check_model_path),  # raises OptionError itself: one message for both paths
    decoy_clocks=OptionSpec(bool, "monolithic formulation: lift the decoy's loop by pi- and gamma-clocks"),
    formulation=OptionSpec(str, "stations (station-graph engine), lazy (rho master + exact decoy oracle), "
                           "decomposed or monolithic", choices=FORMULATIONS),
    connectivity=OptionSpec(str, "loop connectivity: mixed (flow for rho, cuts for the decoy), cuts or flow",
                            choices=CONNECTIVITY),
    split_multiplicity=OptionSpec(bool, "solve the lazy master once per loop multiplicity"),
    rho_layers=OptionSpec(bool, "multiplicity layers in rho's master (faster on m-fold products)"),
    set_relaxation=OptionSpec(bool, "sequence model, default formulation: first solve the set model (station "
                              "engine); its global answers bound or settle the sequence answer"),
    reference_seed=OptionSpec(bool, "sequence model: a short bounded reference search (loops <= 8 states, at most "
                              "10% of the time limit and 5 s) gives the lazy engine a first incumbent"),
)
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
    formulation: str = "stations",
    connectivity: str = "mixed",
    split_multiplicity: bool = True,
    rho_layers: bool = True,
    set_relaxation: bool = True,
    reference_seed: bool = True,
) -> Result:
    """Opaque-optimal plan from the MILP; see the module docstring for the exactness contract."""
    t_start = time.perf_counter()
    _check_options(instance, max_period, max_gap, max_iterations, connectivity, formulation)
    check_model_path(write_model)
    pre = _Prelude()
    if formulation == "stations" and instance.observation != "set":
        formulation = "lazy"  # the station engine encodes the set observation model: a relaxation of this one
        if set_relaxation:
            pre = _step_zero(instance, solver, time_limit, threads, verbose, max_iterations, decode_budget,
                             max_period, t_start)
            if pre.answer is not None:
                return pre.answer
    if reference_seed and instance.observation == "sequence":
        from milp_opacity.solvers.sequence_seed import offer_reference_seed

        pre.seed, pre.seed_from, pre.seed_stats = offer_reference_seed(instance, pre.seed, pre.seed_from, pre.floor,
                                                                       max_period, time_limit, t_start)
    fallback = ""
    if formulation == "stations":
        from milp_opacity.solvers.stations import solve_stations

        try:
            return solve_stations(instance, solver=solver, time_limit=time_limit, max_period=max_period,
                                  verbose=verbose, max_iterations=max_iterations, decode_budget=decode_budget,
                                  threads=threads, write_model=write_model)
        except (UnsupportedError, PeriodSetTooLarge) as exc:  # not compressible, or too large: the lifted one can
            fallback = f"station engine not applicable ({exc}); solved with formulation='lazy'"
            log.info(fallback)
            formulation = "lazy"
    opt = make_solver(solver, time_limit=time_limit, mip_gap=mip_gap, threads=threads, verbose=verbose)
    result = _lazy_engine(instance, pre, opt, t_start, solver=solver, time_limit=time_limit, mip_gap=mip_gap,
                          verbose=verbose, max_period=max_period, max_gap=max_gap, max_iterations=max_iterations,
                          decode_budget=decode_budget, write_model=write_model, decoy_clocks=decoy_clocks,
                          formulation=formulation, connectivity=connectivity,
                          split_multiplicity=split_multiplicity, rho_layers=rho_layers)
    if set_relaxation and instance.observation == "sequence":
        from milp_opacity.solvers.sequence_floor import letter_sync_after

        letter_sync_after(instance, result, t_start, time_limit)
    if fallback:
        result.message = fallback + ("; " + result.message if result.message else "")
    return result


@dataclass
class _Prelude:
    """What step 0 of the sequence model hands the lazy engine (docs/formulation.md, "The sequence model")."""

    floor: float | None = None  # a global lower bound on J_rho
    relaxation: dict[str, Any] = field(default_factory=dict)  # stats["set_relaxation"]
    seed: Plan | None = None  # a certified sequence-opaque plan: the first incumbent
    seed_from: str = ""
    station_oracle: DecoyOracle | None = None
    key_floor: tuple[int, int] | None = None
    seed_stats: dict[str, Any] | None = None  # stats["reference_seed"]
    answer: Result | None = None  # a global answer: returned as it is


def _step_zero(instance: Instance, solver: str, time_limit: float | None, threads: int | None, verbose: bool,
               max_iterations: int, decode_budget: int, max_period: int | None, t_start: float) -> _Prelude:
    """The set model (and its bigram lift) as a relaxation of the sequence model: an answer, or what bounds one."""
    from milp_opacity.solvers.sequence_floor import set_relaxation as relax

    got = relax(instance, solver=solver, time_limit=time_limit, threads=threads, verbose=verbose,
                max_iterations=max_iterations, decode_budget=decode_budget)
    if got.result is not None and (max_period is None or got.result.plan is None
                                   or got.result.plan.period <= max_period):
        got.result.wall_time = time.perf_counter() - t_start
        return _Prelude(answer=got.result)  # (an optimum past the user's max_period is not the answer within it)
    return _Prelude(got.floor, got.stats, got.seed, got.seed_from, got.decoy_oracle, got.key_floor)


def _lazy_engine(instance: Instance, pre: _Prelude, opt: Any, t_start: float, *, solver: str,
                 time_limit: float | None, mip_gap: float, verbose: bool, max_period: int | None,
                 max_gap: int | None, max_iterations: int, decode_budget: int, write_model: str | None,
                 decoy_clocks: bool, formulation: str, connectivity: str, split_multiplicity: bool,
                 rho_layers: bool) -> Result:
    """The ρ master with its period and clock levels and the exact decoy oracle (formulations lazy and others)."""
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
    result.stats["set_relaxation"] = pre.relaxation or None
    if pre.seed_stats is not None:
        result.stats["reference_seed"] = pre.seed_stats
    if pre.floor is not None and pre.floor > j_star:  # a global lower bound above J* (the set model's)
        j_star = pre.floor
    pmax = max_period if max_period is not None else max(default_max_period(instance), int(j_star))
    adaptive = max_period is None and time_limit is not None  # raise the period bound while time allows
    prod = build_product(instance, instance.mission)
    bounds_base = dict(max_multiplicity=max(1, prod.automaton.num_states))
    xi_graph = plain_loop_graph(prod)
    eng = _Engine(instance, prod, xi_graph, bounds_base, dict(bounds_base, connectivity=connectivity), j_star, pmax,
                  min(pmax, max_gap) if max_gap is not None else pmax, opt, solver, verbose, t_start, time_limit,
                  max_iterations, decode_budget, formulation, decoy_clocks, split_multiplicity, rho_layers,
                  write_model, _State())
    eng.station_oracle, eng.key_floor = pre.station_oracle, pre.key_floor
    result.stats["product"] = prod.sizes()
    result.stats["xi_graph"] = {"nodes": xi_graph.num_nodes, "edges": xi_graph.num_edges}
    if formulation != "monolithic":
        _attach_oracle(eng)
    # the set relaxation's best sequence-opaque plan starts the search, unless it lies outside a user's bound
    seed = pre.seed if pre.seed is not None and (max_period is None or pre.seed.period <= max_period) else None
    srch = _search_levels(eng, result, adaptive, max_gap, seed, pre.seed_from)
    _report(eng, srch, result, mip_gap, max_gap)
    if seed is not None and result.plan is not None and (result.plan.J_rho, result.plan.period) == (
            seed.J_rho, seed.period):
        result.message = f"plan: {pre.seed_from}" + ("; " + result.message if result.message else "")
    return result


def _search_levels(eng: _Engine, result: Result, adaptive: bool, max_gap: int | None,
                   seed: Plan | None = None, seed_from: str = "") -> _Search:
    """Period levels in turn (raised while time allows when ``adaptive``); a stop keeps the incumbent.

    ``seed``: a certified plan to start from (the sequence model's relaxation: an own-decoy run, or a relaxation's
    plan with a decoy showing its word). Levels then search
    ``J_rho ≤ J_seed`` until one reaches the seed's period (a plan with its ``J`` and a smaller period
    beats it), ``J_rho < J_seed`` after: the seed is optimal within every level completed past its period."""
    instance, prod, xi_graph, j_star, pmax = eng.instance, eng.prod, eng.xi_graph, eng.j_star, eng.pmax
    formulation, bounds_base = eng.formulation, eng.bounds_base
    srch = _Search()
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
                    added = _station_floor_cuts(instance, eng.station_oracle, floors_done, plevel, eng.st)
                else:
                    added = _floor_cuts(instance, prod, xi_graph, bounds_base["max_multiplicity"], floors_done,
                                        plevel, eng.st)
                result.stats["floor_cuts"] = result.stats.get("floor_cuts", 0) + added
                floors_done = plevel
            _solve_level(eng, srch, plevel)
        except (TimeLimitReached, KeyboardInterrupt) as stop:  # keep the incumbent: report what is proven
            srch.stop = True
            srch.termination = Termination.TIME_LIMIT if isinstance(stop, TimeLimitReached) else Termination.INTERRUPTED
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


def _attach_oracle(eng: _Engine) -> None:
    """The decoy oracle rho's master consults: (E, P) for the set model, rho's support for the sequence model."""
    instance, prod, st = eng.instance, eng.prod, eng.st
    ts_prod = build_product(instance, "true")

    def set_oracle(observed: frozenset[str], period: int, top: int) -> _OracleAnswer:
        ans = _station_answer(eng.station_oracle, observed, period, top)
        if ans is not None:
            st.station_answers += 1
            return ans
        return _decoy_oracle(instance, prod, ts_prod, eng.xi_graph, eng.bounds_kw, observed, period, top, eng.opt,
                             eng.solver, st, eng.verbose, eng.t_start, eng.time_limit, eng.max_iterations,
                             eng.decode_budget)
    if instance.observation == "sequence":
        eng.sequence = _SequenceOracle(instance, prod, ts_prod, eng.xi_graph, eng.bounds_kw, eng.opt, eng.solver, st,
                                       eng.verbose, eng.t_start, eng.time_limit, eng.max_iterations,
                                       eng.decode_budget, set_oracle)
        eng.oracle = eng.sequence
    else:
        eng.oracle = lambda prop: set_oracle(prop.observed, prop.period, prop.top)


def _station_answer(oracle: DecoyOracle | None, observed: frozenset[str], period: int,
                    top: int) -> _OracleAnswer | None:
    """The set relaxation's station oracle on ``(E, P)`` (sequence model), or None where it cannot decide.

    Its question is the set oracle's (is there a decoy showing ``E`` with period ``P``?) in the same
    semantics, answered exactly on the station graph (docs/formulation.md step 0 (f)), usually in
    milliseconds where the product's decoy MILP can take the whole time limit."""
    if oracle is None or not observed <= set(oracle.names):
        return None
    ans = oracle.ask(oracle.bits_of(observed), period, top)
    if ans.outcome == "found" and ans.decoy is not None and ans.gamma is not None:
        return _OracleAnswer("found", ans.decoy, ans.gamma)
    if ans.outcome == "none":
        infinite = ans.upto is None and ans.how == "upper set"  # no decoy at any period ≥ P
        return _OracleAnswer("none", upto=top if infinite else min(top, ans.upto or period))
    return None


def _time_left(eng: _Engine) -> float:
    assert eng.time_limit is not None
    return eng.time_limit - (time.perf_counter() - eng.t_start)


def _check_options(instance: Instance, max_period: int | None, max_gap: int | None, max_iterations: int,
                   connectivity: str, formulation: str) -> None:
    """Refuse what the engine cannot do, naming what is allowed."""
    if instance.observation == "sequence" and formulation in ("decomposed", "monolithic"):
        raise UnsupportedError(
            f"formulation {formulation!r} encodes the 'set' observation model only; this instance uses 'sequence': "
            "use formulation='lazy' (what the default 'stations' runs for it)")
    for name, val in (("max_period", max_period), ("max_gap", max_gap)):
        if val is not None and (not isinstance(val, int) or val < 1):
            raise OptionError(f"{name} must be a positive integer, got {val!r}")
    if max_iterations < 1:
        raise OptionError(f"max_iterations must be >= 1, got {max_iterations!r}")
    if connectivity not in CONNECTIVITY:
        raise OptionError(f"connectivity must be one of {', '.join(CONNECTIVITY)}; got {connectivity!r}")
    if formulation not in FORMULATIONS:
        raise OptionError(f"formulation must be one of {', '.join(FORMULATIONS)}; got {formulation!r}")


def _level_tasks(eng: _Engine, srch: _Search, plevel: int) -> list[int | None]:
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


def _solve_level(eng: _Engine, srch: _Search, plevel: int) -> None:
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
        outcome, plan = _cut_loop(eng.instance, eng.prod, model, mmap, graphs, eng.opt, eng.solver, st, eng.verbose,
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
            srch.offer(plan, outcome)
            if outcome not in ("optimal", "feasible"):
                srch.termination, srch.stop = _termination(outcome), True
                break
            tasks.extend(_gap_levels(int(eng.j_star), _after_decoy_only(eng, srch, plevel)))
            continue
        if outcome == "infeasible":
            continue
        srch.offer(plan, outcome)
        if outcome != "optimal":
            srch.termination, srch.stop = _termination(outcome), True
        break  # a level with a plan: larger clocks at this period bound cannot do better


def _after_decoy_only(eng: _Engine, srch: _Search, plevel: int) -> int:
    """rho's clock bound after the decoy-only model found its best decoy (an incumbent)."""
    best_j = int(srch.incumbent.J_rho) if srch.incumbent is not None else None
    # a plan found at this level (e.g. rho = xi just now) may still lose on P or the
    # prefix to another rho with the same J: search J <= best there; at later levels
    # only a strictly smaller J can win (same J with P <= an earlier level was seen)
    fresh = srch.incumbent is not None and srch.incumbent.period <= plevel and \
        (srch.prev_level is None or srch.incumbent.period > srch.prev_level)
    return min(eng.gap_cap, plevel, (best_j if fresh else best_j - 1) if best_j is not None else eng.gap_cap)


def _level_model(eng: _Engine, plevel: int,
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
    keys = {r: {k: e for e, k in enumerate(_edge_keys(g))} for r, g in graphs.items()}
    for cut in st.cuts:
        _apply_cut(model, graphs, keys, cut)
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


def _export(eng: _Engine, model: pyo.ConcreteModel, mmap: Any, plevel: int, jmax: int) -> None:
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
