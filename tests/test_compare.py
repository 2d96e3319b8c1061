"""``milp-opacity compare``: every file × method × backend × formulation, a table and a CSV.

Run with the real HiGHS, CBC and GLPK (CI installs all three).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

import milp_opacity as mo
from milp_opacity import compare as cmp
from milp_opacity.cli import main
from milp_opacity.solvers import backends
from tests.conftest import MODELS

CASE = str(MODELS / "case_study.yaml")
ALL = [s for s in ("highs", "cbc", "glpk") if backends.backend_available(s)]


def test_compare_backends_and_formulations(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if len(ALL) < 3:
        pytest.skip("CBC or GLPK is not installed (.ci/run installs coinor-cbc and glpk-utils)")
    out = tmp_path / "cmp.csv"
    rc = main(["compare", CASE, "--solvers", "highs,cbc,glpk", "--methods", "milp,unconstrained",
               "--formulations", "lazy,monolithic", "--time-limit", "60", "--csv", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    combos = {(r["method"], r["solver"], r["formulation"]) for r in rows}
    assert combos == {("milp", s, f) for s in ALL for f in ("lazy", "monolithic")} | {("unconstrained", "", "")}
    for r in rows:
        assert r["status"] == "optimal" and r["objective"] == "4" and r["certified"] == "True"
        if r["method"] == "milp":
            assert int(r["binary_vars"]) > 0 and int(r["constraints"]) > 0 and r["gap"] == "0.0"
    monolithic = {r["constraints"] for r in rows if r["formulation"] == "monolithic"}
    lazy = {r["constraints"] for r in rows if r["formulation"] == "lazy"}
    assert len(monolithic) == len(lazy) == 1 and monolithic != lazy  # the same model whatever the backend
    table = text.splitlines()
    assert table[0].split()[:9] == ["instance", "method", "solver", "formulation", "status", "termination", "J", "P",
                                    "prefix"]
    assert "milp [s]" in table[0]
    for r in rows:
        if r["method"] == "milp":
            assert r["period"] == "8" and r["prefix_cost"] == "0" and float(r["milp_time"]) > 0
    assert sum(ln.startswith("case_study") for ln in table) == len(rows)
    assert f"{len(rows)} rows written to {out}" in text


def test_absent_solver_is_named_and_left_out(monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    real = backends.backend_available
    monkeypatch.setattr(backends, "backend_available", lambda n: n != "glpk" and real(n))
    assert main(["compare", CASE, "--solvers", "highs,glpk"]) == 0
    cap = capsys.readouterr()
    assert "solver 'glpk' is not available on this machine (apt-get install glpk-utils" in cap.err
    assert " glpk " not in cap.out and " highs " in cap.out
    assert main(["compare", CASE, "--solvers", "glpk"]) == 2
    assert "none of the solvers glpk is available" in capsys.readouterr().err
    assert main(["compare", CASE, "--solvers", "gurobo"]) == 2
    assert "unknown solver 'gurobo'" in capsys.readouterr().err


def test_errors_and_disagreements_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         case_study: mo.Instance) -> None:
    seq = tmp_path / "seq.yaml"
    mo.save_instance(case_study.with_options(observation="sequence"), seq)
    # the monolithic formulation encodes the set model only: an error row
    assert main(["compare", str(seq), "--formulations", "monolithic"]) == 1
    assert "error" in capsys.readouterr().out
    row = cmp.run_one(case_study, CASE, "milp", {"solver": "highs"})
    other = cmp.CompareRow(**{**row.__dict__, "solver": "cbc", "objective": 5})
    notes = cmp.disagreements([row, other])
    assert len(notes) == 1 and "proven optima differ in J" in notes[0] and "milp/cbc J=5" in notes[0]
    assert cmp.disagreements([row, cmp.CompareRow(**{**row.__dict__, "solver": "cbc"})]) == []
    notes = cmp.disagreements([row, cmp.CompareRow(**{**row.__dict__, "solver": "cbc", "period": 9})])
    assert len(notes) == 1 and "differ in the period P" in notes[0] and "milp/cbc P=9" in notes[0]
    notes = cmp.disagreements([row, cmp.CompareRow(**{**row.__dict__, "solver": "cbc", "prefix_cost": 3})])
    assert len(notes) == 1 and "different prefix costs" in notes[0] and "cbc prefix=3" in notes[0]
    # another method may break the third tie differently (documented): only backends of one engine must agree
    assert cmp.disagreements([row, cmp.CompareRow(**{**row.__dict__, "method": "reference", "solver": "",
                                                      "prefix_cost": 3})]) == []


def test_a_failed_backend_is_a_failure_not_an_optimal_row(monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """A backend that fails every solve (a crash, Gurobi's size-limited licence) used to give a fast ``optimal``
    row (the station search's plan stood, its MILP had failed): now status feasible, termination error, exit 1."""
    def broken(*args: object, **kw: object) -> backends.SolveOutcome:
        return backends.SolveOutcome("error", None, None, None, "Model too large for size-limited license")

    monkeypatch.setattr(backends, "run_solver", broken)
    rc = main(["compare", str(MODELS / "grid_n5_s0.yaml")])
    out = capsys.readouterr().out
    assert rc == 1, out
    row = out.splitlines()[2].split()
    assert row[4] == "feasible" and row[5] == "error"
    assert "FAILED:" in out and "size-limited license" in out and "1 failed run(s)" in out


def test_threads_reach_the_backend(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    seen: list[object] = []
    real = backends.make_solver

    def spy(name: str, **kw: object) -> object:
        seen.append(kw["threads"])
        return real(name, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(backends, "make_solver", spy)
    monkeypatch.setattr("milp_opacity.engines.milp.make_solver", spy)
    assert main(["compare", CASE, "--threads", "1", "--formulations", "lazy"]) == 0
    assert seen and set(seen) == {1}
    with pytest.raises(SystemExit) as stop:  # argparse: usage error
        main(["compare", CASE, "--threads", "0"])
    assert stop.value.code == 2
    assert "--threads must be a whole number from 1 to 64" in capsys.readouterr().err
