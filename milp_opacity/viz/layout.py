"""Where the states go in a drawing: given positions, a grid world's ``r{row}c{col}`` names, a circle for
small systems or a stress layout for larger ones (shared by the TS and plan drawings of :mod:`milp_opacity.viz.draw`)."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import networkx as nx

from milp_opacity.ts.instance import Instance
from milp_opacity.viz.geometry import stress_layout

Pos = dict[str, tuple[float, float]]

_GRID_RE = re.compile(r"^r(\d+)c(\d+)$")


# ---------------------------------------------------------------- positions
def grid_positions(states: Iterable[str]) -> Pos | None:
    """``(col, -row)`` for states named ``r{row}c{col}`` (all of them), else ``None``."""
    out: Pos = {}
    for q in states:
        m = _GRID_RE.match(str(q))
        if m is None:
            return None
        out[str(q)] = (float(m.group(2)), -float(m.group(1)))
    return out


def _positions_from(pos: Mapping[Any, Any] | nx.Graph, states: Sequence[str]) -> Pos:
    """Positions from a mapping or from the ``pos`` node attribute of a graph; every state must be placed."""
    if isinstance(pos, nx.Graph):
        raw = {str(n): d["pos"] for n, d in pos.nodes(data=True) if "pos" in d}
    else:
        raw = {str(k): v for k, v in pos.items()}
    missing = [q for q in states if q not in raw]
    if missing:
        raise ValueError(
            f"no position for state(s) {', '.join(missing[:5])}{' …' if len(missing) > 5 else ''}; "
            "give a position (x, y) for every state (node attribute 'pos' or a mapping)"
        )
    out: Pos = {}
    for q in states:
        x, y = raw[q]
        out[q] = (float(x), float(y))
    return out


def _normalise(pos: Pos, span: float = 2.0) -> Pos:
    """Scale a layout so its larger side is ``span`` (keeps the aspect ratio)."""
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    w = max(max(xs) - min(xs), max(ys) - min(ys)) or 1.0
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    return {q: ((x - cx) * span / w, (y - cy) * span / w) for q, (x, y) in pos.items()}


def ts_layout(inst: Instance, pos: Mapping[Any, Any] | nx.Graph | None = None) -> tuple[Pos, bool]:
    """``(positions, is_map)``: given positions or grid names make a map; otherwise a graph layout.

    Small systems go on a circle in declaration order with ``q0`` on the left,
    which keeps consecutive states adjacent (and is deterministic); larger ones
    get a stress layout (:func:`stress_layout`).
    """
    states = list(inst.states)
    if pos is not None:
        return _positions_from(pos, states), True
    grid = grid_positions(states)
    if grid is not None:
        return grid, True
    n = len(states)
    if n == 1:
        return {states[0]: (0.0, 0.0)}, False
    if n <= 10:
        order = [inst.initial] + [q for q in states if q != inst.initial]
        return {q: (math.cos(math.pi - 2 * math.pi * i / n), math.sin(math.pi - 2 * math.pi * i / n))
                for i, q in enumerate(order)}, False
    raw = stress_layout(inst.graph()) if n <= 200 else nx.circular_layout(inst.graph())
    return _normalise({str(k): (float(v[0]), float(v[1])) for k, v in raw.items()}), False
