"""The set model as a relaxation of the sequence model (engines/sequence/relaxation.py).

Equal words show equal sets: the set optimum's key is a lower bound on the sequence optimum's,
set infeasibility is sequence infeasibility, and a set optimum whose rho has a decoy with its
word is the sequence optimum.  Checked against the lazy sequence engine without the shortcut
and against the set model itself.
"""

from __future__ import annotations

import pytest

import milp_opacity as mo
from milp_opacity.engines.sequence import relaxation as sequence_floor
from milp_opacity.reduce.letter_sync import SyncRefutation
from milp_opacity.ts.families import family
from milp_opacity.ts.generators import random_instance


def key(r: mo.Result) -> tuple | None:
    return None if r.plan is None else (r.plan.J_rho, r.plan.period)


def test_set_optimum_with_a_word_decoy_is_the_sequence_optimum_on_a_map() -> None:
    inst = family("gridmap_close", 10, 0).with_options(observation="sequence")
    r = mo.solve(inst)
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and r.scope == "global"  # _JP: prefix unproven
    assert r.stats["set_relaxation"]["outcome"] == "sequence optimum = set optimum"
    assert mo.certify(inst, r.plan).ok
    s = mo.solve(inst.with_options(observation="set"))
    assert key(s) == key(r)


@pytest.mark.parametrize("seed", range(24))
def test_relaxation_agrees_with_the_lazy_sequence_engine(seed: int) -> None:
    inst = random_instance(3000 + seed, n_states=4 + seed % 2, observation="sequence", n_aps=4, p_unlabelled=0.1,
                           extra_edges=3)
    with_relax = mo.solve(inst, max_period=24, price_of_opacity=False)
    without = mo.solve(inst, max_period=24, set_relaxation=False, price_of_opacity=False)
    set_model = mo.solve(inst.with_options(observation="set"), time_limit=5, price_of_opacity=False)
    for r in (with_relax, without):
        if r.plan is not None:
            assert mo.certify(inst, r.plan).ok
            if set_model.status is mo.Status.OPTIMAL:  # the set optimum (global) is a lower bound
                assert key(r) >= key(set_model)
    if set_model.status is mo.Status.INFEASIBLE:
        assert with_relax.status is mo.Status.INFEASIBLE and without.plan is None
    if with_relax.status is mo.Status.OPTIMAL and without.status is mo.Status.OPTIMAL:
        assert key(with_relax) == key(without)
    if mo.Status.OPTIMAL in (with_relax.status,) and without.status is mo.Status.OPTIMAL_WITHIN_BOUNDS:
        assert key(with_relax) <= key(without)  # the global optimum is never worse than a bounded one
    if with_relax.status is mo.Status.OPTIMAL and without.plan is not None:
        assert key(with_relax) <= key(without)
    if with_relax.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_WITHIN_BOUNDS) and without.status in (
            mo.Status.OPTIMAL, mo.Status.OPTIMAL_WITHIN_BOUNDS) and with_relax.bounds == without.bounds:
        assert key(with_relax) == key(without)


def test_set_infeasibility_is_sequence_infeasibility_for_every_period() -> None:
    for seed in range(300):
        inst = random_instance(seed, n_states=4, observation="sequence")
        if mo.solve(inst.with_options(observation="set"), price_of_opacity=False).status is mo.Status.INFEASIBLE:
            break
    else:
        pytest.fail("no set-infeasible instance among 300 seeds")
    r = mo.solve(inst, price_of_opacity=False)
    assert r.status is mo.Status.INFEASIBLE and r.scope == "global" and r.bounds == {}
    assert r.stats["set_relaxation"]["outcome"].startswith("infeasible for every period")
    ref = mo.solve(inst, method="reference", max_loop_steps=8, price_of_opacity=False)
    assert ref.plan is None


def test_option_is_declared_and_refused_for_bad_values(case_study: mo.Instance) -> None:
    with pytest.raises(mo.OptionError):
        mo.solve(case_study.with_options(observation="sequence"), set_relaxation="maybe")


