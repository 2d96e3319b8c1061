"""Claims never exceed the proof: ``optimal`` is the lexicographic optimum including the prefix cost (else
``optimal_jp``), ``unknown`` never hides a proven bounded answer, and notes never ask for what was given."""

from __future__ import annotations

import json

import pytest

import milp_opacity as mo
from milp_opacity import limits
from milp_opacity.cli import main
from milp_opacity.cli_base import EXIT_OK, EXIT_OPTIMAL_JP, exit_code
from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.prefix_claim import prefix_lower_bound, settle_prefix
from milp_opacity.ts.families import family
from milp_opacity.ts.generators import random_instance, random_map_instance
from milp_opacity.ts.io import save_instance


def lead_in() -> mo.Instance:
    """A loop (p g) reached from s by a cheap lead-in (s a p: 5) and a dear one (s b p: 9)."""
    return mo.Instance(states={"s": [], "a": [], "b": [], "p": ["u"], "g": ["r"]}, initial="s",
                       edges=[("s", "a", 3), ("a", "p", 2), ("s", "b", 4), ("b", "p", 5), ("p", "g", 1),
                              ("g", "p", 1)],
                       formula="GF u", optimize="u", observable=["u"], name="lead_in")


def test_prefix_lower_bound_is_the_cheapest_lead_in() -> None:
    assert prefix_lower_bound(lead_in(), 2) == 5


def test_a_prefix_at_its_lower_bound_is_proven_and_the_answer_optimal() -> None:
    r = mo.solve(lead_in())
    assert r.status == mo.Status.OPTIMAL and r.plan is not None and r.plan.prefix_cost == 5
    assert r.prefix_proven is True and r.prefix_bound == 5
    assert exit_code(r.status) == EXIT_OK


def dear_claim() -> tuple[mo.Instance, mo.Result]:
    inst = lead_in()
    loop = ["p", "g"]
    plan = build_plan(inst, Lasso(["s", "b"], loop), Lasso(["s", "a"], loop), "r")
    return inst, mo.Result(method="milp", status=mo.Status.OPTIMAL, termination=mo.Termination.COMPLETED,
                           plan=plan, objective=plan.J_rho)


def test_a_prefix_above_its_lower_bound_makes_the_claim_optimal_jp() -> None:
    inst, r = dear_claim()
    settle_prefix(inst, "milp", r, limits.Deadline())
    assert r.status == mo.Status.OPTIMAL_JP and r.prefix_proven is False and r.prefix_bound == 5
    assert r.status.is_optimal and r.status.is_global and r.scope == "global"
    assert "optimal in (J, P) over every run; prefix cost not proven minimal (best found 9, lower bound 5)" in \
        r.summary()
    assert r.stats["tie_breaks"]["prefix_margin"] == 4
    assert exit_code(r.status) == EXIT_OPTIMAL_JP
    back = mo.Result.from_dict(json.loads(json.dumps(r.to_dict())))
    assert back.status == mo.Status.OPTIMAL_JP and back.prefix_proven is False and back.prefix_bound == 5
    r.bounds = {"max_period": 10}
    r.settle_scope()
    assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and "prefix cost not proven minimal" in r.summary()


def test_check_shows_the_saved_claim(tmp_path, capsys) -> None:
    inst, r = dear_claim()
    settle_prefix(inst, "milp", r, limits.Deadline())
    save_instance(inst, tmp_path / "i.yaml")
    r.save(tmp_path / "r.json")
    assert main(["check", str(tmp_path / "i.yaml"), str(tmp_path / "r.json")]) == 0
    assert "claim of the saved result: optimal_jp: optimal in (J, P)" in capsys.readouterr().out
    assert main(["check", str(tmp_path / "i.yaml"), str(tmp_path / "r.json"), "--json"]) == 0
    claim = json.loads(capsys.readouterr().out)["claim"]
    assert claim["status"] == "optimal_jp" and claim["prefix_proven"] is False and claim["prefix_bound"] == 5


