"""The bigram lift (reduce/letter_history.py): a set model that is a relaxation of the sequence model.

What must hold (docs/formulation.md step 0 (e)): the lift is a bijection on runs that keeps every cost
and the word; two runs with equal words are opaque to the lifted set intruder (grams counted on the
loop only); so the lift's global optimum never exceeds the sequence optimum, and a lifted optimum
whose projection is sequence-opaque is the sequence optimum.  Checked on runs enumerated by brute
force and against the exhaustive reference.
"""

from __future__ import annotations

import pytest

import milp_opacity as mo
from milp_opacity.certify.checker import certify_loop_counted
from milp_opacity.engines.reference import enumerate_runs
from milp_opacity.engines.stations.solve import solve_stations
from milp_opacity.reduce.letter_history import lift_history, lift_run, project
from milp_opacity.runs.lasso import Lasso, canonical
from milp_opacity.runs.semantics import observed_set, observed_word, period, run_prefix_cost, surveillance_cost
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.ts.families import family
from milp_opacity.ts.generators import random_instance

RICH = dict(n_aps=4, p_unlabelled=0.1, extra_edges=3)


def _loop_bigrams(inst: mo.Instance, run: Lasso) -> set[tuple[frozenset[str], ...]]:
    """The bigrams (and single letters) the run's word shows infinitely often, straight from the definition."""
    letters = [inst.observed(q) for q in run.loop if inst.observed(q)]
    out: set[tuple[frozenset[str], ...]] = {(a,) for a in letters}
    out |= {(letters[i - 1], letters[i]) for i in range(len(letters))}
    return out


@pytest.mark.parametrize("seed", range(12))
def test_lift_keeps_costs_and_shows_the_loop_bigrams(seed: int) -> None:
    inst = random_instance(seed, n_states=5 + seed % 2, observation="sequence", n_aps=4, p_unlabelled=0.1,
                           extra_edges=7)
    lift = lift_history(inst, 2)
    assert lift is not None and set(lift.origin.values()) <= set(inst.states)
    li = lift.instance
    runs = list(enumerate_runs(inst, 3, 7))[:600]
    assert len(runs) >= 20
    for run in runs:
        up = lift_run(lift, run)
        assert canonical(project(lift, up)) == canonical(run)  # the same infinite run
        assert period(li, up) == period(inst, run)
        assert surveillance_cost(li, up, inst.optimize) == surveillance_cost(inst, run, inst.optimize)
        assert run_prefix_cost(li, up) >= run_prefix_cost(inst, canonical(run))
        seen = observed_set(li, up, loop_only=lift.loop_only)
        grams = {lift.grams[a] for a in seen & lift.loop_only}
        assert seen - lift.loop_only == observed_set(inst, run)
        # the loop's grams: every letter with the letter before it (a letter alone only without one)
        want = {g for g in _loop_bigrams(inst, run) if len(g) == 2}
        assert {g for g in grams if len(g) == 2} == want, (run, grams, want)


def test_equal_words_are_opaque_on_the_lift() -> None:
    """The relaxation's lemma, on brute-forced pairs: equal words ⇒ equal loop-counted lifted observations."""
    pairs = 0
    for seed in range(30):
        inst = random_instance(100 + seed, n_states=5 + seed % 2, observation="sequence", n_aps=3,
                               p_unlabelled=0.4, extra_edges=7)
        lift = lift_history(inst, 2)
        assert lift is not None
        by_word: dict[object, list[Lasso]] = {}
        for run in enumerate_runs(inst, 3, 7):
            by_word.setdefault(observed_word(inst, run), []).append(run)
        for runs in by_word.values():
            first = observed_set(lift.instance, lift_run(lift, runs[0]), loop_only=lift.loop_only)
            for other in runs[1:]:
                assert observed_set(lift.instance, lift_run(lift, other), loop_only=lift.loop_only) == first
                pairs += 1
    assert pairs > 200, pairs


