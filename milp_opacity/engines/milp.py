"""``method="milp"``: the main engine (docs/formulation.md indexes its pages).

The default formulation is ``"stations"`` (engines/stations/solve.py, docs/stations.md): the
station engine for the ``set`` model; ``sequence`` instances go through the set relaxation
(step 0, docs/engines/sequence_relaxations.md) and then the lazy engine below.  This module
dispatches and holds the lifted engines.

``formulation="lazy"`` (docs/engines/lazy.md): a master MILP over the plan rho alone (clock-lifted
loop, so ``J_rho`` is linear; prefix; observed set ``E``; period ``P``) proposes the
lexicographically best rho; rho's support is decoded by a circuit search; a decoy
*oracle* then decides exactly whether any decoy xi has rho's ``(E, P)`` (a path floor
and a single-visit witness search by weight-bitset reachability, engines/decoy_search.py;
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
only) with the word oracle of ``engines/sequence/oracle.py``, which answers for rho's
whole loop support (every ordering, every prefix) and may cut that support.
"""


from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

from milp_opacity.engines.lazy.engine import Engine
from milp_opacity.engines.lazy.levels import search_levels
from milp_opacity.engines.lazy.oracle import decoy_oracle
from milp_opacity.engines.lazy.report import report_result
from milp_opacity.engines.lazy.state import OracleAnswer, State
from milp_opacity.engines.sequence.oracle import SequenceOracle
from milp_opacity.engines.stations.oracle import DecoyOracle
from milp_opacity.errors import OptionError, PeriodSetTooLarge, UnsupportedError
from milp_opacity.formulation.export import check_model_path
from milp_opacity.formulation.lifted import plain_loop_graph
from milp_opacity.product.product import build_product
from milp_opacity.solvers.backends import BACKENDS, make_solver, require_backend, unknown_backend
from milp_opacity.solvers.options import TIME_LIMIT, VERBOSE, OptionSpec, declare_options
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def default_max_period(inst: Instance) -> int:
    """Twice the largest weight a simple TS cycle can have (Σ_q max outgoing weight)."""
    succ = inst.successors
    return 2 * sum(max((inst.weight(q, t) for t in succ[q]), default=0) for q in inst.states)


FORMULATIONS = ("stations", "lazy", "decomposed", "monolithic", "synthesizer")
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
                           "stations: the loop model of the proven level; synthesizer: the level model that decided (J, P); "
                           "lazy: the final master with its cuts)",
                           none_ok=True,
                           check=check_model_path),  # raises OptionError itself: one message for both paths
    decoy_clocks=OptionSpec(bool, "monolithic formulation: lift the decoy's loop by pi- and gamma-clocks"),
    formulation=OptionSpec(str, "stations (station-graph engine), lazy (rho master + exact decoy oracle), "
                           "decomposed, monolithic, or synthesizer (one MILP per level over the station "
                           "synthesizer, set model)", choices=FORMULATIONS),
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
    require_backend(solver)  # before any search: an absent backend would otherwise end it, throwing the plan away
    pre = _Prelude()
    if formulation == "stations" and instance.observation != "set":
        formulation = "lazy"  # the station engine encodes the set observation model: a relaxation of this one
        if set_relaxation:
            pre = _step_zero(instance, solver, time_limit, threads, verbose, max_iterations, decode_budget,
                             max_period, t_start)
            if pre.answer is not None:
                return pre.answer
    if reference_seed and instance.observation == "sequence":
        from milp_opacity.engines.sequence.seed import offer_reference_seed

        pre.seed, pre.seed_from, pre.seed_stats = offer_reference_seed(instance, pre.seed, pre.seed_from, pre.floor,
                                                                       max_period, time_limit, t_start)
    fallback = ""
    if formulation in ("stations", "synthesizer"):
        from milp_opacity.engines.stations.solve import solve_stations
        from milp_opacity.engines.stations.synthesizer_milp import SynthesizerLevels

        levels = SynthesizerLevels(solver, threads, verbose) if formulation == "synthesizer" else None
        try:
            return solve_stations(instance, solver=solver, time_limit=time_limit, max_period=max_period,
                                  verbose=verbose, max_iterations=max_iterations, decode_budget=decode_budget,
                                  threads=threads, write_model=write_model, level_search=levels,
                                  formulation=formulation)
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
    result.solve_time += pre.milp_solve_time
    if set_relaxation and instance.observation == "sequence":
        from milp_opacity.engines.sequence.relaxation import letter_sync_after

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
    milp_solve_time: float = 0.0  # seconds step 0 spent in MILP backends (added to the answer's solve_time)


