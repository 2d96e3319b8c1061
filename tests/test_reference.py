"""The exhaustive reference solver on hand-checked instances (docs/semantics.md: opacity, the case study)."""

from __future__ import annotations

import logging

import pytest

import milp_opacity as mo
from milp_opacity.engines.reference import enumerate_runs, solve_reference
from milp_opacity.runs.lasso import Lasso, canonical, rotations_equal
from milp_opacity.runs.semantics import ObsWord
from milp_opacity.solvers.plan_builder import build_plan


def test_case_study_matches_spec(case_study: mo.Instance) -> None:
    """The case study (docs/semantics.md): J_rho = 4, P = 8, gamma = recharge, k = 1, xi a rotation of (q0 q2 q3 q0 q1)."""
    r = mo.solve(case_study, method="reference")
    assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.termination is mo.Termination.COMPLETED
    assert r.method == "reference"
    assert r.certificate is not None and r.certificate.ok, r.certificate
    p = r.plan
    assert p is not None and p.opaque
    assert (p.J_rho, p.period, p.prefix_cost) == (4, 8, 0)
    assert r.objective == 4
    assert p.gamma == "recharge" and p.k == 1
    assert p.J_xi_pi == 8 and p.J_xi_gamma == 8
    assert p.observation == frozenset({"gather", "upload"})
    assert p.rho.prefix == () and rotations_equal(p.rho.loop, ["q0", "q2", "q1", "q0", "q1", "q0", "q1"])
    assert p.xi is not None and rotations_equal(p.xi.loop, ["q0", "q2", "q3", "q0", "q1"])
    assert r.bounds == {"max_prefix_steps": 4, "max_loop_steps": 8}
    assert r.J_star == 4 and r.price_of_opacity == 1
    assert r.stats["runs_enumerated"] > 0


def test_case_study_not_a_solution_has_period_4(case_study: mo.Instance) -> None:
    """The case study's warning: (q0 q2 q1 q0 q2 q1) is the period-4 run, which no recharge decoy matches."""
    plan = mo.solve(case_study, method="reference").plan
    assert plan is not None
    wrong = build_plan(case_study, Lasso([], ["q0", "q2", "q1", "q0", "q2", "q1"]), plan.xi, "recharge")
    cert = mo.certify(case_study, wrong)
    assert not cert.ok and "equal_period" in cert.failed_conditions


def test_bounds_change_the_answer_and_are_reported(case_study: mo.Instance) -> None:
    """With loops of at most 5 states the period-8 run needs 7 states: the best is rho = xi, J = 8."""
    r = mo.solve(case_study, method="reference", max_loop_steps=5, max_prefix_steps=2)
    assert r.bounds == {"max_prefix_steps": 2, "max_loop_steps": 5}
    assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period) == (8, 8)


def test_sequence_model_case_study_hand_checked(case_study: mo.Instance) -> None:
    """Under the sequence model the set-model optimum is not opaque; the optimum is J = P = 8.

    Hand proof: every cycle passes q0, so loops are words over A = q0 q1 (u, 2), B = q0 q2 q1 (g u, 4) and
    C = q0 q2 q3 (g, 6).  A run with a C has a π-gap >= 8.  A decoy contains C; a rho without C shows only
    "u" and "g u", so every C of the decoy is followed by A, and rho is the decoy with each CA replaced by
    B: its period is 4 smaller per CA, never equal.  So J >= 8; rho = xi = (q0 q2 q3 q0 q1) gives 8, and
    P >= J always.
    """
    seq = case_study.with_options(observation="sequence")
    r = mo.solve(seq, method="reference")
    assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period, r.plan.prefix_cost) == (8, 8, 0)
    assert isinstance(r.plan.observation, ObsWord)
    # the set-model answer fails the sequence model on the observation only
    set_plan = mo.solve(case_study, method="reference").plan
    cert = mo.certify(seq, set_plan)
    assert "same_observation" in cert.failed_conditions and "equal_period" not in cert.failed_conditions


def test_decoy_unreachable_is_infeasible(case_study: mo.Instance) -> None:
    d = case_study.to_dict()
    d["edges"] = [e for e in d["edges"] if e[:2] != ["q2", "q3"]]  # q3 (recharge) becomes unreachable
    inst = mo.Instance(**d)
    r = mo.solve(inst, method="reference")
    assert r.status is mo.Status.INFEASIBLE_WITHIN_BOUNDS and r.plan is None
    assert "φ ∧ GF π ∧ GF γ" in r.message and "max_loop_steps=8" in r.message
    assert r.J_star == 4  # the mission alone is still fine


