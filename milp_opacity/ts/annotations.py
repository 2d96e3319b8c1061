"""Annotations an instance carries for the robot, not for the solver: positions and original node ids.

They never change the problem (not part of :meth:`Instance.content_hash`); they are kept on
load/save so that plans can be turned into waypoints on the robot's map and mapped back to
the caller's own node ids.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Mapping
from typing import Any

from milp_opacity.errors import InstanceError


def _state(raw: Any, labels: Mapping[str, Any], what: str) -> str:
    q = str(raw) if isinstance(raw, (str, int)) and not isinstance(raw, bool) else None
    if q is None or q not in labels:
        raise InstanceError(f"{what}: {raw!r} is not a declared state")
    return q


def check_positions(pos: Mapping[Any, Any] | None, labels: Mapping[str, Any]) -> dict[str, tuple[float, ...]] | None:
    """``state -> (x, y)`` or ``(x, y, z)``, finite numbers; ``None`` or ``{}`` for no positions."""
    if not pos:
        return None
    if not isinstance(pos, Mapping):
        raise InstanceError(f"pos: {pos!r} is not a mapping state -> [x, y]")
    out: dict[str, tuple[float, ...]] = {}
    for raw, xy in pos.items():
        q = _state(raw, labels, "pos")
        coords = _coordinates(xy)
        if coords is None:
            raise InstanceError(f"pos: state {q!r} has position {reprlib.repr(xy)}; a position is [x, y] or "
                                "[x, y, z] (finite numbers; a list, tuple or numpy array)")
        out[q] = coords
    return out


def _coordinates(xy: Any) -> tuple[float, ...] | None:
    """``xy`` as a tuple of plain numbers (numpy arrays and scalars, e.g. from ``nx.spring_layout``, too)."""
    if hasattr(xy, "tolist") and not isinstance(xy, (list, tuple)):
        xy = xy.tolist()  # a numpy array: its numbers as Python floats/ints
    if not isinstance(xy, (list, tuple)) or len(xy) not in (2, 3):
        return None
    out = []
    for c in xy:
        if isinstance(c, bool) or not isinstance(c, numbers.Real) or type(c).__name__ == "bool_":
            return None
        c = int(c) if isinstance(c, numbers.Integral) else float(c)
        if not math.isfinite(c):
            return None
        out.append(c)
    return tuple(out)


def hashable(node: Any) -> Any:
    """A node id read back from YAML/JSON: lists become tuples (recursively), so ids stay hashable."""
    if isinstance(node, list):
        return tuple(hashable(x) for x in node)
    return node


def plain(node: Any) -> Any:
    """A node id as YAML/JSON can hold it: tuples become lists (recursively), numpy integers Python ints."""
    if isinstance(node, tuple):
        return [plain(x) for x in node]
    if isinstance(node, numbers.Integral) and not isinstance(node, (int, bool)):
        return int(node)
    return node


def check_node_ids(ids: Mapping[Any, Any] | None, labels: Mapping[str, Any]) -> dict[str, Any] | None:
    """``state -> original node id`` (hashable, distinct); ``None`` or ``{}`` when names are the ids."""
    if not ids:
        return None
    if not isinstance(ids, Mapping):
        raise InstanceError(f"node_ids: {ids!r} is not a mapping state -> node id")
    out: dict[str, Any] = {}
    seen: dict[Any, str] = {}
    for raw, node in ids.items():
        q = _state(raw, labels, "node_ids")
        node = hashable(node)
        try:
            other = seen.get(node)
        except TypeError:
            raise InstanceError(f"node_ids: state {q!r} maps to {node!r}, which is not a usable node id") from None
        if other is not None:
            raise InstanceError(f"node_ids: states {other!r} and {q!r} both map to node {node!r}")
        seen[node] = q
        out[q] = node
    return out


def unwritable_id(node_ids: Mapping[str, Any] | None) -> str | None:
    """Why the original node ids cannot be written to a file and read back equal (None: they can)."""
    for q, node in (node_ids or {}).items():
        if not _round_trips(node):
            return (f"the node id {reprlib.repr(node)} of state {q!r} cannot be written to a file and read back "
                    "(ids that round-trip: strings, integers, finite floats, booleans, tuples of them); relabel the "
                    "graph (networkx.relabel_nodes) or keep the instance in memory")
    return None


def _round_trips(node: Any) -> bool:
    if isinstance(node, tuple):
        return all(_round_trips(x) for x in node)
    if isinstance(node, float):
        return math.isfinite(node)
    return isinstance(node, (str, int, bool))
