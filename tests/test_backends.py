"""Every termination of every backend, and one SIGINT path (solver edge cases)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pyomo.environ as pyo
import pytest
from pyomo.opt import TerminationCondition as TC

import milp_opacity as mo
from milp_opacity import limits
from milp_opacity.solvers import backends
from milp_opacity.solvers.backends import _outcome, _solution_ok, backend_available, run_solver

ROOT = Path(__file__).resolve().parent.parent
ROAD64 = str(ROOT / "models" / "road_n64_s0.yaml")


def _model(x_value: float | None = None) -> pyo.ConcreteModel:
    m = pyo.ConcreteModel()
    m.x = pyo.Var(domain=pyo.Binary)
    m.y = pyo.Var(bounds=(0, 4))
    m.c = pyo.Constraint(expr=m.y <= 3 * m.x)
    m.o = pyo.Objective(expr=m.y - m.x)
    if x_value is not None:
        m.x.set_value(x_value, skip_validation=True)
        m.y.set_value(1.0)
    return m


def _fake(tc: Any) -> Any:
    return SimpleNamespace(solver=SimpleNamespace(termination_condition=tc, message=None), solution=[],
                           problem=SimpleNamespace(lower_bound=None, upper_bound=None))


EXPECTED = {TC.optimal: "error", TC.globallyOptimal: "error", TC.infeasible: "infeasible",
            TC.infeasibleOrUnbounded: "infeasible", TC.maxTimeLimit: "time_limit", TC.maxIterations: "time_limit",
            TC.maxEvaluations: "time_limit", TC.resourceInterrupt: "time_limit", TC.userInterrupt: "time_limit"}


@pytest.mark.parametrize("tc", list(TC), ids=str)
def test_every_termination_without_a_solution_maps_to_a_status(tc: Any) -> None:
    """No solution loaded: never "optimal" or "feasible" (the decoders would read garbage)."""
    out = _outcome(_fake(tc), None, "cbc", _model(), left=None, elapsed=0.0)
    assert out.status == EXPECTED.get(tc, "error") and out.objective is None
    late = _outcome(_fake(tc), None, "glpk", _model(), left=1.0, elapsed=1.0)
    assert late.status in ("infeasible", "time_limit")  # at the limit, a generic failure is the time limit


def test_fractional_or_infeasible_incumbents_are_not_solutions() -> None:
    """CBC's "aborted status, but containing a solution" loaded a fractional point: StopIteration in decoding."""
    assert _solution_ok(_model(1.0), full=True)
    assert not _solution_ok(_model(0.5), full=False)
    bad = _model(0.0)  # integral, but y = 1 > 3·x = 0
    assert _solution_ok(bad, full=False) and not _solution_ok(bad, full=True)


def test_a_swallowed_interrupt_stops_the_next_solve() -> None:
    with limits.interrupt_guard():
        limits._INTERRUPTED.set()  # what the guard's SIGINT handler does before HiGHS swallows the exception
        with pytest.raises(KeyboardInterrupt):
            run_solver(None, "highs", _model(), verbose=False, time_limit=None)
        with pytest.raises(KeyboardInterrupt):
            limits.current().check("anything")
    limits.stop_if_interrupted()  # cleared when the guarded solve ends


@pytest.mark.solvers
@pytest.mark.skipif(not backend_available("cbc"), reason="CBC not installed")
def test_cbc_time_limit_on_road_n64() -> None:
    """Before: exit 3 with StopIteration (3/3 runs), and 5.6-8 s for a 1 s limit."""
    t0 = time.perf_counter()
    res = mo.solve(mo.load_instance(ROAD64), "milp", solver="cbc", time_limit=1)
    assert time.perf_counter() - t0 < 6
    assert res.status in (mo.Status.UNKNOWN, mo.Status.FEASIBLE) or res.status.is_optimal
    assert res.termination in (mo.Termination.TIME_LIMIT, mo.Termination.COMPLETED)
    if res.plan is not None:
        assert res.certificate.ok


