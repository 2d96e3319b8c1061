"""Output files, signals and whole-command time limits of the command line (milp_opacity/outputs.py, cli_base.py).

Outputs never destroy an input or a special file; one atomic writer honours the umask and
leaves no temporary file behind (a killed writer's is removed by the next write); SIGINT and
SIGTERM at any moment end in 130/143 without a traceback and without ``--out``; ``--time-limit``
covers the whole command and saturates; counts such as ``--periods`` are bounded.
"""

from __future__ import annotations

import ast
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import milp_opacity as mo
from milp_opacity import limits, outputs
from milp_opacity.cli import main
from milp_opacity.errors import InstanceFileError, OpacityError, PlanError
from milp_opacity.solvers.result import Result

ROOT = Path(__file__).resolve().parent.parent
CASE = str(ROOT / "models" / "case_study.yaml")
SLOW_CASE = str(ROOT / "models" / "grid_seq_n3_s0.yaml")  # minutes without a limit


def cli(*args: str, timeout: float = 120, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "milp_opacity.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)


def refused(rc: int, err: str, *words: str) -> None:
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith(("solving ", "progress: "))]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("milp-opacity: error: "), err
    assert all(w in lines[0] for w in words), err


@pytest.fixture(scope="module")
def result_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("res") / "result.json"
    assert main(["solve", CASE, "-q", "--out", str(path)]) == 0
    return path


# ---- outputs never destroy inputs or special files ---------------------------------------


def test_out_naming_the_mission_hoa_input_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    hoa = tmp_path / "phi.hoa"
    assert main(["export", CASE, "--format", "hoa", "--automaton", "phi", "--out", str(hoa)]) == 0
    before = hoa.read_bytes()
    capsys.readouterr()
    rc = main(["solve", CASE, "-q", "--formula", "true", "--mission-hoa", str(hoa), "--out", str(hoa)])
    refused(rc, capsys.readouterr().err, "input file")
    assert hoa.read_bytes() == before


