"""``method="enumeration"`` (the paper's Algorithm 1): case study, budgets, honesty, and a differential check."""

from __future__ import annotations

import pytest

import milp_opacity as mo
from milp_opacity.runs.lasso import Lasso, rotations_equal
from milp_opacity.solvers.plan_builder import plan_key
from milp_opacity.ts.generators import random_instance

REF_BOUNDS = {"max_prefix_steps": 4, "max_loop_steps": 8}


def test_case_study(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="enumeration")
    assert r.method == "enumeration"
    assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and r.termination == mo.Termination.COMPLETED
    p = r.plan
    assert p is not None and r.certificate is not None and r.certificate.ok
    assert (p.J_rho, p.period, p.gamma, p.k) == (4, 8, "recharge", 1)
    assert (p.J_xi_pi, p.J_xi_gamma) == (8, 8)
    assert p.observation == frozenset({"gather", "upload"})
    assert rotations_equal(p.rho.loop, ["q0", "q2", "q1", "q0", "q1", "q0", "q1"])  # the paper's rho
    assert rotations_equal(p.xi.loop, ["q0", "q2", "q3", "q0", "q1"])  # the paper's xi
    # the claim is scoped, never global
    assert r.bounds and not r.proven_global and "not a global optimality claim" in r.message
    assert r.bounds["cycles_enumerated"] == r.stats["cycles_enumerated"] > 0
    st = r.stats["per_gamma"]["recharge"]
    assert st["synthesizer"] == {"Y": 5, "Z": 5, "edges": 15}
    assert st["product"]["states"] == 9
    assert st["synthesizer_cycles"] == 6  # the Y-graph of test_synthesizer has 6 simple cycles
    assert st["ratio_filter_passed"] >= 1 and r.stats["candidates"] >= 1 and r.stats["certified"] >= 1
    assert r.stats["certificate_failures"] == 0


def test_case_study_sequence_model(case_study: mo.Instance) -> None:
    """Under Obs the intruder sees (gather upload)^ω of xi, so rho must show it too: J_rho = 8 (reference agrees)."""
    inst = case_study.with_options(observation="sequence")
    r = mo.solve(inst, method="enumeration")
    assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period) == (8, 8)
    ref = mo.solve(inst, method="reference", max_loop_steps=8)
    assert plan_key(inst, ref.plan) == plan_key(inst, r.plan)


def test_budget_stops_are_honest(case_study: mo.Instance) -> None:
    seen = set()
    for m in range(1, 26):
        r = mo.solve(case_study, method="enumeration", max_cycles=m)
        seen.add((r.status, r.termination))
        assert r.stats["decoy_side_cycles"] <= m and r.stats["rho_side_cycles"] <= m
        if r.termination == mo.Termination.BUDGET_LIMIT:
            assert r.status in (mo.Status.FEASIBLE, mo.Status.UNKNOWN)
            assert f"max_cycles={m}" in r.message and not r.stats["complete"]
            assert (r.plan is not None) == (r.status == mo.Status.FEASIBLE)
        else:
            assert (r.status, r.termination) == (mo.Status.OPTIMAL_WITHIN_BOUNDS, mo.Termination.COMPLETED)
        if r.plan is not None:
            assert r.certificate.ok and r.plan.J_rho >= 4
    assert (mo.Status.UNKNOWN, mo.Termination.BUDGET_LIMIT) in seen
    assert (mo.Status.FEASIBLE, mo.Termination.BUDGET_LIMIT) in seen
    assert (mo.Status.OPTIMAL_WITHIN_BOUNDS, mo.Termination.COMPLETED) in seen


def test_time_limit(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="enumeration", time_limit=1e-9)
    assert (r.status, r.termination) == (mo.Status.UNKNOWN, mo.Termination.TIME_LIMIT)
    assert r.plan is None and "time limit" in r.message


@pytest.mark.parametrize("opts", [{"max_cycles": 0}, {"max_cycles": 2.5}, {"time_limit": -1},
                                  {"max_cycle_length": 0}, {"synthesizer_laps": 0}, {"max_cycle": 3}])
def test_bad_options(case_study: mo.Instance, opts: dict) -> None:
    with pytest.raises(mo.OptionError):
        mo.solve(case_study, method="enumeration", **opts)


def test_cycle_length_bound_is_reported(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="enumeration", max_cycle_length=4)
    assert r.bounds["max_cycle_length"] == 4
    # rho needs 7 states and xi 5: neither fits, so nothing is found, and the answer says within what
    assert r.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.plan is None and r.bounds


def _case_variant(edges: list[tuple[str, str, int]], **kw: object) -> mo.Instance:
    base = dict(states={"q0": [], "q1": ["upload"], "q2": ["gather"], "q3": ["recharge"]}, initial="q0",
                formula="GF gather & GF upload", optimize="upload", observable=["gather", "upload"],
                decoys=["recharge"])
    base.update(kw)
    return mo.Instance(edges=edges, **base)  # type: ignore[arg-type]


def test_infeasible_no_decoy_loop() -> None:
    """recharge is a trap: a decoy can never come back from it, so no decoy run exists."""
    inst = _case_variant([("q0", "q1", 1), ("q1", "q0", 1), ("q0", "q2", 2), ("q2", "q1", 1), ("q2", "q3", 2),
                          ("q3", "q3", 2)])
    r = mo.solve(inst, method="enumeration")
    assert (r.status, r.termination) == (mo.Status.INFEASIBLE_WITHIN_BOUNDS, mo.Termination.COMPLETED)
    assert "no decoy run" in r.message and r.bounds
    ref = mo.solve(inst, method="reference")
    assert ref.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS


