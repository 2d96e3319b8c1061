"""Weighted digraphs whose arcs may carry a whole ultimately periodic set of weights.

A caller's arc is either *plain* ``(u, v, w)`` (``w ≥ 1``) or an *arc set* ``(u, v, S)``: one
arc whose weight may be any member of the UP set ``S ⊆ ℕ⁺``.  Internally an arc set is
realised exactly by plain arcs and one private *gadget* node ``L`` (ids ``≥ n``):

* one plain arc ``u → v`` of weight ``h`` for each member ``h`` below ``S.threshold``;
* for the tail members ``{t_r + k·p : k ≥ 0}`` (``t_r = threshold + r``, one per set tail bit ``r``):
  ``u --1--> L``, ``L --p--> L`` and ``L --(t_r - 1)--> v``.  A walk ``u → L (→ L)^k → v`` then
  weighs ``1 + k·p + t_r - 1 = t_r + k·p``, and since ``L`` has no other arcs these are the only
  new ``u → v`` weights.  A start ``t_r = 1`` (needs an exit of weight 0) becomes a plain arc of
  weight 1 and the start ``1 + p``.

Each weight of an arc set is realised by **exactly one** expanded path (the head member, or
the residue ``r = (w - threshold) mod p`` and ``k``), so counting expanded walks counts caller
walks (as sequences of (arc, weight) choices) and walks map back uniquely.  Every expanded
arc carries its caller arc index (``tag``), which is how walks are mapped back and gadget
nodes hidden.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache

import numpy as np

from milp_opacity.errors import ReductionError
from milp_opacity.reduce import bitsets as bs
from milp_opacity.reduce.periods import UPSet


def realise(weights: UPSet, allow_zero: bool = False) -> tuple[list[int], int, list[int]]:
    """See :func:`_realise`; a fresh list each call (callers may extend it)."""
    plain, p, exits = _realise(weights, allow_zero)
    return list(plain), p, list(exits)


@lru_cache(maxsize=16_384)
def _realise(weights: UPSet, allow_zero: bool = False) -> tuple[tuple[int, ...], int, tuple[int, ...]]:
    """Split a weight set into plain weights, a gadget loop ``p`` and gadget exit weights ``t_r - 1``.

    Entry (1) + loops (``k·p``) + exit (``t_r - 1``) weigh ``t_r + k·p``; a tail start ``t_r < 2``
    (no positive exit) is emitted as a plain weight and moved to ``t_r + p``.  ``p = 0`` and no
    exits when ``weights`` is finite.  Shared by arc sets (positive weights) and source offsets
    (``allow_zero``: plain weights are direct starts there).
    """
    if 0 in weights and not allow_zero:
        raise ReductionError(f"arc weights must be positive; the weight set {weights} contains 0")
    plain = weights.elements(0, weights.threshold - 1)
    if weights.is_finite():
        return tuple(plain), 0, ()
    p = weights.period
    exits = []
    for t in (weights.threshold + r for r in np.flatnonzero(bs.to_array(weights.tail, p)).tolist()):
        while t < 2:
            plain.append(t)
            t += p
        exits.append(t - 1)
    return tuple(sorted(plain)), p, tuple(exits)


def clear_caches() -> None:
    """Forget the weight-set splits :func:`realise` remembers."""
    _realise.cache_clear()


class WeightedDigraph:
    """A digraph on caller nodes ``0..n-1`` with positive integer arc weights; build once, query many times.

    Arcs are numbered in the order they are added (``__init__``'s arcs first); several arcs may
    join the same pair, self-loops are allowed.
    """

    def __init__(self, n: int, arcs: Iterable[tuple[int, int, int]] = ()) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ReductionError(f"the number of nodes must be a non-negative integer, got {n!r}")
        self.n = n
        self._arcs: list[tuple[int, int, int | UPSet]] = []
        self._exp: list[tuple[int, int, int, int]] = []  # (src, dst, weight, caller arc index)
        self._gadgets = 0
        self._cache: tuple[np.ndarray, ...] | None = None
        for arc in arcs:
            if len(arc) != 3:
                raise ReductionError(f"an arc is a triple (u, v, w), got {arc!r}")
            self.add_arc(*arc)

    def _node(self, u: object, what: str) -> int:
        if isinstance(u, bool) or not isinstance(u, int | np.integer) or not 0 <= u < self.n:
            raise ReductionError(f"{what} must be a node 0..{self.n - 1}, got {u!r}")
        return int(u)

    def add_arc(self, u: int, v: int, w: int) -> int:
        """A plain arc of weight ``w ≥ 1``; returns its index."""
        u, v = self._node(u, "arc tail"), self._node(v, "arc head")
        if isinstance(w, bool) or not isinstance(w, int | np.integer) or w < 1:
            raise ReductionError(f"arc weights must be positive integers, got {w!r} on ({u}, {v})")
        idx = len(self._arcs)
        self._arcs.append((u, v, int(w)))
        self._exp.append((u, v, int(w), idx))
        self._cache = None
        return idx

    def add_arc_set(self, u: int, v: int, weights: UPSet) -> int:
        """One arc whose weight may be any member of ``weights`` (positive); returns its index."""
        u, v = self._node(u, "arc tail"), self._node(v, "arc head")
        if not isinstance(weights, UPSet):
            raise ReductionError(f"add_arc_set needs a UPSet of weights, got {weights!r}")
        plain, p, exits = _realise(weights)
        idx = len(self._arcs)
        self._arcs.append((u, v, weights))
        self._exp.extend((u, v, w, idx) for w in plain)
        if p:
            gadget = self.n + self._gadgets
            self._gadgets += 1
            self._exp.append((u, gadget, 1, idx))
            self._exp.append((gadget, gadget, p, idx))
            self._exp.extend((gadget, v, t, idx) for t in exits)
        self._cache = None
        return idx

    @property
    def num_arcs(self) -> int:
        return len(self._arcs)

    @property
    def num_gadgets(self) -> int:
        return self._gadgets

    def arc(self, index: int) -> tuple[int, int, int | UPSet]:
        """The caller's arc ``(u, v, w)`` or ``(u, v, weights)``."""
        return self._arcs[index]

    def allows(self, index: int, u: int, v: int, w: int) -> bool:
        """Is ``u --w--> v`` a use of arc ``index``?  (What a walk checker asks.)"""
        a, b, weight = self._arcs[index]
        return (a, b) == (u, v) and (w in weight if isinstance(weight, UPSet) else w == weight)

    def expanded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Arrays ``(src, dst, weight, tag)`` of the plain arcs realising every caller arc."""
        if self._cache is None:
            arr = np.array(self._exp, dtype=np.int64).reshape(-1, 4)
            self._cache = tuple(np.ascontiguousarray(arr[:, i]) for i in range(4))
        src, dst, wt, tag = self._cache
        return src, dst, wt, tag
