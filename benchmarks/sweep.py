"""The bookkeeping of one sweep, whoever runs its tasks: the CSV (schema, resume), status counts, early stops.

Rows are appended and flushed as runs finish, so an interrupted sweep loses only the runs in
flight, and ``--resume`` skips every run id already in the file.
"""

from __future__ import annotations

import csv
import sys
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarks.suites import Task
from benchmarks.worker import base_row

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


@dataclass
class RunSummary:
    """What a sweep did: rows written now, run ids skipped because they were in the file, status counts."""

    written: int = 0
    already_done: int = 0
    statuses: dict[str, int] = field(default_factory=dict)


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


def _closed(outcomes: dict[tuple[Any, ...], dict[int, bool]], task: Task) -> list[int] | None:
    """The failed sizes that close ``task``'s group (its ``stop_after`` largest finished sizes all failed)."""
    if not task.stop_after:
        return None
    done = outcomes.get(task.group, {})
    smaller = sorted(s for s in done if s < task.size)[-task.stop_after:]
    if len(smaller) == task.stop_after and not any(done[s] for s in smaller):
        return smaller
    return None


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
