"""Seeded instance generators: deterministic, valid, the promised shape."""

from __future__ import annotations

import random
import re

import networkx as nx
import pytest

import milp_opacity as mo
from milp_opacity.buchi.translate import formula_aps
from milp_opacity.ts.generators import (
    MAP_MISSION_TEMPLATES,
    MAP_REFERENCE_BOUNDS,
    MISSION_TEMPLATES,
    grid_instance,
    random_instance,
    random_map_instance,
    random_mission,
)


@pytest.mark.parametrize("seed", range(40))
def test_random_instance_shape(seed: int) -> None:
    n = 4 + seed % 3
    inst = random_instance(seed, n)
    assert isinstance(inst, mo.Instance) and inst.num_states == n and inst.initial == "q0"
    g = inst.graph()
    assert nx.is_strongly_connected(g)
    assert inst.num_edges >= n  # Hamiltonian cycle plus extras
    assert all(1 <= w <= 3 for w in inst.edges.values())
    assert any(inst.optimize in inst.label(q) for q in inst.states)
    assert inst.decoys and inst.optimize not in inst.decoys
    assert all(d not in inst.observable for d in inst.decoys)
    assert any(d in inst.label(q) for d in inst.decoys for q in inst.states)
    assert set(formula_aps(inst.formula)) <= set(inst.propositions)
    assert inst.observation == "set"


def test_deterministic_and_seed_sensitive() -> None:
    assert random_instance(7, 5).to_dict() == random_instance(7, 5).to_dict()
    assert grid_instance(3, 3, 7).to_dict() == grid_instance(3, 3, 7).to_dict()
    dicts = {str(random_instance(s, 5).to_dict()) for s in range(20)}
    assert len(dicts) == 20
    # the global random state is neither used nor disturbed
    random.seed(123)
    before = random.random()
    random.seed(123)
    random_instance(3, 6)
    assert random.random() == before


def test_observation_models() -> None:
    a = random_instance(5, 5, observation="sequence")
    b = random_instance(5, 5, observation="set")
    assert a.observation == "sequence" and b.observation == "set"
    da, db = a.to_dict(), b.to_dict()
    da.pop("observation"), db.pop("observation")
    assert da == db  # the model does not change the TS
    models = {random_instance(s, 4, observation="random").observation for s in range(30)}
    assert models == {"set", "sequence"}
    with pytest.raises(ValueError):
        random_instance(0, 4, observation="nonsense")


def test_grid_shape() -> None:
    inst = grid_instance(3, 4, seed=2)
    assert inst.num_states == 12 and inst.initial == "r0c0"
    assert inst.num_edges == 2 * (3 * 3 + 2 * 4)
    for (s, t), w in inst.edges.items():
        (i1, j1), (i2, j2) = (tuple(int(x) for x in q[1:].split("c")) for q in (s, t))
        assert abs(i1 - i2) + abs(j1 - j2) == 1
        assert inst.edges[(t, s)] == w  # symmetric by default
    asym = grid_instance(4, 4, seed=2, symmetric=False)
    assert any(asym.edges[(t, s)] != w for (s, t), w in asym.edges.items())
    with pytest.raises(ValueError):
        grid_instance(1, 1, seed=0)


def test_random_mission_family() -> None:
    rng = random.Random(0)
    seen = set()
    for _ in range(300):
        f = random_mission(rng, ["a", "b", "c", "d"])
        assert set(formula_aps(f)) <= {"a", "b", "c", "d"}
        seen.add(f)
    shapes = {t.format(a="x", b="y", c="z") for t in MISSION_TEMPLATES}
    assert len(seen) > len(MISSION_TEMPLATES)
    assert "true" in seen
    assert random_mission(random.Random(1), []) == "true"
    assert len(shapes) == len(MISSION_TEMPLATES)


def test_generated_instances_are_solvable_objects() -> None:
    """Every generated instance goes through the fast solvers without an error status."""
    for seed in range(10):
        inst = random_instance(seed, 4, observation="random")
        r = mo.solve(inst, method="unconstrained")
        assert r.status.is_optimal or r.status.is_infeasible
    g = grid_instance(3, 3, seed=1, formula="GF a")
    r = mo.solve(g, method="unconstrained")
    assert r.status.is_optimal or r.status.is_infeasible


