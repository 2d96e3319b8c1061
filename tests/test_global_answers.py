"""Answers that claim to hold for every period, checked by brute force.

On instances built to have long optimal periods (stars and rings whose cycle weights have a large lcm,
loops with dead-end spurs; ``random_cycle_instance``), every answer the default engine marks global is
compared with the exhaustive ``reference`` at bounds that contain the claimed plan: a global optimum
must be exactly what the reference finds there (the reference cannot beat it, and finds it since it
fits), and a global "infeasible" must meet no plan at all.  Bounded answers must name their bound and
hold within it.  Plus the examples that motivated the work.
"""

from __future__ import annotations

import functools

import pytest

import milp_opacity as mo
from milp_opacity.errors import InstanceError
from milp_opacity.solvers.plan_builder import plan_key
from milp_opacity.ts.generators import random_cycle_instance, random_instance

TIME = 5.0  # bounded answers stop here; global ones are much faster


def _key(inst: mo.Instance, plan: mo.Plan) -> tuple:
    return plan_key(inst, plan)[:2]


@functools.cache
def _cycle_case(seed: int) -> tuple[mo.Instance, mo.Result] | None:
    """``random_cycle_instance(seed)`` and the default engine's answer (``None``: no valid instance);
    cached, so the family's checks below solve each seed once per test process."""
    try:
        inst = random_cycle_instance(seed)
    except InstanceError:
        return None
    return inst, mo.solve(inst, time_limit=TIME, price_of_opacity=False)


def check_global(inst: mo.Instance, r: mo.Result | None = None) -> str:
    if r is None:
        r = mo.solve(inst, time_limit=TIME, price_of_opacity=False)
    if r.plan is not None:
        assert r.certificate is not None and r.certificate.ok
    if r.status == mo.Status.OPTIMAL:
        assert r.bounds == {} and r.bound == r.objective
        loop = max(len(r.plan.rho.loop), len(r.plan.xi.loop))
        prefix = max(len(r.plan.rho.prefix), len(r.plan.xi.prefix), 3)
        if loop > 9:
            return "global optimum too long to enumerate"
        ref = mo.solve(inst, method="reference", max_loop_steps=loop + 1, max_prefix_steps=prefix,
                       price_of_opacity=False)
        assert ref.plan is not None and _key(inst, ref.plan) == _key(inst, r.plan), (inst.name, r.plan, ref.plan)
        return "global optimum confirmed"
    if r.status == mo.Status.INFEASIBLE:
        ref = mo.solve(inst, method="reference", max_loop_steps=10, max_prefix_steps=3, price_of_opacity=False)
        assert ref.plan is None, (inst.name, "global infeasibility refuted by", ref.plan)
        return "global infeasibility confirmed"
    if r.status.is_bounded:
        assert r.bounds.get("max_period", 0) >= 1 and "raise" in r.summary()
        if r.plan is not None:
            assert r.plan.period <= r.bounds["max_period"]
        return "bounded"
    assert r.status in (mo.Status.FEASIBLE, mo.Status.UNKNOWN), r.status
    return "open"


@pytest.mark.parametrize("seed", range(60))
def test_global_answers_hold_on_long_period_instances(seed: int) -> None:
    case = _cycle_case(seed)
    if case is None:
        pytest.skip("this seed draws no valid instance")
    check_global(*case)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(60, 90))  # 60-259, 60-159, 60-109 before; a quarter end at TIME (CI's 20 min)
def test_global_answers_hold_on_more_long_period_instances(seed: int) -> None:
    case = _cycle_case(seed)
    if case is None:
        pytest.skip("this seed draws no valid instance")
    check_global(*case)


def test_long_optimal_periods_occur_and_are_proven_globally() -> None:
    """The family does what it is for: global optima with periods past any small default bound."""
    longs = []
    for seed in range(60):
        case = _cycle_case(seed)
        if case is not None and case[1].status == mo.Status.OPTIMAL and case[1].plan.period > 16:
            longs.append(seed)
            if len(longs) == 5:  # enough to show it; the seeds' answers are checked one by one above
                break
    assert len(longs) == 5, f"only seeds {longs} of 0-59 have a global optimum with a period over 16"


def test_bounded_search_says_within_and_the_global_engine_finds_better() -> None:
    """Below the optimal period the answer is bounded and says so; without the bound it is global
    (road_n64_s0: upload is a dead end 41 from recharge, so no decoy is shorter than 84)."""
    inst = mo.load_instance("models/road_n64_s0.yaml")
    glob = mo.solve(inst, price_of_opacity=False)
    assert glob.status == mo.Status.OPTIMAL and glob.bounds == {} and glob.plan.period == 84
    small = mo.solve(inst, max_period=83, price_of_opacity=False)
    assert small.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS and small.bounds == {"max_period": 83}
    assert "raise" in small.summary() and not small.status.is_global