def _interrupted_run(args: list[str], delay: float, tmp: Path) -> subprocess.CompletedProcess[str]:
    """Run the CLI and send Ctrl-C ``delay`` seconds after its search first reports progress (on stderr).

    A fixed delay from the start raced the imports: with a cold disk cache they took 10 s here (2.4 s of CPU),
    and an interrupt there has no solve to stop (CI rehearsal at ``befbf50``: no result printed, three failures)."""
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "milp_opacity.cli", "solve", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            # a shell's background job inherits SIGINT ignored: give the child a terminal's default
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    err: list[str] = []
    searching = threading.Event()

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            err.append(line)
            if line.startswith("progress:"):
                searching.set()
        searching.set()  # it ended: no progress will come

    out: list[str] = []
    readers = [threading.Thread(target=read_stderr, daemon=True),
               threading.Thread(target=lambda: out.append(proc.stdout.read() if proc.stdout else ""), daemon=True)]
    for r in readers:
        r.start()
    searching.wait(timeout=120)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)  # the whole group, as a terminal's Ctrl-C (the backend process too)
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:  # the interrupt was lost: fail, and leave no solver running behind
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        pytest.fail("SIGINT lost: still running 60 s after it; stderr: " + "".join(err)[-1500:])
    for r in readers:
        r.join(timeout=10)
    return subprocess.CompletedProcess(proc.args, proc.returncode, "".join(out), "".join(err))


@pytest.mark.parametrize("solver", ["highs", pytest.param("cbc", marks=[
    pytest.mark.solvers, pytest.mark.skipif(not backend_available("cbc"), reason="CBC not installed")]),
    pytest.param("glpk", marks=[
        pytest.mark.solvers, pytest.mark.skipif(not backend_available("glpk"), reason="GLPK not installed")])])
def test_sigint_is_one_clean_path(solver: str, tmp_path: Path) -> None:
    """Before: HiGHS runs reported "stopped (error)" (3/8), CBC/GLPK left Pyomo temporary files behind."""
    # the monolithic formulation on road_n64 runs for minutes: the interrupt lands in the backend
    run = _interrupted_run([ROAD64, "--solver", solver, "--option", "formulation=monolithic"], 1.5, tmp_path)
    assert run.returncode == 130, (run.returncode, run.stderr[-1500:])
    assert "Traceback" not in run.stderr and run.stderr.strip().splitlines()[-1].startswith("milp-opacity: interrupted")
    assert "stopped: interrupted" in run.stdout
    assert list(tmp_path.iterdir()) == [], "temporary files were left behind"


def test_backend_failures_are_reported_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("solver binary crashed")

    monkeypatch.setattr(backends, "_call_backend", boom)
    out = run_solver(None, "cbc", _model(), verbose=False, time_limit=None)
    assert out.status == "error" and "solver binary crashed" in out.log


def test_a_model_transferred_first_still_sees_cuts_added_before_its_next_solve() -> None:
    """HiGHS gets a new model in two steps (transfer, then solve with what is left of the limit, appsi's change
    scan off for that one solve); a re-solve after a new constraint must see it (the scan is restored)."""
    import pyomo.environ as pyo

    from milp_opacity.solvers.backends import make_solver, run_solver

    m = pyo.ConcreteModel()
    m.x = pyo.Var(within=pyo.NonNegativeIntegers, bounds=(0, 10))
    m.obj = pyo.Objective(expr=m.x)
    m.cuts = pyo.ConstraintList()
    opt = make_solver("highs", time_limit=30, mip_gap=0, threads=1, verbose=False)
    assert run_solver(opt, "highs", m, verbose=False, time_limit=30).status == "optimal"
    assert pyo.value(m.x) == 0
    m.cuts.add(m.x >= 3)
    assert run_solver(opt, "highs", m, verbose=False, time_limit=30).status == "optimal"
    assert round(pyo.value(m.x)) == 3
    assert opt.update_config.check_for_new_or_removed_constraints  # restored after the first solve


