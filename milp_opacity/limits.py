"""One wall-clock deadline for every phase of a solve.

A time limit must hold for the whole call, not only for the MILP backend: Spot's
translation of a large formula, the product, the reference enumeration and each
backend solve all take from the same budget.  :class:`Deadline` is that budget;
:func:`active` makes it the *current* deadline for code that has no parameter for it
(the automaton and product builders read :func:`current`), and
:class:`TimeLimitReached` names the phase that ran out so the result can say so
(``Result.stats["stopped_in"]``).

Use::

    deadline = Deadline.after(time_limit)        # None: no limit
    with limits.active(deadline):
        ...
        deadline.check("product")                # raises TimeLimitReached("product") when past
        backend_limit = deadline.left()          # seconds left, or None

and :func:`interrupt_guard` / :func:`stop_if_interrupted` give every phase one SIGINT path;
:func:`watchdog` stops code that never checks the deadline.
"""

from __future__ import annotations

import contextlib
import contextvars
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import FrameType


class TimeLimitReached(Exception):  # noqa: N818 - a signal, not an error
    """The deadline passed during ``phase``; internal: ``solve`` turns it into ``unknown``/``feasible``."""

    def __init__(self, phase: str) -> None:
        super().__init__(f"time limit reached during {phase}")
        self.phase = phase


class BudgetRefused(TimeLimitReached):
    """A model its build budget refused (projected to outlast the time left), well before the deadline itself:
    ``solve`` reports it as ``termination: budget_limit``, not ``time_limit``."""


def stop_termination(stop: TimeLimitReached) -> str:
    """The termination value a stop reports: ``budget_limit`` for a refused model, ``time_limit`` otherwise."""
    return "budget_limit" if isinstance(stop, BudgetRefused) else "time_limit"


@dataclass(frozen=True)
class Deadline:
    """A point on the monotonic clock (``None``: no limit)."""

    at: float | None = None

    @classmethod
    def after(cls, seconds: float | None, start: float | None = None) -> Deadline:
        """The deadline ``seconds`` after ``start`` (a :func:`time.monotonic` reading; default now); ``None`` gives
        the unlimited deadline.  Seconds saturate at :data:`MAX_SECONDS` (``inf`` included)."""
        if seconds is None:
            return cls(None)
        return cls((time.monotonic() if start is None else start) + saturated(seconds))

    def left(self) -> float | None:
        """Seconds left (never negative), or ``None`` without a limit."""
        return None if self.at is None else max(0.0, self.at - time.monotonic())

    def expired(self) -> bool:
        return self.at is not None and time.monotonic() >= self.at

    def check(self, phase: str) -> None:
        """Raise :class:`TimeLimitReached` naming ``phase`` once the deadline has passed.

        Also raises ``KeyboardInterrupt`` when a SIGINT arrived during the solve
        (:func:`interrupt_guard`), so a phase never outlives an interrupt something swallowed.
        """
        stop_if_interrupted()
        if self.expired():
            raise TimeLimitReached(phase)

    def earliest(self, other: Deadline) -> Deadline:
        """The sooner of two deadlines (a phase with its own limit inside a limited call)."""
        if self.at is None:
            return other
        return self if other.at is None or self.at <= other.at else other


MAX_SECONDS = 1e7
"""The longest time limit (about 116 days): a longer one, ``inf`` included, means this; every backend and the
watchdog's timer take it (``1e10`` overflows the platform's ``time_t`` in ``setitimer``, GLPK's ``tmlim`` is an int)."""


def saturated(seconds: float) -> float:
    """``seconds`` capped at :data:`MAX_SECONDS` (the caller refuses NaN and negative values)."""
    return min(float(seconds), MAX_SECONDS)


NO_DEADLINE = Deadline()
_CURRENT: contextvars.ContextVar[Deadline] = contextvars.ContextVar("milp_opacity_deadline", default=NO_DEADLINE)


def current() -> Deadline:
    """The deadline of the solve in progress (:data:`NO_DEADLINE` outside one)."""
    return _CURRENT.get()


@contextlib.contextmanager
def active(deadline: Deadline) -> Iterator[Deadline]:
    """Make ``deadline`` (or the current one, if sooner) current inside the block."""
    chosen = current().earliest(deadline)
    token = _CURRENT.set(chosen)
    try:
        yield chosen
    finally:
        _CURRENT.reset(token)


# ---- SIGINT and SIGTERM: one path whatever the backend does with it ----------------------------
STOP_SIGNALS: list[int] = []  # stop signals received since install_stop_handlers (never cleared by a guard)
_INTERRUPTED = threading.Event()
_GUARD_DEPTH = 0  # interrupt_guard nesting: the outermost one clears the flag on entry and exit
_WATCHDOG_FIRED = threading.Event()
WATCHDOG_PHASE = "a phase without time checks (stopped by the watchdog)"
REPEAT_GRACE = 1.0  # seconds after a SIGINT during which another one is ignored (temporary files are removed)


