"""The MILP engine: the golden answer, other backends, options, and the certify-and-cut guarantee."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import milp_opacity as mo
from milp_opacity import limits
from milp_opacity.certify.checker import Certificate, Failure
from milp_opacity.engines import milp as milp_mod
from milp_opacity.engines.lazy import loop as milp_loop
from milp_opacity.solvers.backends import backend_available
from milp_opacity.solvers.result import Status
from tests.solver_contract import SolverContract


class TestMilpHighs(SolverContract):
    method = "milp"


@pytest.mark.solvers
@pytest.mark.skipif(not backend_available("cbc"), reason="CBC not installed (.ci/run installs coinor-cbc)")
class TestMilpCbc(SolverContract):
    method = "milp"
    options = {"solver": "cbc"}


@pytest.mark.solvers
@pytest.mark.skipif(not backend_available("glpk"), reason="GLPK not installed (.ci/run installs glpk-utils)")
class TestMilpGlpk(SolverContract):
    method = "milp"
    options = {"solver": "glpk"}


def test_milp_is_the_default(case_study: mo.Instance) -> None:
    r = mo.solve(case_study)
    assert r.method == "milp" and r.solver == "highs"


def test_result_reports_model_and_bounds(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="milp")
    model = r.stats["model"]
    assert model["binary_vars"] > 0 and model["integer_vars"] > 0 and model["constraints"] > 0
    assert r.J_star == 4 and r.price_of_opacity == 1
    # J_rho = J* proves global optimality: no bounds attached
    assert r.bounds == {} and r.proven_global
    assert r.bound == 4 and r.gap == 0


def test_certificate_failure_is_cut_and_never_returned(case_study: mo.Instance, monkeypatch: pytest.MonkeyPatch) -> None:
    """Pretend the first decoded run fails certification: every MILP solution decoding to it must be cut."""
    from milp_opacity.engines.lazy import report as milp_report

    real = milp_report.certify
    rejected: list[mo.Lasso] = []

    def flaky(inst: mo.Instance, plan: mo.Plan, **kw: object) -> Certificate:
        if not rejected:
            rejected.append(plan.rho)
        if plan.rho == rejected[0]:
            return Certificate(False, [Failure("equal_period", "injected failure")], {})
        return real(inst, plan, **kw)

    monkeypatch.setattr(milp_loop, "certify", flaky)  # the cut loop certifies every decoded plan
    monkeypatch.setattr(milp_report, "certify", flaky)  # and the prefix polish its polished plan
    r = milp_mod.solve_milp(case_study, formulation="lazy")
    assert rejected, "the injected failure was never hit"
    assert any("certificate failed" in line for line in r.log.splitlines())
    assert r.stats["cuts"] >= 1
    if r.plan is not None:  # whatever comes back is another run, and really certifies
        assert r.plan.rho != rejected[0]
        assert mo.certify(case_study, r.plan).ok
        assert r.plan.J_rho >= 4


def test_station_engine_never_returns_a_plan_that_fails_certification(case_study: mo.Instance,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Pretend every plan of the station engine fails its certificate: it must be dropped, not returned."""
    from milp_opacity.engines.stations import run as station_run

    monkeypatch.setattr(station_run, "certify", lambda inst, plan, **kw: Certificate(
        False, [Failure("equal_period", "injected failure")], {}))
    r = milp_mod.solve_milp(case_study)
    assert r.plan is None and not r.status.is_optimal and not r.status.is_infeasible
    assert any("FAILED certification" in line for line in r.log.splitlines())


