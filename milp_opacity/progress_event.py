"""The progress event itself, below both :mod:`milp_opacity.progress` (which reports it) and
:mod:`milp_opacity.logsetup` (which displays it), so ``logsetup`` need not import ``progress`` (no import circle)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Progress:
    """One progress event.

    ``best``: J_rho of the best certified plan of the problem being solved so far (``None``:
    none yet, or not known to the caller); never a relaxation's value;
    ``bound``: a proven lower bound on the optimal J_rho, among the plans with period at most
    ``detail["level"]`` where the event names a level (``None``: not known);
    ``detail``: engine-specific numbers such as ``level`` (the period bound being searched), ``period`` (that of
    the plan ``best``),
    ``iteration`` and ``cuts``; ``elapsed``: seconds since the outermost :func:`listen`.
    """

    phase: str
    best: float | None = None
    bound: float | None = None
    detail: dict[str, Any] = field(default_factory=dict)
    elapsed: float = 0.0

    def line(self) -> str:
        """``level P≤16 | best J 9 | bound 4 | iteration 3 | cuts 12 | 0.8 s`` (what the CLI shows)."""
        parts = [self.phase]
        if "level" in self.detail:
            parts.append(f"level P≤{self.detail['level']}")
        parts.append("best J " + _show(self.best))
        parts.append("bound " + _show(self.bound))
        for key, value in self.detail.items():
            if key != "level":
                parts.append(f"{key} {_show(value)}")
        parts.append(f"{self.elapsed:.1f} s")
        return " | ".join(parts)


def _show(x: Any) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        if math.isinf(x):
            return "∞"
        return str(int(x)) if x == int(x) else f"{x:.4g}"
    return str(x)