def _step_zero(instance: Instance, solver: str, time_limit: float | None, threads: int | None, verbose: bool,
               max_iterations: int, decode_budget: int, max_period: int | None, t_start: float) -> _Prelude:
    """The set model (and its bigram lift) as a relaxation of the sequence model: an answer, or what bounds one."""
    from milp_opacity.engines.sequence.relaxation import set_relaxation as relax

    got = relax(instance, solver=solver, time_limit=time_limit, threads=threads, verbose=verbose,
                max_iterations=max_iterations, decode_budget=decode_budget)
    if got.result is not None and (max_period is None or got.result.plan is None
                                   or got.result.plan.period <= max_period):
        got.result.wall_time = time.perf_counter() - t_start
        got.result.solve_time += got.milp_solve_time  # time in MILP backends, the relaxation's included
        return _Prelude(answer=got.result)  # (an optimum past the user's max_period is not the answer within it)
    return _Prelude(got.floor, got.stats, got.seed, got.seed_from, got.decoy_oracle, got.key_floor,
                    milp_solve_time=got.milp_solve_time)


def _lazy_engine(instance: Instance, pre: _Prelude, opt: Any, t_start: float, *, solver: str,
                 time_limit: float | None, mip_gap: float, verbose: bool, max_period: int | None,
                 max_gap: int | None, max_iterations: int, decode_budget: int, write_model: str | None,
                 decoy_clocks: bool, formulation: str, connectivity: str, split_multiplicity: bool,
                 rho_layers: bool) -> Result:
    """The ρ master with its period and clock levels and the exact decoy oracle (formulations lazy and others)."""
    from milp_opacity.engines.unconstrained import solve_unconstrained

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
    eng = Engine(instance, prod, xi_graph, bounds_base, dict(bounds_base, connectivity=connectivity), j_star, pmax,
                  min(pmax, max_gap) if max_gap is not None else pmax, opt, solver, verbose, t_start, time_limit,
                  max_iterations, decode_budget, formulation, decoy_clocks, split_multiplicity, rho_layers,
                  write_model, State())
    eng.station_oracle, eng.key_floor = pre.station_oracle, pre.key_floor
    result.stats["product"] = prod.sizes()
    result.stats["xi_graph"] = {"nodes": xi_graph.num_nodes, "edges": xi_graph.num_edges}
    if formulation != "monolithic":
        _attach_oracle(eng)
    # the set relaxation's best sequence-opaque plan starts the search, unless it lies outside a user's bound
    seed = pre.seed if pre.seed is not None and (max_period is None or pre.seed.period <= max_period) else None
    srch = search_levels(eng, result, adaptive, max_gap, seed, pre.seed_from)
    report_result(eng, srch, result, mip_gap, max_gap)
    if seed is not None and result.plan is not None and (result.plan.J_rho, result.plan.period) == (
            seed.J_rho, seed.period):
        result.message = f"plan: {pre.seed_from}" + ("; " + result.message if result.message else "")
    return result


def _attach_oracle(eng: Engine) -> None:
    """The decoy oracle rho's master consults: (E, P) for the set model, rho's support for the sequence model."""
    instance, prod, st = eng.instance, eng.prod, eng.st
    ts_prod = build_product(instance, "true")

    def set_oracle(observed: frozenset[str], period: int, top: int) -> OracleAnswer:
        ans = _station_answer(eng.station_oracle, observed, period, top)
        if ans is not None:
            st.station_answers += 1
            return ans
        return decoy_oracle(instance, prod, ts_prod, eng.xi_graph, eng.bounds_kw, observed, period, top, eng.opt,
                             eng.solver, st, eng.verbose, eng.t_start, eng.time_limit, eng.max_iterations,
                             eng.decode_budget)
    if instance.observation == "sequence":
        eng.sequence = SequenceOracle(instance, prod, ts_prod, eng.xi_graph, eng.bounds_kw, eng.opt, eng.solver, st,
                                       eng.verbose, eng.t_start, eng.time_limit, eng.max_iterations,
                                       eng.decode_budget, set_oracle)
        eng.oracle = eng.sequence
    else:
        eng.oracle = lambda prop: set_oracle(prop.observed, prop.period, prop.top)


def _station_answer(oracle: DecoyOracle | None, observed: frozenset[str], period: int,
                    top: int) -> OracleAnswer | None:
    """The set relaxation's station oracle on ``(E, P)`` (sequence model), or None where it cannot decide.

    Its question is the set oracle's (is there a decoy showing ``E`` with period ``P``?) in the same
    semantics, answered exactly on the station graph (docs/formulation.md step 0 (f)), usually in
    milliseconds where the product's decoy MILP can take the whole time limit."""
    if oracle is None or not observed <= set(oracle.names):
        return None
    ans = oracle.ask(oracle.bits_of(observed), period, top)
    if ans.outcome == "found" and ans.decoy is not None and ans.gamma is not None:
        return OracleAnswer("found", ans.decoy, ans.gamma)
    if ans.outcome == "none":
        infinite = ans.upto is None and ans.how == "upper set"  # no decoy at any period ≥ P
        return OracleAnswer("none", upto=top if infinite else min(top, ans.upto or period))
    return None


def _check_options(instance: Instance, max_period: int | None, max_gap: int | None, max_iterations: int,
                   connectivity: str, formulation: str) -> None:
    """Refuse what the engine cannot do, naming what is allowed."""
    if instance.observation == "sequence" and formulation in ("decomposed", "monolithic", "synthesizer"):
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
