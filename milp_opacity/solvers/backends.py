"""MILP backends reachable through Pyomo, detected at run time.

HiGHS (``highspy``, Pyomo's ``appsi_highs``) is the default; others are used by
name when installed.  Options are translated per backend so that ``time_limit``,
``mip_gap``, ``threads`` and ``verbose`` mean the same thing everywhere.

Solver output never goes to stdout: it is logged line by line under
``milp_opacity.solver.<backend>`` at DEBUG (at INFO with ``verbose=True``), so the
CLI's ``-vv`` shows it and ``--json`` output stays clean.
"""

from __future__ import annotations

import contextlib
import logging
import math
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from milp_opacity import limits
from milp_opacity.errors import OptionError, SolverNotAvailableError
from milp_opacity.formulation import build_budget

BACKENDS: dict[str, tuple[str, str]] = {
    # name: (Pyomo solver name, how to install)
    "highs": ("appsi_highs", "pip install highspy"),
    "cbc": ("cbc", "apt-get install coinor-cbc (Debian) or conda install coin-or-cbc"),
    "glpk": ("glpk", "apt-get install glpk-utils (Debian)"),
    "scip": ("scip_direct", "pip install 'milp_opacity[scip]' (or pip install pyscipopt)"),
    "gurobi": ("gurobi", "install Gurobi with a license (gurobi_cl on PATH)"),
    "cplex": ("cplex", "install CPLEX (cplex on PATH)"),
}


def solver_logger(name: str) -> logging.Logger:
    """Where a backend's raw output goes (one record per line)."""
    return logging.getLogger(f"milp_opacity.solver.{name}")


# Pyomo's capture looks for the handlers of the solver logger to keep them writing to the real
# stderr; with none anywhere (no logging configured, e.g. in Jupyter) it falls back to
# logging.lastResort's stream, whose fileno() fails in a notebook kernel.  A NullHandler here
# changes nothing else: the records still propagate to whatever handler the caller set up.
logging.getLogger("milp_opacity.solver").addHandler(logging.NullHandler())


def _log_level(verbose: bool) -> int:
    return logging.INFO if verbose else logging.DEBUG


def backend_available(name: str) -> bool:
    if name not in BACKENDS:
        return False
    try:
        return bool(pyo.SolverFactory(BACKENDS[name][0]).available(exception_flag=False))
    except Exception:
        return False


def available_backends() -> list[str]:
    return [n for n in BACKENDS if backend_available(n)]


@dataclass
class SolveOutcome:
    status: str  # "optimal" | "infeasible" | "time_limit" | "feasible" | "error"
    objective: float | None
    bound: float | None
    nodes: int | None
    log: str


SOLVE_LOCK = threading.RLock()
"""One backend call at a time per process.  Pyomo's output capture (``capture_output``/``TeeStream``, used by appsi's
HiGHS interface around every transfer and solve) redirects the process-wide ``sys.stdout``/``sys.stderr`` and file
descriptors 1 and 2, and HiGHS keeps one thread scheduler per process: four threads solving at once deadlocked in
TeeStream's reader threads or died of its exceptions.  Building models, products and plans stays parallel; waiting
for the lock comes off the waiting solve's time limit."""

_HIGHS_SCHEDULER: list[int | None] = []  # thread count HiGHS's process-wide scheduler was started with


def _highs_thread_scheduler(threads: int | None) -> None:
    """Restart HiGHS's process-wide thread scheduler when the thread count changes.

    HiGHS starts one scheduler per process on its first solve and refuses a later
    ``threads`` that differs ("the scheduler has already been initialized"), which
    made a ``threads=1`` solve after a default one fail with a solver error.
    """
    if _HIGHS_SCHEDULER and _HIGHS_SCHEDULER[0] == threads:
        return
    if _HIGHS_SCHEDULER:
        import highspy

        highspy.Highs.resetGlobalScheduler(True)
        _HIGHS_SCHEDULER.clear()
    _HIGHS_SCHEDULER.append(threads)


def unknown_backend(name: str) -> str | None:
    """Why ``name`` is not a backend (None: it is one; whether it is installed is checked when solving)."""
    if name in BACKENDS:
        return None
    return (f"unknown solver {name!r}; known: {', '.join(BACKENDS)} (installed here: "
            f"{', '.join(available_backends()) or 'none'})")


def require_backend(name: str) -> None:
    """Fail before any work when ``name`` is not a backend, or not installed here (saying how to install it)."""
    if name not in BACKENDS:
        raise OptionError(unknown_backend(name))
    pyomo_name, how = BACKENDS[name]
    if not backend_available(name):
        raise SolverNotAvailableError(
            f"solver {name!r} (Pyomo {pyomo_name!r}) is not available on this machine: {how}; installed here: "
            f"{', '.join(available_backends()) or 'none'}")


