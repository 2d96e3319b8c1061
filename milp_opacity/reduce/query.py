"""Compiling one :func:`~milp_opacity.reduce.walks.walk_weights` query into a recurrence.

* Arc sets are already plain arcs plus gadgets (:mod:`milp_opacity.reduce.digraph`).
* Finite source offsets are direct starts; an offset tail ``{t + k·p}`` gets the same gadget
  behind a private super source started at weight 0 (``super --1--> L --p--> L --(t-1)--> x``).
* A caller node that fails ``node_filter`` but is a source or a target, or (with ``min_arcs=1``)
  a node that is both, is split into a *start* copy (out-arcs only; the source starts there),
  an *end* copy (in-arcs only; the target reads there) and, if it passes the filter, a *middle*
  copy (every arc; visits in between).  Each caller walk is then exactly one internal walk, so
  "≥ 1 arc", "filtered except at the ends" and walk counts are plain reachability and counting.
* Nodes that no source reaches, or from which no read node is reachable, are pruned: no walk to a
  target visits them, so no answer changes, while the transient and the mat-vecs get shorter.
* Corridor chains of what is left become single arcs (:mod:`milp_opacity.reduce.corridors`) where
  that makes rows cheaper; walks are expanded back through it.
* The gcd ``g`` of the remaining arc and start weights is divided out (``Query.scale``): every walk
  weight is a multiple of ``g``, so the system's rows ``s`` are the caller's weights ``g·s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from milp_opacity.reduce.corridors import Corridors, contract
from milp_opacity.reduce.digraph import WeightedDigraph, realise
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.recurrence import System

Arcs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # src, dst, weight, caller arc (-1: an offset part)


@dataclass
class Query:
    """A compiled query: the recurrence plus what is needed to read answers and map walks back."""

    system: System                # on the contracted nodes and arcs (see ``corridors``)
    caller: np.ndarray            # internal node -> caller node (-1: gadget or super source)
    tag: np.ndarray               # internal arc -> caller arc index (-1: part of a source offset)
    starts: dict[int, set[int]]   # system node -> weights at which walks start there
    read: dict[int, list[int]]    # caller target -> system nodes whose rows it sums
    in_ptr: np.ndarray            # the in-arcs of system node v: in_arc[in_ptr[v]:in_ptr[v + 1]]
    in_arc: np.ndarray
    corridors: Corridors          # internal (pruned) nodes and arcs, and how system arcs expand into them
    scale: int = 1                # every weight of the system (arcs, starts) is the caller's divided by this


@dataclass
class _Copies:
    mid: np.ndarray    # expanded node -> its middle copy (-1: filtered out)
    start: np.ndarray  # -> its start copy (-1: none, the middle copy serves)
    end: np.ndarray    # -> its end copy (-1: none)
    free: int          # the next unused internal id

    def inject_at(self, x: int) -> int:
        return int(self.start[x] if self.start[x] >= 0 else self.mid[x])


def _copies(graph: WeightedDigraph, sources: Mapping[int, UPSet], targets: list[int], passes: np.ndarray,
            min_arcs: int) -> _Copies:
    total = graph.n + graph.num_gadgets
    mid = np.arange(total)
    mid[: graph.n][~passes] = -1
    start, end = np.full(total, -1), np.full(total, -1)
    free = total
    is_target = np.zeros(graph.n, dtype=bool)
    is_target[targets] = True
    for x in set(sources) | set(targets):
        both = x in sources and is_target[x]
        if passes[x] and not (both and min_arcs == 1):
            continue  # the plain node serves as start and end
        if x in sources:
            start[x], free = free, free + 1
        if is_target[x]:
            end[x], free = free, free + 1
    return _Copies(mid, start, end, free)


def _arcs(graph: WeightedDigraph, c: _Copies) -> Arcs:
    """Every expanded arc from each out-version (middle, start) to each in-version (middle, end)."""
    src, dst, wt, tag = graph.expanded()
    parts = []
    for out_v in (c.mid, c.start):
        for in_v in (c.mid, c.end):
            a, b = out_v[src], in_v[dst]
            keep = (a >= 0) & (b >= 0)
            parts.append((a[keep], b[keep], wt[keep], tag[keep]))
    return tuple(np.concatenate(col) for col in zip(*parts))  # type: ignore[return-value]


def _offset_arcs(sources: Mapping[int, UPSet], c: _Copies) -> tuple[list[tuple[int, int, int, int]],
                                                                    dict[int, list[int]]]:
    """Gadget arcs for offset tails and the direct starts ``weight -> internal nodes``."""
    extra: list[tuple[int, int, int, int]] = []
    starts: dict[int, list[int]] = {}
    super_source = -1
    for x, offsets in sources.items():
        plain, p, exits = realise(offsets, allow_zero=True)
        for o in plain:
            starts.setdefault(o, []).append(c.inject_at(x))
        if p:
            if super_source < 0:
                super_source, c.free = c.free, c.free + 1
                starts.setdefault(0, []).append(super_source)
            gadget, c.free = c.free, c.free + 1
            extra += [(super_source, gadget, 1, -1), (gadget, gadget, p, -1)]
            extra += [(gadget, c.inject_at(x), t, -1) for t in exits]
    return extra, starts


def compile_query(graph: WeightedDigraph, sources: Mapping[int, UPSet], targets: list[int], passes: np.ndarray,
                  min_arcs: int) -> Query:
    """The pruned recurrence of one query (see the module docstring)."""
    c = _copies(graph, sources, targets, passes, min_arcs)
    arcs = _arcs(graph, c)
    extra, starts = _offset_arcs(sources, c)
    if extra:
        e = np.array(extra, dtype=np.int64)
        arcs = tuple(np.concatenate([col, e[:, i]]) for i, col in enumerate(arcs))  # type: ignore[assignment]
    caller = np.full(c.free, -1)
    caller[: graph.n] = np.arange(graph.n)
    for copy in (c.start, c.end):
        has = np.flatnonzero(copy >= 0)
        caller[copy[has]] = has
    read = {}
    for v in targets:
        nodes = [int(c.end[v]) if c.end[v] >= 0 else int(c.mid[v])]
        if min_arcs == 0 and c.start[v] >= 0:
            nodes.append(int(c.start[v]))  # the walk of 0 arcs
        read[v] = [x for x in nodes if x >= 0]
    return _prune(c.free, arcs, starts, caller, read)


def _reach(n: int, src: np.ndarray, dst: np.ndarray, roots: list[int]) -> np.ndarray:
    """Nodes reachable from ``roots`` (a virtual root ``n`` points at them)."""
    a = np.concatenate([src, np.full(len(roots), n)])
    b = np.concatenate([dst, np.array(roots, dtype=np.int64)])
    g = sp.csr_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(n + 1, n + 1))
    mask = np.zeros(n + 1, dtype=bool)
    mask[breadth_first_order(g, n, directed=True, return_predecessors=False)] = True
    return mask[:n]


def _prune(n: int, arcs: Arcs, starts: dict[int, list[int]], caller: np.ndarray,
           read: dict[int, list[int]]) -> Query:
    src, dst, wt, tag = arcs
    roots = sorted({x for xs in starts.values() for x in xs})
    keep = _reach(n, src, dst, roots) & _reach(n, dst, src, sorted({x for xs in read.values() for x in xs}))
    new = np.cumsum(keep) - 1
    k = int(keep.sum())
    use = keep[src] & keep[dst]
    src, dst, wt, tag = new[src[use]], new[dst[use]], wt[use], tag[use]
    fixed = np.zeros(k, dtype=bool)
    for x in [x for xs in starts.values() for x in xs] + [x for xs in read.values() for x in xs]:
        if keep[x]:
            fixed[new[x]] = True
    cor = contract(k, src, dst, wt, fixed)
    to_sys = np.full(n, -1, dtype=np.int64)  # expanded node -> system node (-1: pruned or contracted)
    to_sys[keep] = cor.renumber[new[keep]]
    used = [s for s, xs in starts.items() if any(keep[x] for x in xs)]
    g = _common_divisor(cor.wt, used)
    injections: dict[int, list[int]] = {}
    where: dict[int, set[int]] = {}
    for s, xs in starts.items():
        for x in xs:
            if keep[x]:
                injections.setdefault(s // g, []).append(int(to_sys[x]))
                where.setdefault(int(to_sys[x]), set()).add(s // g)
    system = System(cor.n, cor.src, cor.dst, cor.wt // g,
                    {s: np.array(xs, dtype=np.int64) for s, xs in injections.items()})
    order = np.argsort(cor.dst, kind="stable")
    in_ptr = np.searchsorted(cor.dst[order], np.arange(cor.n + 1))
    return Query(system, caller[keep], tag, where,
                 {v: [int(to_sys[x]) for x in xs if keep[x]] for v, xs in read.items()}, in_ptr, order, cor, g)


def _common_divisor(wt: np.ndarray, starts: list[int]) -> int:
    """The gcd of every arc weight and start weight (1 if there is none): every walk weight is a multiple of it.

    Dividing it out is exact (weights ``g·s`` of the system are the caller's; no other weight occurs) and
    shortens the recurrence ``g`` times: a map stretched into corridors of ``k`` cells has station arcs
    that are all multiples of ``k + 1``, and times in milliseconds are often multiples of 10 or 100.
    """
    g = int(np.gcd.reduce(wt)) if wt.size else 0
    for s in starts:
        g = math.gcd(g, int(s))
    return max(1, g)