def test_own_decoy_run_is_the_fallback_plan_when_the_lazy_engine_has_none(case_study: mo.Instance,
                                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that is its own decoy shows its own word: the set engine's single-visit decoys are sequence-opaque
    plans. With the lazy engine stopped by its budget (no plan), the answer is one of them, certified, feasible.
    (The letter-synchronised pairs, which settle the case study, are switched off here.)"""
    monkeypatch.setattr(sequence_floor, "refute_level", lambda inst, level, **kw: SyncRefutation(level=level))
    inst = case_study.with_options(observation="sequence")
    r = mo.solve(inst, method="milp", decode_budget=1)
    assert r.status is mo.Status.FEASIBLE and r.plan is not None and "its own decoy" in r.message
    assert r.plan.rho == r.plan.xi and mo.certify(inst, r.plan).ok
    assert r.stats["set_relaxation"]["own_decoy"] == {"J_rho": r.plan.J_rho, "period": r.plan.period}
    assert r.bound == 4 and r.objective >= r.bound  # the set optimum's J: a global lower bound
    bare = mo.solve(inst, method="milp", decode_budget=1, set_relaxation=False)
    assert bare.plan is None or (bare.plan.J_rho, bare.plan.period) >= (r.plan.J_rho, r.plan.period)


def test_a_seed_outside_the_users_bound_is_not_used(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    own = mo.solve(inst, method="milp", decode_budget=1).plan
    assert own is not None and own.period == 8
    r = mo.solve(inst, method="milp", max_period=7)  # the own-decoy run (P = 8), the optimum, lies outside
    assert "seed" not in r.stats and (r.plan is None or r.plan.period <= 7)
    assert r.status is mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.bounds == {"max_period": 7}


@pytest.mark.parametrize("seed", range(12))
def test_seeded_lazy_search_keeps_its_claims(seed: int) -> None:
    """The own-decoy run seeds the lazy engine's incumbent: its levels search J ≤ J_seed until one covers the
    seed's period, J < J_seed after. Same answers (key and status) as the unseeded engine within equal bounds."""
    inst = random_instance(3100 + seed, n_states=4 + seed % 2, observation="sequence", n_aps=4, p_unlabelled=0.1,
                           extra_edges=3)
    seeded = mo.solve(inst, max_period=20, price_of_opacity=False)
    bare = mo.solve(inst, max_period=20, set_relaxation=False, price_of_opacity=False)
    if seeded.plan is not None:
        assert mo.certify(inst, seeded.plan).ok
    if "seed" in seeded.stats:
        s = seeded.stats["seed"]
        assert seeded.plan is not None and key(seeded) <= (s["J_rho"], s["period"])
    if seeded.status.is_optimal and bare.status.is_optimal and seeded.bounds == bare.bounds:
        assert key(seeded) == key(bare)
    if bare.status.is_optimal and bare.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and seeded.plan is not None:
        assert key(seeded) <= key(bare)
    if seeded.status is mo.Status.OPTIMAL and bare.plan is not None:
        assert key(seeded) <= key(bare)
    if seeded.plan is not None and seeded.plan.period <= 20:  # a certified plan inside the bound
        assert not bare.status.is_infeasible, (seed, bare.message)


def test_period_ladder_keeps_its_steps_above_a_raised_floor() -> None:
    """road_seq 8 (J* = 6): the bigram floor 20 and the seed's period 29 are rungs' business, not the ladder's
    start (starting at 2 × 20 = 40 made the first level too big to finish in 60 s)."""
    from milp_opacity.engines.lazy.levels import _period_ladder, _period_levels

    assert _period_ladder(6, 6, 200) == _period_levels(6, 200) == [12, 24, 48, 96, 192, 200]
    assert _period_ladder(6, 20, 200) == [24, 48, 96, 192, 200]
    assert _period_ladder(6, 20, 200, 29) == [24, 29, 48, 96, 192, 200]
    assert _period_ladder(6, 20, 200, 300) == [24, 48, 96, 192, 200]  # a seed beyond the bound adds nothing


def test_key_floor_excludes_exactly_the_keys_below_it() -> None:
    """(J, P) ≥ (j, p) lexicographically, on a toy model with the master's variable names."""
    import pyomo.environ as pyo

    from milp_opacity.formulation.milp_model import add_key_floor
    from milp_opacity.solvers.backends import make_solver, run_solver

    def best(jmax: int, j_min: int = 0) -> tuple[int, int]:
        m = pyo.ConcreteModel()
        m.period = pyo.Var(within=pyo.PositiveIntegers, bounds=(1, 20))
        m.J_rho = pyo.Var(within=pyo.NonNegativeReals, bounds=(0, jmax))
        m.gap = pyo.Constraint(expr=m.J_rho >= j_min)
        add_key_floor(m, 3, 7)
        m.obj = pyo.Objective(expr=21 * m.J_rho + m.period)
        out = run_solver(make_solver("highs", time_limit=10, mip_gap=0, threads=1, verbose=False), "highs", m,
                         verbose=False, time_limit=10)
        assert out.status == "optimal"
        return round(pyo.value(m.J_rho)), round(pyo.value(m.period))

    assert best(jmax=10) == (3, 7)  # at the floor's J, P reaches the floor's P
    assert best(jmax=10, j_min=4) == (4, 1)  # above it, every period is allowed
    assert best(jmax=3) == (3, 7)  # a model whose clock ends at the floor's J: P ≥ the floor's P


def test_relaxation_hands_the_lazy_engine_its_key_floor(monkeypatch: pytest.MonkeyPatch) -> None:
    """gridmap_far 10 s1 (sequence): the bigram optimum (16, 30) is not sequence-opaque; the lazy engine's first
    level (J ≤ 16, P ≤ 26) lies below that key and is refuted at once (it spent a 30 s limit there before)."""
    from milp_opacity.engines.sequence import relaxation as sequence_floor

    monkeypatch.setattr(sequence_floor, "SHARE", 1.0)  # the lift's budget, not the machine's speed, decides
    monkeypatch.setattr(sequence_floor, "LIFT_CAP_LIMITED", 40.0)
    inst = family("gridmap_far", 10, 1).with_options(observation="sequence")
    r = mo.solve(inst, time_limit=60, max_iterations=1)  # one master solve per level after that
    assert r.plan is not None and mo.certify(inst, r.plan).ok
    assert "global lower bound J_rho ≥ 16" in r.stats["set_relaxation"]["bigrams"]["outcome"]
    assert r.stats["levels"][0] == {"max_period": 26, "max_gap": 16, "outcome": "infeasible"}


def test_the_station_oracle_answers_the_set_question_of_the_lazy_engine() -> None:
    """Seed 3007 of the agreement test above: most of its (E, P) questions are answered on the station graph."""
    inst = random_instance(3007, n_states=5, observation="sequence", n_aps=4, p_unlabelled=0.1, extra_edges=3)
    r = mo.solve(inst, max_period=24, price_of_opacity=False)
    assert r.stats["oracle"]["station_answers"] >= 1
    assert r.stats["oracle"]["station_answers"] > r.stats["oracle"]["calls"]


@pytest.mark.parametrize("seed", range(8))
def test_station_floor_cuts_refute_only_periods_without_a_decoy(seed: int) -> None:
    """Every (E, P-interval) cut read off the station decoy sets holds for the product's exact decoy model."""
    import time

    from milp_opacity.engines.lazy.floor_cuts import station_floor_cuts
    from milp_opacity.engines.lazy.state import State
    from milp_opacity.engines.stations.oracle import ExactFallback
    from milp_opacity.engines.stations.solve import solve_stations

    inst = random_instance(4100 + seed, n_states=4 + seed % 3, observation="set", n_aps=4, p_unlabelled=0.1,
                           extra_edges=3)
    got: dict = {}
    solve_stations(inst, time_limit=10, collect=got)
    if "oracle" not in got:
        pytest.skip("no station oracle: the instance ends before the decoy sets are built")
    st = State()
    station_floor_cuts(inst, got["oracle"], 0, 10, st)
    exact = ExactFallback(inst, "highs", None, time.perf_counter())
    for observed, lo, hi in st.ep_cuts:
        assert observed is not None
        for p in range(lo, hi + 1):
            assert exact.ask(observed, p, p).outcome == "none", (sorted(observed), p)


def test_station_floor_cuts_are_counted_and_added_once_per_period_range() -> None:
    """Each period level adds the station floors of its new periods only; the result counts them."""
    from milp_opacity.engines.lazy.floor_cuts import station_floor_cuts
    from milp_opacity.engines.lazy.state import State
    from milp_opacity.engines.stations.solve import solve_stations

    inst = random_instance(3007, n_states=5, observation="sequence", n_aps=4, p_unlabelled=0.1, extra_edges=3)
    r = mo.solve(inst, max_period=24, price_of_opacity=False)
    assert r.stats["floor_cuts"] >= 1 and r.stats["oracle"]["no_decoy_cuts"] >= r.stats["floor_cuts"]
    got: dict = {}
    solve_stations(inst.with_options(observation="set"), time_limit=10, collect=got)
    st = State()
    station_floor_cuts(inst, got["oracle"], 0, 12, st)
    first = list(st.ep_cuts)
    station_floor_cuts(inst, got["oracle"], 12, 24, st)
    assert st.ep_cuts[:len(first)] == first and all(hi > 12 for _, _, hi in st.ep_cuts[len(first):])


@pytest.mark.parametrize(("large", "time_limit", "plain", "lift"),
                         [(False, None, 3.0, 8.0), (False, 60.0, 3.0, 15.0), (False, 8.0, 2.0, 2.0),
                          (True, None, 19.0, 8.0), (True, 60.0, 19.0, 15.0), (True, 20.0, 15.0, 5.0),
                          (True, 24.0, 18.0, 6.0)])
def test_relaxation_stage_budgets(monkeypatch: pytest.MonkeyPatch, large: bool, time_limit: float | None,
                                  plain: float, lift: float) -> None:
    """The plain stage may use min(CAP, ¼ of a limit), or on maps of LARGE_STATES states or more CAP_LARGE plus
    CAP_PER_STATE per state, and ¾ of a limit (a map's reduction alone takes seconds, growing with the map: 3 s left
    a road network of 2,945 junctions without any answer, 15 s a chain of 98,308 states); the lift gets what is left
    of min(15 s, ¼ of the limit) since step 0 began, or ``LIFT_CAP`` of its own without a limit."""
    from milp_opacity.engines.sequence import relaxation as sequence_floor

    if large:
        monkeypatch.setattr(sequence_floor, "LARGE_STATES", 4)  # the case study's 4 states
        monkeypatch.setattr(sequence_floor, "CAP_PER_STATE", 1.0)  # 15 s + 4 s

    budgets: list[float] = []

    def stage(instance, out, lift_, budget, t0, **kw):  # type: ignore[no-untyped-def]
        budgets.append(budget)
        out.stats["stage"] = {"set_status": "optimal"}  # a global plain optimum that is not sequence-opaque
        return False

    monkeypatch.setattr(sequence_floor, "_stage", stage)
    inst = mo.load_instance("models/case_study.yaml").with_options(observation="sequence")
    sequence_floor.set_relaxation(inst, solver="highs", time_limit=time_limit, threads=None, verbose=False,
                                  max_iterations=10, decode_budget=100)
    assert len(budgets) == 2
    assert budgets[0] == pytest.approx(plain)
    assert lift - 0.5 <= budgets[1] <= lift


def test_a_relaxation_plan_without_a_proof_still_seeds_the_lazy_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    """Seed 20 (5 states, 4 propositions): the set optimum's rho has a decoy with its word.  Where the station
    engine cannot prove its plan (a road network of 2,945 junctions: two periods undecided), that plan, checked
    for a decoy with rho's word, is still the lazy engine's first incumbent (there: J = 186 = the global lower
    bound instead of the own-decoy run's 954).  Simulated by reporting the proven answer as merely feasible."""
    from milp_opacity.engines.stations import solve as stations

    inst = random_instance(20, n_states=5, observation="sequence", n_aps=4, p_unlabelled=0.1, extra_edges=3)
    proven = mo.solve(inst, price_of_opacity=False)
    assert proven.status == mo.Status.OPTIMAL and "set model's optimum" in proven.message
    assert proven.plan.rho != proven.plan.xi
    real = stations.solve_stations

    def unproven(*args, **kwargs):  # type: ignore[no-untyped-def]
        r = real(*args, **kwargs)
        if r.status == mo.Status.OPTIMAL:
            r.status = mo.Status.FEASIBLE
        return r

    monkeypatch.setattr(stations, "solve_stations", unproven)
    r = mo.solve(inst, price_of_opacity=False, max_period=20)
    rel = r.stats["set_relaxation"]
    assert rel["word_decoy_plan"] == {"J_rho": proven.plan.J_rho, "period": proven.plan.period}
    assert r.stats["seed"]["from"] == "the set model's plan, with a decoy showing its word"
    assert (r.plan.J_rho, r.plan.period) == (proven.plan.J_rho, proven.plan.period)
    assert mo.certify(inst, r.plan).ok


@pytest.mark.parametrize("k", [0, 16, 300])
def test_a_refutation_below_the_seed_skips_the_word_decoy_search(k: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """``case_chain_seq``: the set optimum (J = 4(k+1)) has no decoy showing its word, the own-decoy seed
    (J = P = 8(k+1)) is optimal, and the letter-synchronised refutation, tried first, says so: the search for a
    decoy with the set optimum's word (a whole word product) is never started (docs/formulation.md step 0 (g))."""
    def no_search(*args: object, **kw: object) -> None:
        raise AssertionError("the word-decoy search ran although a refutation below the seed settles the answer")

    monkeypatch.setattr(sequence_floor, "_sequence_opaque", no_search)
    r = mo.solve(family("case_chain_seq", k, 0), time_limit=60, price_of_opacity=False)
    assert r.status is mo.Status.OPTIMAL and not r.bounds and r.objective == r.plan.period == 8 * (k + 1)
    assert r.stats["set_relaxation"]["letter_sync"]["refuted"]