def make_solver(name: str, *, time_limit: float | None, mip_gap: float, threads: int | None, verbose: bool) -> Any:
    require_backend(name)
    pyomo_name = BACKENDS[name][0]
    if not (0 <= mip_gap < 1):
        raise OptionError(f"mip_gap must be in [0, 1), got {mip_gap!r}")
    opt = pyo.SolverFactory(pyomo_name)
    if name == "highs":
        hopts: dict[str, Any] = {"mip_rel_gap": mip_gap, "mip_abs_gap": 0.5 if mip_gap == 0 else 1e-6}
        if time_limit is not None:
            opt.config.time_limit = time_limit
        if threads:
            hopts["threads"] = threads
        opt.highs_options = hopts  # the scheduler is (re)started under SOLVE_LOCK, right before the solve
        # Re-solves fix and unfix variables (the multiplicity split, oracle models).  By default
        # appsi treats a fixed variable as a parameter and rebuilds every constraint that holds
        # it on each change: ~3.4 s per re-solve of a 33k-row master (road n=96), mostly row
        # deletions.  The model is linear, so fixed variables can stay variables with equal bounds.
        opt.update_config.treat_fixed_vars_as_params = False
        # appsi always captures HiGHS's console output (at the file-descriptor level) into this
        # logger; no tee to sys.stdout, which fought Pyomo's capture (TeeStream deadlock).
        opt.config.solver_output_logger = solver_logger(name)
        opt.config.log_level = _log_level(verbose)
    elif name == "cbc":
        opt.options["ratioGap"] = mip_gap
        opt.options["allowableGap"] = 0.5 if mip_gap == 0 else 0
        if time_limit is not None:
            opt.options["seconds"] = max(1, int(math.ceil(time_limit)))
        if threads:
            opt.options["threads"] = threads
    elif name == "glpk":
        opt.options["mipgap"] = mip_gap
        if time_limit is not None:
            opt.options["tmlim"] = max(1, int(math.ceil(time_limit)))
    elif name == "scip":  # pyscipopt through Pyomo's scip_direct (SCIP runs one thread: threads is not used)
        opt.options["limits/gap"] = mip_gap
        if time_limit is not None:
            opt.options["limits/time"] = time_limit
    elif name in ("gurobi", "cplex"):
        opt.options["mipgap" if name == "cplex" else "MIPGap"] = mip_gap
        if time_limit is not None:
            opt.options["timelimit" if name == "cplex" else "TimeLimit"] = time_limit
    return opt


@contextlib.contextmanager
def _solver_output_to_log(name: str, verbose: bool) -> Any:
    """Shell-command backends (CBC, GLPK, ...): tee their output, live, into the solver logger.

    Pyomo tees a subprocess's output to ``sys.stdout``; pointing ``sys.stdout`` at a
    :class:`pyomo.common.log.LogStream` for the call turns each line into a log record
    (these backends use no file-descriptor capture, so nothing else is redirected).
    Nobody listening at that level: no tee at all.
    """
    logger, level = solver_logger(name), _log_level(verbose)
    if not logger.isEnabledFor(level):
        yield False
        return
    from pyomo.common.log import LogStream

    stream = LogStream(level, logger)
    with contextlib.redirect_stdout(stream):  # type: ignore[type-var]
        yield True
    stream.flush()


MIN_START_SECONDS = 0.05  # a subprocess backend is not started with less time left than this