def test_highs_presolve_is_switched_off_only_for_a_solve_it_could_not_finish_in_time(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """HiGHS's presolve ignores the time limit: a solve whose model it could not presolve in half the time left runs
    without it, and the options are restored after; small models, no limit or no HiGHS model yet: untouched."""
    seen: list[Any] = []

    class FakeHighs:
        def __init__(self, nnz: int) -> None:
            self._solver_model = SimpleNamespace(getNumNz=lambda: nnz)
            self.highs_options: dict[str, Any] = {"mip_rel_gap": 0.0}

        def solve_once(self) -> None:
            seen.append(self.highs_options.get("presolve"))

    rate = backends.PRESOLVE_NNZ_PER_SECOND
    big = FakeHighs(nnz=int(rate * 20))  # 20 s of presolve at the slowest measured rate
    with backends._presolve_within(big, 30.0):
        big.solve_once()
    with backends._presolve_within(big, 60.0):
        big.solve_once()
    with backends._presolve_within(big, None):
        big.solve_once()
    assert seen == ["off", None, None]
    assert big.highs_options == {"mip_rel_gap": 0.0}  # restored
    fresh = SimpleNamespace(highs_options={})  # no HiGHS model transferred yet: nothing to measure
    with backends._presolve_within(fresh, 0.1):
        assert "presolve" not in fresh.highs_options


def test_an_absent_backend_is_refused_before_any_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """It used to be found absent only when the first MILP was built, after the whole station search (whose plan
    was then thrown away): now the solve stops at once, naming the backend and how to install it."""
    import milp_opacity.engines.unconstrained as unconstrained

    real = backends.backend_available
    monkeypatch.setattr(backends, "backend_available", lambda n: n != "cbc" and real(n))

    def no_search(*args: Any, **kw: Any) -> Any:
        raise AssertionError("the search started")

    monkeypatch.setattr(unconstrained, "solve_unconstrained", no_search)
    inst = mo.load_instance(str(ROOT / "models" / "grid_n5_s0.yaml"))
    for formulation in ("stations", "lazy"):
        with pytest.raises(mo.SolverNotAvailableError, match=r"'cbc'.*apt-get install coinor-cbc"):
            mo.solve(inst, solver="cbc", formulation=formulation)


def test_scip_is_reached_through_pyscipopt() -> None:
    """SCIP through Pyomo's scip_direct (pip install pyscipopt, the 'scip' extra), not a shell binary."""
    assert backends.BACKENDS["scip"][0] == "scip_direct" and "pyscipopt" in backends.BACKENDS["scip"][1]
    try:
        import pyscipopt  # noqa: F401
    except ImportError:
        assert not backend_available("scip")
        pytest.skip("pyscipopt is not installed (pip install 'milp_opacity[scip]')")
    assert backend_available("scip")
    opt = backends.make_solver("scip", time_limit=5, mip_gap=0.0, threads=None, verbose=False)
    m = _model()
    out = run_solver(opt, "scip", m, verbose=False, time_limit=5)
    assert out.status == "optimal" and out.objective == pytest.approx(-1.0) and pyo.value(m.x) == pytest.approx(1)
    m.c2 = pyo.Constraint(expr=m.x + m.y >= 7)  # x <= 1, y <= 4: infeasible
    assert run_solver(opt, "scip", m, verbose=False, time_limit=5).status == "infeasible"
    r = mo.solve(mo.load_instance(str(ROOT / "models" / "grid_n5_s0.yaml")), solver="scip", price_of_opacity=False)
    base = mo.solve(mo.load_instance(str(ROOT / "models" / "grid_n5_s0.yaml")), price_of_opacity=False)
    assert r.status == base.status and r.plan.to_dict() == base.plan.to_dict() and r.solve_time > 0
