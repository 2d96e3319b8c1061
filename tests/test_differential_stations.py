"""Differential tests of the station engine (the default ``formulation="stations"``, docs/stations.md).

Against the exhaustive ``reference`` (loops and prefixes bounded in states) and the lifted ``lazy``
formulation (periods bounded by ``max_period``) on seeded random instances, most of them maps with
many unlabelled states and missions with ``X``, ``U``, ``G !x``.  The solvers are exact within
different bounds, so each comparison is made where it is meaningful: a plan one solver certifies
inside the other's bounds must not beat that solver's optimum there, an "infeasible" must not meet a
plan inside its bounds, and two optima both inside both bounds must be equal in ``(J_rho, P)``.  Every
plan certifies.
"""

from __future__ import annotations

import pytest

import milp_opacity as mo
from milp_opacity.solvers.plan_builder import plan_key
from milp_opacity.ts.generators import MAP_REFERENCE_BOUNDS, random_instance, random_map_instance

MAX_PERIOD = 24  # the station and lazy engines are asked within this period bound (fast, comparable)


def _inside_reference(plan: mo.Plan, loop: int, prefix: int) -> bool:
    return all(r is not None and len(r.loop) <= loop and len(r.prefix) <= prefix for r in (plan.rho, plan.xi))


def _agree(inst: mo.Instance, new: mo.Result, other: mo.Result, inside_other, inside_new, tag: str) -> None:
    """``new`` and ``other`` are exact within their own bounds; compare where both speak."""
    def key(r: mo.Result) -> tuple | None:
        return plan_key(inst, r.plan)[:2] if r.plan is not None else None

    kn, ko = key(new), key(other)
    if other.plan is not None and inside_new(other.plan):
        assert not new.status.is_infeasible, (tag, "new says infeasible but", ko)
        if new.status.is_optimal:
            assert kn <= ko, (tag, "new is worse", kn, ko)
    if new.plan is not None and inside_other(new.plan):
        assert not other.status.is_infeasible, (tag, "other says infeasible but new has", kn)
        if other.status.is_optimal:
            assert ko <= kn, (tag, "other is worse", kn, ko)


def _check_new(inst: mo.Instance, **opts: object) -> mo.Result:
    new = mo.solve(inst, method="milp", max_period=MAX_PERIOD, price_of_opacity=False, **opts)
    assert new.status != mo.Status.ERROR, new.message
    if new.plan is not None:
        assert new.certificate is not None and new.certificate.ok
        assert mo.certify(inst, new.plan).ok
    if new.status.is_optimal and new.bounds:
        assert new.bounds["max_period"] <= MAX_PERIOD and new.plan is not None and new.plan.period <= MAX_PERIOD
    return new


def against_reference(inst: mo.Instance, loop: int, prefix: int) -> None:
    ref = mo.solve(inst, method="reference", max_prefix_steps=prefix, max_loop_steps=loop, price_of_opacity=False)
    new = _check_new(inst)
    bound = new.bounds.get("max_period", float("inf"))
    _agree(inst, new, ref, lambda p: _inside_reference(p, loop, prefix), lambda p: p.period <= bound, inst.name)


def against_lazy(inst: mo.Instance) -> None:
    new = _check_new(inst)
    lazy = mo.solve(inst, method="milp", formulation="lazy", max_period=MAX_PERIOD, price_of_opacity=False,
                    time_limit=20)
    if lazy.plan is not None:
        assert lazy.certificate.ok
    bound = new.bounds.get("max_period", float("inf"))
    inside_lazy = (lambda p: p.period <= lazy.bounds.get("max_period", MAX_PERIOD)) if (
        lazy.status.is_optimal or lazy.status.is_infeasible) else (lambda p: False)
    _agree(inst, new, lazy, inside_lazy, lambda p: p.period <= bound, inst.name)
    if new.status.is_optimal and lazy.status.is_optimal and max(new.plan.period, lazy.plan.period) <= min(
            bound, lazy.bounds.get("max_period", MAX_PERIOD)):
        assert plan_key(inst, new.plan)[:2] == plan_key(inst, lazy.plan)[:2]


@pytest.mark.parametrize("seed", range(40))
def test_random_instances_match_reference(seed: int) -> None:
    against_reference(random_instance(seed, n_states=4, observation="set"), 8, 4)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1000, 1200))
def test_five_state_instances_match_reference(seed: int) -> None:
    against_reference(random_instance(seed, n_states=5, observation="set"), 8, 4)


MAP_LOOP, MAP_PREFIX = MAP_REFERENCE_BOUNDS["max_loop_steps"], MAP_REFERENCE_BOUNDS["max_prefix_steps"]


@pytest.mark.parametrize("seed", range(60))
def test_small_maps_match_reference(seed: int) -> None:
    against_reference(random_map_instance(seed), MAP_LOOP, MAP_PREFIX)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(60, 320))
def test_more_small_maps_match_reference(seed: int) -> None:
    against_reference(random_map_instance(seed), MAP_LOOP, MAP_PREFIX)


@pytest.mark.parametrize("seed", range(15))
def test_small_maps_match_the_lifted_formulation(seed: int) -> None:
    against_lazy(random_map_instance(seed))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(15, 100))
def test_more_small_maps_match_the_lifted_formulation(seed: int) -> None:
    against_lazy(random_map_instance(seed))


def test_golden_instances_are_solved_globally() -> None:
    """Every bundled model with an expected optimum: the default engine proves it for every period."""
    import glob

    for path in sorted(glob.glob("models/*.yaml")):
        inst = mo.load_instance(path)
        expected = inst._cache.get("expected")
        if not expected:
            continue
        r = mo.solve(inst)
        # every period; optimal_jp where the prefix cost is not proven minimal (the result says by how much)
        assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and r.bounds == {}, (path, r.status, r.message)
        assert r.prefix_proven is (r.status == mo.Status.OPTIMAL), path
        assert r.objective == expected["J_rho"], path
        if "period" in expected:
            assert r.plan is not None and r.plan.period == expected["period"], path
