"""Running out of a budget, an iteration cap or time is never ``infeasible`` (once a wrong answer).

Before the fix, ``decode_budget`` exhaustion cut supports without proof and an
empty master was then reported as ``infeasible`` (exit 0) on instances whose
optimum is known.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import milp_opacity as mo
from milp_opacity.cli import main

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "models" / "case_study.yaml"
NOT_PROVEN = (mo.Status.UNKNOWN, mo.Status.FEASIBLE)


def assert_not_a_proof(res: mo.Result) -> None:
    assert not res.status.is_infeasible and not res.status.is_optimal, (res.status, res.message)
    assert res.status in NOT_PROVEN
    assert res.termination != mo.Termination.COMPLETED
    if res.status == mo.Status.UNKNOWN:
        assert res.plan is None and res.bounds == {}, res.bounds
    else:
        assert res.certificate is not None and res.certificate.ok


@pytest.mark.parametrize("budget", [1, 2])
def test_decode_budget_exhaustion_is_not_infeasible(budget: int) -> None:
    """The lazy formulation cut supports unproven when the circuit search ran out (the bug's path)."""
    res = mo.solve(mo.load_instance(CASE), "milp", decode_budget=budget, formulation="lazy")
    assert_not_a_proof(res)
    assert "decode_budget" in res.message


@pytest.mark.parametrize("formulation", ["stations", "decomposed", "monolithic"])
def test_decode_budget_never_gives_infeasible(formulation: str) -> None:
    res = mo.solve(mo.load_instance(CASE), "milp", decode_budget=1, formulation=formulation)
    assert not res.status.is_infeasible, (res.status, res.message)
    if res.plan is not None:
        assert res.certificate.ok


def test_decode_budget_exhaustion_cli_exit_code(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["solve", str(CASE), "--option", "decode_budget=1", "--option", "formulation=lazy", "-q"])
    out = capsys.readouterr()
    assert rc not in (0, 4) and "infeasible" not in out.out


@pytest.mark.slow
@pytest.mark.parametrize("budget", [10])  # 5 too before (41 s; CI's 20 minutes)
def test_decode_budget_road_n5(budget: int) -> None:
    """The issue's reproduction: any decode_budget <= 10 on road_n5_s0 gave ``infeasible``."""
    res = mo.solve(mo.load_instance(ROOT / "models" / "road_n5_s0.yaml"), "milp", decode_budget=budget,
                   formulation="lazy")
    assert_not_a_proof(res)


def test_enumeration_cycle_budget_is_not_infeasible() -> None:
    res = mo.solve(mo.load_instance(CASE), "enumeration", max_cycles=1)
    assert_not_a_proof(res)
    assert res.termination == mo.Termination.BUDGET_LIMIT


def test_reference_time_limit_is_not_infeasible() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n12_s0.yaml")
    res = mo.solve(inst, "reference", time_limit=0.01, max_loop_steps=12, max_prefix_steps=6)
    assert_not_a_proof(res)
    assert res.termination == mo.Termination.TIME_LIMIT
