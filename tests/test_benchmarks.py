"""The benchmark runner: stable schema, resumption, timeouts and crashes recorded, the tiny suite end to end."""

from __future__ import annotations

import csv
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from benchmarks import report
from benchmarks.run import COLUMNS, base_row, main, run_tasks
from benchmarks.suites import (
    CURRENT_FORMULATION,
    CURRENT_SERIES,
    NEW_DEFAULT_SERIES,
    SUITES,
    UNCONSTRAINED_SERIES,
    Task,
    get_suite,
    run_id_options,
    series_label,
)
from milp_opacity.ts.families import family

EXPECTED_COLUMNS = (
    "run_id", "suite", "family", "size", "seed", "instance",
    "ts_states", "ts_edges", "buchi_states", "product_states", "product_edges",
    "synth_Y", "synth_Z", "synth_edges",
    "binary_vars", "integer_vars", "continuous_vars", "constraints",
    "method", "solver", "time_limit",
    "status", "termination", "objective", "bound", "gap", "J_star", "price_of_opacity", "known_optimum", "bounds",
    "build_time", "solve_time", "wall_time", "peak_memory_mb",
    "message", "error",
)

Send = Callable[[dict[str, Any]], None]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _header(path: Path) -> tuple[str, ...]:
    with path.open(newline="") as fh:
        return tuple(next(csv.reader(fh)))


def _tasks(n: int, method: str = "fake", **kw: Any) -> list[Task]:
    return [Task("test", "fake", size, 0, method, time_limit=1.0, **kw) for size in range(n)]


def _ok(task: Task, send: Send) -> dict[str, Any]:
    send({"instance": f"fake{task.size}", "ts_states": task.size})
    return {"status": "optimal", "termination": "completed", "objective": task.size, "wall_time": 0.01}


def _by_size(task: Task, send: Send) -> dict[str, Any]:
    """Size 1 hangs, size 2 dies of a signal, size 3 raises, the rest succeed."""
    send({"instance": f"fake{task.size}", "ts_states": task.size})
    if task.size == 1:
        time.sleep(60)
    if task.size == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    if task.size == 3:
        raise RuntimeError("solver exploded")
    return _ok(task, send)


def _fail(task: Task, send: Send) -> dict[str, Any]:
    return {"status": "unknown", "termination": "time_limit", "wall_time": 1.0}


def test_schema_is_pinned() -> None:
    assert COLUMNS == EXPECTED_COLUMNS
    assert len(set(COLUMNS)) == len(COLUMNS)