def test_set_only_formulations_refuse_the_sequence_model_clearly(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    for formulation in ("decomposed", "monolithic"):
        with pytest.raises(mo.UnsupportedError, match="formulation='lazy'"):
            mo.solve(inst, method="milp", formulation=formulation)


def test_unknown_and_missing_solvers(case_study: mo.Instance) -> None:
    with pytest.raises(mo.OptionError, match="unknown solver 'nosuch'"):
        mo.solve(case_study, method="milp", solver="nosuch")
    if not backend_available("gurobi"):
        with pytest.raises(mo.SolverNotAvailableError, match="gurobi"):
            mo.solve(case_study, method="milp", solver="gurobi")


def test_unknown_option_lists_legal_ones(case_study: mo.Instance) -> None:
    with pytest.raises(mo.OptionError, match="time_limit"):
        mo.solve(case_study, method="milp", timelimit=3)


@pytest.mark.parametrize("formulation", ["lazy", "decomposed", "monolithic"])
def test_write_model_names_the_formulation(case_study: mo.Instance, tmp_path: pytest.TempPathFactory,
                                           formulation: str) -> None:
    path = tmp_path / "model.lp"  # type: ignore[operator]
    mo.solve(case_study, method="milp", write_model=str(path), formulation=formulation)
    text = path.read_text()
    names = ["flow_conservation", "prefix_choice", "observed_by_loop", "period_weight_is_P",
             "J_rho_covers_gaps", "one_prefix", "observed_by_prefix"]
    if formulation != "lazy":  # the lazy master has rho only; the decoy lives in the oracle's models
        names.append("xi_visits_decoy")
    if formulation == "monolithic":
        names.append("harmonic_decoy")
    for name in names:
        assert name in text, name


@pytest.mark.parametrize("formulation", ["lazy", "decomposed", "monolithic"])
def test_every_formulation_gives_the_paper_answer(case_study: mo.Instance, formulation: str) -> None:
    r = mo.solve(case_study, method="milp", formulation=formulation)
    assert r.status == Status.OPTIMAL and r.bounds == {}
    assert (r.plan.J_rho, r.plan.period) == (4, 8)
    assert r.stats["formulation"] == formulation


def test_lazy_formulation_asks_the_decoy_oracle_and_cuts_pairs(case_study: mo.Instance) -> None:
    """The paper's rho of period 4 has no decoy of period 4: that (E, P) must be cut (since the path
    floors, before the first master: no closed walk of weight 4 meets upload and recharge), and the
    oracle must find the decoy of the answer."""
    r = mo.solve(case_study, method="milp", formulation="lazy")
    oracle = r.stats["oracle"]
    assert oracle["calls"] >= 1 and oracle["no_decoy_cuts"] >= 1 and oracle["decoys_found"] >= 1
    cuts = [re.search(r"cut E = \{(.*)\}, (\d+) ≤ P ≤ (\d+): no decoy has them", line) for line in r.log.splitlines()]
    assert any(c and c[1] == "gather, upload" and int(c[2]) <= 4 <= int(c[3]) for c in cuts)


def test_unknown_formulation_lists_legal_ones(case_study: mo.Instance) -> None:
    with pytest.raises(mo.OptionError, match="lazy, decomposed, monolithic|decomposed, lazy, monolithic"):
        mo.solve(case_study, method="milp", formulation="benders")


def test_user_bounds_are_reported(case_study: mo.Instance) -> None:
    # with P <= 7 the paper's answer (P = 8) is out of reach: no opaque plan within that bound
    r = mo.solve(case_study, method="milp", max_period=7)
    assert r.status == Status.INFEASIBLE_WITHIN_BOUNDS and r.bounds == {"max_period": 7}


def test_time_limit_stops_cleanly(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="milp", time_limit=0.0001)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE, Status.UNKNOWN)
    if r.plan is not None:
        assert mo.certify(case_study, r.plan).ok


def test_default_method_is_the_milp_for_both_observation_models(case_study: mo.Instance) -> None:
    seq = case_study.with_options(observation="sequence")
    r = mo.solve(seq)  # no method given
    assert r.method == "milp" and "chosen by default" not in r.message
    assert r.status.is_optimal and r.plan is not None and r.plan.J_rho == 8
    assert mo.solve(case_study).method == "milp"


def test_thread_counts_can_change_within_one_process(case_study: mo.Instance) -> None:
    """HiGHS keeps one thread scheduler per process; a different ``threads`` later must still solve."""
    for threads in (None, 1, 2, 1):
        r = mo.solve(case_study, method="milp", threads=threads)
        assert r.status == Status.OPTIMAL, (threads, r.message)


@pytest.mark.parametrize("split", [True, False])
def test_multiplicity_split_is_only_a_speed_choice(case_study: mo.Instance, split: bool) -> None:
    r = mo.solve(case_study, method="milp", split_multiplicity=split)
    assert r.status == Status.OPTIMAL and (r.plan.J_rho, r.plan.period) == (4, 8)


