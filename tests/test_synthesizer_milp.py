"""``formulation="synthesizer"`` (docs/synthesizer_milp.md): one MILP per level over the station synthesizer.

Differential: on seeded random instances and small maps it must agree with the exhaustive ``reference``
(within the reference's bounds) and, exactly, with the default ``formulation="stations"`` on status, ``J``,
``P`` and bounds (both scan the same levels and horizons; only the way a level is decided differs).  Every
plan certifies.  The model itself is checked against the period sets it is presolved with.
"""

from __future__ import annotations

import glob

import pyomo.environ as pyo
import pytest

import milp_opacity as mo
from milp_opacity.buchi.translate import buchi
from milp_opacity.errors import UnsupportedError
from milp_opacity.formulation.synthesizer_model import (
    build_level_model,
    decode,
)
from milp_opacity.formulation.synthesizer_walks import rho_walks, single_visit_graphs, xi_walks
from milp_opacity.reduce.decoys import DecoySets
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import station_prefixes
from milp_opacity.reduce.segments import RhoLoops, SegmentGraph
from milp_opacity.reduce.stations import build_station_graph
from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers.backends import make_solver, run_solver
from milp_opacity.solvers.plan_builder import build_plan, plan_key
from milp_opacity.ts.generators import MAP_REFERENCE_BOUNDS, random_instance, random_map_instance

MAX_PERIOD = 24
MAP_LOOP, MAP_PREFIX = MAP_REFERENCE_BOUNDS["max_loop_steps"], MAP_REFERENCE_BOUNDS["max_prefix_steps"]


def _key(r: mo.Result) -> tuple:
    """Status, (J, P) and bounds; ``optimal_jp`` reads as ``optimal`` here (the formulations must agree on (J, P);
    whether each proves its prefix minimal is checked by :func:`_prefixes_consistent`)."""
    status = mo.Status.OPTIMAL if r.status == mo.Status.OPTIMAL_JP else r.status
    return status, None if r.plan is None else (r.plan.J_rho, r.plan.period), r.bounds


def _prefixes_consistent(a: mo.Result, b: mo.Result) -> None:
    """A prefix proven minimal is no dearer than the other formulation's plan at the same (J, P)."""
    if a.plan is None or b.plan is None or (a.plan.J_rho, a.plan.period) != (b.plan.J_rho, b.plan.period):
        return
    for x, y in ((a, b), (b, a)):
        if x.prefix_proven:
            assert x.plan.prefix_cost <= y.plan.prefix_cost, (x.plan.prefix_cost, y.plan.prefix_cost)


def _certified(inst: mo.Instance, r: mo.Result) -> None:
    assert r.status != mo.Status.ERROR, r.message
    if r.plan is not None:
        assert r.certificate is not None and r.certificate.ok
        assert mo.certify(inst, r.plan).ok
    assert not r.stats.get("synthesizer", {}).get("plans_failed"), r.stats["synthesizer"]


def _inside_reference(plan: mo.Plan, loop: int, prefix: int) -> bool:
    return all(x is not None and len(x.loop) <= loop and len(x.prefix) <= prefix for x in (plan.rho, plan.xi))


def compare(inst: mo.Instance, loop: int, prefix: int) -> mo.Result:
    """The synthesizer against the default engine (exactly) and the reference (where both speak)."""
    new = mo.solve(inst, method="milp", formulation="synthesizer", max_period=MAX_PERIOD, price_of_opacity=False)
    _certified(inst, new)
    assert new.stats.get("formulation") == "synthesizer" or "formulation='lazy'" in new.message
    default = mo.solve(inst, method="milp", max_period=MAX_PERIOD, price_of_opacity=False)
    _certified(inst, default)
    assert _key(new) == _key(default), (inst.name, _key(new), _key(default), new.message)
    _prefixes_consistent(new, default)
    ref = mo.solve(inst, method="reference", max_prefix_steps=prefix, max_loop_steps=loop, price_of_opacity=False)
    bound = new.bounds.get("max_period", float("inf"))
    kn = None if new.plan is None else plan_key(inst, new.plan)[:2]
    kr = None if ref.plan is None else plan_key(inst, ref.plan)[:2]
    if ref.plan is not None and ref.plan.period <= bound:
        assert not new.status.is_infeasible, (inst.name, "synthesizer infeasible but the reference has", kr)
        if new.status.is_optimal:
            assert kn <= kr, (inst.name, kn, kr)
    if new.plan is not None and _inside_reference(new.plan, loop, prefix):
        assert not ref.status.is_infeasible, (inst.name, kn)
        if ref.status.is_optimal:
            assert kr <= kn, (inst.name, kn, kr)
    return new


