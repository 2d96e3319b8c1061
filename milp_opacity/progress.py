"""Progress events from the engines: a hook any caller can listen to.

An engine calls :func:`report` at the moments a user waiting for a long solve
cares about (a new period level, a master iteration, a new incumbent).  The
call costs almost nothing when nobody listens.  Listeners are registered with
:func:`listen` (a context manager, local to the current thread/context), e.g.
the CLI's live progress line::

    from milp_opacity import progress
    with progress.listen(lambda ev: print(ev.line())):
        mo.solve(inst)

or :func:`show` for the CLI's own display (a tqdm bar on a terminal or in a notebook).

Every event is also logged at DEBUG under ``milp_opacity.progress``.

What ``best`` may show: only the ``J_rho`` of a certified plan of the problem being
solved, one the result would return (or beat).  An engine that solves a *relaxation*
(the sequence model's set-model step) runs inside :func:`relaxation`: its events
keep their bound (a relaxation's lower bound bounds the problem too) and lose their
``best`` (a relaxation's plan need not be a plan of the problem).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from typing import Any

from milp_opacity.progress_event import Progress

log = logging.getLogger("milp_opacity.progress")


Listener = Callable[[Progress], None]
_listeners: ContextVar[tuple[Listener, ...]] = ContextVar("milp_opacity_progress_listeners", default=())
_started: ContextVar[float | None] = ContextVar("milp_opacity_progress_started", default=None)
_relaxed: ContextVar[str | None] = ContextVar("milp_opacity_progress_relaxation", default=None)
_QUIET = "\0quiet"  # (a phase no engine names: inside quiet(), nothing is reported)


def report(phase: str, *, best: float | None = None, bound: float | None = None, **detail: Any) -> None:
    """Tell the listeners (and the DEBUG log) where an engine is; cheap when nobody listens."""
    listeners = _listeners.get()
    if not listeners and not log.isEnabledFor(logging.DEBUG):
        return
    t0 = _started.get()
    relaxed = _relaxed.get()
    if relaxed == _QUIET:
        return
    if relaxed is not None:  # a relaxation's plan is no plan of the problem: its J is not "best", nor its period
        phase, best = relaxed, None
        detail.pop("period", None)
    event = Progress(phase, best, bound, detail, 0.0 if t0 is None else time.perf_counter() - t0)
    log.debug("%s", event.line())
    for listener in listeners:
        try:
            listener(event)
        except Exception:  # a broken display must never break a solve
            log.exception("progress listener %r failed", listener)


@contextlib.contextmanager
def listen(listener: Listener) -> Iterator[None]:
    """Call ``listener(event)`` for every :func:`report` made inside the block."""
    token = _listeners.set(_listeners.get() + (listener,))
    start = _started.set(_started.get() or time.perf_counter())
    try:
        yield
    finally:
        _started.reset(start)
        _listeners.reset(token)


@contextlib.contextmanager
def relaxation(phase: str) -> Iterator[None]:
    """Report the events made inside the block as ``phase``, without their ``best``.

    For an engine run on a relaxation of the problem being solved (its incumbents are
    plans of the relaxation only; its lower bounds hold for the problem too).
    """
    token = _relaxed.set(_QUIET if _relaxed.get() == _QUIET else phase)  # (inside quiet(): still nothing)
    try:
        yield
    finally:
        _relaxed.reset(token)


@contextlib.contextmanager
def show(stream: Any = None) -> Iterator[None]:
    """The CLI's live display for solves inside the block: a tqdm status bar on a terminal or in a Jupyter
    notebook, one plain line per change on any other stream (``stream``: default stderr)."""
    from milp_opacity.logsetup import ProgressLine  # (a display: imported only when one is shown)

    line = ProgressLine(stream)
    try:
        with listen(line):
            yield
    finally:
        line.close()


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Report nothing from inside the block: for a sub-problem an engine solves (e.g. one decoy question), whose
    iteration counts and plans are not the engine's."""
    token = _relaxed.set(_QUIET)
    try:
        yield
    finally:
        _relaxed.reset(token)