def run_solver(opt: Any, name: str, model: pyo.ConcreteModel, *, verbose: bool, time_limit: float | None) -> SolveOutcome:
    """Solve and load the incumbent (if any); normalise every termination into a short status.

    Statuses: ``optimal``, ``infeasible``, ``feasible`` / ``feasible_time_limit`` (a verified
    incumbent), ``time_limit``, ``error``.  A loaded solution is used only if it is integral
    and satisfies the model (CBC reports "aborted" runs with a fractional "solution").  A
    SIGINT stops here whatever the backend did with it (:func:`milp_opacity.limits.stop_if_interrupted`);
    subprocess backends run in a private temporary folder, removed even when interrupted.
    """
    limits.stop_if_interrupted()
    left = None if time_limit is None else max(0.01, time_limit)
    if name != "highs" and left is not None and left < MIN_START_SECONDS:
        return SolveOutcome("time_limit", None, None, None, f"no time left to start {name}")
    built = getattr(model, "build_seconds", 0.0)
    if name == "highs" and getattr(opt, "_model", None) is not model and not build_budget.transfer_fits(built, left):
        return SolveOutcome("time_limit", None, None, None, f"not handed to HiGHS: a model built in {built:.1f} s takes "
                            f"about {(build_budget.TRANSFER_FACTOR - 1) * built:.0f} s to transfer, {left:.0f} s left")
    t0 = time.perf_counter()
    with SOLVE_LOCK, _private_tempdir(active=name != "highs"):
        if left is not None:  # the time spent waiting for another thread's solve counts
            left = max(0.01, left - (time.perf_counter() - t0))
        t0 = time.perf_counter()
        try:
            res = _call_backend(opt, name, model, verbose, left)
        except subprocess.TimeoutExpired:  # the backend ignored its own limit: Pyomo killed it
            limits.stop_if_interrupted()
            return SolveOutcome("time_limit", None, None, None, f"{name} killed after its time limit")
        except Exception as exc:  # a crashed or unparsable backend run, or an interrupt Pyomo wrapped
            limits.stop_if_interrupted()
            why = f"{name} failed: {type(exc).__name__}: {str(exc)[:300]}"
            late = left is not None and time.perf_counter() - t0 >= 0.95 * left  # GLPK exits non-zero at its limit
            return SolveOutcome("time_limit" if late else "error", None, None, None, why)
    limits.stop_if_interrupted()  # HiGHS turns a SIGINT into an error status
    with SOLVE_LOCK:  # loading the solution quiets Pyomo's process-wide logger
        return _outcome(res, opt, name, model, left, time.perf_counter() - t0)


PRESOLVE_NNZ_PER_SECOND = 40_000
"""HiGHS's presolve does not check its time limit; its slowest measured rate: a 1.63-million-nonzero master
(``roadmap_far`` 250 s0 in the sequence model) presolved in 38.6 s, 9 s past the solve's time limit."""


def _call_backend(opt: Any, name: str, model: pyo.ConcreteModel, verbose: bool, left: float | None) -> Any:
    if name == "highs":
        _highs_thread_scheduler(opt.highs_options.get("threads"))  # under SOLVE_LOCK: no solve is running
        # the legacy appsi interface resets config.time_limit from its own `timelimit` argument
        opt.config.log_level = _log_level(verbose)
        if left is None or getattr(opt, "_model", None) is model:
            with _presolve_within(opt, left):
                return opt.solve(model, tee=False, load_solutions=False, timelimit=left)
        # a new model: transfer it first, so that HiGHS's own limit is what is left *after* the transfer
        # (appsi reads the limit before it builds the HiGHS model, which takes seconds on large masters)
        t0 = time.perf_counter()
        opt.set_instance(model)
        left = max(0.01, left - (time.perf_counter() - t0))
        with _no_update_scan(opt), _presolve_within(opt, left):  # nothing changed since the transfer: no scan
            return opt.solve(model, tee=False, load_solutions=False, timelimit=left)
    kw: dict[str, Any] = {}
    if left is not None:
        key = {"cbc": "seconds", "glpk": "tmlim", "scip": "limits/time", "gurobi": "TimeLimit",
               "cplex": "timelimit"}[name]
        seconds = max(1, int(math.ceil(left))) if name == "glpk" else round(max(0.1, left), 2)  # glpsol: integer
        opt.options[key] = seconds
        kw["timelimit"] = seconds  # Pyomo also kills the process shortly after (subprocess.TimeoutExpired)
    with _solver_output_to_log(name, verbose) as tee:
        return opt.solve(model, tee=tee, load_solutions=False, **kw)


@contextlib.contextmanager
def _presolve_within(opt: Any, left: float | None) -> Iterator[None]:
    """HiGHS's presolve switched off for one solve when, at :data:`PRESOLVE_NNZ_PER_SECOND`, it could take more than
    half of the ``left`` seconds: it never checks the time limit, so a long one overruns it.  Only the speed changes."""
    nnz = None
    if left is not None:
        try:
            nnz = int(opt._solver_model.getNumNz())
        except Exception:  # no HiGHS model yet (or another appsi version): leave the options alone
            nnz = None
    if nnz is None or nnz / PRESOLVE_NNZ_PER_SECOND <= 0.5 * left or opt.highs_options.get("presolve") == "off":
        yield
        return
    saved = dict(opt.highs_options)
    solver_logger("highs").info("presolve off for this solve: %d nonzeros, %.0f s left (it does not check its "
                                "time limit)", nnz, left)
    opt.highs_options = {**saved, "presolve": "off"}
    try:
        yield
    finally:
        opt.highs_options = saved


_UPDATE_CHECKS = ("check_for_new_or_removed_constraints", "check_for_new_or_removed_vars",
                  "check_for_new_or_removed_params", "check_for_new_objective", "update_constraints", "update_vars",
                  "update_params", "update_named_expressions", "update_objective")


