"""The weight-indexed recurrence behind :mod:`milp_opacity.reduce.walks`, with its periodicity certificate.

Nodes ``0..N-1`` (already expanded and pruned), arcs ``(u, v, w)`` with ``w ≥ 1``, injections
``I_s ⊆ nodes`` (walk starts of weight ``s``; finitely many ``s``, the last one ``s_I``).  With
values capped at ``c`` (``c = 1``: reached or not; ``c = 2``: 0, 1 or ≥ 2 walks)

    X_s(v) = min(c, Σ_{arcs (u, v, w)} X_{s-w}(u) + [v ∈ I_s]),   X_s = 0 for s < 0.

**Theorem (certificate).**  Let ``W`` be the largest arc weight and ``Ω_s = (X_{s-W+1}, …, X_s)``.
For ``s ≥ s_I`` the next row depends only on the window: ``X_{s+1} = F(Ω_s)`` for one fixed map
``F`` (no injection after ``s_I``), hence ``Ω_{s+1} = G(Ω_s)``.  If ``Ω_m = Ω_n`` with
``s_I ≤ m < n``, induction on ``j`` gives ``Ω_{m+j} = Ω_{n+j}`` for every ``j ≥ 0``, so
``X_t = X_{t+q}`` for every ``t ≥ m - W + 1`` with ``q = n - m``: every node's sequence is periodic
from ``max(0, m - W + 1)`` with period ``q``, for **every** ``s``, not only the computed ones.
The windows range over a finite set, so a repeat always exists; ``limit`` only bounds the work.

Rows are stored packed (``c`` bit planes of ``⌈N/8⌉`` bytes), windows found again through a
polynomial rolling hash of the rows and **verified byte for byte** before being trusted (a hash
collision can cost time, never correctness).  One sparse matrix ``M`` with a column block per
distinct weight turns a step into one sparse product over the gathered rows ``X_{s-w}``; rows are
computed in batches of up to the least arc weight ``w₀`` (row ``s + j``, ``j < w₀``, reads only rows
before ``s``), so a station graph whose arcs weigh hundreds costs one product per hundreds of rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from milp_opacity.errors import PeriodSetTooLarge, ReductionError

_MOD = (1 << 61) - 1
_BATCH_VALUES = 1 << 22  # unpacked values one batch of rows may gather
_BASE = 1_000_003


@dataclass
class System:
    """A compiled recurrence: ``matrix[v, j·n + u]`` = number of arcs ``u → v`` of weight ``weights[j]``."""

    n: int
    src: np.ndarray
    dst: np.ndarray
    wt: np.ndarray
    injections: dict[int, np.ndarray]  # weight s -> nodes started at s
    weights: np.ndarray = field(init=False)
    order: int = field(init=False)
    last_injection: int = field(init=False)
    matrix: sp.csr_matrix = field(init=False)

    def __post_init__(self) -> None:
        self.weights = np.unique(self.wt).astype(np.int64)
        self.order = int(self.weights[-1]) if self.weights.size else 1
        self.last_injection = max(self.injections, default=0)
        col = np.searchsorted(self.weights, self.wt) * self.n + self.src
        data = np.ones(self.src.size, dtype=np.int32)
        self.matrix = sp.csr_matrix((data, (self.dst, col)), shape=(self.n, self.n * max(1, self.weights.size)))
        self.matrix.sum_duplicates()


@dataclass
class Run:
    """The rows ``X_0 … X_horizon`` of one recurrence and, if found, its certificate."""

    system: System
    cap: int
    hist: np.ndarray  # row pad + s holds X_s, packed: cap planes of ceil(n/8) bytes
    horizon: int
    certified: bool
    start: int | None = None   # X_t = X_{t+period} for every t >= start (start may be negative)
    period: int | None = None
    stopped_by: str | None = None  # None (certified), "limit" or "memory"

    @property
    def pad(self) -> int:
        return self.system.order

    def reduce(self, s: int) -> int:
        """An index ``≤ horizon`` whose row equals row ``s`` (needs the certificate beyond the horizon)."""
        if s <= self.horizon:
            return s
        if not self.certified:
            raise ReductionError(f"row {s} is beyond the horizon {self.horizon} of an uncertified run")
        assert self.start is not None and self.period is not None
        return self.start + (s - self.start) % self.period

    def value(self, node: int, s: int) -> int:
        """``X_s(node)`` (0 for ``s < 0``)."""
        if s < 0:
            return 0
        row = self.hist[self.pad + self.reduce(s)]
        b = (self.system.n + 7) // 8
        byte, bit = node >> 3, node & 7
        return sum(int(row[k * b + byte] >> bit & 1) for k in range(self.cap))

    def column(self, nodes: list[int]) -> np.ndarray:
        """``min(cap, Σ_{v ∈ nodes} X_s(v))`` for ``s = 0 … horizon``."""
        b = (self.system.n + 7) // 8
        rows = self.hist[self.pad: self.pad + self.horizon + 1]
        out = np.zeros(self.horizon + 1, dtype=np.int64)
        for v in nodes:
            for k in range(self.cap):
                out += (rows[:, k * b + (v >> 3)] >> (v & 7)) & 1
        return np.minimum(out, self.cap)


def _steps(system: System, hist: np.ndarray, pad: int, s: int, count: int, cap: int) -> np.ndarray:
    """Rows ``X_s … X_{s+count-1}`` (unpacked values, one row per line) from the stored earlier rows.

    Needs ``count ≤`` the least arc weight: then every row of the batch reads only rows before ``s``, so a
    station graph whose arcs weigh hundreds takes one sparse product per hundreds of rows, not one per row."""
    n = system.n
    if system.weights.size:
        idx = pad + s + np.arange(count)[:, None] - system.weights[None, :]
        rows = hist[idx.reshape(-1)]
        vals = np.unpackbits(rows.reshape(-1, (n + 7) // 8), axis=1, count=n, bitorder="little")
        vals = vals.reshape(count, system.weights.size, cap, n).sum(axis=2, dtype=np.int32)
        y = np.asarray(system.matrix @ vals.reshape(count, -1).T).T
    else:
        y = np.zeros((count, n), dtype=np.int64)
    for j in range(count):
        inj = system.injections.get(s + j)
        if inj is not None:
            np.add.at(y[j], inj, 1)
    return np.minimum(y, cap)


def _pack(values: np.ndarray, cap: int) -> np.ndarray:
    """Rows of values (one per line) as packed rows: ``cap`` bit planes each."""
    return np.concatenate([np.packbits(values >= k, axis=-1, bitorder="little") for k in range(1, cap + 1)], axis=-1)


def _row_hash(packed: np.ndarray) -> int:
    """A row's hash (any function works: equal hashes are only candidates, verified row by row)."""
    return hash(packed.tobytes())