def test_a_gram_shown_only_in_a_prefix_is_not_counted(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    lift = lift_history(inst, 2)
    assert lift is not None
    rho = Lasso(["q0", "q1", "q0", "q1", "q0"], ["q2", "q1", "q0"])  # u u, then (g u)^ω
    xi = Lasso(["q0"], ["q2", "q3", "q0", "q1", "q0"])  # (g u)^ω
    plan = build_plan(lift.instance, lift_run(lift, rho), lift_run(lift, xi), "recharge")
    assert not mo.certify(lift.instance, plan).ok  # the whole-run set intruder sees rho's "u u"
    assert certify_loop_counted(lift.instance, plan, lift.loop_only).failed_conditions == ["equal_period"]
    other = Lasso(["q0", "q1", "q0"], ["q1", "q0", "q2", "q1", "q0"])  # (u g u)^ω: shows "u u" on its loop
    plan2 = build_plan(lift.instance, lift_run(lift, other), lift_run(lift, xi), "recharge")
    assert "same_observation" in certify_loop_counted(lift.instance, plan2, lift.loop_only).failed_conditions


def _lower_bound_checked(inst: mo.Instance, ref: mo.Result, time_limit: float) -> str:
    """A global bigram answer must not cut the reference's sequence-opaque plan; its plans project back."""
    lift = lift_history(inst, 2)
    assert lift is not None
    r = solve_stations(lift.instance, time_limit=time_limit, prefix_hidden=lift.loop_only)
    if r.status is mo.Status.INFEASIBLE:
        assert ref.plan is None, (inst.name, ref.plan)
    if r.plan is None:
        return r.status.value
    assert certify_loop_counted(lift.instance, r.plan, lift.loop_only).ok
    back = build_plan(inst, project(lift, r.plan.rho), project(lift, r.plan.xi), r.plan.gamma)
    assert (back.J_rho, back.period) == (r.plan.J_rho, r.plan.period)
    if r.status is mo.Status.OPTIMAL and ref.plan is not None:
        assert (r.plan.J_rho, r.plan.period) <= (ref.plan.J_rho, ref.plan.period), inst.name
        return "tight" if (r.plan.J_rho, r.plan.period) == (ref.plan.J_rho, ref.plan.period) else "below"
    return r.status.value


@pytest.mark.parametrize("seed", range(20))
def test_bigram_optimum_is_a_lower_bound_on_the_sequence_optimum(seed: int) -> None:
    """Against the exhaustive reference: a global bigram answer never cuts a sequence-opaque plan."""
    inst = random_instance(4000 + seed, n_states=5, observation="sequence", **RICH)
    ref = mo.solve(inst, method="reference", max_prefix_steps=3, max_loop_steps=7, price_of_opacity=False)
    _lower_bound_checked(inst, ref, 2.0)


# seeds 0–599 (5 states, 4 propositions) where the reference's set and sequence optima differ (loops ≤ 8,
# prefixes ≤ 4): found by scanning, and re-checked below, so a changed generator fails loudly, never silently
DIFFER = (3, 69, 80, 96, 177, 276, 305, 346, 393, 434, 440, 505, 565, 571)


@pytest.mark.slow
def test_bigram_optimum_is_a_lower_bound_where_the_intruders_differ() -> None:
    """Where the set and sequence optima differ, the bigram lift sits between them (never above the sequence one)."""
    outcomes: dict[str, int] = {}
    for seed in DIFFER:
        inst = random_instance(seed, n_states=5, observation="sequence", **RICH)
        ref = mo.solve(inst, method="reference", max_prefix_steps=4, max_loop_steps=8, price_of_opacity=False)
        ref_set = mo.solve(inst.with_options(observation="set"), method="reference", max_prefix_steps=4,
                           max_loop_steps=8, price_of_opacity=False)
        ks = None if ref.plan is None else (ref.plan.J_rho, ref.plan.period)
        assert ks != (None if ref_set.plan is None else (ref_set.plan.J_rho, ref_set.plan.period)), seed
        got = _lower_bound_checked(inst, ref, 2.0)
        outcomes[got] = outcomes.get(got, 0) + 1
    assert outcomes.get("tight", 0) >= 2, outcomes


def test_bigram_relaxation_proves_a_grid_world_globally() -> None:
    """grid_seq 6: the set optimum (J 12, P 19) has no decoy with its word; the bigram optimum (J 12, P 24)
    has one, so it is the sequence optimum for every period (the lazy engine alone: a J = 19 plan, no proof)."""
    inst = family("grid_seq", 6, 0)
    r = mo.solve(inst, time_limit=60)
    assert r.status is mo.Status.OPTIMAL and r.scope == "global" and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period) == (12, 24)
    assert r.stats["set_relaxation"]["bigrams"]["outcome"] == "sequence optimum = bigram set model optimum"
    assert r.stats["set_relaxation"]["set_period"] == 19  # the plain set model's optimum key is lower


def test_lift_refuses_bad_orders_and_stops_at_its_size_cap() -> None:
    inst = family("grid_seq", 4, 0)
    with pytest.raises(ValueError, match="order"):
        lift_history(inst, 0)
    assert lift_history(inst, 2, max_states=5) is None


def test_global_only_stops_where_no_global_answer_is_in_reach(case_study: mo.Instance) -> None:
    """The case study's lift has a level (J 4) with infinitely many candidate periods (ρ = (q0 q2 q1)^m is a power
    for every m ≥ 2, so each is refuted on its own): the engine would widen its horizon forever."""
    lift = lift_history(case_study.with_options(observation="sequence"), 2)
    assert lift is not None
    quick = solve_stations(lift.instance, time_limit=60, prefix_hidden=lift.loop_only, global_only=True)
    assert quick.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and quick.termination is mo.Termination.COMPLETED
    assert quick.stats["final_horizon"] == quick.stats["stations"]["first_horizon"]  # no widening
    assert (quick.plan.J_rho, quick.plan.period) == (8, 8)
    level4 = next(lv for lv in quick.stats["levels"] if lv["lambda"] == 4)
    assert any("k ≥ 0" in s for s in level4["candidate_sets"].values())  # the infinite candidate family
    slow = solve_stations(lift.instance, time_limit=2, prefix_hidden=lift.loop_only)
    assert slow.stats["final_horizon"] > slow.stats["stations"]["first_horizon"]
