"""Progress events say only what exists: "best" is a certified plan of the problem solved, fields belong to a phase."""

from __future__ import annotations

import io

import pytest

import milp_opacity as mo
from milp_opacity import progress
from milp_opacity.logsetup import ProgressLine
from tests.conftest import MODELS
from tests.test_sequence_milp import prefix_order_instance, rotation_instance


def _sequence_case_study() -> mo.Instance:
    return mo.load_instance(MODELS / "case_study.yaml").with_options(observation="sequence")


def _set_case_study() -> mo.Instance:
    return mo.load_instance(MODELS / "case_study.yaml")


@pytest.mark.parametrize(("make", "options"), [
    (_sequence_case_study, {}),
    pytest.param(_sequence_case_study, {"set_relaxation": False, "reference_seed": False},  # the lazy engine's
                 marks=pytest.mark.slow),  # incumbents (about 2 s)
    (_set_case_study, {}),
    (_set_case_study, {"formulation": "lazy"}),
    (rotation_instance, {}),  # the relaxation's own optimum is the answer
    (prefix_order_instance, {}),
], ids=["sequence", "sequence-lazy", "set", "set-lazy", "rotation", "prefix_order"])
def test_best_is_only_ever_a_plan_the_result_can_return(make, options) -> None:
    """Every ``best`` is the J of a certified plan so far: non-increasing, never below the final optimum,
    and the last one is the plan returned (the set relaxation's plans, lighter under the sequence intruder,
    must not show)."""
    inst = make()
    events: list[progress.Progress] = []
    with progress.listen(events.append):
        r = mo.solve(inst, "milp", price_of_opacity=False, **options)
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_WITHIN_BOUNDS) and r.plan is not None
    bests = [e.best for e in events if e.best is not None]
    assert bests, [e.line() for e in events]
    assert bests == sorted(bests, reverse=True), [e.line() for e in events]
    assert min(bests) == r.plan.J_rho, [e.line() for e in events]
    assert all(e.bound is None or e.bound <= r.plan.J_rho for e in events if "level" not in e.detail)


def test_the_case_study_relaxation_shows_its_bound_not_its_plan() -> None:
    """Under the sequence intruder the set model's plan has J = 4 and the answer is J = 8: 4 is a bound."""
    events: list[progress.Progress] = []
    with progress.listen(events.append):
        r = mo.solve(_sequence_case_study(), "milp", price_of_opacity=False)
    assert r.objective == 8
    relaxed = [e for e in events if e.phase == "set relaxation"]
    assert relaxed and any(e.bound == 4 for e in relaxed)
    assert all(e.best in (None, 8) for e in events)


def test_relaxation_drops_best_and_keeps_bound() -> None:
    events: list[progress.Progress] = []
    with progress.listen(events.append):
        with progress.relaxation("set relaxation"):
            progress.report("stations", best=2, bound=1, level=4, period=6)
        progress.report("milp", best=5, bound=3)
    assert [(e.phase, e.best, e.bound) for e in events] == [("set relaxation", None, 1), ("milp", 5, 3)]
    assert events[0].detail == {"level": 4}


def test_the_line_starts_afresh_when_the_phase_changes() -> None:
    out = io.StringIO()
    line = ProgressLine(out, every=3600, bar=False)
    line(progress.Progress("set relaxation", None, 2, {"level": 14, "J": 2}, 0.1))
    line(progress.Progress("milp", 4, None, {"cuts": 3}, 0.2))
    line.close()
    assert out.getvalue().splitlines() == [
        "progress: set relaxation | level P≤14 | best J – | bound 2 | J 2 | 0.1 s",
        "progress: milp | best J 4 | bound – | cuts 3 | 0.2 s"]


def test_a_phase_change_alone_is_a_new_line_off_a_terminal() -> None:
    out = io.StringIO()
    line = ProgressLine(out, every=3600, bar=False)
    line(progress.Progress("a", None, None, {}, 0.1))
    line(progress.Progress("b", None, None, {}, 0.2))
    assert len(out.getvalue().splitlines()) == 2


def test_a_terminal_gets_a_tqdm_bar() -> None:
    pytest.importorskip("tqdm")
    out = io.StringIO()
    line = ProgressLine(out, bar=True)
    line(progress.Progress("milp", None, 4, {"level": 8}, 0.1))
    line(progress.Progress("milp", 9, None, {"level": 16}, 0.2))
    line.close()
    text = out.getvalue()
    assert "\r" in text and text.endswith("\n")
    last = text.rstrip("\n").split("\r")[-1]
    assert last.startswith("progress: milp | level P≤16 | best J 9 | bound 4 | ")


def test_no_events_no_bar() -> None:
    out = io.StringIO()
    ProgressLine(out, bar=True).close()
    assert out.getvalue() == ""


def test_show_gives_the_display_to_any_caller() -> None:
    out = io.StringIO()
    with progress.show(out):
        mo.solve(_set_case_study(), "milp", price_of_opacity=False)
    lines = out.getvalue().splitlines()
    assert lines and all(x.startswith("progress: stations | ") for x in lines), lines
    assert "best J 4" in lines[-1]


def test_quiet_reports_nothing_even_from_a_relaxation_inside() -> None:
    events: list[progress.Progress] = []
    with progress.listen(events.append):
        with progress.quiet():
            progress.report("milp", iteration=2)
            with progress.relaxation("set relaxation"):
                progress.report("stations", bound=1)
        progress.report("milp", iteration=7)
    assert [(e.phase, e.detail) for e in events] == [("milp", {"iteration": 7})]


@pytest.mark.slow  # about 2 s
def test_the_engines_iterations_count_up_without_a_sub_problems() -> None:
    """The decoy oracle's own MILP loop is a sub-problem: its iteration counts must not show as the engine's."""
    events: list[progress.Progress] = []
    with progress.listen(events.append):
        mo.solve(_sequence_case_study(), "milp", price_of_opacity=False, set_relaxation=False, reference_seed=False)
    its = [e.detail["iteration"] for e in events if "iteration" in e.detail]
    assert its and its == sorted(its), its