def stop_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived inside :func:`interrupt_guard` (even one a backend
    swallowed or turned into an error status), :class:`TimeLimitReached` if the :func:`watchdog` fired."""
    if _INTERRUPTED.is_set() or STOP_SIGNALS:
        raise KeyboardInterrupt
    if _WATCHDOG_FIRED.is_set() and threading.current_thread() is threading.main_thread():
        raise TimeLimitReached(WATCHDOG_PHASE)  # the watchdog guards the main thread's solve only, not other threads


@contextlib.contextmanager
def interrupt_guard() -> Iterator[None]:
    """While the block runs, a SIGINT is remembered as well as raised.

    HiGHS turns a ``KeyboardInterrupt`` raised in its callbacks into an error status and
    Pyomo wraps it in other exceptions; with the flag set, the next
    :func:`stop_if_interrupted` (every backend call, every :meth:`Deadline.check`) raises it
    again.  A second SIGINT within :data:`REPEAT_GRACE` seconds is ignored so that clean-up
    (backend processes, temporary folders) is not cut short; a later one interrupts again.
    Installed only in the main thread and only over Python's default handler.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    install = main and previous is signal.default_int_handler

    first: list[float] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if first and time.monotonic() - first[0] < REPEAT_GRACE:
            return  # a repeated SIGINT (terminal and `timeout` both send one): let the first one clean up
        first[:] = [time.monotonic()]
        _INTERRUPTED.set()
        raise KeyboardInterrupt

    global _GUARD_DEPTH
    outer = _GUARD_DEPTH == 0  # only the outermost guard owns the flag: an inner one must not forget it
    _GUARD_DEPTH += 1
    if outer:
        _INTERRUPTED.clear()
    if install:
        signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        if install:
            signal.signal(signal.SIGINT, previous)
        _GUARD_DEPTH -= 1
        if outer:
            _INTERRUPTED.clear()


IMPORT_RETRY = 0.1  # seconds: the watchdog waits for an import in progress to finish


def importing(frame: FrameType | None) -> bool:
    """Is ``frame`` (or a caller) running an import?"""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


def watchdog_grace(left: float) -> float:
    """How long past the deadline the :func:`watchdog` waits: 10 %, at least 0.5 s, at most 5 s."""
    return min(5.0, max(0.5, 0.1 * left))


class ImportCut(BaseException):  # noqa: N818 - a stop nothing may swallow, not an error
    """The :func:`watchdog` of a whole command (``cut_imports=True``) stopped an import half-way: the process ends."""


@contextlib.contextmanager
def watchdog(deadline: Deadline, cut_imports: bool = False) -> Iterator[None]:
    """A safety net for code that never checks the deadline: past it (plus a grace of 10 %, at
    least 0.5 s, at most 5 s) :class:`TimeLimitReached` is raised in the main thread, as a SIGINT
    raises ``KeyboardInterrupt``.

    An import in progress is never cut by it (a half-imported module, hidden by some
    ``except Exception``, breaks later code): the watchdog waits for it, or, with
    ``cut_imports`` (a command that ends at once when it fires), raises :class:`ImportCut`.

    Uses ``SIGALRM``, so only in the main thread, and only when no one else uses it (no
    handler installed, no timer running).  Like an interrupt, a watchdog stop a backend
    swallows is raised again by the next :func:`stop_if_interrupted`.
    """
    left = deadline.left()
    free = (threading.current_thread() is threading.main_thread() and hasattr(signal, "SIGALRM")
            and signal.getsignal(signal.SIGALRM) == signal.SIG_DFL and signal.getitimer(signal.ITIMER_REAL)[0] == 0)
    if left is None or not free:
        yield
        return

    def fire(signum: int, frame: FrameType | None) -> None:
        if importing(frame):  # an import cut in half leaves a broken module that `except Exception` may hide
            if cut_imports:
                _WATCHDOG_FIRED.set()
                raise ImportCut
            signal.setitimer(signal.ITIMER_REAL, IMPORT_RETRY)
            return
        _WATCHDOG_FIRED.set()
        raise TimeLimitReached(WATCHDOG_PHASE)

    _WATCHDOG_FIRED.clear()
    signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, min(MAX_SECONDS, left + watchdog_grace(left)))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        _WATCHDOG_FIRED.clear()


def install_stop_handlers() -> Callable[[], None]:
    """SIGINT and SIGTERM both raise ``KeyboardInterrupt`` and are remembered for the whole command.

    The command line installs this first thing, before its heavy imports: a signal at any
    moment then ends in its own exit code, never a traceback, and one that an import or a
    backend swallows is raised again by the next :func:`stop_if_interrupted` (the CLI also
    checks :func:`stop_signal` before it writes ``--out``).  A repeated signal within
    :data:`REPEAT_GRACE` seconds is ignored so that clean-up finishes.  Returns the function that
    restores the previous handlers (and forgets the signals); a no-op outside the main thread.
    A signal :mod:`milp_opacity.early_signals` recorded during start-up counts as received now.
    """
    from milp_opacity import early_signals

    STOP_SIGNALS.clear()
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    first: list[float] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if first and time.monotonic() - first[0] < REPEAT_GRACE:
            return
        first[:] = [time.monotonic()]
        STOP_SIGNALS.append(signum)
        raise KeyboardInterrupt

    saved = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)
             if signal.getsignal(s) is not signal.SIG_IGN}  # nohup / a background job keep ignoring them
    for s in (signal.SIGINT, signal.SIGTERM):
        if saved.get(s) is early_signals.record:  # the command line's start-up: nothing to go back to
            saved[s] = signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL
    if early_signals.PENDING:  # a signal during the start-up imports: the caller's stop_if_interrupted() stops
        first[:] = [time.monotonic()]
        STOP_SIGNALS.append(early_signals.PENDING[0])
        early_signals.PENDING.clear()

    def restore() -> None:
        for s, h in saved.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        STOP_SIGNALS.clear()

    return restore


def stop_signal() -> int | None:
    """The first SIGINT/SIGTERM received since :func:`install_stop_handlers` (None: none)."""
    return STOP_SIGNALS[0] if STOP_SIGNALS else None
