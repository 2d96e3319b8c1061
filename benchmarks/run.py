"""Run a benchmark suite: one worker process per run, a hard timeout, one CSV row per run, resumable.

    python -m benchmarks.run --suite tiny [--workers N] [--time-limit S] [--out results.csv] [--resume]
    python -m benchmarks.run --suite scaling --scheduler tcp://HOST:8786     # on a Dask cluster

Each run gets a fresh worker process (forked from this one, so the heavy
imports are paid once) in its own process group: a run that hangs past its
hard timeout is killed together with any solver subprocess (cbc, glpsol) and
recorded as ``timeout``; a worker that dies is recorded as ``crashed``; an
exception inside the solver is recorded as ``error``.  None of these stops the
sweep.  Rows are appended and flushed as runs finish, so an interrupted sweep
loses only the runs in flight, and ``--resume`` skips every run id already in
the file.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from benchmarks.suites import SUITES, Task, get_suite, with_time_limit

COLUMNS: tuple[str, ...] = (
    "run_id", "suite", "family", "size", "seed", "instance",
    "ts_states", "ts_edges", "buchi_states", "product_states", "product_edges",
    "synth_Y", "synth_Z", "synth_edges",
    "binary_vars", "integer_vars", "continuous_vars", "constraints",
    "method", "solver", "time_limit",
    "status", "termination", "objective", "bound", "gap", "J_star", "price_of_opacity", "known_optimum", "bounds",
    "build_time", "solve_time", "wall_time", "peak_memory_mb",
    "message", "error",
)
"""The CSV schema, in order.  Changing it breaks resumption of old files: tests pin it."""

PROVEN = ("optimal", "optimal_jp", "optimal_within_bounds", "infeasible", "infeasible_within_bounds")
"""Statuses that count as "finished": a proof either way (within the run's reported bounds)."""

Execute = Callable[[Task, Callable[[dict[str, Any]], None]], dict[str, Any]]


def hard_timeout(task: Task) -> float:
    """Seconds after which a worker is killed: the solver's own limit plus room to build, certify and report."""
    return task.time_limit + max(10.0, 0.25 * task.time_limit)


# ---------------------------------------------------------------------------------------------
# inside the worker
# ---------------------------------------------------------------------------------------------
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


def _child(task: Task, conn: Connection, execute_fn: Execute) -> None:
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


# ---------------------------------------------------------------------------------------------
# the parent: scheduling, timeouts, CSV
# ---------------------------------------------------------------------------------------------
@dataclass
class _Running:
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


@dataclass
class RunSummary:
    """What a sweep did: rows written now, run ids skipped because they were in the file, status counts."""

    written: int = 0
    already_done: int = 0
    statuses: dict[str, int] = field(default_factory=dict)


def base_row(task: Task) -> dict[str, Any]:
    return {
        "run_id": task.run_id, "suite": task.suite, "family": task.family, "size": task.size, "seed": task.seed,
        "method": task.method, "solver": task.solver or "", "time_limit": task.time_limit,
    }


def read_rows(path: Path) -> list[dict[str, str]]:
    """Rows of an existing results file; a file with another header is refused (resuming it would mix schemas)."""
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None:
            return []
        if tuple(reader.fieldnames) != COLUMNS:
            raise SystemExit(f"{path}: its columns differ from benchmarks.run.COLUMNS (an older schema?); "
                             "write to a new --out file")
        return [r for r in reader if r.get("run_id") and None not in r and all(v is not None for v in r.values())]


class _Writer:
    """Appends rows and flushes each one: a killed sweep keeps every finished run."""

    def __init__(self, path: Path, rows: list[dict[str, str]] | None) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fresh = rows is None
        if not fresh:  # rewrite the kept rows: drops a torn last line from an interrupted sweep
            tmp = path.with_name(path.name + ".tmp")
            with tmp.open("w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=COLUMNS)
                w.writeheader()
                w.writerows(rows or [])
            tmp.replace(path)
        self.fh = path.open("w" if fresh else "a", newline="")
        self.writer = csv.DictWriter(self.fh, fieldnames=COLUMNS, restval="", extrasaction="ignore")
        if fresh:
            self.writer.writeheader()
            self.fh.flush()

    def write(self, row: dict[str, Any]) -> None:
        self.writer.writerow({k: ("" if row.get(k) is None else row.get(k, "")) for k in COLUMNS})
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


class _Progress:
    """tqdm when it is installed, one line per finished run otherwise."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done, self.enabled, self.bar = total, 0, enabled, None
        if enabled:
            try:
                import tqdm

                tqdm.tqdm.monitor_interval = 0  # no monitor thread: workers are forked from this process
                self.bar = tqdm.tqdm(total=total, unit="run", dynamic_ncols=True)
            except ImportError:
                self.bar = None

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        if not self.enabled:
            return
        wall = row.get("wall_time")
        text = f"{row['run_id']}: {row.get('status')}" + (f" ({float(wall):.1f} s)" if wall not in ("", None) else "")
        if self.bar is not None:
            self.bar.set_postfix_str(text[-70:], refresh=False)
            self.bar.update(1)
        else:
            print(f"[{self.done}/{self.total}] {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _kill(r: _Running) -> None:
    """Kill the worker's whole process group (the worker and any solver binary it started)."""
    try:
        os.killpg(r.proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, OSError):
        try:
            r.proc.kill()
        except Exception:  # noqa: BLE001
            pass
    r.proc.join(5)


def _drain(r: _Running) -> None:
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


def _finish(r: _Running, now: float, timed_out: bool) -> dict[str, Any]:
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


def _closed(outcomes: dict[tuple[Any, ...], dict[int, bool]], task: Task) -> list[int] | None:
    """The failed sizes that close ``task``'s group (its ``stop_after`` largest finished sizes all failed)."""
    if not task.stop_after:
        return None
    done = outcomes.get(task.group, {})
    smaller = sorted(s for s in done if s < task.size)[-task.stop_after:]
    if len(smaller) == task.stop_after and not any(done[s] for s in smaller):
        return smaller
    return None


def preload() -> None:
    """Import every solver before forking: all workers then run the code as it was when the sweep started.

    (In a tree that is being edited, a worker importing on its own could pick
    up a half-written module.)  It also saves each worker the import time.
    """
    from milp_opacity.solvers.registry import METHODS, _load

    for method in METHODS:
        try:
            _load(method)
        except Exception:  # noqa: BLE001 - an unavailable method fails in its own runs, with its own message
            pass
    import milp_opacity.ts.families  # noqa: F401


def reap(running: list[_Running]) -> list[tuple[_Running, dict[str, Any]]]:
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
            _kill(r)
        else:
            r.proc.join(5)
            if r.proc.is_alive():
                _kill(r)
        _drain(r)
        r.conn.close()
        running.remove(r)
        done.append((r, _finish(r, now, timed_out)))
    return done


class Sweep:
    """The bookkeeping of one sweep, whoever runs the tasks: CSV rows, status counts, early stops, progress."""

    def __init__(self, tasks: list[Task], path: Path, resume: bool, overwrite: bool, progress: bool) -> None:
        ids = [t.run_id for t in tasks]
        if len(set(ids)) != len(ids):
            raise ValueError("duplicate run ids in the task list")
        existing: list[dict[str, str]] | None = None
        if path.exists() and path.stat().st_size > 0:
            if resume:
                existing = read_rows(path)
            elif not overwrite:
                raise SystemExit(f"{path} exists: pass --resume to continue it or --overwrite to start over")
        self.summary = RunSummary()
        self.outcomes: dict[tuple[Any, ...], dict[int, bool]] = {}
        done_ids: set[str] = set()
        by_id = {t.run_id: t for t in tasks}
        for row in existing or []:
            done_ids.add(row["run_id"])
            t = by_id.get(row["run_id"])
            if t is not None and row["status"] != "skipped":
                self.outcomes.setdefault(t.group, {})[t.size] = row["status"] in PROVEN
        self.todo = deque(t for t in tasks if t.run_id not in done_ids)
        self.summary.already_done = len(tasks) - len(self.todo)
        self.writer = _Writer(path, existing)
        self.bar = _Progress(len(self.todo), progress)

    def record(self, row: dict[str, Any], task: Task) -> None:
        self.writer.write(row)
        self.summary.written += 1
        self.summary.statuses[row["status"]] = self.summary.statuses.get(row["status"], 0) + 1
        if row["status"] != "skipped":
            self.outcomes.setdefault(task.group, {})[task.size] = row["status"] in PROVEN
        self.bar.update(row)

    def next_task(self) -> Task | None:
        """The next task to run; tasks of a group closed by ``stop_after`` are recorded as skipped on the way."""
        while self.todo:
            task = self.todo.popleft()
            failed = _closed(self.outcomes, task)
            if failed is None:
                return task
            self.record(base_row(task) | {"status": "skipped", "error": "skipped: this method already failed at "
                                          f"the smaller sizes {failed} of the same family and seed"}, task)
        return None

    def close(self) -> None:
        self.writer.close()
        self.bar.close()


def _run_local(sweep: Sweep, workers: int, execute_fn: Execute, timeout_fn: Callable[[Task], float]) -> None:
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    running: list[_Running] = []
    try:
        while sweep.todo or running:
            while len(running) < workers and (task := sweep.next_task()) is not None:
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_child, args=(task, send, execute_fn), daemon=True)
                start = time.monotonic()
                proc.start()
                send.close()
                running.append(_Running(task, proc, recv, start, start + timeout_fn(task)))
            if running:
                for r, row in reap(running):
                    sweep.record(row, r.task)
    finally:
        for r in running:  # interrupted: take the workers down with us, record nothing half-done
            _kill(r)


def run_tasks(tasks: Iterable[Task], out: str | Path, *, workers: int | None = None, resume: bool = False,
              overwrite: bool = False, execute_fn: Execute = execute,
              timeout_fn: Callable[[Task], float] = hard_timeout, progress: bool = True,
              scheduler: Any = None) -> RunSummary:
    """Run ``tasks`` into the CSV ``out``; see the module docstring for what is recorded and when.

    ``scheduler``: a Dask distributed scheduler address (or a ``distributed.Client``) to run
    the tasks on that cluster instead of local worker processes (benchmarks/cluster.py);
    ``workers`` then caps the runs in flight (default: the cluster's thread count; locally 1).
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    sweep = Sweep(list(tasks), Path(out), resume, overwrite, progress)
    try:
        if scheduler is not None:
            from benchmarks.cluster import run_on_cluster

            run_on_cluster(sweep, scheduler, workers, execute_fn, timeout_fn)
        else:
            if sweep.todo and execute_fn is execute:
                preload()
            _run_local(sweep, workers or 1, execute_fn, timeout_fn)
    finally:
        sweep.close()
    return sweep.summary


# ---------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", required=True, choices=sorted(SUITES), help="which sweep (benchmarks/suites.py)")
    ap.add_argument("--workers", type=int, default=None, help="parallel runs (default 1; with --scheduler the "
                    "cluster's thread count)")
    ap.add_argument("--time-limit", type=float, default=None, help="solver time limit per run, seconds "
                    "(default: the suite's; the hard kill comes at limit + max(10, 25%%))")
    ap.add_argument("--out", default=None, help="CSV file (default benchmarks/results/SUITE.csv)")
    ap.add_argument("--resume", action="store_true", help="keep the rows already in --out and skip their run ids")
    ap.add_argument("--overwrite", action="store_true", help="start --out afresh if it exists")
    ap.add_argument("--filter", default=None, help="only run ids containing this text")
    ap.add_argument("--list", action="store_true", help="print the run ids and exit")
    ap.add_argument("--no-early-stop", action="store_true",
                    help="run every size even after a group's consecutive failures (costs time; finds non-monotone reach)")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    ap.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="run on a Dask distributed cluster (e.g. tcp://host:8786) instead of local workers; "
                         "--workers then caps the runs in flight (default: the cluster's threads)")
    args = ap.parse_args(argv)
    suite = get_suite(args.suite)
    tasks = suite.tasks()
    if args.time_limit is not None:
        if not args.time_limit > 0:
            ap.error("--time-limit must be positive")
        tasks = with_time_limit(tasks, args.time_limit)
    if args.filter:
        tasks = [t for t in tasks if args.filter in t.run_id]
    if args.no_early_stop:
        tasks = [dataclasses.replace(t, stop_after=None) for t in tasks]
    if args.list:
        for t in tasks:
            print(t.run_id)
        return 0
    out = args.out or f"benchmarks/results/{suite.name}.csv"
    t0 = time.monotonic()
    summary = run_tasks(tasks, out, workers=args.workers, resume=args.resume, overwrite=args.overwrite,
                        progress=not args.quiet, scheduler=args.scheduler)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary.statuses.items())) or "nothing to do"
    print(f"{summary.written} runs written to {out} ({summary.already_done} already there) in "
          f"{time.monotonic() - t0:.0f} s: {counts}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