def test_out_onto_a_fifo_is_refused_and_the_fifo_stays(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    rc = main(["solve", CASE, "-q", "--out", str(fifo)])
    refused(rc, capsys.readouterr().err, "not a regular file")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_out_onto_a_device_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    link = tmp_path / "null"  # a link to /dev/null: before the fix the rename replaced the link, never /dev/null
    link.symlink_to(os.devnull)
    for target in (str(link), os.devnull):
        rc = main(["solve", CASE, "-q", "--out", target])
        refused(rc, capsys.readouterr().err, "not a regular file")
    assert link.is_symlink() and stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_out_as_a_hard_link_or_symlink_of_an_input_is_refused(tmp_path: Path, result_file: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    plan = tmp_path / "plan.json"
    plan.write_bytes(result_file.read_bytes())
    hard, soft = tmp_path / "hard.json", tmp_path / "soft.json"
    os.link(plan, hard)
    soft.symlink_to(plan)
    before = plan.read_bytes()
    for out in (hard, soft):
        rc = main(["waypoints", CASE, str(plan), "--out", str(out)])
        refused(rc, capsys.readouterr().err, "input file")
    inst = tmp_path / "inst.yaml"
    inst.write_text(Path(CASE).read_text())
    os.link(inst, tmp_path / "inst_link.yaml")
    rc = main(["export", str(inst), "--out", str(tmp_path / "inst_link.yaml")])
    refused(rc, capsys.readouterr().err, "input file")
    rc = main(["compare", str(inst), "--csv", str(tmp_path / "inst_link.yaml")])
    refused(rc, capsys.readouterr().err, "--csv", "input file")
    assert plan.read_bytes() == before and inst.read_text() == Path(CASE).read_text()


def test_library_writers_refuse_special_files(tmp_path: Path, result_file: Path) -> None:
    from milp_opacity.export.graphfiles import write_graphml

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    result = Result.load(result_file)
    inst = mo.load_instance(CASE)
    for call, error in ((lambda: result.save(fifo), PlanError), (lambda: result.plan.save(fifo), PlanError),
                        (lambda: mo.save_instance(inst, fifo), InstanceFileError),
                        (lambda: write_graphml(inst, fifo), InstanceFileError),
                        (lambda: mo.save_instance(inst, tmp_path), InstanceFileError)):
        with pytest.raises(error, match="not a regular file|directory"):
            call()
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


# ---- one atomic writer -------------------------------------------------------------------


def test_new_files_honour_the_umask_and_replaced_files_keep_their_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        new = tmp_path / "new.json"
        outputs.atomic_write(new, "{}\n")
        assert stat.S_IMODE(os.stat(new).st_mode) == 0o644  # mkstemp made 0600
        os.chmod(new, 0o600)
        outputs.atomic_write(new, "[]\n")
        assert stat.S_IMODE(os.stat(new).st_mode) == 0o600 and new.read_text() == "[]\n"
        os.umask(0o077)
        other = tmp_path / "other.json"
        outputs.atomic_write(other, "x")
        assert stat.S_IMODE(os.stat(other).st_mode) == 0o600
    finally:
        os.umask(old)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dest = tmp_path / "plan.json"
    dest.write_text("old")

    def boom(fd: int) -> None:
        raise KeyboardInterrupt  # a signal in the middle of the write

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        outputs.atomic_write(dest, "new")
    assert dest.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]
    assert not outputs.LIVE_TEMPS


def test_stale_temporaries_of_ours_are_removed_and_nothing_else(tmp_path: Path) -> None:
    dest = tmp_path / "r.json"
    dead = _dead_pid()
    host = outputs.host_tag()
    stale_dead = tmp_path / f".r.json.{host}-{dead}-0badc0de{outputs.TEMP_SUFFIX}"
    live_young = tmp_path / f".r.json.{host}-{os.getppid()}-0badc0de{outputs.TEMP_SUFFIX}"
    live_old = tmp_path / f".r.json.{host}-{os.getppid()}-00c0ffee{outputs.TEMP_SUFFIX}"
    other_host = tmp_path / f".r.json.abcdef-{dead}-0badc0de{outputs.TEMP_SUFFIX}"
    foreign = [tmp_path / ".r.json.abc123.tmp", tmp_path / f".s.json.{host}-{dead}-0badc0de{outputs.TEMP_SUFFIX}"]
    for p in (stale_dead, live_young, live_old, other_host, *foreign):
        p.write_text("partial")
    hour_ago = time.time() - outputs.STALE_AFTER - 60
    os.utime(live_old, (hour_ago, hour_ago))
    outputs.atomic_write(dest, "ok")
    left = {p.name for p in tmp_path.iterdir()}
    assert stale_dead.name not in left and live_old.name not in left
    assert {live_young.name, other_host.name, *(p.name for p in foreign), "r.json"} == left


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_one_atomic_writer_and_no_import_circle() -> None:
    package = ROOT / "milp_opacity"
    for path in package.rglob("*.py"):
        text = path.read_text()
        if path.name != "outputs.py":
            assert "mkstemp(" not in text and "os.replace(" not in text, f"{path}: write through outputs.atomic_write"
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and node.module == "milp_opacity.cli":
                assert path.name == "__main__.py", f"{path} imports the entry point (an import circle)"
            if path.name in ("cli.py", "commands.py", "cli_base.py") and isinstance(node, ast.ImportFrom) \
                    and (node.module or "").startswith("milp_opacity"):
                assert not [a.name for a in node.names if a.name.startswith("_") and not a.name.endswith("__")], path


# ---- signals -----------------------------------------------------------------------------


def test_an_interrupt_an_import_swallows_still_stops_the_command(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    import milp_opacity.commands as commands

    real = commands.load_from_args

    def swallowing(args: object, path: str | None = None) -> object:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
        except KeyboardInterrupt:  # what a careless import does
            pass
        return real(args, path)

    monkeypatch.setattr(commands, "load_from_args", swallowing)
    out = tmp_path / "r.json"
    rc = main(["solve", CASE, "-q", "--out", str(out)])
    assert rc == 130 and not out.exists()
    assert "interrupted" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored for the caller


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.15, 0.3, 0.6, 1.0, 1.6, 2.4])
def test_sigint_at_any_moment_of_start_up_gives_130_and_one_line(tmp_path: Path, delay: float) -> None:
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, "-m", "milp_opacity.cli", "solve", CASE, "-q", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    if "<frozen site>" in stderr and "milp_opacity" not in stderr:
        pytest.skip("the signal came during Python's own start-up (site), before any of the package runs")
    assert "Traceback" not in stderr, stderr
    if proc.returncode in (0, -signal.SIGINT) and "result written" in stdout:
        # the command had already finished: a complete answer (a signal after its handlers were restored, in the
        # interpreter's teardown, ends the process by the signal's default action - the answer stands)
        assert out.exists()
        return
    assert proc.returncode == 130 and "milp-opacity: interrupted" in stderr and not out.exists(), (proc.returncode,
                                                                                                     stderr)
    assert [p.name for p in tmp_path.iterdir()] == []


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stop_signal_during_the_solve_removes_every_temporary(tmp_path: Path, sig: int, code: int) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out" / "r.json"
    out.parent.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.Popen([sys.executable, "-m", "milp_opacity.cli", "solve", SLOW_CASE, "--solver", "cbc",
                             "--time-limit", "60", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    t0 = time.monotonic()
    _wait_for(lambda: any(tmp.iterdir()), 40)  # CBC's files in Pyomo's temporary folder: the solve is running
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code and "Traceback" not in stderr, stderr
    assert not out.exists() and list(out.parent.iterdir()) == []
    assert list(tmp.iterdir()) == [], "temporary files left in TMPDIR"
    assert time.monotonic() - t0 < 60


def _wait_for(cond: object, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():  # type: ignore[operator]
            return
        time.sleep(0.05)
    pytest.skip("the solve never reached the backend on this machine")


def test_stop_handlers_record_sigterm_as_143() -> None:
    from milp_opacity.cli_base import interrupted_code

    restore = limits.install_stop_handlers()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        assert limits.stop_signal() == signal.SIGTERM and interrupted_code() == 143
        with pytest.raises(KeyboardInterrupt):
            limits.stop_if_interrupted()  # remembered, whatever swallowed it
    finally:
        restore()
    assert limits.stop_signal() is None and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


# ---- extreme values ----------------------------------------------------------------------


@pytest.mark.parametrize("value", ["1e10", "inf", "1e308"])
def test_huge_time_limits_saturate(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", CASE, "-q", "--time-limit", value]) == 0
    assert "status: optimal" in capsys.readouterr().out


def test_library_time_limit_saturates() -> None:
    r = mo.solve(mo.load_instance(CASE), time_limit=1e10, price_of_opacity=False)
    assert r.status.value == "optimal"


@pytest.mark.parametrize("value", ["nan", "-1", "0", "-inf", "soon"])
def test_bad_time_limits_are_refused(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["solve", CASE, "--time-limit", value])
    refused(exc.value.code, capsys.readouterr().err, "--time-limit")


def test_periods_are_bounded(result_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["waypoints", CASE, str(result_file), "--periods", "100000000"])
    refused(exc.value.code, capsys.readouterr().err, "between 1 and 1,000,000")
    rc = main(["waypoints", CASE, str(result_file), "--periods", "1000000"])  # legal flag, too many rows here
    refused(rc, capsys.readouterr().err, "periods must be between 1 and")
    with pytest.raises(PlanError, match="between 1 and"):
        mo.waypoints(mo.load_instance(CASE), Result.load(result_file).plan, periods=10**8)


# ---- the whole command's time limit ------------------------------------------------------


def test_the_time_line_and_the_limit_count_the_whole_call(monkeypatch: pytest.MonkeyPatch) -> None:
    from milp_opacity.solvers import registry

    real = registry.load_method

    def slow_load(name: str) -> object:
        time.sleep(0.6)  # a method whose modules take long to import
        return real(name)

    monkeypatch.setattr(registry, "load_method", slow_load)
    inst = mo.load_instance(CASE)
    r = mo.solve(inst, price_of_opacity=False)
    assert r.wall_time >= 0.6  # the call's wall time (it was taken after the imports)
    r = mo.solve(inst, price_of_opacity=False, time_limit=0.3)
    assert r.termination.value == "time_limit" and r.plan is None


def _many_gf(tmp_path: Path, n: int = 22) -> Path:
    props = [f"p{i}" for i in range(n)]
    doc = {"name": "many_gf", "initial": "q0", "states": {f"q{j}": props[j * 6:(j + 1) * 6] for j in range(4)},
           "edges": [["q0", "q1", 1], ["q1", "q2", 1], ["q2", "q3", 1], ["q3", "q0", 1], ["q1", "q0", 1]],
           "formula": " & ".join(f"GF {p}" for p in props), "optimize": "p0", "observable": ["p1"],
           "decoys": [props[-1]], "observation": "set"}
    path = tmp_path / "many_gf.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.slow
@pytest.mark.parametrize("command", ["info", "export", "solve"])
def test_time_limit_bounds_the_whole_command(tmp_path: Path, command: str) -> None:
    path = _many_gf(tmp_path)  # Spot needs minutes for 22 GF conjuncts
    extra = {"info": [], "export": ["--format", "hoa", "--automaton", "product"], "solve": ["--json"]}[command]
    limit = 4.0
    t0 = time.monotonic()
    proc = cli(command, str(path), "--time-limit", str(limit), *extra, timeout=120)
    elapsed = time.monotonic() - t0
    assert elapsed <= 1.1 * limit + 2, elapsed
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    if command == "solve":  # the result says it (JSON on stdout)
        data = json.loads(proc.stdout)
        assert data["status"] == "unknown" and data["termination"] == "time_limit" and "time limit" in data["message"]
    else:
        assert "time limit 4 s reached" in proc.stderr


@pytest.mark.slow
def test_solve_time_limit_counts_start_up(tmp_path: Path) -> None:
    t0 = time.monotonic()
    proc = cli("solve", SLOW_CASE, "--time-limit", "5", "-q", "--out", str(tmp_path / "r.json"))
    elapsed = time.monotonic() - t0
    assert proc.returncode in (1, 4, 5), proc.stderr
    assert elapsed <= 1.1 * 5 + 2, elapsed  # start-up and loading included (they took 2-3 s here)


def test_errors_module_is_the_root(tmp_path: Path) -> None:
    with pytest.raises(OpacityError):
        outputs.check_output(tmp_path, "the file", OpacityError)


def test_the_watchdog_never_cuts_an_import_in_half(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "slow_module_for_the_watchdog.py").write_text("import time\ntime.sleep(0.9)\nDONE = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(limits.TimeLimitReached):
        with limits.watchdog(limits.Deadline.after(0.05)):  # fires at 0.55 s, inside the import
            import slow_module_for_the_watchdog  # noqa: F401
            time.sleep(3)
    assert sys.modules["slow_module_for_the_watchdog"].DONE  # a broken half-module some `except Exception` hides


def test_the_parser_imports_no_heavy_module_and_names_the_default_method() -> None:
    from milp_opacity.cli_base import DEFAULT_METHOD
    from milp_opacity.solvers.registry import DEFAULT_METHOD as REGISTRY_DEFAULT

    assert DEFAULT_METHOD == REGISTRY_DEFAULT
    code = ("import sys; from milp_opacity.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('spot', 'pyomo', 'networkx', 'numpy', 'scipy') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.stdout.strip() == "[]", proc.stdout + proc.stderr  # the heavy imports come under --time-limit


@pytest.mark.slow
def test_a_command_that_runs_out_of_time_in_process_leaves_no_broken_module() -> None:
    code = (f"from milp_opacity.cli import main; a = main(['solve', {CASE!r}, '-q', '--time-limit', '0.2']); "
            f"b = main(['solve', {CASE!r}, '-q']); print('codes', a, b)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert "codes 1 0" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]  # imports are never cut in-process