@pytest.mark.parametrize("seed", range(12))
def test_random_instances_agree(seed: int) -> None:
    compare(random_instance(seed, n_states=4, observation="set"), 8, 4)


def test_the_model_decides_levels_and_reports_its_size() -> None:
    """Seed 10: two levels below the optimum are refuted and the optimum (7, 17) is found with the model's help."""
    r = compare(random_instance(10, n_states=4, observation="set"), 8, 4)
    st = r.stats["synthesizer"]
    assert st["model"] == "synthesizer_level" and st["solves"] >= 2 and st["milp_time"] > 0
    sized = [lv for lv in st["levels"] if "size" in lv]
    assert sized and all(lv["size"]["nonzeros"] > 0 and lv["size"]["constraints"] > 0 for lv in sized)
    assert any(lv.get("outcome", "").startswith("infeasible") for lv in sized)  # a level refuted by the MILP
    assert st.get("plans_certified", 0) >= 1


def test_proper_powers_go_to_the_exact_count_and_are_cut() -> None:
    """Map seed 5: a ρ cycle decodes to a proper power; the exact count refutes its (E, P), the pair is cut and
    the re-solved model gives the default engine's answer."""
    st = compare(random_map_instance(5), MAP_LOOP, MAP_PREFIX).stats["synthesizer"]
    assert st["rho_power_decodes"] >= 1 and sum(lv.get("cuts", 0) for lv in st["levels"]) >= 1


def test_what_the_model_cannot_decide_falls_back_to_the_oracle() -> None:
    """Seed 31 (5 states): the optimum (5, 6) needs a decoy with two π-positions (k = 1, equal gaps), which the
    model does not encode; the candidate is decided by the station oracle, which finds the plan."""
    r = compare(random_instance(31, n_states=5, observation="set"), 8, 4)
    st = r.stats["synthesizer"]
    assert st["fallback"]["plans"] >= 1 and st["fallback"]["candidates"] >= st["fallback"]["plans"]
    assert r.plan is not None and (r.plan.J_rho, r.plan.period) == (5, 6)


def test_a_decoy_with_several_gamma_positions_comes_from_the_model() -> None:
    """Seed 78 (4 states): the optimum (4, 4) has a decoy with one π- and two γ-positions (k = 2); the model's
    several-γ cycles find it (P = k·μ), no candidate falls back."""
    r = compare(random_instance(78, n_states=4, observation="set"), 8, 4)
    st = r.stats["synthesizer"]
    assert r.plan is not None and r.plan.k == 2 and (r.plan.J_rho, r.plan.period) == (4, 4)
    assert st.get("several_gamma_decodes", 0) >= 1 and st["fallback"]["candidates"] == 0


@pytest.mark.parametrize("seed", range(6))
def test_small_maps_agree(seed: int) -> None:
    compare(random_map_instance(seed), MAP_LOOP, MAP_PREFIX)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12, 72))
def test_more_random_instances_agree(seed: int) -> None:
    compare(random_instance(seed, n_states=4 + seed % 2, observation="set"), 8, 4)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6, 66))
def test_more_small_maps_agree(seed: int) -> None:
    compare(random_map_instance(seed), MAP_LOOP, MAP_PREFIX)


SET_MODELS = [p for p in sorted(glob.glob("models/*.yaml")) if mo.load_instance(p).observation == "set"]
FAST_MODELS = ("models/case_study.yaml", "models/road_n5_s0.yaml", "models/grid_n5_s0.yaml")


@pytest.mark.parametrize("path", [pytest.param(p, marks=() if p in FAST_MODELS else pytest.mark.slow)
                                  for p in SET_MODELS])
def test_bundled_set_models_agree_with_the_default(path: str) -> None:
    inst = mo.load_instance(path)
    new = mo.solve(inst, method="milp", formulation="synthesizer", time_limit=60, price_of_opacity=False)
    _certified(inst, new)
    default = mo.solve(inst, method="milp", time_limit=60, price_of_opacity=False)
    assert _key(new) == _key(default), (path, _key(new), _key(default))
    _prefixes_consistent(new, default)
    expected = inst._cache.get("expected")
    if expected:
        assert new.status.is_global and new.status.is_optimal and new.objective == expected["J_rho"], path


def test_sequence_instances_are_refused_with_what_is_allowed() -> None:
    inst = random_instance(3, n_states=4, observation="sequence")
    with pytest.raises(UnsupportedError, match="'set' observation model only"):
        mo.solve(inst, method="milp", formulation="synthesizer")


def _level_parts(inst: mo.Instance, lam: int):
    aut = buchi(inst.mission)
    sg = build_station_graph(inst, aut)
    names = sorted(inst.observable)
    obs = [sum(1 << names.index(a) for a in inst.observed(q)) for q in sg.stations]
    prefixes = station_prefixes(sg, obs)
    pis = [i for i, q in enumerate(sg.stations) if inst.optimize in inst.label(q)]
    decoys = DecoySets(sg, prefixes, obs, pis, list(inst.decoys))
    segs = SegmentGraph(sg, obs, pis)
    return sg, names, obs, prefixes, pis, decoys, segs, RhoLoops(segs, prefixes, lam)


