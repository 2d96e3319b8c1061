"""Stop signals that arrive while the command line is still importing, before ``main()`` runs.

Imported first by :mod:`milp_opacity.cli`.  When the process *is* the command line
(``milp-opacity``, ``python -m milp_opacity`` or ``python -m milp_opacity.cli``), SIGINT and
SIGTERM are only recorded here, so an import is never cut in half (which would print a
traceback); ``main()`` then installs the real handlers
(:func:`milp_opacity.limits.install_stop_handlers`), sees the recorded signal and exits
130/143 at once.  A library import (tests, notebooks) changes nothing.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from types import FrameType

PENDING: list[int] = []


def record(signum: int, frame: FrameType | None) -> None:
    PENDING.append(signum)


def is_command_line(argv0: str, orig_argv: list[str]) -> bool:
    """Is this process the ``milp-opacity`` command (not a program importing the package)?

    ``python -m`` shows ``-m`` as ``argv[0]`` while the package is imported; ``sys.orig_argv`` names the module.
    """
    name = os.path.basename(os.path.normpath(argv0)) if argv0 not in ("", "-m", "-c") else ""
    if name in ("milp-opacity", "milp-opacity.exe"):
        return True
    for i, arg in enumerate(orig_argv[:-1]):
        if arg == "-m":
            return orig_argv[i + 1] in ("milp_opacity", "milp_opacity.cli")
    return False


COMMAND_LINE = bool(sys.argv) and is_command_line(sys.argv[0], list(getattr(sys, "orig_argv", [])))
"""The process is the command: it ends when ``main()`` returns (so a cut import can never be reused)."""

if COMMAND_LINE and threading.current_thread() is threading.main_thread():
    for _s in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(_s) is not signal.SIG_IGN:
            signal.signal(_s, record)