def run(system: System, cap: int, limit: int, max_bytes: int) -> Run:
    """Rows ``X_0 …`` until a verified window repeat (certified) or ``limit`` (or the memory cap) is reached."""
    n, pad = system.n, system.order
    row_bytes = cap * ((n + 7) // 8)
    if (pad + 1) * row_bytes > max_bytes:
        raise PeriodSetTooLarge(f"the recurrence window ({pad} rows of {row_bytes} bytes) exceeds "
                                f"max_bytes = {max_bytes}; raise it or use smaller arc weights")
    fits = max_bytes // row_bytes if row_bytes else limit + pad + 1
    hist = np.zeros((pad + min(limit + 1, 1024, fits - pad), row_bytes), dtype=np.uint8)
    zero_hash = _row_hash(np.zeros(row_bytes, dtype=np.uint8))
    row_hash = [zero_hash] * pad  # hash of row pad + s at index pad + s
    oldest = pow(_BASE, pad - 1, _MOD)
    h = 0
    for _ in range(pad):
        h = (h * _BASE + zero_hash) % _MOD
    seen: dict[int, list[int]] = {}
    least = int(system.weights[0]) if system.weights.size else limit + 1
    batch = max(1, min(least, _BATCH_VALUES // max(1, system.weights.size * cap * n)))
    s = 0
    while s <= limit:
        if pad + s >= hist.shape[0]:
            grown = min(2 * hist.shape[0], pad + limit + 1, fits)
            if grown <= hist.shape[0]:
                return Run(system, cap, hist, s - 1, False, stopped_by="memory")
            hist = np.concatenate([hist, np.zeros((grown - hist.shape[0], row_bytes), dtype=np.uint8)])
        count = min(batch, limit + 1 - s, hist.shape[0] - pad - s)
        rows = _pack(_steps(system, hist, pad, s, count, cap), cap)
        hist[pad + s: pad + s + count] = rows
        for t in range(s, s + count):
            rh = _row_hash(rows[t - s])
            row_hash.append(rh)
            h = ((h - row_hash[t] * oldest) * _BASE + rh) % _MOD  # drop X_{t-W}, append X_t
            if t < system.last_injection:
                continue
            for m in seen.get(h, ()):
                if np.array_equal(hist[m + 1: m + pad + 1], hist[t + 1: t + pad + 1]):
                    hist[pad + t + 1: pad + s + count] = 0  # the batch's rows past the horizon
                    return Run(system, cap, hist, t, True, start=m - pad + 1, period=t - m)
            seen.setdefault(h, []).append(t)
        s += count
    return Run(system, cap, hist, limit, False, stopped_by="limit")
