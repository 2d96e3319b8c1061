"""One benchmark run in its own process: what it measures, and how the parent watches, times out and reaps it.

Shared by local sweeps (:mod:`benchmarks.run`, forked or spawned workers) and cluster sweeps
(:mod:`benchmarks.cluster`, a fresh subprocess on a Dask worker): the same row, the same hard
timeout, the same ``timeout`` / ``crashed`` / ``error`` statuses wherever the run happened.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from benchmarks.suites import Task

Execute = Callable[[Task, Callable[[dict[str, Any]], None]], dict[str, Any]]


def hard_timeout(task: Task) -> float:
    """Seconds after which a worker is killed: the solver's own limit plus room to build, certify and report."""
    return task.time_limit + max(10.0, 0.25 * task.time_limit)


def _num(x: Any) -> Any:
    if isinstance(x, float):
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return round(x, 6)
    return "" if x is None else x


def execute(task: Task, send: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """Build the family member, solve it, and describe the run as a (partial) CSV row.

    The instance sizes are sent ahead (``send``) so that a run killed by the
    hard timeout still says what it was working on.  Product sizes are read
    after the solve, from the solver's own cached product, so that building
    them here never shortens the solver's measured time.
    """
    import logging

    import milp_opacity as mo
    from milp_opacity.buchi.translate import buchi
    from milp_opacity.product.product import build_product
    from milp_opacity.ts.families import family, known_optimum

    logging.getLogger("pyomo").setLevel(logging.ERROR)  # e.g. "Loading a SolverResults object with an 'aborted' status"
    inst = family(task.family, task.size, task.seed)
    known = known_optimum(task.family, task.size)
    info: dict[str, Any] = {
        "instance": inst.name, "ts_states": len(inst.states), "ts_edges": len(inst.edges),  # type: ignore[arg-type]
        "buchi_states": buchi(inst.mission).num_states, "known_optimum": known["J_rho"] if known else "",
    }
    send(info)
    r = mo.solve(inst, method=task.method, **task.solve_options())
    prod = build_product(inst, inst.mission)
    row = dict(info)
    row.update(product_states=prod.num_states, product_edges=prod.num_edges)
    synth = [g.get("synthesizer") for g in (r.stats.get("per_gamma") or {}).values() if g.get("synthesizer")]
    if synth:  # summed over the decoy candidates: one synthesizer per γ
        row.update(synth_Y=sum(s["Y"] for s in synth), synth_Z=sum(s["Z"] for s in synth),
                   synth_edges=sum(s["edges"] for s in synth))
    model = r.stats.get("model") or {}
    for key in ("binary_vars", "integer_vars", "continuous_vars", "constraints"):
        row[key] = model.get(key, "")
    row.update(
        status=r.status.value, termination=r.termination.value, objective=_num(r.objective), bound=_num(r.bound),
        gap=_num(r.gap), J_star=_num(r.J_star), price_of_opacity=_num(r.price_of_opacity),
        bounds=json.dumps(r.bounds, sort_keys=True) if r.bounds else "", build_time=_num(r.build_time),
        solve_time=_num(r.solve_time), wall_time=_num(r.wall_time), solver=task.solver or r.solver or "",
        message=(r.message or "")[:300],
    )
    return row


def _peak_memory_mb() -> float | None:
    """Peak resident set of this worker or of its solver subprocesses, whichever is larger (Linux: KiB)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return None
    kib = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    return round(kib / (1024 * 1024 if sys.platform == "darwin" else 1024), 1)


def _proc_peak_kib(pid: int) -> int | None:
    """``VmHWM`` (peak resident set, KiB) of a live process from ``/proc`` (Linux), or None."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _descendants(pid: int) -> list[int]:
    """Live descendants of ``pid`` (``/proc/PID/task/TID/children``; empty where the kernel does not list them)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tids = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tids:
            try:
                with open(f"/proc/{p}/task/{tid}/children") as fh:
                    kids = [int(x) for x in fh.read().split()]
            except (OSError, ValueError):
                continue
            out += kids
            todo += kids
    return out


def tree_peak_memory_mb(pid: int) -> float | None:
    """Peak RSS of a live worker or of any of its subprocesses, whichever is larger (the parent's view).

    The kernel keeps the high-water mark, so one reading just before a kill
    sees the worker's whole peak (a subprocess that already ended is missed).
    """
    peaks = [k for k in (_proc_peak_kib(p) for p in [pid, *_descendants(pid)]) if k is not None]
    return round(max(peaks) / 1024, 1) if peaks else None


def run_child(task: Task, conn: Connection, execute_fn: Execute) -> None:
    """Worker entry point: its own process group, so that a kill takes the solver's subprocesses with it."""
    try:
        os.setpgrp()
    except OSError:  # pragma: no cover
        pass
    try:
        row = execute_fn(task, lambda d: conn.send(("info", d)))
        row["peak_memory_mb"] = _peak_memory_mb()
        conn.send(("row", row))
    except BaseException as exc:  # noqa: BLE001 - everything is recorded, nothing escapes the worker
        tb = traceback.format_exc(limit=3).strip().splitlines()
        conn.send(("error", {"error": f"{type(exc).__name__}: {exc}"[:500], "traceback": tb[-1] if tb else "",
                             "peak_memory_mb": _peak_memory_mb()}))
    finally:
        conn.close()


@dataclass
class Running:
    """A run in flight: its process, the pipe it reports on, its deadline and what it said so far."""

    task: Task
    proc: Any
    conn: Connection
    start: float
    deadline: float
    info: dict[str, Any] = field(default_factory=dict)
    row: dict[str, Any] | None = None
    error: dict[str, Any] | None = None
    peak_mb: float | None = None  # the parent's last reading: the worker's peak so far, for rows it cannot send

    def sample_memory(self) -> None:
        peak = tree_peak_memory_mb(self.proc.pid)
        if peak is not None:
            self.peak_mb = max(peak, self.peak_mb or 0.0)


def base_row(task: Task) -> dict[str, Any]:
    return {
        "run_id": task.run_id, "suite": task.suite, "family": task.family, "size": task.size, "seed": task.seed,
        "method": task.method, "solver": task.solver or "", "time_limit": task.time_limit,
    }


def kill_run(r: Running) -> None:
    """Kill the worker's whole process group (the worker and any solver binary it started)."""
    try:
        os.killpg(r.proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, OSError):
        try:
            r.proc.kill()
        except Exception:  # noqa: BLE001
            pass
    r.proc.join(5)


def _drain(r: Running) -> None:
    try:
        while r.conn.poll():
            kind, payload = r.conn.recv()
            if kind == "info":
                r.info.update(payload)
            elif kind == "row":
                r.row = payload
            elif kind == "error":
                r.error = payload
    except (EOFError, OSError):
        pass


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"worker killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"worker killed by signal {-code}"
    return f"worker exited with code {code} without reporting a result"


def _finish(r: Running, now: float, timed_out: bool) -> dict[str, Any]:
    row = base_row(r.task) | r.info
    if r.row is not None:
        row |= r.row
    elif r.error is not None:
        row |= {"status": "error", "error": r.error["error"], "peak_memory_mb": r.error.get("peak_memory_mb"),
                "wall_time": round(now - r.start, 3)}
    elif timed_out:
        row |= {"status": "timeout", "wall_time": round(now - r.start, 3), "peak_memory_mb": r.peak_mb,
                "error": f"killed after {now - r.start:.1f} s (hard timeout {hard_timeout(r.task):g} s; "
                         f"solver time limit {r.task.time_limit:g} s)"}
    else:
        row |= {"status": "crashed", "wall_time": round(now - r.start, 3), "peak_memory_mb": r.peak_mb,
                "error": _exit_reason(r.proc.exitcode)}
    return row


def preload() -> None:
    """Import every solver before forking: all workers then run the code as it was when the sweep started.

    (In a tree that is being edited, a worker importing on its own could pick
    up a half-written module.)  It also saves each worker the import time.
    """
    from milp_opacity.solvers.registry import METHODS, load_method

    for method in METHODS:
        try:
            load_method(method)
        except Exception:  # noqa: BLE001 - an unavailable method fails in its own runs, with its own message
            pass
    import milp_opacity.ts.families  # noqa: F401


def reap(running: list[Running]) -> list[tuple[Running, dict[str, Any]]]:
    """Wait (at most 1 s) for a worker to report or die; finish, and drop from ``running``, those done or late.

    A worker past its deadline is killed with its process group (solver binaries too) and
    recorded as ``timeout``; one that died without a word as ``crashed``.
    """
    now = time.monotonic()
    wait([r.conn for r in running] + [r.proc.sentinel for r in running],
         timeout=max(0.0, min(min(r.deadline for r in running) - now, 1.0)))
    now = time.monotonic()
    done = []
    for r in list(running):
        _drain(r)
        if r.row is None and r.error is None and r.proc.is_alive():
            r.sample_memory()  # at least once a second, and right before a kill
            if now < r.deadline:
                continue
        timed_out = r.row is None and r.error is None and r.proc.is_alive()
        if timed_out:
            kill_run(r)
        else:
            r.proc.join(5)
            if r.proc.is_alive():
                kill_run(r)
        _drain(r)
        r.conn.close()
        running.remove(r)
        done.append((r, _finish(r, now, timed_out)))
    return done
