"""``write_model``: the exported model's optimum is the answer, for HiGHS, CBC and GLPK alike.

Each bundled model with an expected optimum is solved by the default engine (station MILP at the
proven level) and by the lazy formulation (its final master with every cut); the file written is read
back by each solver's own reader (highspy; the ``cbc`` and ``glpsol`` binaries) and must have the
optimum the package reports, and the header must say how the objective maps to the answer.
"""

from __future__ import annotations

import glob
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import milp_opacity as mo

MODELS = [p for p in sorted(glob.glob("models/*.yaml")) if mo.load_instance(p)._cache.get("expected")]


def _highs(path: Path) -> float:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    assert h.readModel(str(path)) == highspy.HighsStatus.kOk
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return h.getInfo().objective_function_value


def _cbc(path: Path) -> float:
    out = subprocess.run(["cbc", str(path), "solve", "quit"], capture_output=True, text=True, timeout=120).stdout
    m = re.search(r"Objective value:\s*([-\d.eE+]+)", out)
    assert m and "Optimal" in out, out[-500:]
    return float(m.group(1))


def _glpk(path: Path, tmp: Path) -> float:
    fmt = "--freemps" if path.suffix == ".mps" else "--lp"
    report = tmp / "glpk.txt"
    subprocess.run(["glpsol", fmt, str(path), "-o", str(report)], capture_output=True, text=True, timeout=120,
                   check=True)
    text = report.read_text()
    assert "INTEGER OPTIMAL" in text or "OPTIMAL" in text, text[:500]
    m = re.search(r"Objective:\s+\S+\s*=\s*([-\d.eE+]+)", text)
    assert m, text[:500]
    return float(m.group(1))


@pytest.mark.solvers
@pytest.mark.parametrize("suffix", [".lp", ".mps"])
@pytest.mark.parametrize("path", MODELS[:4])
def test_station_model_export_has_the_answer_as_optimum(path: str, suffix: str, tmp_path: Path) -> None:
    if not (shutil.which("cbc") and shutil.which("glpsol")):
        pytest.skip("cbc and glpsol are installed by .ci/run (Debian coinor-cbc, glpk-utils)")
    inst = mo.load_instance(path)
    out = tmp_path / f"model{suffix}"
    r = mo.solve(inst, write_model=str(out))
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and out.exists()  # _JP: prefix not proven
    head = " ".join(line.lstrip("\\* ") for line in out.read_text().splitlines()[:6])
    assert "proven level" in head
    expected = r.stats["milp"]["exported_objective"]
    k = int(re.search(r"objective = (\d+)\*J", head).group(1))
    assert int(expected) // k == r.objective  # the header's mapping gives J_rho back
    for value in (_highs(out), _cbc(out), _glpk(out, tmp_path)):
        assert value == pytest.approx(expected)


@pytest.mark.solvers
def test_lazy_master_export_has_the_answer_as_optimum(tmp_path: Path) -> None:
    if not (shutil.which("cbc") and shutil.which("glpsol")):
        pytest.skip("cbc and glpsol are installed by .ci/run (Debian coinor-cbc, glpk-utils)")
    inst = mo.load_instance("models/case_study.yaml")
    out = tmp_path / "master.lp"
    r = mo.solve(inst, formulation="lazy", write_model=str(out))
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and out.exists()  # _JP: prefix not proven
    text = " ".join(line.lstrip("\\* ") for line in out.read_text().splitlines()[:6])
    k_j, k_p = (int(x) for x in re.search(r"objective = (\d+)\*J_rho \+ (\d+)\*P", text).groups())
    for value in (_highs(out), _cbc(out), _glpk(out, tmp_path)):
        j, rest = divmod(round(value), k_j)
        assert (j, rest // k_p) == (r.plan.J_rho, r.plan.period)


def _scip(path: Path) -> float | None:
    try:
        import pyscipopt
    except ImportError:
        return None
    m = pyscipopt.Model()
    m.hideOutput()
    m.readProblem(str(path))
    m.optimize()
    assert m.getStatus() == "optimal"
    return m.getObjVal()


@pytest.mark.solvers
@pytest.mark.parametrize("suffix", [".lp", ".mps"])
@pytest.mark.parametrize("path", ["models/case_study.yaml", "models/case_study_x3_chain.yaml", "models/gridmap_far_n10_s0.yaml"])
def test_synthesizer_decision_model_export_gives_the_period(path: str, suffix: str, tmp_path: Path) -> None:
    """formulation='synthesizer': the file is the level model that decided (J, P), with P and E free and the
    formulation's constraint families; read alone by HiGHS, CBC, GLPK and SCIP its optimum is the plan's P."""
    if not (shutil.which("cbc") and shutil.which("glpsol")):
        pytest.skip("cbc and glpsol are installed by .ci/run (Debian coinor-cbc, glpk-utils)")
    inst = mo.load_instance(path)
    out = tmp_path / f"decision{suffix}"
    r = mo.solve(inst, formulation="synthesizer", write_model=str(out))
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and out.exists()
    text = out.read_text()
    head = " ".join(line.lstrip("\\* ") for line in text.splitlines()[:8])
    assert "synthesizer decision model" in head and "objective = P" in head
    assert r.stats["milp"]["decision_model"] == [r.plan.J_rho, r.plan.period]
    if suffix == ".lp":  # Pyomo's symbolic labels: the families read like the formulation
        for family in ("flow_rho", "flow_xi", "equal_period", "observation_coupling", "visit_pi", "visit_gamma"):
            assert family in text, family
    values = [_highs(out), _cbc(out), _glpk(out, tmp_path), _scip(out)]
    for value in values:
        assert value is None or value == pytest.approx(r.plan.period)


def test_bad_model_path_is_refused_before_solving(tmp_path: Path) -> None:
    inst = mo.load_instance("models/case_study.yaml")
    for bad in (tmp_path / "missing" / "m.lp", tmp_path, tmp_path / "m.txt"):
        with pytest.raises(mo.OptionError):
            mo.solve(inst, write_model=str(bad))
