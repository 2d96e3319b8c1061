"""Contracting corridors of a compiled recurrence, with the map that expands its walks back.

A node with exactly one in-arc and one out-arc (not a self-loop), at which no walk starts and
which no target reads, is a *corridor* node: every walk through it enters by its in-arc and
leaves by its out-arc.  A maximal chain ``u → x₁ → … → x_r → v`` of corridor nodes is replaced
by one arc ``u → v`` whose weight is the chain's sum.  Walks of the contracted graph and walks of
the original one between kept nodes are then in one-to-one correspondence (each contracted arc
expands to exactly one arc sequence), with the same weights, so weight sets, walk counts and
the concrete walks are unchanged; only the recurrence gets fewer nodes and heavier arcs, which
:mod:`milp_opacity.reduce.recurrence` computes in batches of its least arc weight.

This is the station idea applied inside one query: a map's long unlabelled corridors (a chain of
cells between two junctions) cost one row per *weight* on a handful of nodes instead of one row
per weight on every cell.  It is applied only where it makes the recurrence cheaper by the
estimate of :func:`_row_cost` (on a grid, where few nodes are corridors, the extra distinct weights
would cost more than the nodes saved).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Corridors:
    """The contracted graph and how to expand it: arc ``e`` of the contracted graph is the original arc
    sequence ``chain_arc[chain_ptr[e]:chain_ptr[e + 1]]``; contracted node ``v`` is original node ``node[v]``."""

    n: int
    src: np.ndarray
    dst: np.ndarray
    wt: np.ndarray
    node: np.ndarray       # contracted node -> original node
    renumber: np.ndarray   # original node -> contracted node (-1: contracted away)
    chain_ptr: np.ndarray
    chain_arc: np.ndarray
    base_dst: np.ndarray   # the original arcs' heads and weights, for expanded walks
    base_wt: np.ndarray

    def expand(self, arcs: list[int]) -> np.ndarray:
        """The original arcs of a contracted arc sequence, in order."""
        if not arcs:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([self.chain_arc[self.chain_ptr[e]: self.chain_ptr[e + 1]] for e in arcs])


def identity(n: int, src: np.ndarray, dst: np.ndarray, wt: np.ndarray) -> Corridors:
    """No contraction: every arc is its own chain."""
    m = src.size
    return Corridors(n, src, dst, wt, np.arange(n), np.arange(n), np.arange(m + 1), np.arange(m), dst, wt)


def _row_cost(n: int, wt: np.ndarray) -> float:
    """Values one recurrence row gathers (nodes × distinct weights), per row of a batch (least weight)."""
    if wt.size == 0:
        return 0.0
    w = np.unique(wt)
    return n * w.size / float(w[0])


def contract(n: int, src: np.ndarray, dst: np.ndarray, wt: np.ndarray, fixed: np.ndarray) -> Corridors:
    """Contract every corridor chain (``fixed``: nodes that must stay, e.g. starts and read nodes);
    the identity where that would not make rows cheaper."""
    indeg = np.bincount(dst, minlength=n)
    outdeg = np.bincount(src, minlength=n)
    inner = (indeg == 1) & (outdeg == 1) & ~fixed
    inner[src[src == dst]] = False
    if not inner.any():
        return identity(n, src, dst, wt)
    out_arc = np.full(n, -1, dtype=np.int64)
    from_inner = np.flatnonzero(inner[src])
    out_arc[src[from_inner]] = from_inner
    heads = np.flatnonzero(~inner[src])  # every chain starts with an arc out of a kept node
    multi = np.flatnonzero(inner[dst[heads]])
    chains: list[list[int]] = []
    for e in heads[multi].tolist():
        seq = [e]
        x = int(dst[e])
        while inner[x]:
            seq.append(int(out_arc[x]))
            x = int(dst[seq[-1]])
        chains.append(seq)
    lengths = np.ones(heads.size, dtype=np.int64)
    lengths[multi] = [len(c) for c in chains]
    chain_ptr = np.concatenate([[0], np.cumsum(lengths)])
    chain_arc = np.empty(int(chain_ptr[-1]), dtype=np.int64)
    chain_arc[chain_ptr[:-1]] = heads
    for i, seq in zip(multi.tolist(), chains):
        chain_arc[chain_ptr[i]: chain_ptr[i + 1]] = seq
    if chain_ptr[-1] != src.size:  # pragma: no cover - a cycle of corridor nodes only: unreachable, pruned before
        return identity(n, src, dst, wt)
    keep = ~inner
    renumber = np.cumsum(keep) - 1
    renumber[inner] = -1
    last = chain_arc[chain_ptr[1:] - 1]
    new_wt = np.add.reduceat(wt[chain_arc], chain_ptr[:-1]) if heads.size else wt[:0]
    out = Corridors(int(keep.sum()), renumber[src[heads]], renumber[dst[last]], new_wt.astype(wt.dtype),
                    np.flatnonzero(keep), renumber, chain_ptr, chain_arc, dst, wt)
    if _row_cost(out.n, out.wt) >= _row_cost(n, wt):
        return identity(n, src, dst, wt)
    return out