def test_header_and_resume(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    tasks = _tasks(4)
    s1 = run_tasks(tasks[:2], out, execute_fn=_ok, progress=False)
    assert s1.written == 2 and _header(out) == COLUMNS
    s2 = run_tasks(tasks, out, resume=True, execute_fn=_ok, progress=False)
    assert (s2.written, s2.already_done) == (2, 2)
    s3 = run_tasks(tasks, out, resume=True, execute_fn=_ok, progress=False)
    assert s3.written == 0
    ids = [r["run_id"] for r in _rows(out)]
    assert sorted(ids) == sorted(t.run_id for t in tasks) and len(ids) == len(set(ids))
    assert _header(out) == COLUMNS


def test_existing_file_needs_resume_or_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    run_tasks(_tasks(1), out, execute_fn=_ok, progress=False)
    with pytest.raises(SystemExit, match="--resume"):
        run_tasks(_tasks(1), out, execute_fn=_ok, progress=False)
    run_tasks(_tasks(2), out, overwrite=True, execute_fn=_ok, progress=False)
    assert len(_rows(out)) == 2


def test_resume_refuses_another_schema(tmp_path: Path) -> None:
    out = tmp_path / "old.csv"
    out.write_text("run_id,status\nx,optimal\n")
    with pytest.raises(SystemExit, match="columns differ"):
        run_tasks(_tasks(1), out, resume=True, execute_fn=_ok, progress=False)


def test_timeout_crash_and_error_are_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    t0 = time.monotonic()
    summary = run_tasks(_tasks(5), out, workers=2, execute_fn=_by_size, timeout_fn=lambda t: 1.5, progress=False)
    assert time.monotonic() - t0 < 20
    rows = {int(r["size"]): r for r in _rows(out)}
    assert summary.written == 5 and sorted(rows) == [0, 1, 2, 3, 4]
    assert rows[0]["status"] == rows[4]["status"] == "optimal"
    assert rows[1]["status"] == "timeout" and "hard timeout" in rows[1]["error"]
    assert rows[1]["instance"] == "fake1" and rows[1]["ts_states"] == "1"  # what it was working on survives
    assert rows[2]["status"] == "crashed" and "SIGKILL" in rows[2]["error"]
    assert rows[3]["status"] == "error" and "solver exploded" in rows[3]["error"]


def test_failing_group_is_closed_early(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    run_tasks(_tasks(5, stop_after=2), out, execute_fn=_fail, progress=False)
    status = {int(r["size"]): r["status"] for r in _rows(out)}
    assert status == {0: "unknown", 1: "unknown", 2: "skipped", 3: "skipped", 4: "skipped"}


def test_suites_are_well_formed() -> None:
    for name, suite in SUITES.items():
        tasks = suite.tasks()
        assert tasks, name
        assert len({t.run_id for t in tasks}) == len(tasks)
        assert all(t.suite == name for t in tasks)
    tiny = get_suite("tiny").tasks()
    assert {t.method for t in tiny} == {"milp", "enumeration", "reference", "unconstrained"}
    scaling = get_suite("scaling").tasks()
    assert {t.method for t in scaling} == {"milp", "enumeration"} and {t.time_limit for t in scaling} == {60.0}
    assert {t.solver for t in get_suite("solvers").tasks()} >= {"highs"}


def test_tiny_suite_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "tiny.csv"
    assert main(["--suite", "tiny", "--out", str(out), "--quiet"]) == 0
    rows = _rows(out)
    assert _header(out) == COLUMNS and len(rows) == len(get_suite("tiny").tasks())
    assert {r["status"] for r in rows} <= {"optimal", "optimal_jp", "optimal_within_bounds"}
    assert {r["status"] for r in rows if r["method"] in ("reference", "enumeration")} == {"optimal_within_bounds"}
    for r in rows:  # every method agrees on these tiny instances, and the known optimum holds
        same = [s for s in rows if s["instance"] == r["instance"]]
        assert {s["objective"] for s in same} == {r["objective"]}
        if r["known_optimum"]:
            assert r["objective"] == r["known_optimum"]
        if r["method"] == "milp":
            assert int(r["binary_vars"]) > 0 and int(r["constraints"]) > 0
        if r["method"] == "enumeration":
            assert int(r["synth_Y"]) > 0
        assert int(r["product_states"]) > 0 and int(r["buchi_states"]) > 0
    assert main(["--suite", "tiny", "--out", str(out), "--resume", "--quiet"]) == 0
    assert len(_rows(out)) == len(rows)
    out_dir = tmp_path / "report"
    assert report.main([str(out), "--out-dir", str(out_dir), "--no-plots"]) == 0
    text = (out_dir / "report.md").read_text()
    assert "milp" in text and "enumeration" in text


def test_model_pieces_script_prints_and_writes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks import model_pieces

    out = tmp_path / "pieces.csv"
    assert model_pieces.main(["--only", "connectivity", "--time-limit", "2", "--csv", str(out)]) == 0
    assert "| connectivity | grid n=6 s0 |" in capsys.readouterr().out
    rows = out.read_text().splitlines()
    assert rows[0].startswith("experiment,") and len(rows) == 3


# ---------------------------------------------------------------------------------------------
# the maps suite: series labels, peak memory, the comparison tables
# ---------------------------------------------------------------------------------------------
def test_maps_suite_composition() -> None:
    tasks = get_suite("maps").tasks()
    assert {t.time_limit for t in tasks} == {60.0}
    assert {t.series for t in tasks} == {NEW_DEFAULT_SERIES, CURRENT_SERIES, UNCONSTRAINED_SERIES}
    assert {t.options for t in tasks if t.series == CURRENT_SERIES} == {CURRENT_FORMULATION}
    instances = {(t.family, t.size, t.seed) for t in tasks}
    grids = {f for f, _, _ in instances if f.startswith("gridmap")}
    assert grids == {f"gridmap{k}_{p}" for k in ("", "6") for p in ("far", "close", "spur", "random")}
    assert {(n, s) for f, n, s in instances if f == "gridmap_spur"} == {(n, s) for n in (10, 20, 30, 50)
                                                                        for s in (0, 1, 2)}
    assert {n for f, n, _ in instances if f.startswith("roadmap")} == {250, 500, 1000}
    assert len(instances) == 8 * 4 * 3 + 2 * 3 * 3 and len(tasks) == 3 * len(instances)
    assert all(t.stop_after is None for t in tasks if t.series == NEW_DEFAULT_SERIES)  # every size gets its proof
    for t in tasks[:3]:  # the family members exist (the largest are built in test_families)
        assert family(t.family, t.size, t.seed).num_states == t.size * t.size


def test_sequence_suite_composition() -> None:
    tasks = get_suite("sequence").tasks()
    assert {t.method for t in tasks} == {"milp", "reference"}
    assert {t.family for t in tasks} == {"grid_seq", "road_seq", "case_chain_seq", "case_copies_seq"}
    assert family(tasks[0].family, tasks[0].size, tasks[0].seed).observation == "sequence"
    assert all(t.stop_after is None for t in tasks if t.method == "milp")  # a global proof may follow a failed size
    assert all(t.stop_after == 2 for t in tasks if t.method == "reference")
    fitted = [t for t in tasks if t.method == "reference" and dict(t.options).get("max_loop_steps") == "fit"]
    assert {t.family for t in fitted} == {"case_chain_seq"} and len({t.series for t in fitted}) == 1
    for t in fitted:  # room for the known optimum's loop (5(k + 1) states), which the default 8 never gives
        assert t.solve_options()["max_loop_steps"] == 5 * (t.size + 1)
    with pytest.raises(ValueError, match="known optimum"):
        Task("sequence", "grid_seq", 4, 0, "reference", options=(("max_loop_steps", "fit"),)).solve_options()


def test_series_labels_and_groups() -> None:
    a = Task("s", "f", 1, 0, "milp", "highs")
    b = Task("s", "f", 1, 0, "milp", "highs", options=(("formulation", "lazy"),))
    assert a.series == "milp (highs)" and b.series == "milp (highs) [formulation='lazy']"
    assert a.group != b.group  # two formulations do not close each other's groups
    assert series_label("milp", "highs", run_id_options(b.run_id)) == b.series
    e = Task("s", "f", 1, 0, "enumeration", options=(("max_cycles", None),))
    assert e.series == "enumeration" and series_label("enumeration", None, run_id_options(e.run_id)) == "enumeration"
    assert run_id_options(a.run_id) == ""


def _hog(task: Task, send: Send) -> dict[str, Any]:
    """Size 0: 160 MB then done; size 1: 120 MB then hang (killed); size 2: nothing."""
    blob = bytearray((160, 120, 0)[task.size] * 1024 * 1024)
    blob[::4096] = b"\x01" * len(blob[::4096])  # touch every page: resident, not just reserved
    if task.size == 1:
        time.sleep(60)
    del blob
    return _ok(task, send)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads VmHWM from /proc (Linux)")
def test_peak_memory_is_per_run_and_survives_a_kill(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    run_tasks(_tasks(3), out, workers=1, execute_fn=_hog, timeout_fn=lambda t: 3.0, progress=False)
    rows = {int(r["size"]): r for r in _rows(out)}
    assert rows[1]["status"] == "timeout"
    peak = {n: float(rows[n]["peak_memory_mb"]) for n in rows}
    assert peak[0] >= 160 and peak[1] >= 120  # the killed run still says how much it held
    assert peak[2] < peak[0] - 100  # each run is measured on its own, not the sweep's maximum so far


def _fake_row(family_: str, size: int, series: tuple[str, tuple[tuple[str, Any], ...]], status: str, wall: float,
              mb: float, objective: int = 10) -> dict[str, Any]:
    method, opts = series
    t = Task("maps", family_, size, 0, method, "highs" if method == "milp" else None, 60.0, opts)
    proof = status.startswith("optimal")
    return {**base_row(t), "status": status, "termination": "completed" if proof else "time_limit",
            "objective": objective if proof else "", "wall_time": wall, "peak_memory_mb": mb}


def test_report_compares_new_default_current_and_unconstrained(tmp_path: Path) -> None:
    new, cur, unc = ("milp", ()), ("milp", CURRENT_FORMULATION), ("unconstrained", ())
    rows = [
        _fake_row("gridmap_far", 10, new, "optimal", 2.0, 300), _fake_row("gridmap_far", 10, cur, "optimal", 8.0, 900),
        _fake_row("gridmap_far", 10, unc, "optimal", 0.1, 80, objective=8),
        _fake_row("gridmap_far", 50, new, "optimal", 6.0, 700), _fake_row("gridmap_far", 50, cur, "timeout", 75.0, 9000),
        _fake_row("gridmap_far", 50, unc, "optimal", 0.2, 90, objective=8),
        _fake_row("gridmap_spur", 10, new, "optimal", 3.0, 400), _fake_row("gridmap_spur", 10, cur, "optimal_within_bounds", 1.5, 500),
    ]
    path = tmp_path / "maps.csv"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, restval="")
        w.writeheader()
        w.writerows(rows)
    assert report.main([str(path), "--out-dir", str(tmp_path / "rep"), "--no-plots"]) == 0
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "New default vs current formulation" in text and "opacity's extra time" in text
    assert "| gridmap_far | 1 | 0.25 | 0.25 | 0.25 | 0.25 |" in text  # 2 s / 8 s; the 50x50 timeout is left out
    assert "| all | 2 | 1.12 | 2 | 0.25 |" in text  # median of 0.25 and 2 (3 s / 1.5 s: a bounded proof, same J)
    assert "| gridmap_far | 2 | 25 | 30 | 20 |" in text  # new / unconstrained: 2/0.1 and 6/0.2
    assert "| gridmap_far | 50 | 700 | 9000 |" in text  # peak memory of the largest size, the timeout's included
    swapped = tmp_path / "swapped"
    assert report.main([str(path), "--out-dir", str(swapped), "--no-plots", "--new", CURRENT_SERIES,
                        "--current", NEW_DEFAULT_SERIES]) == 0
    assert "| gridmap_far | 1 | 4 | 4 | 4 | 4 |" in (swapped / "report.md").read_text()


@pytest.mark.parametrize(("kind", "size"), [("grid8", 8), ("road", 60)])
def test_independent_maps_are_valid_instances_and_their_answers_certify(kind: str, size: int, tmp_path: Path) -> None:
    """benchmarks/independent_maps.py: maps from another generator than ours, strongly connected, six stations;
    a small one solves in both models with a certified plan, and the script writes its CSV."""
    import networkx as nx

    from benchmarks import independent_maps

    inst = independent_maps.build(kind, size, 0, "sequence")
    g = nx.DiGraph(list(inst.edges))
    assert nx.is_strongly_connected(g) and g.number_of_nodes() == inst.num_states
    assert sum(1 for q in inst.states if inst.label(q)) == 6
    for obs in ("set", "sequence"):
        row = independent_maps.run(kind, size, 0, obs, 30.0)
        assert row["status"] in ("optimal", "optimal_jp", "optimal_within_bounds", "feasible", "infeasible")
        assert row["J_rho"] is None or row["certified"]
    with pytest.raises(ValueError, match="grid8"):
        independent_maps.build("hex", size, 0)
    out = tmp_path / "m.csv"
    monkey_maps = ((kind, size, 0),)
    independent_maps.MAPS, saved = monkey_maps, independent_maps.MAPS
    try:
        independent_maps.main(["--time-limit", "20", "--out", str(out), "--observation", "set"])
    finally:
        independent_maps.MAPS = saved
    assert len(list(csv.DictReader(out.open()))) == 1


def test_fitted_reference_finds_the_global_optimum_inside_its_bounds(tmp_path) -> None:
    """The fitted reading of the sequence suite's target: the reference, bounded by the MILP's optimal plan, finds that plan's J."""
    from benchmarks import fitted_reference as fr

    row = fr.fitted_row("case_copies_seq", 1, 30.0)  # the case study in the sequence model: J = P = 8
    assert row["milp_status"] == "optimal" and row["J_rho"] == 8 and row["finishes"] is True
    assert row["fit_loop"] == 5 and row["reference_J"] == 8
    assert fr.summary([row, {"family": "case_copies_seq", "states": 8, "milp_status": "feasible"}])[-1] == (
        "| `case_copies_seq` | 4 | 4 | 1.0× |")
    out = tmp_path / "fit.csv"
    assert fr.main(["--families", "case_copies_seq", "--sizes", "1", "--out", str(out)]) == 0
    assert out.read_text().splitlines()[1].startswith("case_copies_seq,1,4,optimal,8,8,")


def test_filter_and_exclude_select_the_default_series(capsys: pytest.CaptureFixture[str]) -> None:
    """The documented command for the maps suite's default series lists exactly its 114 runs."""
    assert main(["--suite", "maps", "--filter", "/milp/highs/tl60", "--exclude", "formulation=", "--list"]) == 0
    ids = capsys.readouterr().out.split()
    wanted = [t.run_id for t in get_suite("maps").tasks() if t.series == NEW_DEFAULT_SERIES]
    assert sorted(ids) == sorted(wanted) and len(ids) == 114
