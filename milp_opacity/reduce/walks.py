"""Exact weight sets of walks in weighted digraphs, with a certified periodic tail.

:func:`walk_weights` answers, for target nodes ``v``: which weights do walks (``≥ 0`` arcs, or
``≥ 1`` with ``min_arcs=1``) from the sources to ``v`` have, a source with offset set ``O``
contributing ``o +`` (walk weight) for each ``o ∈ O``.  Let ``R_s`` be the set of nodes reached
with weight exactly ``s``: ``R_s = ⋃_{arcs (u, v, w)} {v : u ∈ R_{s-w}} ∪ {sources with offset s}``.
This is a Boolean linear recurrence of order ``W`` (largest arc weight), run by
:mod:`milp_opacity.reduce.recurrence`, whose docstring proves the certificate: **once the
window ``(R_{s-W+1}, …, R_s)`` equals an earlier window ending at ``m`` (and no source starts
after ``m``), every ``R_t`` with ``t ≥ m - W + 1`` repeats with period ``s - m``**, so each target's
:class:`~milp_opacity.reduce.periods.UPSet` is exact for every weight.  If ``limit`` comes first
the answer is exact only up to the horizon (``certified = False``, ``exact_upto = horizon``).

**Query compilation** (per call, vectorised): arc sets become gadgets
(:mod:`milp_opacity.reduce.digraph`); offsets with tails get the same gadgets behind a private
super source injected at weight 0, finite offsets are injected directly; a caller node ``x`` that
fails ``node_filter`` but is a source or target (or, with ``min_arcs=1``, a node that is both)
is split into a start copy (out-arcs only, sources start there), an end copy (in-arcs only,
targets read there) and, if it passes the filter, a middle copy (all arcs, for visits in
between), so "≥ 1 arc" and "filtered except at the ends" are plain reachability; nodes not
reachable from a source, or from which no target is reachable, are pruned (which shortens the
transient and the mat-vecs and cannot change any answer).

**API** (for the station compression and the global proofs)::

    g = WeightedDigraph(n, [(u, v, w), ...]); g.add_arc_set(u, v, UPSet.progression(5, 3))
    ww = walk_weights(g, {s: 0, t: UPSet.finite([2, 4])}, limit=10_000, targets=[...],
                      node_filter=lambda x: not labelled[x], min_arcs=0)
    ww.certified, ww.threshold, ww.period      # one certificate for all targets
    ww.weights(v) -> UPSet; ww[v] -> TargetWeights(weights, exact_upto)
    ww.walk(v, w) -> Walk | None               # nodes, (arc index, weight) per arc, offset; O(w) steps
    ww.walk_count(v, w) -> 0 | 1 | 2           # 2 = "two or more"; count_at_least_two(v, w)
    closed_walk_weights(g, x, limit=...)       # closed walks x -> x with >= 1 arc; read .weights(x)

Uncertified answers raise :class:`~milp_opacity.errors.ReductionError` when asked about a weight
beyond their horizon, so a caller cannot silently claim anything past it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from milp_opacity import limits
from milp_opacity.errors import PeriodSetTooLarge, ReductionError
from milp_opacity.reduce.bitsets import from_array
from milp_opacity.reduce.digraph import WeightedDigraph
from milp_opacity.reduce.periods import MAX_BITS, UPSet
from milp_opacity.reduce.query import Query, compile_query
from milp_opacity.reduce.recurrence import Run, run

DEFAULT_MAX_BYTES = 512 * 2**20
"""Default memory cap for the stored rows of one run (beyond it the run stops, uncertified)."""

NodeFilter = Callable[[int], bool] | Collection[int] | None


@dataclass(frozen=True)
class Walk:
    """One walk in caller terms: ``nodes[0]`` is the source, ``arcs[i] = (arc index, weight used)``
    joins ``nodes[i]`` to ``nodes[i+1]``; its weight is ``offset + Σ weights``."""

    nodes: tuple[int, ...]
    arcs: tuple[tuple[int, int], ...]
    offset: int

    @property
    def weight(self) -> int:
        return self.offset + sum(w for _, w in self.arcs)

    @property
    def source(self) -> int:
        return self.nodes[0]

    @property
    def target(self) -> int:
        return self.nodes[-1]


@dataclass(frozen=True)
class TargetWeights:
    """A target's weight set; ``exact_upto = None``: exact for every weight, else only for weights ``≤ exact_upto``."""

    weights: UPSet
    exact_upto: int | None