# ---------------------------------------------------------------------------------------------
# small maps for differential tests
# ---------------------------------------------------------------------------------------------
MAP_SEEDS = range(120)


def test_random_map_instances_are_valid_small_maps() -> None:
    kinds, decoy_counts, pi_seen, starts_on_station = set(), set(), set(), 0
    for seed in MAP_SEEDS:
        inst = random_map_instance(seed)
        assert isinstance(inst, mo.Instance) and inst.observation == "set"
        assert nx.is_strongly_connected(inst.graph())  # every station reachable and left
        stations = [q for q in inst.states if inst.label(q)]
        assert 2 <= len(stations) <= 5 and len(stations) <= max(2, inst.num_states // 3)  # mostly unlabelled
        assert any(inst.optimize in inst.label(q) for q in stations)
        assert all(any(d in inst.label(q) for q in stations) for d in inst.decoys)
        assert 1 <= len(inst.decoys) <= 2 and not set(inst.decoys) & inst.observable
        assert set(formula_aps(inst.formula)) <= set(inst.propositions)
        kind = inst.name.split("_")[2]
        assert (8 <= inst.num_states <= 16) if kind == "road" else (inst.num_states <= 25)
        assert all(1 <= w <= 3 for w in inst.edges.values())
        kinds.add(kind)
        decoy_counts.add(len(inst.decoys))
        pi_seen.add(inst.optimize in inst.observable)
        starts_on_station += bool(inst.label(inst.initial))
    assert kinds == {"grid", "road"} and decoy_counts == {1, 2} and pi_seen == {True, False}
    assert 0 < starts_on_station < len(MAP_SEEDS) // 2
    assert random_map_instance(7).to_dict() == random_map_instance(7).to_dict()
    assert len({str(random_map_instance(s).to_dict()) for s in range(30)}) == 30


def test_random_map_formula_mix() -> None:
    formulas = [random_map_instance(seed).formula for seed in MAP_SEEDS]
    shapes = {t.format(a="a", b="b", c="c") for t in MAP_MISSION_TEMPLATES}
    seen = {re.sub(r"\b[a-d]\b", "_", f) for f in formulas}
    assert len(seen) >= len(shapes) - 1  # (almost) every template drawn
    for needle in (" U ", "X", "G !", "F ", "-> F", "-> X(!"):
        assert any(needle in f for f in formulas), needle


def test_random_map_options() -> None:
    grid = random_map_instance(3, kind="grid", max_side=3)
    assert grid.num_states <= 9 and grid.name.startswith("random_map_grid")
    road = random_map_instance(3, kind="road", max_nodes=30, n_stations=5)
    assert 8 <= road.num_states <= 30 and sum(bool(road.label(q)) for q in road.states) == 5
    seq = random_map_instance(3, observation="sequence")
    a, b = seq.to_dict(), random_map_instance(3).to_dict()
    assert a.pop("observation") == "sequence" and b.pop("observation") == "set" and a == b
    assert {random_map_instance(s, observation="random").observation for s in range(20)} == {"set", "sequence"}
    assert random_map_instance(4, formula="GF a").formula == "GF a"
    for bad in (dict(kind="maze"), dict(max_side=2), dict(max_nodes=100), dict(n_stations=1)):
        with pytest.raises(ValueError):
            random_map_instance(0, **bad)


def test_random_maps_are_both_feasible_and_infeasible() -> None:
    """The unconstrained planner (the mission alone) and the exact bounded reference (opacity) both see both."""
    unconstrained = {mo.solve(random_map_instance(s), method="unconstrained").status for s in range(40)}
    assert {s.is_optimal for s in unconstrained} == {True, False} and all(s.is_optimal or s.is_infeasible
                                                                           for s in unconstrained)
    answers = set()
    for seed in range(12):
        inst = random_map_instance(seed, observation="sequence" if seed % 4 == 3 else "set")
        r = mo.solve(inst, method="reference", time_limit=30, **MAP_REFERENCE_BOUNDS)
        assert r.status.is_optimal or r.status.is_infeasible, (seed, r.status, r.message)
        if r.plan is not None:
            assert mo.certify(inst, r.plan).ok
        answers.add(r.status.is_optimal)
    assert answers == {True, False}