@pytest.mark.parametrize("rho_layers", [True, False])
def test_prefix_tie_break_is_within_the_documented_gap(rho_layers: bool) -> None:
    """Seed 1226: (q0 q2)^ω (prefix cost 0) and q0 (q2 q3)^ω (prefix cost 2) tie on J = P = 5.
    (J, P) must match the reference; the prefix cost may not (docs/semantics.md: the MILP prices
    the product prefix, which for (q0 q2)^ω has to run into the loop until the automaton is on an
    accepting cycle, so both loops cost 2 in the model).  If this starts to agree, the gap closed."""
    from milp_opacity.ts.generators import random_instance

    inst = random_instance(1226, n_states=4, observation="set")
    ref = mo.solve(inst, method="reference", max_prefix_steps=4, max_loop_steps=8, price_of_opacity=False)
    mil = mo.solve(inst, method="milp", max_period=8, price_of_opacity=False, rho_layers=rho_layers)
    assert ref.plan is not None and mil.plan is not None and mil.status == Status.OPTIMAL
    assert (ref.plan.J_rho, ref.plan.period, ref.plan.prefix_cost) == (5, 5, 0)
    assert (mil.plan.J_rho, mil.plan.period) == (5, 5) and mil.plan.prefix_cost in (0, 2)
    assert mo.certify(inst, mil.plan).ok


GOLDEN = sorted(p for p in (Path(__file__).resolve().parent.parent / "models").glob("*.yaml")
                if "expected:" in p.read_text())


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_golden_instances_give_their_expected_optimum(path: Path) -> None:
    """Every saved instance with an ``expected`` block: the default MILP proves exactly that answer."""
    inst = mo.load_instance(path)
    expected = inst._cache["expected"]
    r = mo.solve(inst, method="milp")
    # global in (J, P); optimal_jp where the prefix cost is not proven minimal (then it says how far it may be)
    assert r.status in (Status.OPTIMAL, Status.OPTIMAL_JP) and r.plan is not None, r.message
    assert r.prefix_proven is (r.status == Status.OPTIMAL) and r.prefix_bound <= r.plan.prefix_cost
    got = {"J_star": r.J_star, "J_rho": r.plan.J_rho, "period": r.plan.period, "gamma": r.plan.gamma, "k": r.plan.k}
    assert {k: got[k] for k in expected if k in got} == {k: v for k, v in expected.items() if k in got}
    assert mo.certify(inst, r.plan).ok