def test_infeasible_ratio_filter() -> None:
    """A single loop q0 q1 q2 q3 with pi-gap 5 and gamma-gaps 2 and 3: 5 is no multiple of 3."""
    inst = mo.Instance(
        states={"q0": ["p"], "q1": ["g"], "q2": [], "q3": ["g"]}, initial="q0",
        edges=[("q0", "q1", 1), ("q1", "q2", 1), ("q2", "q3", 1), ("q3", "q0", 2)],
        formula="true", optimize="p", observable=["p"], decoys=["g"],
    )
    r = mo.solve(inst, method="enumeration")
    assert r.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS
    assert "ratio filter" in r.message
    assert r.stats["per_gamma"]["g"]["accepting_decoy_loops"] >= 1
    assert r.stats["per_gamma"]["g"]["ratio_filter_passed"] == 0


def test_every_returned_plan_is_certified_without_the_registry(case_study: mo.Instance) -> None:
    """solve_enumeration itself certifies (the registry checks again): call it directly."""
    from milp_opacity.engines.enumeration.solve import solve_enumeration

    r = solve_enumeration(case_study)
    assert r.plan is not None and mo.certify(case_study, r.plan).ok


def _outside_reference_bounds(plan: mo.Plan) -> bool:
    runs: list[Lasso] = [plan.rho] + ([plan.xi] if plan.xi is not None else [])
    return any(len(x.prefix) > REF_BOUNDS["max_prefix_steps"] or len(x.loop) > REF_BOUNDS["max_loop_steps"]
               for x in runs)


def _differential(seeds: range, n_states: int, laps: int = 1) -> dict[str, int]:
    """Enumeration vs the exhaustive reference.  Returns the tally; fails only on a contradiction."""
    tally = {"instances": 0, "equal": 0, "enumeration_worse": 0, "enumeration_missed": 0, "both_infeasible": 0,
             "enumeration_better_outside_reference_bounds": 0, "not_complete": 0, "certificate_failures": 0}
    for seed in seeds:
        inst = random_instance(seed, n_states=n_states, observation="random")
        e = mo.solve(inst, method="enumeration", time_limit=20, synthesizer_laps=laps)
        ref = mo.solve(inst, method="reference", time_limit=30, **REF_BOUNDS)
        tally["instances"] += 1
        tally["certificate_failures"] += e.stats["certificate_failures"]
        assert e.status != mo.Status.ERROR, e.message
        if e.plan is not None:
            assert e.certificate is not None and e.certificate.ok, (seed, str(e.certificate))
        if e.termination != mo.Termination.COMPLETED or ref.termination != mo.Termination.COMPLETED:
            tally["not_complete"] += 1
            continue
        ek = plan_key(inst, e.plan) if e.plan else None
        rk = plan_key(inst, ref.plan) if ref.plan else None
        if ek is not None and (rk is None or ek < rk):
            # only possible if the enumeration's plan lies outside what the reference enumerates
            assert _outside_reference_bounds(e.plan), (seed, ek, rk, e.plan.summary())
            tally["enumeration_better_outside_reference_bounds"] += 1
        elif ek is None and rk is None:
            tally["both_infeasible"] += 1
        elif ek is None:
            tally["enumeration_missed"] += 1
        elif ek == rk:
            tally["equal"] += 1
        else:
            tally["enumeration_worse"] += 1
    return tally


def test_differential_against_reference() -> None:
    tally = _differential(range(40), 5)
    tally6 = _differential(range(100, 130), 6)
    print(f"\nenumeration vs reference (n=5, seeds 0-39): {tally}")
    print(f"enumeration vs reference (n=6, seeds 100-129): {tally6}")
    total = {k: tally[k] + tally6[k] for k in tally}
    assert total["certificate_failures"] == 0, "a candidate the enumeration believed in failed the checker"
    agree = total["equal"] + total["both_infeasible"]
    assert agree >= 0.75 * total["instances"], total  # a baseline may miss, but it is not a useless one


def test_more_laps_never_hurt() -> None:
    """Unrolling the synthesizer cycles only adds decoys (with complete runs), so the answer can only improve."""
    for seed in range(100, 125):
        inst = random_instance(seed, n_states=6, observation="random")
        one = mo.solve(inst, method="enumeration", synthesizer_laps=1)
        two = mo.solve(inst, method="enumeration", synthesizer_laps=2)
        assert one.termination == two.termination == mo.Termination.COMPLETED
        if one.plan is not None:
            assert two.plan is not None and plan_key(inst, two.plan) <= plan_key(inst, one.plan), seed


def test_laps_find_a_decoy_the_paper_misses() -> None:
    """Seed 6 (7 states): the optimal decoy repeats q2 q3 q4 in one lap of its observation pattern."""
    inst = random_instance(6, n_states=7, observation="random")
    one = mo.solve(inst, method="enumeration")
    two = mo.solve(inst, method="enumeration", synthesizer_laps=2)
    ref = mo.solve(inst, method="reference", **REF_BOUNDS)
    assert plan_key(inst, two.plan) == plan_key(inst, ref.plan) < plan_key(inst, one.plan)


@pytest.mark.slow
def test_differential_against_reference_large() -> None:
    tally = _differential(range(200, 300), 7)
    tally2 = _differential(range(300, 340), 7, laps=2)
    print(f"\nenumeration vs reference (n=7, seeds 200-299, laps=1): {tally}")
    print(f"enumeration vs reference (n=7, seeds 300-339, laps=2): {tally2}")
    for t in (tally, tally2):
        assert t["certificate_failures"] == 0
        assert t["equal"] + t["both_infeasible"] >= 0.6 * t["instances"], t
