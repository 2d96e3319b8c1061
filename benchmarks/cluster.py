"""Benchmark sweeps on a Dask distributed cluster (``python -m benchmarks.run --scheduler ADDRESS``).

For campaigns that outgrow one machine.  The parent keeps everything a local sweep keeps
(the CSV written and flushed row by row, ``--resume``, the early stop of failing groups,
the progress bar) and hands each run to the cluster as one task through Dask's own API
(``Client.submit`` of :func:`run_isolated`, a function of this importable module; Dask
ships its arguments with cloudpickle).  On the worker the run gets its own fresh Python
process in its own session, exactly as a local run gets its own forked process: the hard
timeout, computed here per task, kills it there with any solver binary it started, and a
timeout, a crash or an exception is recorded, never lost.  (A subprocess rather than a
fork because Dask's worker processes are daemonic and may not fork children.)  A task
the cluster itself loses (a worker died, the code is missing there) is recorded as
``crashed`` with Dask's reason, and the campaign then exits non-zero.

The workers need ``benchmarks`` and ``milp_opacity`` importable: ``pip install .[benchmarks]``
installs both (the distribution ships the ``benchmarks`` package), or a shared checkout on
``PYTHONPATH``; and the MILP backends the suite uses.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import IO, Any, Protocol

import cloudpickle

from benchmarks.suites import Task
from benchmarks.worker import Execute, Running, base_row, reap, run_child

LOST_GRACE = 60.0
"""Seconds past a task's hard timeout after which the parent gives up on a cluster that has not answered."""


class SweepLike(Protocol):
    """What the cluster runner needs of :class:`benchmarks.sweep.Sweep`."""

    def next_task(self) -> Task | None: ...

    def record(self, row: dict[str, Any], task: Task) -> None: ...


class _Subprocess:
    """A ``subprocess.Popen`` with the interface of ``multiprocessing.Process`` that ``reap`` uses."""

    def __init__(self, popen: subprocess.Popen[bytes], conn: Connection) -> None:
        self.popen, self.pid = popen, popen.pid
        self.sentinel = os.dup(conn.fileno())  # the pipe reaches EOF when the child dies (a second fd: wait()
        # refuses the same object twice)

    def is_alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def exitcode(self) -> int | None:
        return self.popen.poll()

    def join(self, timeout: float | None = None) -> None:
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            pass

    def kill(self) -> None:
        self.popen.kill()


def child_main() -> None:
    """Entry point of the run's process: (task, execute_fn) by cloudpickle on stdin, messages on the inherited pipe."""
    fd = int(sys.argv[1])
    task, execute_fn = cloudpickle.loads(sys.stdin.buffer.read())
    run_child(task, Connection(fd, readable=False), execute_fn)


def _stderr_tail(err: IO[bytes], limit: int = 300) -> str:
    err.seek(0)
    lines = err.read().decode(errors="replace").strip().splitlines()
    return " | ".join(lines[-3:])[-limit:]


def run_isolated(task: Task, execute_fn: Execute, timeout: float) -> dict[str, Any]:
    """One run in a fresh process, killed (with its process group) after ``timeout`` s; its CSV row, whatever
    happened.  Runs on the Dask worker."""
    read_fd, write_fd = os.pipe()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p and os.path.isdir(p)))
    with tempfile.TemporaryFile() as err:
        popen = subprocess.Popen(
            [sys.executable, "-c", "from benchmarks.cluster import child_main; child_main()", str(write_fd)],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err, pass_fds=(write_fd,),
            start_new_session=True, env=env, cwd=os.getcwd())
        os.close(write_fd)
        conn = Connection(read_fd, writable=False)
        assert popen.stdin is not None
        try:
            popen.stdin.write(cloudpickle.dumps((task, execute_fn)))
            popen.stdin.close()
        except BrokenPipeError:  # the child died before reading: reaped as crashed below
            pass
        start = time.monotonic()
        proc = _Subprocess(popen, conn)
        running = [Running(task, proc, conn, start, start + timeout)]
        try:
            while True:
                done = reap(running)
                if done:
                    row = done[0][1]
                    break
        finally:
            os.close(proc.sentinel)
        if row.get("status") == "crashed" and (tail := _stderr_tail(err)):
            row["error"] = f"{row.get('error', '')}: {tail}"[:500]
    return row


def _lost(task: Task, why: str) -> dict[str, Any]:
    return base_row(task) | {"status": "crashed", "error": f"cluster: {why}"[:500]}


def run_on_cluster(sweep: SweepLike, scheduler: Any, workers: int | None, execute_fn: Execute,
                   timeout_fn: Callable[[Task], float]) -> None:
    """Feed the sweep's tasks to the cluster, at most ``workers`` (default: its threads) in flight."""
    from distributed import Client, wait

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    pending: dict[Any, tuple[Task, float, float]] = {}  # future -> (task, hard timeout, when the parent gives up)
    try:
        slots = workers or max(1, sum(client.nthreads().values()))
        while True:
            while len(pending) < slots and (task := sweep.next_task()) is not None:
                limit = timeout_fn(task)
                fut = client.submit(run_isolated, task, execute_fn, limit, pure=False)
                pending[fut] = (task, limit, time.monotonic() + limit + max(LOST_GRACE, limit))
            if not pending:
                break
            try:
                done = wait(list(pending), timeout=1.0, return_when="FIRST_COMPLETED").done
            except TimeoutError:  # nothing finished within the second: check the overdue ones
                done = set()
            now = time.monotonic()
            for fut in list(pending):
                task, limit, give_up = pending[fut]
                if fut in done:
                    try:
                        row = fut.result()
                    except Exception as exc:  # the cluster lost the run: recorded, the sweep goes on
                        row = _lost(task, f"{type(exc).__name__}: {exc}")
                elif now >= give_up:
                    fut.cancel()
                    row = _lost(task, f"no answer within {limit + max(LOST_GRACE, limit):.0f} s (hard timeout "
                                f"{limit:g} s): a stalled or lost worker")
                else:
                    continue
                del pending[fut]
                sweep.record(row, task)
    finally:
        if pending:
            client.cancel(list(pending))
        if client is not scheduler:
            client.close()
