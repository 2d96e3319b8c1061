"""The one logging set-up of the command line, and its live progress line.

Everything the package says goes through :mod:`logging` under ``milp_opacity.*``
(the engines, ``milp_opacity.progress``, and the raw MILP solver output under
``milp_opacity.solver.<backend>`` at DEBUG).  The CLI maps its flags onto it:

=========  ======================================================  ==============
flag       what reaches stderr                                     level
=========  ======================================================  ==============
``-q``     errors only (no progress line)                          ERROR
(none)     warnings and the live progress line                     WARNING
``-v``     + what each engine does (levels, iterations, cuts)      INFO
``-vv``    + the raw solver log and every progress event           DEBUG
=========  ======================================================  ==============

stdout carries only the command's answer (the JSON with ``--json``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import shutil
import sys
import time
from collections.abc import Iterator
from typing import Any, TextIO

from milp_opacity.progress_event import Progress

ROOT_LOGGER = "milp_opacity"
_HANDLER_MARK = "_milp_opacity_cli_handler"


def level_for(verbosity: int) -> int:
    """``-q`` → -1, no flag → 0, ``-v`` → 1, ``-vv`` → 2."""
    if verbosity < 0:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(verbosity, logging.DEBUG)


def configure(verbosity: int, stream: TextIO | None = None) -> logging.Handler:
    """Route ``milp_opacity.*`` (and Pyomo's warnings) to ``stream`` (stderr) at the flag's level."""
    level = level_for(verbosity)
    root = logging.getLogger(ROOT_LOGGER)
    for h in list(root.handlers):  # configure() may run more than once in one process (tests)
        if getattr(h, _HANDLER_MARK, False):
            root.removeHandler(h)
    handler = logging.StreamHandler(stream if stream is not None else sys.stderr)
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s" if verbosity >= 1 else "%(message)s"))
    setattr(handler, _HANDLER_MARK, True)
    root.addHandler(handler)
    root.setLevel(level)
    root.propagate = False
    # Pyomo's own warnings (e.g. "Loading a SolverResults object with an 'aborted' status") are noise
    # unless the user asked for detail.
    logging.getLogger("pyomo").setLevel(logging.WARNING if verbosity >= 1 else logging.ERROR)
    return handler


@contextlib.contextmanager
def configured(verbosity: int, stream: TextIO | None = None) -> Iterator[logging.Handler]:
    """:func:`configure` for the duration of a command, then the previous logging state again.

    The CLI's entry point can run many times in one process (tests, notebooks); a handler
    left behind would keep writing to a stream that is gone.
    """
    root, pyomo = logging.getLogger(ROOT_LOGGER), logging.getLogger("pyomo")
    saved = (root.level, root.propagate, pyomo.level, list(root.handlers))
    handler = configure(verbosity, stream)
    try:
        yield handler
    finally:
        handler.flush()
        root.removeHandler(handler)
        root.setLevel(saved[0])
        root.propagate = saved[1]
        pyomo.setLevel(saved[2])
        for h in saved[3]:
            if h not in root.handlers:
                root.addHandler(h)


class ProgressLine:
    """The live progress display on stderr: a tqdm status bar on a terminal or in a notebook, one line per change
    elsewhere.

    Events of one phase are merged (a field an event leaves out keeps its last value), so an engine can
    report only what it knows at that point; a new phase starts from nothing (a level, a bound or a count
    of one phase says nothing about the next).  Off a terminal a line is written when the phase, level,
    best J or bound changes, or every ``every`` seconds, so a log file stays short.
    """

    def __init__(self, stream: TextIO | None = None, every: float = 5.0, bar: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) or in_notebook()
        self.every = every
        self.phase: str | None = None
        self.best: float | None = None
        self.bound: float | None = None
        self.detail: dict[str, Any] = {}
        self._last_key: tuple[Any, ...] | None = None
        self._last_time = 0.0
        self._dirty = False
        self._want_bar = self.tty if bar is None else bar
        self._bar: Any = None  # made at the first event: a solve that reports nothing leaves no empty bar

    def __call__(self, event: Progress) -> None:
        if event.phase != self.phase:  # fields belong to one phase
            self.phase, self.best, self.bound, self.detail = event.phase, None, None, {}
        self.best = event.best if event.best is not None else self.best
        self.bound = event.bound if event.bound is not None else self.bound
        self.detail.update(event.detail)
        merged = Progress(event.phase, self.best, self.bound, dict(self.detail), event.elapsed)
        if self._want_bar and self._bar is None:
            self._bar = _make_bar(self.stream, merged.line().rsplit(" | ", 1)[0])
            self._want_bar = self._bar is not None
        if self._bar is not None:
            self._bar.set_description_str(merged.line().rsplit(" | ", 1)[0], refresh=True)  # tqdm shows the time
            return
        key = (self.phase, self.detail.get("level"), self.best, self.bound)
        now = time.monotonic()
        if not self.tty and key == self._last_key and now - self._last_time < self.every:
            return
        self._last_key, self._last_time = key, now
        text = "progress: " + merged.line()
        if self.tty:
            self.stream.write("\r\x1b[K" + text[:200])
            self._dirty = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the live display (a terminal's cursor goes to the next line)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._dirty:
            self.stream.write("\n")
            self.stream.flush()
            self._dirty = False


def in_notebook() -> bool:
    """Is this a Jupyter kernel (where stderr is no terminal but shows a live widget or line)?"""
    shell = getattr(sys.modules.get("IPython"), "get_ipython", lambda: None)()
    return type(shell).__name__ == "ZMQInteractiveShell"


def _make_bar(stream: TextIO, first: str) -> Any:
    """A tqdm status bar (no total: the engines do not know one), or None where tqdm is missing."""
    try:
        if in_notebook() and importlib.util.find_spec("ipywidgets") is not None:
            from tqdm.notebook import tqdm
        else:  # (a notebook without ipywidgets: tqdm's text bar, which a notebook shows in place too)
            from tqdm import tqdm
    except ImportError:
        return None
    size = shutil.get_terminal_size()  # (a pty may report 0 x 0, where tqdm would hide its bar: 80 x 24 then)
    return tqdm(total=None, desc=first, file=stream, bar_format="progress: {desc} | {elapsed}", leave=True,
                ncols=size.columns, nrows=size.lines, mininterval=0.1)