def harmonic_impossible() -> mo.Instance:
    """a(pi) -> g(gam) -> b(pi) is the only way to gam: every pi-gap is shorter than the gam-gap, so k < 1."""
    return mo.Instance(
        states={"a": ["pi"], "g": ["gam"], "b": ["pi"]}, initial="a",
        edges=[("a", "g", 1), ("g", "b", 1), ("b", "a", 1), ("a", "b", 1)],
        formula="true", optimize="pi", observable=["pi"],
    )


def test_no_harmonic_decoy_is_infeasible() -> None:
    r = mo.solve(harmonic_impossible(), method="reference", max_loop_steps=9)
    assert r.status is mo.Status.INFEASIBLE_WITHIN_BOUNDS
    assert "k ≥ 1" in r.message


def test_unsatisfiable_mission_is_infeasible(case_study: mo.Instance) -> None:
    inst = case_study.with_options(formula="G !gather & GF gather")
    r = mo.solve(inst, method="reference")
    assert r.status is mo.Status.INFEASIBLE_WITHIN_BOUNDS
    assert r.message.startswith("no run satisfies φ ∧ GF π")


def test_time_limit_reports_unknown(case_study: mo.Instance) -> None:
    r = solve_reference(case_study, time_limit=1e-9)
    assert r.termination is mo.Termination.TIME_LIMIT
    assert r.status is mo.Status.UNKNOWN and r.plan is None and "time limit" in r.message


def test_time_limit_bound_is_valid(case_study: mo.Instance, monkeypatch: pytest.MonkeyPatch) -> None:
    """With a clock that ticks once per call, stop at every point of the search: a bound never exceeds 4."""
    import types

    from milp_opacity import limits

    seen = set()
    for limit in range(1, 40):
        clock = iter(range(10**6))
        monkeypatch.setattr(limits, "time", types.SimpleNamespace(monotonic=lambda c=clock: float(next(c))))
        r = solve_reference(case_study, time_limit=limit, max_loop_steps=8)
        if r.termination is mo.Termination.TIME_LIMIT:
            assert r.status is mo.Status.UNKNOWN and r.plan is None and r.bounds == {}  # nothing proven
            low = r.stats.get("lower_bound_within_bounds")
            assert r.bound is None and (low is None or low <= 4)  # no global bound from the reference alone
            seen.add("timeout" if low is None else "bound")
        else:
            assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.plan.J_rho == 4
            assert r.stats["lower_bound_within_bounds"] == 4
            seen.add("optimal")
    assert seen == {"bound", "optimal"}


