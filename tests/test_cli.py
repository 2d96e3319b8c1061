"""The command line: real subprocesses for the user-facing paths, in-process fakes for the exit-code contract.

Exit codes: 0 success (certified plan or proven infeasibility; ``check``: the
plan certifies), 1 no plan / certification fails, 2 bad input or usage, 3
internal error.  Solving uses ``--method reference`` (exact, fast on the case
study), so these tests do not depend on the MILP.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import milp_opacity as mo
from milp_opacity.cli import main
from milp_opacity.product.product import build_product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers import registry
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Result, Status, Termination

ROOT = Path(__file__).resolve().parent.parent
CASE = str(ROOT / "models" / "case_study.yaml")
RHO = Lasso([], ["q0", "q2", "q1", "q0", "q1", "q0", "q1"])
XI = Lasso([], ["q0", "q2", "q3", "q0", "q1"])


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "milp_opacity.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def one_error_line(err: str) -> str:
    """The one error line; besides it stderr may only hold the progress line printed before solving."""
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if ln.startswith("milp-opacity: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    assert all(ln.startswith(("solving ", "progress: ")) for ln in lines[:-1]), err
    assert "Traceback" not in err
    return errors[0]


# ---------------------------------------------------------------------------
# real subprocesses


def test_solve_case_study_human_output() -> None:
    proc = cli("solve", CASE, "--method", "reference")
    assert proc.returncode == 4, proc.stderr  # the reference's answers hold within its loop bounds: exit 4
    out = proc.stdout
    assert "status: optimal within max_prefix_steps = 4, max_loop_steps = 8" in out
    assert "raise option max_prefix_steps / max_loop_steps" in out
    assert "J_rho(pi) = 4" in out and "period P = 8" in out
    assert "gamma = recharge" in out and "k = 1" in out
    assert "certificate: OK" in out
    assert "solving case_study with reference" in proc.stderr  # the progress line goes to stderr


def test_solve_json_out_then_check(tmp_path: Path) -> None:
    out_file = tmp_path / "result.json"
    proc = cli("solve", CASE, "--method", "reference", "--json", "--out", str(out_file))
    assert proc.returncode == 4, proc.stderr
    data = json.loads(proc.stdout)  # stdout is pure JSON
    assert data["status"] == "optimal_within_bounds" and data["scope"] == "bounded"
    assert data["objective"] == 4 and data["J_star"] == 4
    assert data["plan"]["period"] == 8 and data["plan"]["gamma"] == "recharge"
    assert data["certificate"]["ok"] is True
    assert json.loads(out_file.read_text()) == data
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]  # no temporary file left

    check = cli("check", CASE, str(out_file))
    assert check.returncode == 0, check.stderr
    assert "certificate: OK" in check.stdout

    # a tampered plan (period claimed 4, the true period is 8) fails: exit 1, the condition named
    data["plan"]["period"] = 4
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(data["plan"]))
    check = cli("check", CASE, str(bad), "--json")
    assert check.returncode == 1
    cert = json.loads(check.stdout)
    assert cert["ok"] is False and [f["condition"] for f in cert["failures"]] == ["claimed_values"]


def test_check_paper_plan_and_a_wrong_one(tmp_path: Path, case_study: mo.Instance) -> None:
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    build_plan(case_study, RHO, XI, "recharge").save(good)
    double = Lasso([], ["q0", "q2", "q1", "q0", "q2", "q1"])  # period 4, not 8: not a solution (docs/semantics.md, the case study)
    build_plan(case_study, double, XI, "recharge").save(bad)
    assert cli("check", CASE, str(good)).returncode == 0
    proc = cli("check", CASE, str(bad))
    assert proc.returncode == 1
    assert "certificate: FAILED" in proc.stdout and "[equal_period]" in proc.stdout


def test_info() -> None:
    proc = cli("info", CASE, "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert (info["states"], info["edges"], info["initial"]) == (4, 6, "q0")
    assert info["observable"] == ["gather", "upload"] and info["decoys"] == ["recharge"]
    assert [a["gamma"] for a in info["automata"]] == [None, "recharge"]
    inst = mo.load_instance(CASE)
    for entry in info["automata"]:
        assert entry["product"] == build_product(inst, entry["formula"]).sizes()
        assert entry["buchi"]["states"] >= 1
    assert "synthesizer" in info["automata"][1]  # sizes, or a clear "not available"
    human = cli("info", CASE)
    assert human.returncode == 0
    assert "4 states, 6 edges" in human.stdout and "product" in human.stdout
    assert "bipartite synthesizers" in human.stdout


def test_info_reports_the_sequence_coupling(tmp_path: Path) -> None:
    seq = tmp_path / "seq.yaml"
    seq.write_text(Path(CASE).read_text().replace("observation: set", "observation: sequence"))
    info = json.loads(cli("info", str(seq), "--json").stdout)
    c = info["sequence_coupling"]
    assert c["complete"] and c["decoy_product"]["states"] > 0 and c["observer"]["Y"] >= 1
    assert c["prefix_pairs"]["states"] >= c["observer"]["Y"]
    assert "sequence_coupling" not in json.loads(cli("info", CASE, "--json").stdout)  # set model: nothing of it
    human = cli("info", str(seq))
    assert "sequence coupling" in human.stdout and "prefix pairs" in human.stdout
    assert info["bigram_lift"] == {"states": 10, "edges": 16, "bigrams": 6}  # (state, letter before) pairs
    assert "bigram lift" in human.stdout and "10 states / 16 edges" in human.stdout


def test_methods() -> None:
    proc = cli("methods", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = {r["method"]: r for r in json.loads(proc.stdout)}
    assert set(rows) == set(registry.METHODS)
    assert rows[registry.DEFAULT_METHOD]["default"] is True
    assert rows["reference"]["available"] and "max_loop_steps" in rows["reference"]["options"]


def test_methods_human(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    assert f"{registry.DEFAULT_METHOD} (default)" in out
    assert "reference" in out and "--option max_prefix_steps=...  integer >= 0, default 4" in out


def test_console_script_installed() -> None:
    exe = shutil.which("milp-opacity", path=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    assert exe, "the milp-opacity console script is not installed (pip install -e .)"
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and mo.__version__ in proc.stdout


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["solve", CASE, "--method", "simplex"], "registered methods: milp, reference"),
        (["solve", CASE, "--method", "reference", "--option", "max_loop=3"], "its options are: max_prefix_steps"),
        (["solve", CASE, "--method", "reference", "--option", "nonsense"], "expected KEY=VALUE"),
        (["check", CASE, "no_such_plan.json"], "does not exist"),
    ],
)
def test_usage_errors_one_line(args: list[str], fragment: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 2
    assert fragment in one_error_line(capsys.readouterr().err)


def test_usage_error_subprocess() -> None:
    proc = cli("solve", CASE, "--method", "simplex")
    assert proc.returncode == 2
    assert "unknown method 'simplex'" in one_error_line(proc.stderr)


@pytest.mark.parametrize("args", [[], ["frobnicate"], ["solve"], ["solve", CASE, "--time-limit", "-1"],
                                  ["solve", CASE, "--time-limit", "soon"]])
def test_argparse_usage_errors(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err  # one line, as every other error
    assert err.startswith("milp-opacity: error: ") and "--help" in err and "Traceback" not in err


# ---------------------------------------------------------------------------
# in-process, with fake methods: the exit-code and --out contract, whatever the solver does

CALLS: list[dict[str, Any]] = []


def fake_solve(instance: mo.Instance, *, mode: str = "good", solver: str = "highs", time_limit: float | None = None,
               level: Any = None, verbose: bool = False) -> Result:
    """A stand-in solver whose behaviour the test chooses."""
    CALLS.append({"mode": mode, "solver": solver, "time_limit": time_limit, "level": level, "verbose": verbose})
    logging.getLogger("milp_opacity.fake").info("solver chatter")
    if mode == "good":
        return Result("fake", Status.OPTIMAL, Termination.COMPLETED, plan=build_plan(instance, RHO, XI, "recharge"),
                      objective=4)
    if mode == "uncertifiable":  # the plan is wrong: solve() must withhold it
        double = Lasso([], ["q0", "q2", "q1", "q0", "q2", "q1"])
        return Result("fake", Status.OPTIMAL, Termination.COMPLETED,
                      plan=build_plan(instance, double, XI, "recharge"), objective=4)
    if mode == "infeasible":
        return Result("fake", Status.INFEASIBLE, Termination.COMPLETED, message="no opaque run")
    if mode == "bounded":  # a proof inside a period bound only: the status must say so, and exit 4
        return Result("fake", Status.OPTIMAL, Termination.COMPLETED, plan=build_plan(instance, RHO, XI, "recharge"),
                      objective=4, bounds={"max_period": 8})
    if mode == "bounded_infeasible":
        return Result("fake", Status.INFEASIBLE, Termination.COMPLETED, bounds={"max_period": 8})
    if mode == "feasible":
        return Result("fake", Status.FEASIBLE, Termination.TIME_LIMIT, plan=build_plan(instance, RHO, XI, "recharge"),
                      objective=4)
    if mode == "unknown":
        return Result("fake", Status.UNKNOWN, Termination.TIME_LIMIT, message="time limit")
    if mode == "unavailable":
        raise mo.SolverNotAvailableError(f"MILP backend {solver!r} is not installed; available: highs")
    raise RuntimeError("boom")


def fake_plain(instance: mo.Instance, *, depth: int = 3) -> Result:
    """A stand-in method without solver/time-limit options."""
    CALLS.append({"depth": depth})
    return Result("plain", Status.INFEASIBLE, Termination.COMPLETED)


@pytest.fixture
def fakes(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    monkeypatch.setitem(registry.METHODS, "fake", f"{__name__}:fake_solve")
    monkeypatch.setitem(registry.METHODS, "plain", f"{__name__}:fake_plain")
    CALLS.clear()
    return CALLS


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = main(list(args))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return rc, cap.out, cap.err


@pytest.mark.parametrize(("mode", "code", "written"),
                         [("good", 0, True), ("infeasible", 0, True), ("bounded", 4, True),
                          ("bounded_infeasible", 4, True), ("feasible", 5, True), ("uncertifiable", 1, False),
                          ("unknown", 1, False), ("unavailable", 2, False), ("crash", 3, False)])
def test_exit_codes_and_out(fakes: list[dict[str, Any]], capsys: pytest.CaptureFixture[str], tmp_path: Path,
                            mode: str, code: int, written: bool) -> None:
    out_file = tmp_path / "plan.json"
    rc, out, err = run(capsys, "solve", CASE, "--method", "fake", "--option", f"mode={mode}", "--out", str(out_file))
    assert rc == code, err
    assert out_file.exists() == written
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    if mode == "uncertifiable":
        assert "FAILED certification" in out + err
    if mode == "unavailable":
        assert "not installed" in one_error_line(err)
    if mode == "crash":
        assert "internal error" in err and "RuntimeError: boom" in err
    if written:
        expected = {"good": "optimal", "infeasible": "infeasible", "bounded": "optimal_within_bounds",
                    "bounded_infeasible": "infeasible_within_bounds", "feasible": "feasible"}[mode]
        assert json.loads(out_file.read_text())["status"] == expected


def test_crash_traceback_only_with_verbose(fakes: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["solve", CASE, "--method", "fake", "-o", "mode=crash", "--verbose"])
    assert rc == 3 and "Traceback" in capsys.readouterr().err


def test_solver_and_time_limit_are_mapped(fakes: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "solve", CASE, "-m", "fake", "--solver", "cbc", "--time-limit", "2.5")
    assert rc == 0
    assert fakes[-1]["solver"] == "cbc"
    assert 2.0 < fakes[-1]["time_limit"] <= 2.5  # what is left of the command's limit: loading counts against it
    assert "solving case_study with fake (cbc)" in err
    rc, out, err = run(capsys, "solve", CASE, "-m", "plain", "--solver", "cbc", "--time-limit", "2")
    assert rc == 0 and fakes[-1] == {"depth": 3}
    assert "has no 'solver' option; --solver ignored" in err and "--time-limit ignored" in err


def test_option_values_are_typed(fakes: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]) -> None:
    for raw, value in [("7", 7), ("0.5", 0.5), ("true", True), ("cbc", "cbc"), ("[1, 2]", [1, 2])]:
        assert run(capsys, "solve", CASE, "-m", "fake", "-o", f"level={raw}")[0] == 0
        assert fakes[-1]["level"] == value
    rc, _, err = run(capsys, "solve", CASE, "-m", "fake", "--solver", "cbc", "-o", "solver=glpk")
    assert rc == 2 and "give it once" in one_error_line(err)


def test_verbose_levels_reach_the_method_and_json_stays_clean(fakes: list[dict[str, Any]],
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "solve", CASE, "-m", "fake", "--json", "-v")
    assert rc == 0 and fakes[-1]["verbose"] is False  # -v: the engine's log, not the raw solver log
    assert json.loads(out)["status"] == "optimal"
    assert "milp_opacity.fake: solver chatter" in err  # logged, to stderr
    rc, out, err = run(capsys, "solve", CASE, "-m", "fake", "--json", "-vv")
    assert rc == 0 and fakes[-1]["verbose"] is True
    rc, out, err = run(capsys, "solve", CASE, "-m", "fake", "--json")
    assert rc == 0 and "solver chatter" not in err  # default: warnings only


@pytest.mark.parametrize("where", ["missing_dir", "is_dir", "input"])
def test_bad_out_path_fails_before_solving(fakes: list[dict[str, Any]], capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path, where: str) -> None:
    inst = tmp_path / "cs.yaml"
    shutil.copy(CASE, inst)
    target = {"missing_dir": tmp_path / "nope" / "plan.json", "is_dir": tmp_path, "input": inst}[where]
    rc, _, err = run(capsys, "solve", str(inst), "-m", "fake", "--out", str(target))
    assert rc == 2 and "--out" in one_error_line(err)
    assert fakes == []  # nothing was solved
    assert inst.read_text() == Path(CASE).read_text()


def test_check_bad_plan_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    (tmp_path / "notjson.json").write_text("{rho: ")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "noplan.json").write_text(json.dumps({"method": "x", "status": "infeasible", "plan": None}))
    (tmp_path / "norho.json").write_text(json.dumps({"xi": None}))
    cases = {"notjson.json": "not valid JSON", "list.json": "a plan is a JSON object", "noplan.json": "holds no plan",
             "norho.json": "no 'rho'", "missing.json": "does not exist", ".": "is a directory"}
    for name, fragment in cases.items():
        rc, _, err = run(capsys, "check", CASE, str(tmp_path / name))
        assert rc == 2, name
        assert fragment in one_error_line(err), name


def test_check_run_only(capsys: pytest.CaptureFixture[str], tmp_path: Path, case_study: mo.Instance) -> None:
    plan = tmp_path / "unconstrained.json"
    build_plan(case_study, Lasso([], ["q0", "q2", "q1"])).save(plan)
    rc, out, _ = run(capsys, "check", CASE, str(plan))
    assert rc == 1 and "[xi_is_run]" in out
    rc, out, _ = run(capsys, "check", CASE, str(plan), "--run-only")
    assert rc == 0 and "certificate: OK" in out


def test_result_carries_instance_and_check_names_another_instance(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "result.json"
    assert main(["solve", CASE, "--method", "reference", "-q", "--out", str(out_file)]) == 4  # a bounded answer
    data = json.loads(out_file.read_text())
    inst = mo.load_instance(CASE)
    assert data["instance"] == "case_study" and data["version"] == mo.__version__
    assert data["instance_hash"] == inst.content_hash() and len(data["instance_hash"]) == 64
    assert Result.load(out_file).instance_hash == inst.content_hash()
    capsys.readouterr()
    assert main(["check", CASE, str(out_file)]) == 0
    assert "another instance" not in capsys.readouterr().err
    # the same TS with one more edge: another problem, another hash; check says so in one line
    other = inst.with_options(edges=inst.to_dict()["edges"] + [["q1", "q2", 5]], name="case_study_plus")
    other_file = tmp_path / "other.yaml"
    mo.save_instance(other, other_file)
    assert main(["check", str(other_file), str(out_file)]) == 0  # the plan still certifies there
    err = capsys.readouterr().err
    notes = [ln for ln in err.splitlines() if "this result is for another instance" in ln]
    assert len(notes) == 1 and "'case_study'" in notes[0] and other.content_hash()[:12] in notes[0]


def test_content_hash_ignores_name_and_order(case_study: mo.Instance) -> None:
    d = case_study.to_dict()
    shuffled = dict(d, name="renamed", edges=list(reversed(d["edges"])),
                    states=dict(reversed(list(d["states"].items()))))
    assert mo.Instance(**shuffled).content_hash() == case_study.content_hash()
    assert case_study.with_options(optimize="gather", decoys=["recharge"]).content_hash() != case_study.content_hash()
    assert case_study.with_options(observation="sequence").content_hash() != case_study.content_hash()
