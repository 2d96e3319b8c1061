"""The exact unconstrained surveillance planner (docs/semantics.md, "Unconstrained baseline")."""

from __future__ import annotations

import milp_opacity as mo
from milp_opacity.runs.lasso import Lasso


def test_case_study_j_star(case_study: mo.Instance) -> None:
    r = mo.solve(case_study, method="unconstrained")
    assert r.status is mo.Status.OPTIMAL and r.bounds == {} and r.proven_global
    assert r.objective == 4 and r.J_star == 4
    assert r.certificate is not None and r.certificate.ok and not r.certificate.opacity_checked
    p = r.plan
    assert p is not None and not p.opaque
    assert p.rho == Lasso([], ["q0", "q2", "q1"])  # the case study's loop, entered at q0: no prefix
    assert (p.J_rho, p.period, p.prefix_cost) == (4, 4, 0)


def test_unsatisfiable_mission(case_study: mo.Instance) -> None:
    r = mo.solve(case_study.with_options(formula="G !gather & GF gather"), method="unconstrained")
    assert r.status is mo.Status.INFEASIBLE and r.plan is None and r.objective is None
    assert "no run satisfies" in r.message


def test_pi_unreachable() -> None:
    inst = mo.Instance(states={"a": [], "b": ["p"]}, initial="a", edges=[("a", "a", 1), ("b", "a", 1)],
                       formula="true", optimize="p", observable=[], propositions=["p", "g"])
    r = mo.solve(inst, method="unconstrained")
    assert r.status is mo.Status.INFEASIBLE


def star(extra: str = "true") -> mo.Instance:
    """Hub c, leaves A (pi, a) at 1 and B (pi, b) at 2: GF a & GF b forces c A c B: both gaps are 3."""
    return mo.Instance(
        states={"c": [], "A": ["pi", "a"], "B": ["pi", "b"], "D": ["g"]}, initial="c",
        edges=[("c", "A", 1), ("A", "c", 1), ("c", "B", 2), ("B", "c", 2), ("c", "D", 5), ("D", "c", 5)],
        formula=f"GF a & GF b & ({extra})", optimize="pi", observable=["a", "b"],
    )


def test_star_needs_a_repeated_hub() -> None:
    """The optimal loop revisits the unlabelled hub: J* is a max over gaps, not a simple cycle weight."""
    r = mo.solve(star(), method="unconstrained")
    assert r.status is mo.Status.OPTIMAL and r.certificate.ok
    assert r.objective == 3
    assert sorted(r.plan.rho.loop) == ["A", "B", "c", "c"]


def test_acceptance_can_cost_a_detour() -> None:
    """G F g forces the 10-long detour to D: the gap through D is 1 + 5 + 5 + 1 = 12 at best."""
    r = mo.solve(star("GF g"), method="unconstrained")
    assert r.status is mo.Status.OPTIMAL and r.certificate.ok
    assert r.objective == 12


def test_prefix_part_of_the_mission() -> None:
    """'F g' only costs a prefix: the loop stays c A c B with J* = 3, and the prefix visits D first."""
    r = mo.solve(star("F g"), method="unconstrained")
    assert r.status is mo.Status.OPTIMAL and r.certificate.ok
    assert r.objective == 3
    assert "D" in r.plan.rho.prefix


def test_verbose(case_study: mo.Instance, capsys, caplog) -> None:
    import logging

    from milp_opacity.engines.unconstrained import solve_unconstrained

    with caplog.at_level(logging.INFO, logger="milp_opacity"):
        solve_unconstrained(case_study, verbose=True)
    assert any("J* = 4" in r.getMessage() and r.name == "milp_opacity.unconstrained" for r in caplog.records)
    assert capsys.readouterr().out == ""  # logged, never printed