@contextlib.contextmanager
def _no_update_scan(opt: Any) -> Iterator[None]:
    """appsi's change scan switched off for one solve (right after ``set_instance``), then restored."""
    uc = opt.update_config
    saved = {k: uc[k] for k in _UPDATE_CHECKS if k in uc}
    try:
        for k in saved:
            uc[k] = False
        yield
    finally:
        for k, v in saved.items():
            uc[k] = v


def _outcome(res: Any, opt: Any, name: str, model: pyo.ConcreteModel, left: float | None,
             elapsed: float) -> SolveOutcome:
    from pyomo.opt import TerminationCondition as TC

    tc = res.solver.termination_condition
    has_sol = len(res.solution) > 0 and tc not in (TC.infeasible, TC.infeasibleOrUnbounded)
    if has_sol:
        with _quiet("pyomo.core"):  # "Loading a SolverResults object with an 'aborted' status": checked below
            model.solutions.load_from(res)
        proven = tc in (TC.optimal, TC.globallyOptimal)
        if name != "highs" or not proven:  # HiGHS's optimal points are integral (its own tolerances)
            has_sol = _solution_ok(model, full=not proven)
    lb = _finite(getattr(res.problem, "lower_bound", None))
    ub = _finite(getattr(res.problem, "upper_bound", None))
    nodes = None
    if name == "highs":
        try:
            nodes = int(opt._solver_model.getInfo().mip_node_count)
        except Exception:
            nodes = None
    if tc in (TC.optimal, TC.globallyOptimal) and has_sol:
        status = "optimal"
    elif tc in (TC.infeasible, TC.infeasibleOrUnbounded):  # the models are bounded: "or unbounded" is infeasible
        status = "infeasible"
    elif tc in (TC.maxTimeLimit, TC.maxIterations, TC.maxEvaluations, TC.resourceInterrupt, TC.userInterrupt):
        status = "feasible_time_limit" if has_sol else "time_limit"
    elif has_sol:
        status = "feasible"
    elif left is not None and elapsed >= 0.95 * left:
        status = "time_limit"  # e.g. GLPK reports its time limit as a generic failure, CBC as "aborted"
    else:
        status = "error"
    msg = getattr(res.solver, "message", None)
    msg = "" if msg is None or type(msg).__name__ == "UndefinedData" or str(msg) == "<undefined>" else str(msg)
    if status == "error":
        msg = f"{name} stopped with termination {tc}" + (f": {msg}" if msg else "")
    return SolveOutcome(status, ub if has_sol else None, lb, nodes, msg)


def _finite(x: Any) -> float | None:
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


def _solution_ok(model: pyo.ConcreteModel, *, full: bool, tol: float = 1e-5) -> bool:
    """Integral where the model says so and (``full``) every active constraint met: a usable incumbent."""
    for v in model.component_data_objects(pyo.Var, active=True):
        if v.value is None:  # not in any active constraint: not written to the backend
            continue
        if (v.is_binary() or v.is_integer()) and abs(v.value - round(v.value)) > tol:
            return False
    if not full:
        return True
    for c in model.component_data_objects(pyo.Constraint, active=True):
        body = pyo.value(c.body, exception=False)
        if body is None:
            return False
        if (c.has_lb() and body < pyo.value(c.lower) - tol * max(1.0, abs(pyo.value(c.lower)))) or (
                c.has_ub() and body > pyo.value(c.upper) + tol * max(1.0, abs(pyo.value(c.upper)))):
            return False
    return True


@contextlib.contextmanager
def _quiet(logger_name: str) -> Iterator[None]:
    lg = logging.getLogger(logger_name)
    level = lg.level
    lg.setLevel(logging.ERROR)
    try:
        yield
    finally:
        lg.setLevel(level)


@contextlib.contextmanager
def _private_tempdir(active: bool) -> Iterator[None]:
    """Pyomo's problem, solution and log files in a folder of our own, removed in every case (SIGINT too)."""
    if not active:
        yield
        return
    from pyomo.common.tempfiles import TempfileManager

    folder = tempfile.mkdtemp(prefix="milp_opacity_")
    saved = TempfileManager.tempdir
    stack = getattr(TempfileManager, "_context_stack", None)
    depth = len(stack) if isinstance(stack, list) else None
    TempfileManager.tempdir = folder
    try:
        yield
    finally:
        TempfileManager.tempdir = saved
        try:
            while depth is not None and isinstance(stack, list) and len(stack) > depth:
                TempfileManager.pop(remove=False)  # a context an interrupted solve left pushed; files go below
        finally:
            shutil.rmtree(folder, ignore_errors=True)
