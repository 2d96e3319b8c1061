"""What every ``milp-opacity`` command shares: exit codes, argument types, output files, the time limit.

Below both :mod:`milp_opacity.cli` (parser, entry point, solve/check/info/methods) and
:mod:`milp_opacity.commands` (waypoints, export, compare), so neither imports the other's
private names.  Imports only the standard library at module level: the entry point
installs its signal handlers before anything heavy is loaded.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from milp_opacity import limits
from milp_opacity.errors import OpacityError

PROG = "milp-opacity"
EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_BOUNDED, EXIT_FEASIBLE, EXIT_OPTIMAL_JP, EXIT_INTERRUPTED, EXIT_TERMINATED = 4, 5, 6, 130, 143
DEFAULT_METHOD = "milp"  # solvers.registry.DEFAULT_METHOD, named here so the parser imports no solver (tested)
MAX_PERIODS = 1_000_000  # --periods: the waypoints' own cap (export/waypoints.py) narrows it per plan


class UsageError(OpacityError):
    """A command-line argument that argparse cannot check by itself (bad --out path, KEY=VALUE, ...)."""


class CommandTimeLimit(Exception):  # noqa: N818 - a stop, not an error
    """The command's ``--time-limit`` passed outside a solve (loading, info, export, waypoints)."""

    def __init__(self, seconds: float, phase: str) -> None:
        super().__init__(f"time limit {seconds:g} s reached during {phase}; no answer")
        self.phase = phase


def exit_code(status: Any) -> int:
    """The exit code of ``solve`` for a result status: a script tells global from bounded answers by it alone."""
    from milp_opacity.solvers.result import Status

    if status == Status.OPTIMAL_JP:  # optimal in (J, P) over every run; the prefix cost not proven minimal
        return EXIT_OPTIMAL_JP
    if status.is_global:
        return EXIT_OK
    if status.is_bounded:
        return EXIT_BOUNDED
    if status == Status.FEASIBLE:
        return EXIT_FEASIBLE
    return EXIT_FAIL


def interrupted_code() -> int:
    """130 after SIGINT (or an interrupt raised some other way), 143 after SIGTERM."""
    return EXIT_TERMINATED if limits.stop_signal() == signal.SIGTERM else EXIT_INTERRUPTED


def forget_handled_interrupt() -> None:
    """Tell CPython that the interrupt was handled, so the exit code stays 130/143.

    CPython marks a ``KeyboardInterrupt`` that leaves code an extension module runs through
    ``PyRun_String`` during its import (seen with Ctrl-C while numpy/Pyomo load) as unhandled,
    and at exit kills itself with SIGINT (exit status -2) although ``main()`` caught it and
    returned.  Best effort: other interpreters have no such flag.
    """
    try:
        import ctypes

        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, AttributeError, ValueError, OSError):
        pass


def warn(text: str) -> None:
    sys.stderr.write(f"{PROG}: warning: {text}\n")
    sys.stderr.flush()


def note(args: argparse.Namespace, text: str) -> None:
    """One line on stderr before anything that can take long (stdout stays clean for --json)."""
    if not getattr(args, "quiet", False):
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def jsonable(x: Any) -> Any:
    """json.dumps fallback: sets sorted, objects with to_dict() as that, anything else as its string."""
    if isinstance(x, (set, frozenset)):
        return sorted(x)
    if hasattr(x, "to_dict"):
        return x.to_dict()
    return str(x)


def dumps(data: Any) -> str:
    """Indented JSON; infinities and NaN as strings (JSON has none)."""

    def fix(v: Any) -> Any:
        if isinstance(v, float) and (math.isinf(v) or math.isnan(v)):
            return str(v)
        if isinstance(v, dict):
            return {str(k): fix(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [fix(x) for x in v]
        return v

    return json.dumps(fix(data), indent=2, default=jsonable) + "\n"


# ---- output files --------------------------------------------------------------------------


def inputs_of(args: argparse.Namespace) -> list[str]:
    """Every file the command reads: an output may be none of them."""
    found = [getattr(args, k, None) for k in ("file", "plan", "mission_hoa")] + list(getattr(args, "files", None) or [])
    return [str(f) for f in found if isinstance(f, str)]


def check_out_path(out: str | None, args: argparse.Namespace, flag: str = "--out") -> Path | None:
    """Fail before any work (not after minutes of it) when ``out`` cannot be written."""
    if out is None:
        return None
    from milp_opacity.outputs import check_output

    return check_output(out, f"{flag} {out!r}", UsageError, inputs_of(args))


def write_output(text: str, out: Path | None, args: argparse.Namespace, flag: str = "--out") -> None:
    """``text`` to stdout, or atomically to ``out``; never after an interrupt, even one something swallowed."""
    if limits.stop_signal() is not None:
        raise KeyboardInterrupt
    if out is None:
        sys.stdout.write(text)
        return
    from milp_opacity.outputs import atomic_write

    atomic_write(out, text, what=f"{flag} {str(out)!r}", error=UsageError, inputs=inputs_of(args))


# ---- argument types ----------------------------------------------------------------------


def time_limit_arg(text: str) -> float:
    """Seconds > 0; ``inf`` and anything above :data:`limits.MAX_SECONDS` saturate there."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: the time limit must be a positive number of seconds "
                                         f"(up to inf; above {limits.MAX_SECONDS:g} it means {limits.MAX_SECONDS:g})")
    return limits.saturated(value)


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive whole number")
    return value


def periods_arg(text: str) -> int:
    """1 to :data:`MAX_PERIODS`: each period is a lap of rows, so 10^8 of them would exhaust memory."""
    value = positive_int(text)
    if value > MAX_PERIODS:
        raise argparse.ArgumentTypeError(f"{text!r}: give between 1 and {MAX_PERIODS:,} periods")
    return value


def load_plan(path: str) -> Any:
    """A Plan from a plan file or from a saved Result (its "plan" key), with one-line errors."""
    from milp_opacity.solvers.result import Plan

    return Plan.load(path)


# ---- the whole command's time limit --------------------------------------------------------


@contextmanager
def within(deadline: limits.Deadline, seconds: float | None) -> Iterator[None]:
    """Run a command's own phases (loading, info, export, waypoints) inside ``deadline``: the automaton and product
    builders read it, the watchdog stops code that never looks; running out is :class:`CommandTimeLimit`."""
    if deadline.at is None:
        yield
        return
    from milp_opacity.early_signals import COMMAND_LINE

    try:  # an import is cut only in a process that ends with the command (not in tests or notebooks)
        with limits.active(deadline), limits.watchdog(deadline, cut_imports=COMMAND_LINE):
            deadline.check("start-up")
            yield
    except limits.TimeLimitReached as stop:
        raise CommandTimeLimit(seconds or 0.0, stop.phase) from None
    except limits.ImportCut:  # the command ends now: a half-imported module is never used
        raise CommandTimeLimit(seconds or 0.0, "start-up (loading modules)") from None


def time_left(deadline: limits.Deadline, seconds: float | None, phase: str) -> float | None:
    """What is left of the command's limit for a solve (None: no limit); none left is :class:`CommandTimeLimit`."""
    left = deadline.left()
    if left is not None and left <= 0:
        raise CommandTimeLimit(seconds or 0.0, phase)
    return left


def existing(paths: Iterable[str]) -> list[str]:
    return [p for p in paths if Path(p).exists()]