def test_adaptive_bound_stopped_keeps_the_last_finished_level(case_study: mo.Instance,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Without max_loop_steps the bound is raised while time allows; a stop mid-level keeps the level before."""
    import types

    from milp_opacity import limits

    seen = set()
    for limit in (1, 10, 20, 30, 40, 50, 60):
        clock = iter(range(10**7))
        monkeypatch.setattr(limits, "time", types.SimpleNamespace(monotonic=lambda c=clock: float(next(c))))
        r = solve_reference(case_study, time_limit=limit)
        assert r.termination is mo.Termination.TIME_LIMIT  # the raising only ends at the time limit here
        if r.status is mo.Status.UNKNOWN:
            assert r.plan is None and r.bounds == {}
            seen.add("unknown")
        else:
            assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.plan.J_rho == 4
            assert r.bounds["max_loop_steps"] >= 8 and r.bound is None
            seen.add("bounded")
    assert seen == {"unknown", "bounded"}


@pytest.mark.parametrize("opts", [{"max_loop_steps": 0}, {"max_prefix_steps": -1}, {"max_loop_steps": 2.5},
                                  {"time_limit": 0}])
def test_bad_options(case_study: mo.Instance, opts: dict) -> None:
    with pytest.raises(mo.OptionError):
        mo.solve(case_study, method="reference", **opts)


def test_options_exposed_by_registry() -> None:
    opts = mo.method_options("reference")
    assert set(opts) == {"max_prefix_steps", "max_loop_steps", "time_limit", "max_runs", "verbose"}


def test_enumeration_is_canonical_and_complete(case_study: mo.Instance) -> None:
    """Every run once: canonical lassos only, no duplicates, and nothing missing versus a naive walk."""
    runs = list(enumerate_runs(case_study, 3, 6))
    assert len(runs) == len(set(runs))
    assert all(canonical(r) == r for r in runs)
    naive = set()
    edges = case_study.edges

    def walks(start: str, n: int) -> list[tuple[str, ...]]:
        out = [(start,)]
        for _ in range(n - 1):
            out = [w + (t,) for w in out for (s, t) in edges if s == w[-1]]
        return out

    for p in range(0, 4):
        prefixes = [()] if p == 0 else walks(case_study.initial, p)
        for pre in prefixes:
            starts = [case_study.initial] if not pre else [t for (s, t) in edges if s == pre[-1]]
            for s0 in starts:
                for n in range(1, 7):
                    for lp in walks(s0, n):
                        if (lp[-1], lp[0]) in edges:
                            naive.add(canonical(Lasso(pre, lp)))
    # a canonical form never needs more prefix or loop states than a representation of it
    assert naive == set(runs)


def test_verbose_logs_at_info(case_study: mo.Instance, capsys: pytest.CaptureFixture[str],
                              caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="milp_opacity"):
        solve_reference(case_study, verbose=True)
    assert any(r.name == "milp_opacity.reference" and r.levelno == logging.INFO for r in caplog.records)
    assert capsys.readouterr().out == ""  # logged, never printed


def detour_instance(observation: str = "set") -> mo.Instance:
    """The only decoy lives behind the observable state x, so rho must take the longer prefix through x.

    rho' = s0 (hub P)^ω (prefix cost 1) shows nothing; every decoy shows x.  rho = s0 x (hub P)^ω
    (prefix cost 2) shows x, like xi = s0 x (d0 d1)^ω: J = P = 2 for both, k = 1.  rho = xi itself
    would have prefix cost 4.
    """
    return mo.Instance(
        states={"s0": [], "x": ["x"], "hub": [], "P": ["p"], "d0": ["p", "g"], "d1": []}, initial="s0",
        edges=[("s0", "x", 1), ("s0", "hub", 1), ("x", "hub", 1), ("x", "d0", 3), ("hub", "P", 1),
               ("P", "hub", 1), ("d0", "d1", 1), ("d1", "d0", 1)],
        formula="true", optimize="p", observable=["x"], decoys=["g"], observation=observation,
    )


@pytest.mark.parametrize("model", ["set", "sequence"])
def test_prefix_observation_forces_a_detour(model: str) -> None:
    r = mo.solve(detour_instance(model), method="reference")
    assert r.status is mo.Status.OPTIMAL_WITHIN_BOUNDS and r.certificate.ok, r.message
    p = r.plan
    assert (p.J_rho, p.period, p.prefix_cost) == (2, 2, 2)
    assert p.rho.prefix[:2] == ("s0", "x") and "d0" not in p.rho.loop
    assert p.xi is not None and "d0" in p.xi.loop and p.k == 1
    assert r.J_star == 2  # unconstrained: s0 (hub P)^ω, no detour needed


@pytest.mark.parametrize("prefix", [0, 1, 2, 3])
def test_loops_are_enumerated_only_where_a_prefix_can_reach(prefix: int) -> None:
    """Loops start only at states q0 reaches in ≤ max_prefix_steps transitions (elsewhere no run within the bounds
    has them): the same runs, in the same order, as from the loops at every state."""
    from milp_opacity.engines import reference
    from milp_opacity.ts.families import family

    inst = family("gridmap_far", 10, 0)
    near = reference._within_steps(inst, prefix)
    assert inst.initial in near and len(near) < len(inst.states)
    every = reference.primitive_loops(inst, 6)
    assert reference.primitive_loops(inst, 6, starts=near) == {q: every[q] for q in inst.states if q in near}
    expected = [Lasso((), loop) for loop in every[inst.initial]] + [
        Lasso(pre, loop) for pre in reference.prefix_walks(inst, prefix) for s in inst.successors[pre[-1]]
        for loop in every[s] if loop[-1] != pre[-1]]
    assert list(enumerate_runs(inst, prefix, 6)) == expected
