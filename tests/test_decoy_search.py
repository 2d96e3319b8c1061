"""The combinatorial decoy searches against brute force: the floor never exceeds a real decoy's
period, the single-visit witness finds every such decoy with a once-round product loop, and
whatever it returns certifies with exactly the asked-for ``(E, P)``."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from milp_opacity.certify.checker import certify
from milp_opacity.engines.decoy_search import decoy_period_floor, single_visit_decoy
from milp_opacity.engines.reference import enumerate_runs
from milp_opacity.formulation.lifted import plain_loop_graph
from milp_opacity.product.product import Product, build_product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import surveillance_cost
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.ts.families import family
from milp_opacity.ts.generators import random_instance
from milp_opacity.ts.instance import Instance

SEEDS = range(60)


def _decoys(inst: Instance) -> Iterator[tuple[Lasso, str, frozenset[str], int]]:
    """Every certified decoy (as the plan (xi, xi)) within small enumeration bounds."""
    for lasso in enumerate_runs(inst, 3, 6):
        jp = surveillance_cost(inst, lasso, inst.optimize)
        if math.isinf(jp):
            continue
        for gm in inst.decoys:  # type: ignore[union-attr]
            jg = surveillance_cost(inst, lasso, gm)
            if math.isinf(jg) or jp % jg:
                continue
            plan = build_plan(inst, lasso, lasso, gm)
            if certify(inst, plan).ok:
                assert plan.xi is not None
                yield plan.xi, gm, frozenset(plan.observation), plan.period  # type: ignore[arg-type]


def _once_round(prod: Product, lasso: Lasso) -> bool:
    """Has the product an accepting loop over ``lasso``'s loop that closes after one round (m = 1)?"""
    loop = list(lasso.loop)

    def step(states: set[int], q: str) -> set[int]:
        return {u for v in states for u in prod.succ[v] if prod.ts_state(u) == q}

    here = set(prod.initial)  # at q0, the run's first state
    for q in (list(lasso.prefix) + loop[:1])[1:]:
        here = step(here, q)
    starts, frontier = set(here), set(here)
    while frontier:  # every product state at the loop's first position, after any number of rounds
        nxt = set(frontier)
        for q in loop[1:] + loop[:1]:
            nxt = step(nxt, q)
        frontier = nxt - starts
        starts |= nxt
    for v0 in starts:
        layer = {(v0, v0 in prod.accepting)}
        for q in loop[1:] + loop[:1]:
            layer = {(u, acc or u in prod.accepting) for v, acc in layer for u in prod.succ[v] if prod.ts_state(u) == q}
        if (v0, True) in layer:
            return True
    return False


@pytest.mark.parametrize("seed", SEEDS)
def test_floor_is_sound_and_single_visit_search_is_complete(seed: int) -> None:
    inst = random_instance(seed, 5)
    prod = build_product(inst, inst.mission)
    g = plain_loop_graph(prod)
    decoys = list(inst.decoys)  # type: ignore[arg-type]
    mult = prod.automaton.num_states
    by_key: dict[tuple[frozenset[str], int], list[tuple[Lasso, str]]] = {}
    for xi, gm, e, p in _decoys(inst):
        by_key.setdefault((e, p), []).append((xi, gm))
    for (e, p), found in by_key.items():
        # a real decoy's period is admissible, so the floor of [1, p] is at most p
        assert decoy_period_floor(prod, g, e, p, p, decoys, mult) == p
        floor = decoy_period_floor(prod, g, e, 1, p, decoys, mult)
        assert floor is not None and floor <= p
        single = [(xi, gm) for xi, gm in found
                  if sum(inst.optimize in inst.label(q) for q in xi.loop) == 1
                  and sum(gm in inst.label(q) for q in xi.loop) == 1 and _once_round(prod, xi)]
        if single:
            assert single_visit_decoy(prod, g, e, p, decoys) is not None, (e, p, single[0])
    for e in {k[0] for k in by_key} | {frozenset()}:
        for p in range(1, 20):
            hit = single_visit_decoy(prod, g, e, p, decoys)
            if hit is not None:
                plan = build_plan(inst, hit[0], hit[0], hit[1])
                assert certify(inst, plan).ok
                assert plan.period == p and plan.observation == e


def test_floor_sees_a_pi_behind_a_dead_end() -> None:
    """road n=64 seed 0: upload sits at the end of a one-neighbour spur and recharge is 41 away, so
    no decoy loop is shorter than 84; the MILP relaxation (no connectivity) had proposed 65."""
    inst = family("road", 64, 0)
    prod = build_product(inst, inst.mission)
    g = plain_loop_graph(prod)
    e = frozenset({"gather", "upload"})
    floor = decoy_period_floor(prod, g, e, 30, 128, list(inst.decoys), prod.automaton.num_states)  # type: ignore[arg-type]
    assert floor == 84
    hit = single_visit_decoy(prod, g, e, floor, list(inst.decoys))  # type: ignore[arg-type]
    assert hit is not None
    plan = build_plan(inst, hit[0], hit[0], hit[1])
    assert certify(inst, plan).ok and plan.period == 84
    assert single_visit_decoy(prod, g, e, 83, list(inst.decoys)) is None  # type: ignore[arg-type]
