"""Benchmark sweeps on a real Dask cluster: ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1.

The documented recipe, for real: the tasks go through Dask's API to worker processes that
import the benchmark code themselves; timeouts, crashes and errors are recorded exactly as
locally, the answers are the local answers, and a campaign whose runs crash exits non-zero.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest

from benchmarks import run
from benchmarks.run import COLUMNS, main, run_tasks
from benchmarks.suites import Task
from tests.test_benchmarks import _by_size, _tasks

distributed = pytest.importorskip("distributed")
ROOT = Path(__file__).resolve().parents[1]
START_SECONDS = 90  # for the scheduler and both workers to come up (a loaded CI machine)


def _short(task: Task) -> float:
    return 3.0


def _start(args: list[str], env: dict[str, str], cwd: Path, log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as fh:  # its own session: the kill takes a worker's nanny and its worker process
        return subprocess.Popen([sys.executable, "-m", "dask", *args], env=env, cwd=cwd, stdout=fh,
                                stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A scheduler on a free port of 127.0.0.1 and two one-thread workers, this checkout on their path."""
    where = tmp_path_factory.mktemp("dask")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    info = where / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                     str(info)], env, where, where / "scheduler.log")]
    try:
        deadline = time.monotonic() + START_SECONDS
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() < deadline and procs[0].poll() is None, (where / "scheduler.log").read_text()
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            procs.append(_start(["worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                 "--no-dashboard", "--death-timeout", "60"], env, where, where / f"worker{i}.log"))
        with distributed.Client(address, timeout=START_SECONDS) as client:
            client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
        yield address
    finally:
        _stop(procs)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _answers(path: Path) -> dict[str, tuple[str, str, str]]:
    return {r["run_id"]: (r["status"], r["objective"], r["price_of_opacity"]) for r in _rows(path)}


@pytest.mark.slow
def test_tiny_suite_on_the_cluster_gives_the_local_answers(cluster: str, tmp_path: Path) -> None:
    """``python -m benchmarks.run --suite tiny --scheduler ...``: before, every run crashed (the workers could not
    unpickle ``__main__.execute``) and the runner still exited 0."""
    local, remote = tmp_path / "local.csv", tmp_path / "cluster.csv"
    assert main(["--suite", "tiny", "--out", str(local), "--quiet", "--workers", "2"]) == 0
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "benchmarks.run", "--suite", "tiny", "--out", str(remote), "--quiet",
           "--scheduler", cluster]  # as documented: the runner is __main__ there
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    got, want = _answers(remote), _answers(local)
    assert len(want) == 12 and got == want
    assert {s for s, _, _ in got.values()} <= {"optimal", "optimal_jp", "optimal_within_bounds"}
    with remote.open(newline="") as fh:
        assert tuple(next(csv.reader(fh))) == COLUMNS
    assert all(r["peak_memory_mb"] for r in _rows(remote))
    assert main(["--suite", "tiny", "--out", str(remote), "--resume", "--quiet", "--scheduler", cluster]) == 0
    assert len(_rows(remote)) == 12


@pytest.mark.slow
def test_timeouts_crashes_and_errors_on_the_cluster(cluster: str, tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    t0 = time.monotonic()
    summary = run_tasks(_tasks(5), out, scheduler=cluster, execute_fn=_by_size, timeout_fn=_short, progress=False)
    assert time.monotonic() - t0 < 60
    rows = {int(r["size"]): r for r in _rows(out)}
    assert summary.written == 5 and sorted(rows) == [0, 1, 2, 3, 4]
    assert rows[0]["status"] == rows[4]["status"] == "optimal"
    assert rows[1]["status"] == "timeout" and rows[1]["instance"] == "fake1"  # killed on the worker
    assert rows[2]["status"] == "crashed" and "SIGKILL" in rows[2]["error"]
    assert rows[3]["status"] == "error" and "solver exploded" in rows[3]["error"]


def _crashing_sweep(tasks: list[Task], out: str, **kw: object) -> run.RunSummary:
    kw.update(execute_fn=_by_size, progress=False)
    return run_tasks([t for t in _tasks(3) if t.size != 1], out, **kw)  # type: ignore[arg-type]


def test_a_campaign_with_crashed_runs_exits_non_zero(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(run, "run_tasks", _crashing_sweep)
    assert main(["--suite", "tiny", "--out", str(tmp_path / "r.csv"), "--quiet"]) == 1
    assert "1 of 2 runs crashed" in capsys.readouterr().err


def test_the_distribution_ships_the_benchmark_package() -> None:
    """Workers import ``benchmarks`` from the installed distribution (``pip install .[benchmarks]``)."""
    from setuptools import find_packages

    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    found = find_packages(str(ROOT), include=find["include"], exclude=find.get("exclude", ()))
    assert {"milp_opacity", "milp_opacity.solvers", "milp_opacity.engines.lazy", "benchmarks"} <= set(found)
    assert not any(p.startswith("tests") for p in found)
