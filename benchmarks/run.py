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
the file.  A campaign in which runs crashed exits with status 1 and says how many.

The pieces: :mod:`benchmarks.worker` (one run, its row, its timeout),
:mod:`benchmarks.sweep` (the CSV and the bookkeeping), :mod:`benchmarks.cluster` (Dask).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from benchmarks.cluster import run_on_cluster
from benchmarks.suites import SUITES, Task, get_suite, with_time_limit
from benchmarks.sweep import COLUMNS, PROVEN, RunSummary, Sweep, read_rows
from benchmarks.worker import Execute, Running, base_row, execute, hard_timeout, kill_run, preload, reap, run_child

__all__ = ["COLUMNS", "PROVEN", "Execute", "RunSummary", "Sweep", "base_row", "execute", "hard_timeout", "main",
           "read_rows", "run_tasks"]


def _run_local(sweep: Sweep, workers: int, execute_fn: Execute, timeout_fn: Callable[[Task], float]) -> None:
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    running: list[Running] = []
    try:
        while sweep.todo or running:
            while len(running) < workers and (task := sweep.next_task()) is not None:
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=run_child, args=(task, send, execute_fn), daemon=True)
                start = time.monotonic()
                proc.start()
                send.close()
                running.append(Running(task, proc, recv, start, start + timeout_fn(task)))
            if running:
                for r, row in reap(running):
                    sweep.record(row, r.task)
    finally:
        for r in running:  # interrupted: take the workers down with us, record nothing half-done
            kill_run(r)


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
            run_on_cluster(sweep, scheduler, workers, execute_fn, timeout_fn)
        else:
            if sweep.todo and execute_fn is execute:
                preload()
            _run_local(sweep, workers or 1, execute_fn, timeout_fn)
    finally:
        sweep.close()
    return sweep.summary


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
    ap.add_argument("--exclude", default=None, help="leave out run ids containing this text (after --filter)")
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
    if args.exclude:
        tasks = [t for t in tasks if args.exclude not in t.run_id]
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
    crashed = summary.statuses.get("crashed", 0)
    if crashed:  # a lost run is a broken campaign (a worker without the code, a dead machine), not a result
        print(f"python -m benchmarks.run: error: {crashed} of {summary.written} runs crashed (their rows say why)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