class WalkWeights:
    """The answer of :func:`walk_weights`: per-target weight sets, concrete walks, capped walk counts.

    ``certified``: every target's set is exact for every weight (periodic from ``threshold`` with
    ``period``, for all targets at once); otherwise sets are exact only up to ``exact_upto``
    (= ``horizon``) and ``stopped_by`` says why (``"limit"`` or ``"memory"``).
    """

    def __init__(self, query: Query, result: Run, limit: int, max_bytes: int) -> None:
        self._query, self._run, self._limit, self._max_bytes = query, result, limit, max_bytes
        self._counts: Run | None = None
        self._cache: dict[int, UPSet] = {}
        self.targets = tuple(query.read)
        self.scale = g = query.scale  # the system counts weight in units of g (every walk weight is a multiple)
        self.certified = result.certified
        self.horizon = (result.horizon + 1) * g - 1  # rows 0..h cover every weight below (h + 1)·g
        self.stopped_by = result.stopped_by
        self.period = None if result.period is None else result.period * g
        self.threshold = None if result.start is None else max(0, result.start) * g

    @property
    def exact_upto(self) -> int | None:
        return None if self.certified else self.horizon

    def _target(self, v: int) -> list[int]:
        if v not in self._query.read:
            raise ReductionError(f"node {v!r} is not a target of this query (targets: {len(self.targets)} nodes)")
        return self._query.read[v]

    def _rows(self) -> Run:
        if self._run.hist.size == 0 and self._run.horizon >= 0 and self._query.system.n:
            self._run = run(self._query.system, 1, self._run.horizon, self._max_bytes)  # after release_rows()
        return self._run

    def weights(self, v: int) -> UPSet:
        """The weights of walks from the sources to ``v`` (exact up to :attr:`exact_upto`)."""
        nodes = self._target(v)
        if v not in self._cache:
            col, g = self._rows().column(nodes) > 0, self.scale  # rows in units of g
            if self.certified:
                t0, q = self.threshold, self.period
                assert t0 is not None and q is not None
                _refuse_above_cap(max(t0, q))  # before spreading: a set UPSet would refuse anyway
                head = from_array(_spread(col[: t0 // g], g))
                tail = from_array(_spread(col[t0 // g: (t0 + q) // g], g))
                self._cache[v] = UPSet.from_periodic(head, t0, q, tail)
            else:
                members = np.flatnonzero(col)
                top = int(members[-1]) if members.size else -1
                _refuse_above_cap(max(0, top) * g)
                self._cache[v] = UPSet.finite(from_array(_spread(col[: top + 1], g)))
        return self._cache[v]

    def __getitem__(self, v: int) -> TargetWeights:
        return TargetWeights(self.weights(v), self.exact_upto)

    def _check_weight(self, w: int, horizon: int, certified: bool) -> None:
        if isinstance(w, bool) or not isinstance(w, int | np.integer) or w < 0:
            raise ReductionError(f"a walk weight must be a non-negative integer, got {w!r}")
        if w > horizon and not certified:
            raise ReductionError(f"weight {w} is beyond the exact horizon {horizon} of this uncertified answer; "
                                 f"raise limit")

    def walk(self, v: int, w: int) -> Walk | None:
        """One walk of weight exactly ``w`` from a source to ``v`` (None if ``w`` is not a member)."""
        nodes = self._target(v)
        self._check_weight(w, self.horizon, self.certified)
        if w % self.scale:
            return None
        rows, s = self._rows(), int(w) // self.scale
        end = next((x for x in nodes if rows.value(x, s)), None)
        return None if end is None else _backtrack(self._query, rows, end, s)

    def walks(self, v: int, w: int, k: int = 2) -> list[Walk]:
        """Up to ``k`` distinct walks of weight exactly ``w`` from a source to ``v`` (distinct as (arc, weight)
        sequences, as :meth:`walk_count` counts them); the first is :meth:`walk`'s.

        Depth-first over the predecessor choices of the stored rows: every reached state has a reached
        predecessor or is a start, so no branch dead-ends and each further walk costs one backtrack.
        """
        nodes = self._target(v)
        self._check_weight(w, self.horizon, self.certified)
        if w % self.scale:
            return []
        rows, w = self._rows(), int(w) // self.scale  # in the system's units from here on
        q, system = self._query, self._query.system
        out: list[Walk] = []
        for end in (x for x in nodes if rows.value(x, w)):
            # frames [node, remaining weight, next option]; option 0: the walk starts here; option i: in-arc i-1
            stack: list[list[int]] = [[end, w, 0]]
            path: list[int] = []  # the internal arcs of the frames above the first, end first
            while stack and len(out) < k:
                frame = stack[-1]
                node, s, i = frame
                opts = q.in_arc[q.in_ptr[node]: q.in_ptr[node + 1]]
                step = None
                while i <= len(opts):
                    cur, i = i, i + 1
                    if cur == 0:
                        if s in q.starts.get(node, ()):
                            step = "start"
                            break
                        continue
                    e = int(opts[cur - 1])
                    u, we = int(system.src[e]), int(system.wt[e])
                    if s - we >= 0 and rows.value(u, s - we):
                        step = (e, u, s - we)
                        break
                frame[2] = i
                if step == "start":
                    out.append(_to_caller(q, [f[0] for f in reversed(stack)], path[::-1], s))
                elif step is not None:
                    e, u, rest = step
                    stack.append([u, rest, 0])
                    path.append(e)
                else:
                    stack.pop()
                    if path:
                        path.pop()
            if len(out) >= k:
                break
        return out

    def walk_count(self, v: int, w: int) -> int:
        """The number of distinct walks of weight ``w`` to ``v``, capped at 2 (2 means "two or more").

        Walks are distinct when their start (source, offset) or their sequence of (arc, weight)
        choices differ; parallel arcs count separately.
        """
        nodes = self._target(v)
        if self._counts is None:
            self._counts = run(self._query.system, 2, self._limit // self.scale, self._max_bytes)
        self._check_weight(w, (self._counts.horizon + 1) * self.scale - 1, self._counts.certified)
        if w % self.scale:
            return 0
        return min(2, sum(self._counts.value(x, int(w) // self.scale) for x in nodes))

    def count_at_least_two(self, v: int, w: int) -> bool:
        """Do at least two distinct walks of weight ``w`` reach ``v``?"""
        return self.walk_count(v, w) >= 2

    def release_rows(self) -> None:
        """Free the stored rows; :meth:`walk` (and new :meth:`weights`) recompute them on demand."""
        self._run.hist = self._run.hist[:0]
        self._counts = None


def _backtrack(q: Query, rows: Run, node: int, s: int) -> Walk:
    """Follow in-arcs whose tail was reached at the remaining weight, back to a start."""
    system = q.system
    nodes, arcs = [node], []
    while s not in q.starts.get(node, ()):
        for e in q.in_arc[q.in_ptr[node]: q.in_ptr[node + 1]]:
            u, w = int(system.src[e]), int(system.wt[e])
            if rows.value(u, s - w):
                break
        else:  # pragma: no cover - a reached node always has a reached predecessor or a start
            raise AssertionError(f"internal node {node} reached at {s} without a predecessor")
        arcs.append(int(e))
        nodes.append(u)
        node, s = u, s - w
    nodes.reverse()
    arcs.reverse()
    return _to_caller(q, nodes, arcs, s)


def _to_caller(q: Query, nodes: list[int], arcs: list[int], offset: int) -> Walk:
    """Expand contracted corridors, then drop gadget nodes (summing their arcs into one caller arc) and the
    super source's offset part.  ``offset`` is in the system's units; the corridors keep the caller's weights."""
    offset *= q.scale
    cor = q.corridors
    base = cor.expand(arcs)
    wt = cor.base_wt[base]
    nodes = [int(cor.node[nodes[0]])] + cor.base_dst[base].tolist()
    i = 0
    while q.caller[nodes[i]] < 0:  # the super source and its offset gadget
        offset += int(wt[i])
        i += 1
    out_nodes, out_arcs, acc = [int(q.caller[nodes[i]])], [], 0
    for j in range(i, len(base)):
        acc += int(wt[j])
        if q.caller[nodes[j + 1]] >= 0:
            out_arcs.append((int(q.tag[base[j]]), acc))
            out_nodes.append(int(q.caller[nodes[j + 1]]))
            acc = 0
    return Walk(tuple(out_nodes), tuple(out_arcs), offset)


def _passes(n: int, node_filter: NodeFilter) -> np.ndarray:
    if node_filter is None:
        return np.ones(n, dtype=bool)
    if callable(node_filter):
        return np.array([bool(node_filter(x)) for x in range(n)], dtype=bool)
    ok = np.zeros(n, dtype=bool)
    ok[[int(x) for x in node_filter if isinstance(x, int | np.integer) and 0 <= x < n]] = True
    return ok


def _offsets(value: UPSet | int, source: int) -> UPSet:
    if isinstance(value, UPSet):
        return value
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ReductionError(f"the offset of source {source} must be a non-negative int or a UPSet, got {value!r}")
    return UPSet.finite([int(value)])


def _node_list(graph: WeightedDigraph, nodes: Iterable[int], what: str) -> list[int]:
    out = []
    for x in nodes:
        if isinstance(x, bool) or not isinstance(x, int | np.integer) or not 0 <= x < graph.n:
            raise ReductionError(f"{what} must be nodes 0..{graph.n - 1} of the graph, got {x!r}")
        out.append(int(x))
    return out


def walk_weights(graph: WeightedDigraph, sources: Mapping[int, UPSet | int], *, limit: int,
                 targets: Iterable[int] | None = None, node_filter: NodeFilter = None, min_arcs: int = 0,
                 max_bytes: int = DEFAULT_MAX_BYTES) -> WalkWeights:
    """Exact weight sets of walks from ``sources`` (node -> offset or offset set) to each target.

    ``limit``: the largest weight computed if no certificate is found earlier; ``targets``: None =
    every node; ``node_filter`` (a predicate or a collection of allowed nodes): only walks whose
    nodes all pass, except the first (a source) and the last (the target); ``min_arcs=1``: walks
    of at least one arc only; ``max_bytes``: cap on the stored rows.
    """
    if not isinstance(graph, WeightedDigraph):
        raise ReductionError(f"walk_weights needs a WeightedDigraph, got {type(graph).__name__}")
    if isinstance(limit, bool) or not isinstance(limit, int | np.integer) or limit < 0:
        raise ReductionError(f"limit must be a non-negative integer, got {limit!r}")
    if min_arcs not in (0, 1):
        raise ReductionError(f"min_arcs must be 0 or 1, got {min_arcs!r}")
    if not isinstance(sources, Mapping):
        raise ReductionError(f"sources must map nodes to offsets (int or UPSet), got {type(sources).__name__}")
    offsets = {x: _offsets(o, x) for x, o in zip(_node_list(graph, sources, "sources"), sources.values())}
    tgts = list(range(graph.n)) if targets is None else list(dict.fromkeys(_node_list(graph, targets, "targets")))
    query = compile_query(graph, offsets, tgts, _passes(graph.n, node_filter), min_arcs)
    return WalkWeights(query, run(query.system, 1, int(limit) // query.scale, max_bytes), int(limit), max_bytes)


def _spread(col: np.ndarray, g: int) -> np.ndarray:
    """Row ``s`` of the system is weight ``g·s``: the caller's indicator over weights ``0 … g·(len - 1)``."""
    if g == 1 or col.size == 0:
        return col
    out = np.zeros((col.size - 1) * g + 1, dtype=bool)
    out[::g] = col
    return out


def _refuse_above_cap(weight: int) -> None:
    """:class:`PeriodSetTooLarge` where a weight set would need more than ``MAX_BITS`` bits (as :class:`UPSet`
    refuses it), checked before the caller's indicator is allocated: in units of a large factor a short run
    can stand for weights in the billions."""
    if weight > MAX_BITS:
        raise PeriodSetTooLarge(f"a weight set would need {weight} bits, above the cap {MAX_BITS}; shrink the "
                                "instance's weights or its bounds")


MAX_LIMIT = 1 << 24
"""The largest horizon :func:`walk_weights_until_certified` grows a query's limit to."""


def walk_weights_until_certified(graph: WeightedDigraph, sources: Mapping[int, UPSet | int], *, limit: int,
                                 max_limit: int = MAX_LIMIT, **kw: Any) -> WalkWeights:
    """:func:`walk_weights`, run again with a four times larger ``limit`` (up to ``max_limit``) while it stops at
    its limit uncertified: a fixed horizon is a size cliff (a chain of 196,608 cells has loops of weight 262,152)."""
    while True:
        ww = walk_weights(graph, sources, limit=limit, **kw)
        if ww.certified or ww.stopped_by != "limit" or limit >= max_limit:
            return ww
        limits.current().check("walk-weight recurrence")  # a larger run only while the solve has time
        limit = min(max_limit, 4 * limit)


def closed_walk_weights(graph: WeightedDigraph, x: int, *, limit: int, node_filter: NodeFilter = None,
                        max_bytes: int = DEFAULT_MAX_BYTES) -> WalkWeights:
    """Weights of closed walks ``x → … → x`` with at least one arc (they may pass ``x`` in between
    if ``x`` passes ``node_filter``); read them with ``.weights(x)``."""
    return walk_weights(graph, {x: 0}, limit=limit, targets=[x], node_filter=node_filter, min_arcs=1,
                        max_bytes=max_bytes)
