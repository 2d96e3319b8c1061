"""The third tie-break (prefix cost) of the default station engine (engines/stations/prefix_bound.py).

``stats.tie_breaks`` carries ``prefix_proven`` (the plan's prefix cost is the least over every run with the
plan's ``(J_rho, P)``), ``prefix_lower_bound`` (a bound every such run meets) and ``prefix_margin``.  Checked
against the exhaustive ``reference`` on seeded small instances: when both find the same level, the reference's
prefix is never below the bound, and where the engine claims its prefix proven and its plan lies inside the
reference's bounds the two prefix costs are equal.
"""

from __future__ import annotations

import pytest

import milp_opacity as mo
from milp_opacity.ts.generators import MAP_REFERENCE_BOUNDS, random_instance, random_map_instance

TS_BOUNDS = {"max_loop_steps": 8, "max_prefix_steps": 4}
WIDE_MAP_BOUNDS = {"max_loop_steps": 8, "max_prefix_steps": 5}  # slow: up to ~15 s a map


def _inside(plan: mo.Plan, bounds: dict[str, int]) -> bool:
    return len(plan.rho.loop) <= bounds["max_loop_steps"] and len(plan.rho.prefix) <= bounds["max_prefix_steps"]


def _check(inst: mo.Instance, bounds: dict[str, int]) -> None:
    new = mo.solve(inst, method="milp", max_period=24, price_of_opacity=False)
    assert new.status != mo.Status.ERROR, new.message
    if new.plan is None or not new.status.is_optimal:
        return
    assert new.certificate is not None and new.certificate.ok
    tb = new.stats["tie_breaks"]
    cost = new.plan.prefix_cost
    assert isinstance(tb["prefix_proven"], bool)
    assert 0 <= tb["prefix_lower_bound"] <= cost and tb["prefix_margin"] == cost - tb["prefix_lower_bound"]
    assert tb["prefix_proven"] == (tb["prefix_margin"] == 0)
    assert (tb["prefix_cost"] == "proven") == tb["prefix_proven"]
    ref = mo.solve(inst, method="reference", price_of_opacity=False, **bounds)
    if ref.plan is None or (ref.plan.J_rho, ref.plan.period) != (new.plan.J_rho, new.plan.period):
        return  # the reference's bounds keep it from this level: nothing to compare
    assert ref.plan.prefix_cost >= tb["prefix_lower_bound"], (inst.name, ref.plan.prefix_cost, tb)
    if tb["prefix_proven"] and _inside(new.plan, bounds):
        assert ref.plan.prefix_cost == cost, (inst.name, ref.plan.prefix_cost, cost)
    if ref.status.is_optimal and _inside(new.plan, bounds):
        assert ref.plan.prefix_cost <= cost


@pytest.mark.parametrize("seed", range(40))
def test_small_instances_prefix_against_reference(seed: int) -> None:
    _check(random_instance(seed, n_states=4, observation="set"), TS_BOUNDS)


@pytest.mark.parametrize("seed", range(30))
def test_small_maps_prefix_against_reference(seed: int) -> None:
    _check(random_map_instance(seed), MAP_REFERENCE_BOUNDS)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(40))
def test_small_maps_prefix_against_a_wider_reference(seed: int) -> None:
    _check(random_map_instance(seed), WIDE_MAP_BOUNDS)


def test_road_n64_prefix_is_proven_minimal() -> None:
    """The bundled road network: the least prefix over every run of the optimal level (the lifted formulation
    finds the same 38; the station MILP's π-station entry alone costs more)."""
    r = mo.solve(mo.load_instance("models/road_n64_s0.yaml"))
    assert r.status == mo.Status.OPTIMAL and r.plan is not None
    tb = r.stats["tie_breaks"]
    assert tb["prefix_proven"] and r.plan.prefix_cost == tb["prefix_lower_bound"] == 38
    assert r.stats["milp"]["entry_cost"] > r.plan.prefix_cost


def test_gridmap_far_loop_is_entered_early() -> None:
    """A far start: the station MILP's cheapest π-station entry (29) ends with steps the loop repeats; the plan
    enters its loop where the prefix first meets it, and the bound it reports holds."""
    from milp_opacity.ts.map_families import grid_map

    r = mo.solve(grid_map(30, 0, placement="far"), price_of_opacity=False)
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and r.plan is not None and r.certificate.ok
    assert (r.status == mo.Status.OPTIMAL) == r.prefix_proven
    tb = r.stats["tie_breaks"]
    assert r.plan.prefix_cost <= 2 < r.stats["milp"]["entry_cost"]
    assert tb["prefix_lower_bound"] <= r.plan.prefix_cost