@pytest.mark.parametrize("seed", range(10))
def test_the_model_alone_matches_the_period_sets(seed: int) -> None:
    """Without the engine: at level J*, the model is feasible iff some E has a period in Rλ(E) ∩ D¹(E) below the
    horizon, its optimum is at most the least such period, and its decoy cycle is a certified decoy of that period."""
    inst = random_instance(seed, n_states=4, observation="set")
    base = mo.solve(inst, method="unconstrained")
    if base.plan is None:
        pytest.skip("no run at all")
    lam, hi = int(base.objective), MAX_PERIOD
    sg, names, obs, prefixes, pis, decoys, segs, rl = _level_parts(inst, lam)
    least = min((p for e in rl.observations() for p in [(rl.periods(e) & decoys.single_visit(e)).min_geq(1)]
                 if p is not None and p <= hi), default=None)
    periods = list(range(1, hi + 1))
    rho, xi = rho_walks(rl, hi, UPSet.finite(periods)), xi_walks(single_visit_graphs(sg, obs, pis), prefixes, hi)
    if not rho.choices or not xi.choices:
        assert least is None
        return
    gam = [{s for s in range(len(sg.stations)) if g in sg.label(s)} for g in decoys.decoys]
    m, lmap = build_level_model(rho, xi, periods, len(names), set(pis), gam, list(decoys.decoys))
    for family in ("flow_rho", "flow_xi", "visit_pi", "visit_gamma", "observation_coupling", "equal_period", "ratio"):
        assert isinstance(getattr(m, family), pyo.Constraint)
    out = run_solver(make_solver("highs", time_limit=30, mip_gap=0, threads=1, verbose=False), "highs", m,
                     verbose=False, time_limit=30)
    assert out.status == ("optimal" if least is not None else out.status), (out.status, least)
    if out.status != "optimal":
        assert out.status == "infeasible" and least is None
        return
    sol = decode(m, lmap)
    if least is None:  # only a power of a single cycle (outside Rλ, Lemma 3) can be optimal here
        assert rl.lasso_of(sol.rho_choice.end, sol.rho_choice.row, sol.rho_steps) is None
    else:
        assert sol.period <= least
    loop = [sg.stations[sol.xi_choice.part]]
    for arc, w in sol.xi_steps:
        loop += sg.realize(arc, w)
    xi_run = Lasso(prefixes.states((sol.xi_choice.part, sol.xi_choice.row[0], sol.xi_choice.row[1])), loop[:-1])
    own = build_plan(inst, xi_run, xi_run, sol.gamma)  # a decoy is an opaque plan by itself
    assert mo.certify(inst, own).ok and own.period == sol.period and own.k == 1
    assert sum(1 << names.index(a) for a in own.observation) == sol.shown


def test_a_level_model_that_does_not_finish_proves_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Seed 10 with every level MILP stopped by its time limit: the plan found without the model stands, but
    nothing is claimed optimal (the default engine proves (7, 17) optimal here)."""
    from milp_opacity.solvers import backends

    def stopped(*_: object, **__: object) -> backends.SolveOutcome:
        return backends.SolveOutcome("time_limit", None, None, None, "stopped (test)")

    monkeypatch.setattr(backends, "run_solver", stopped)
    inst = random_instance(10, n_states=4, observation="set")
    r = mo.solve(inst, method="milp", formulation="synthesizer", max_period=MAX_PERIOD, price_of_opacity=False)
    _certified(inst, r)
    assert r.status == mo.Status.FEASIBLE and "synthesizer MILP" in r.message, (r.status, r.message)
    assert any(str(lv.get("outcome", "")).startswith("not solved") for lv in r.stats["synthesizer"]["levels"])


@pytest.mark.slow  # about 4 s with CBC (on road_n12 GLPK did not finish the level model within 60 s)
@pytest.mark.parametrize("backend", ["cbc", "glpk"])
def test_other_backends_solve_the_level_model(backend: str) -> None:
    from milp_opacity.solvers.backends import available_backends

    if backend not in available_backends():
        pytest.skip(f"{backend} is not installed")
    inst = mo.load_instance("models/road_n5_s0.yaml")
    r = mo.solve(inst, method="milp", formulation="synthesizer", solver=backend, time_limit=60)
    default = mo.solve(inst, method="milp", time_limit=60)
    _certified(inst, r)
    assert r.stats["synthesizer"]["solves"] >= 1 and _key(r) == _key(default)