def test_a_model_projected_to_overrun_the_time_limit_is_not_built(case_study: mo.Instance,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Building and transferring a model cannot be interrupted: one projected (from the largest one built) to take
    longer than the time left is not started; the solve stops by its time limit, claiming nothing more."""
    from milp_opacity.formulation import build_budget as bb

    rate = bb.BuildRate()
    assert rate.projected(10**6) == 0.0  # nothing calibrated yet: never refused
    rate.record(100, 1.0)
    assert rate.edges == 0  # too small to calibrate
    rate.record(10_000, 0.5)
    assert rate.projected(bb.SAMPLE_EDGES - 1) == 0.0  # below the sample size: overhead, never refused
    assert rate.projected(10_000) == pytest.approx(bb.TRANSFER_FACTOR * 0.5)  # the calibrating size itself
    assert rate.projected(40_000) == pytest.approx(bb.TRANSFER_FACTOR * 2.0)
    # before the first large build the measured prior projects (7 s to build the measured 213,650-edge master)
    monkeypatch.setattr(bb, "RATES", {})
    assert bb.rate("master").projected(bb.SAMPLE_EDGES - 1) == 0.0
    assert bb.rate("master").projected(213_650) == pytest.approx(bb.TRANSFER_FACTOR * 7.0)
    assert bb.rate("decoy").projected(19_600) == pytest.approx(bb.TRANSFER_FACTOR * 2.5)
    bb.record("decoy", 10_000, 50.0)  # a slow decoy model does not change how masters are projected
    assert bb.rate("master").projected(213_650) == pytest.approx(bb.TRANSFER_FACTOR * 7.0)
    # a model is refused when its build and transfer would not leave SOLVE_SHARE of the time left for its solve
    monkeypatch.setattr(bb, "RATES", {"master": rate})  # 40,000 edges: 2 s build, TRANSFER_FACTOR * 2 s in all
    cost = bb.TRANSFER_FACTOR * 2.0
    with limits.active(limits.Deadline.after(cost / (1 - bb.SOLVE_SHARE) + 5)):
        bb.check_affordable(40_000, "roomy")
    with limits.active(limits.Deadline.after(cost / (1 - bb.SOLVE_SHARE) - 1)), \
            pytest.raises(limits.BudgetRefused, match="tight"):
        bb.check_affordable(40_000, "tight")
    monkeypatch.setattr(bb, "RATES", {})
    monkeypatch.setattr(bb, "SAMPLE_EDGES", 1)
    monkeypatch.setattr(bb, "TRANSFER_FACTOR", 1e9)
    inst = case_study.with_options(observation="sequence")  # its lazy search needs a second, larger master
    # (no seed: the bounded reference's plan, proven by the letter-synchronised pairs, would answer without a model)
    r = mo.solve(inst, formulation="lazy", time_limit=60, reference_seed=False, price_of_opacity=False)
    # refused (the lift that would feed the model, or the model itself), not stopped by the clock: its own termination
    assert r.termination is mo.Termination.BUDGET_LIMIT and r.status is mo.Status.UNKNOWN
    assert r.wall_time < 30
    assert r.stats["stopped_in"].startswith(("model build", "clock lift")), r.stats["stopped_in"]


def test_a_slow_build_is_not_transferred_when_its_transfer_cannot_fit(case_study: mo.Instance,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The rate per edge can miss a model's shape (a chain master with a huge period bound: 12 s to build, 25 s to
    transfer where the rate said a few); the build's own time is checked again before the transfer starts."""
    from milp_opacity.formulation import build_budget as bb
    from milp_opacity.formulation.lifted import lifted_loop_graph
    from milp_opacity.formulation.milp_model import ModelBounds, build_model
    from milp_opacity.product.product import build_product
    from milp_opacity.solvers.backends import make_solver, run_solver

    assert bb.transfer_fits(0.5, 0.1)  # a quick build is overhead: never refused
    assert bb.transfer_fits(100.0, None)  # no deadline
    assert bb.transfer_fits(2.0, 2 * (bb.TRANSFER_FACTOR - 1) * 2.0 / (1 - bb.SOLVE_SHARE))
    assert not bb.transfer_fits(2.0, (bb.TRANSFER_FACTOR - 1) * 2.0 / (1 - bb.SOLVE_SHARE) - 0.1)
    prod = build_product(case_study, case_study.mission)
    model, _ = build_model(case_study, prod, {"rho": lifted_loop_graph(prod, 8)}, ModelBounds(max_period=16, max_gap=8, max_multiplicity=1))
    assert 0 < model.build_seconds < bb.MIN_REFUSED_BUILD
    opt = make_solver("highs", time_limit=60, mip_gap=0.0, threads=1, verbose=False)
    model.build_seconds = 30.0  # as if it had taken 30 s: its transfer (about 90 s) does not fit in 60
    got = run_solver(opt, "highs", model, verbose=False, time_limit=60)
    assert got.status == "time_limit" and "not handed to HiGHS" in got.log and getattr(opt, "_model", None) is None
    model.build_seconds = 0.01
    assert run_solver(opt, "highs", model, verbose=False, time_limit=60).status == "optimal"


def test_a_clock_lift_stops_once_it_outgrows_any_affordable_model(case_study: mo.Instance) -> None:
    """The lift feeding a master stops as soon as it passes twice the edges a model could afford; below that it is
    the same graph as without the cap."""
    from milp_opacity.formulation.lifted import lifted_loop_graph
    from milp_opacity.product.product import build_product

    prod = build_product(case_study, case_study.mission)
    full = lifted_loop_graph(prod, 8)
    capped = lifted_loop_graph(prod, 8, max_edges=full.num_edges)
    assert (capped.nodes, capped.edges) == (full.nodes, full.edges)
    with pytest.raises(limits.TimeLimitReached, match="clock lift"):
        lifted_loop_graph(prod, 8, max_edges=1)


def test_no_solve_starts_in_the_last_second_of_a_limit() -> None:
    """A model handed to HiGHS costs about a second before the solver reads its limit (milp_loop.RESERVE_SECONDS):
    with less than min(1 s, 2 % of the limit) left, no build or re-solve starts."""
    import time

    from milp_opacity.engines.lazy.loop import out_of_time

    now = time.perf_counter()
    assert not out_of_time(now, None)
    assert out_of_time(now - 59.5, 60.0) and not out_of_time(now - 58.0, 60.0)
    assert out_of_time(now - 9.9, 10.0) and not out_of_time(now - 9.5, 10.0)  # 0.2 s reserve at 10 s