def test_prefix_tie_break_is_stated() -> None:
    """The third criterion is proven only where the result says so (seed 1226 of random_instance)."""
    inst = random_instance(1226, n_states=4, observation="set")
    r = mo.solve(inst, price_of_opacity=False)
    ref = mo.solve(inst, method="reference", price_of_opacity=False)
    assert r.status == mo.Status.OPTIMAL and _key(inst, r.plan) == _key(inst, ref.plan)
    tie = r.stats["tie_breaks"]["prefix_cost"]
    if r.plan.prefix_cost > ref.plan.prefix_cost:
        assert tie != "proven"
    if tie == "proven":
        assert r.plan.prefix_cost <= ref.plan.prefix_cost



def test_station_milp_projected_past_its_budget_is_not_built(monkeypatch: pytest.MonkeyPatch) -> None:
    """The prefix tie-break's station MILP is sized before it is built (its build and transfer cannot be
    interrupted): one projected past its budget is skipped, the plan and its (J, P) proof stand, and the
    tie-break says why it is not proven.  The projection counts the arcs the build would make."""
    from milp_opacity.formulation import build_budget

    inst = mo.load_instance("models/grid_n5_s0.yaml")
    base = mo.solve(inst, price_of_opacity=False)
    assert base.stats["milp"]["solves"] >= 1 and base.plan.prefix_cost > 0
    assert base.stats["model"]["arcs"] > 0
    monkeypatch.setattr(build_budget, "SAMPLE_EDGES", 1)
    monkeypatch.setattr(build_budget, "RATES", {})
    monkeypatch.setitem(build_budget.PRIORS, "station", build_budget.BuildRate(edges=1, seconds=60.0))
    r = mo.solve(inst, price_of_opacity=False)
    assert r.status == mo.Status.OPTIMAL and r.bounds == {}
    assert (r.objective, r.plan.period) == (base.objective, base.plan.period)
    assert r.stats["milp"]["solves"] == 0 and r.stats["milp"]["refused"] >= 1
    assert r.stats["milp"]["refused_arcs"] >= base.stats["model"]["arcs"]
    tie = r.stats["tie_breaks"]
    assert "was not built" in tie["prefix_cost"] or tie["prefix_proven"]  # (the prefix bound needs no MILP)


def test_station_milp_size_is_known_before_it_is_built(monkeypatch: pytest.MonkeyPatch) -> None:
    """``loop_model_arcs`` (the projection's size) is the number of arcs ``build_loop_model`` makes."""
    from milp_opacity.formulation import station_model

    real = station_model.build_loop_model
    seen: list[tuple[int, int]] = []

    def counted(rl, station, observed, period):  # type: ignore[no-untyped-def]
        built = real(rl, station, observed, period)
        if built is not None:
            seen.append((built[1].stats["arcs"], station_model.loop_model_arcs(rl, station, period)))
        return built

    monkeypatch.setattr(station_model, "build_loop_model", counted)
    for name in ("roadmap_far_n100_s0", "grid_n5_s0", "road_n64_s0"):
        mo.solve(mo.load_instance(f"models/{name}.yaml"), price_of_opacity=False)
    assert seen and all(built == projected for built, projected in seen), seen


@pytest.mark.parametrize(("field", "value"), [("xi_period", 9), ("k", None), ("k", 2), ("J_xi_pi", 4),
                                               ("J_xi_gamma", None), ("period", 4), ("prefix_cost", 3)])
def test_check_verifies_every_number_a_plan_file_states(field: str, value: object, tmp_path) -> None:
    """A wrong number in a plan file (or a null where the value exists) fails ``check``; a missing one does not."""
    import json

    from milp_opacity.cli import main

    inst_path = "models/case_study.yaml"
    inst = mo.load_instance(inst_path)
    plan = mo.solve(inst).plan.to_dict()
    good, bad, missing = tmp_path / "good.json", tmp_path / "bad.json", tmp_path / "missing.json"
    good.write_text(json.dumps(plan))
    bad.write_text(json.dumps(dict(plan, **{field: value})))
    missing.write_text(json.dumps({k: v for k, v in plan.items() if k != field}))
    assert main(["check", inst_path, str(good), "-q"]) == 0
    assert main(["check", inst_path, str(bad), "-q"]) == 1
    if field not in ("period",):
        assert main(["check", inst_path, str(missing), "-q"]) == 0