@pytest.mark.parametrize("seed", [0, 6, 14, 19, 22])
def test_optimal_means_a_proven_prefix_and_the_bound_never_exceeds_the_references(seed: int) -> None:
    for inst in (random_instance(seed), random_map_instance(seed)):
        r = mo.solve(inst, max_period=24, price_of_opacity=False)
        if not r.status.is_optimal:
            continue
        assert r.plan is not None and r.prefix_proven is not None
        if r.status.is_global:  # optimal: the prefix is proven; optimal_jp: it is not
            assert r.prefix_proven is (r.status == mo.Status.OPTIMAL)
        ref = mo.solve(inst, method="reference", max_prefix_steps=4, max_loop_steps=6, price_of_opacity=False)
        if ref.plan is not None and (ref.plan.J_rho, ref.plan.period) == (r.plan.J_rho, r.plan.period):
            assert r.prefix_bound is not None and r.prefix_bound <= ref.plan.prefix_cost
            if r.prefix_proven:
                assert r.plan.prefix_cost <= ref.plan.prefix_cost


def test_unknown_never_hides_a_bounded_infeasibility() -> None:
    # the lazy engine's iteration budget stops it after two period levels, each proven to hold no plan
    r = mo.solve(random_map_instance(0), formulation="lazy", max_iterations=2, price_of_opacity=False)
    assert r.termination == mo.Termination.BUDGET_LIMIT
    assert r.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.bounds == {"max_period": 8}
    assert "no opaque plan with period ≤ 8" in r.message


def test_a_note_asks_for_the_limit_that_stopped_the_search() -> None:
    r = mo.solve(family("grid", 3, 1), max_period=12, price_of_opacity=False)
    assert r.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.bounds == {"max_period": 12}
    assert "raise max_period" in r.message and "time limit" not in r.message


@pytest.mark.slow
def test_a_note_never_asks_for_a_time_limit_that_was_given() -> None:
    r = mo.solve(family("grid", 3, 1), time_limit=2, price_of_opacity=False)
    # the decoy scan stops inside its event search: the periods it decided before are still a proof
    assert r.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.bounds["max_period"] >= 1, (r.status, r.message)
    assert "give a time limit" not in r.message and "raise the time limit" in r.message
    assert "raise option max_period" not in r.summary()  # max_period did not stop it: the station horizon did


def _timed_cases() -> list[mo.Instance]:
    """30 seeded small instances that reach the time limit of 1 s: long-period cycles in both observation models
    (the sequence model runs the most phases: set relaxation, bigram lift, letter pairs, lazy engine)."""
    from milp_opacity.errors import InstanceError
    from milp_opacity.ts.generators import random_cycle_instance

    out = []
    for s in range(40):
        try:
            inst = random_cycle_instance(s)
        except InstanceError:
            continue
        out += [inst, inst.with_options(observation="sequence")]
        if len(out) >= 30:
            break
    return out


@pytest.mark.slow
def test_the_time_limit_holds_within_a_tenth_and_a_second() -> None:
    import time

    import milp_opacity.engines.milp  # noqa: F401 - the clock starts once the method is loaded (Pyomo, SciPy: seconds)

    limit, over = 1.0, []
    for inst in _timed_cases():
        t = time.perf_counter()
        r = mo.solve(inst, time_limit=limit)
        wall = time.perf_counter() - t
        if wall > 1.1 * limit + 1:
            over.append((inst.name, round(wall, 2), r.stats.get("stopped_in")))
    assert not over, over


def test_the_prefix_claim_is_in_the_instances_units() -> None:
    """Weights with a common factor are solved divided by it; the prefix bound comes back multiplied."""
    inst = lead_in()
    tripled = mo.Instance(**{**inst.to_dict(), "edges": [(s, t, 3 * w) for (s, t), w in inst.edges.items()]})
    r = mo.solve(tripled, price_of_opacity=False)
    assert r.status == mo.Status.OPTIMAL and r.plan.prefix_cost == 15 and r.prefix_bound == 15
