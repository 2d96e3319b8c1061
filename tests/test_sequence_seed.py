"""The sequence model's first incumbent from a short bounded reference search (engines/sequence/seed.py)."""

from __future__ import annotations

import time

import pytest

import milp_opacity as mo
from milp_opacity.engines.sequence import seed as sequence_seed
from milp_opacity.ts.families import family


def test_a_bounded_reference_plan_seeds_the_lazy_engine() -> None:
    """case_copies_seq k=2: the bounded reference finds J = 5 with P = 10 at once, while three master solves alone
    keep the own-decoy run (J = 8); seeded, the answer is that plan (or a better one), certified, and it says where it came from."""
    inst = family("case_copies_seq", 2)
    r = mo.solve(inst, max_iterations=3, price_of_opacity=False)
    s = r.stats["reference_seed"]
    assert s["status"] == "optimal_within_bounds" and (s["J_rho"], s["period"]) == (5, 10)
    assert r.plan is not None and mo.certify(inst, r.plan).ok
    assert (r.plan.J_rho, r.plan.period) <= (5, 10)
    assert r.stats["seed"] == {"J_rho": 5, "period": 10, "from": sequence_seed.SEED_FROM}
    assert r.bound is not None and r.bound <= r.plan.J_rho  # a seed is an incumbent, not a proof
    bare = mo.solve(inst, max_iterations=3, reference_seed=False, price_of_opacity=False)
    assert "reference_seed" not in bare.stats
    assert bare.plan is None or (bare.plan.J_rho, bare.plan.period) >= (r.plan.J_rho, r.plan.period)


def test_the_search_keeps_to_its_share_of_the_time(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    now = time.perf_counter()
    assert sequence_seed.reference_seed(inst, 1.0, now).stats["budget"] == pytest.approx(0.1, abs=1e-3)
    assert sequence_seed.reference_seed(inst, None, now).stats["budget"] == sequence_seed.SEED_CAP
    late = sequence_seed.reference_seed(inst, 10.0, now - 9.95)  # 0.05 s left: half of it is too little
    assert late.plan is None and late.stats == {"skipped": "no time left"}


def test_the_set_model_is_not_seeded(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, price_of_opacity=False)
    assert "reference_seed" not in r.stats and r.status is mo.Status.OPTIMAL


def test_a_seed_past_the_users_period_bound_replaces_nothing(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    plan = sequence_seed.reference_seed(inst, None, time.perf_counter()).plan
    assert plan is not None and plan.period == 8
    assert sequence_seed.better_seed(inst, None, plan) and sequence_seed.better_seed(inst, None, plan, 8)
    assert not sequence_seed.better_seed(inst, None, plan, 7) and not sequence_seed.better_seed(inst, plan, plan)
