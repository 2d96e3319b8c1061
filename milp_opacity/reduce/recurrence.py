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
polynomial hash of the rows modulo 2^64 (from prefix sums, a batch of rows at once) and **verified
byte for byte** before being trusted (a hash collision can cost time, never correctness).  One sparse
matrix ``M`` with a column block per
distinct weight turns a step into one sparse product over the gathered rows ``X_{s-w}``; rows are
computed in batches of up to the least arc weight ``w₀`` (row ``s + j``, ``j < w₀``, reads only rows
before ``s``), so a station graph whose arcs weigh hundreds costs one product per hundreds of rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from milp_opacity.errors import PeriodSetTooLarge, ReductionError

_BATCH_VALUES = 1 << 22  # unpacked values one batch of rows may gather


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


_M64 = (1 << 64) - 1
_B = 0x9E3779B97F4A7C15  # odd: invertible modulo 2^64
_B_INV = pow(_B, -1, 1 << 64)
_SCALAR_ROWS = 32
"""Batches shorter than this update the window hashes row by row in Python (numpy's per-call cost would dominate:
a road map whose least arc weight is 1 has batches of one row); longer ones in one vectorised step.  Both compute
the same numbers."""


def _row_hashes(packed: np.ndarray) -> np.ndarray:
    """A 64-bit hash per packed row (any function works: equal hashes are only candidates, verified row by row)."""
    return np.fromiter((hash(r.tobytes()) & _M64 for r in packed), dtype=np.uint64, count=packed.shape[0])


class _Windows:
    """Hashes of the windows ``(X_{t-W+1}, …, X_t)``, ``H_t = Σ_{i<W} h(X_{t-i})·B^i mod 2^64``: with
    ``S_r = Σ_{j≤r} h_j·B^{-j}`` (stored per row), ``H_r = B^r·(S_r - S_{r-W})``, so a whole batch takes a few
    numpy operations, and equal windows anywhere get equal hashes."""

    def __init__(self, pad: int, zero_hash: int, size: int) -> None:
        self.pad = pad
        self.prefix = np.zeros(max(size, pad + 1), dtype=np.uint64)
        self.next = 0  # rows whose prefix sum is stored
        self.fwd, self.inv = 1, 1  # B^next, B^-next
        self.append(np.full(pad, zero_hash, dtype=np.uint64))

    def append(self, hashes: np.ndarray) -> list[int]:
        """Store the next rows' hashes; return the hashes of the windows ending at them (rows < pad: garbage)."""
        r0, count = self.next, hashes.size
        if r0 + count > self.prefix.size:
            grown = np.zeros(max(2 * self.prefix.size, r0 + count), dtype=np.uint64)
            grown[: r0] = self.prefix[: r0]
            self.prefix = grown
        if count < _SCALAR_ROWS:
            return self._append_rows(hashes.tolist())
        inv = np.uint64(self.inv) * _powers(_B_INV, count)
        fwd = np.uint64(self.fwd) * _powers(_B, count)
        before = self.prefix[r0 - 1] if r0 else np.uint64(0)
        sums = before + np.cumsum(hashes * inv, dtype=np.uint64)
        self.prefix[r0: r0 + count] = sums
        self.next = r0 + count
        self.fwd = self.fwd * pow(_B, count, 1 << 64) & _M64
        self.inv = self.inv * pow(_B_INV, count, 1 << 64) & _M64
        back = np.arange(r0, r0 + count) - self.pad
        old = np.where(back >= 0, self.prefix[np.maximum(back, 0)], np.uint64(0))
        return (fwd * (sums - old)).tolist()

    def _append_rows(self, hashes: list[int]) -> list[int]:
        out = []
        r = self.next
        total = int(self.prefix[r - 1]) if r else 0
        fwd, inv, prefix, pad = self.fwd, self.inv, self.prefix, self.pad
        for h in hashes:
            total = (total + h * inv) & _M64
            prefix[r] = total
            old = int(prefix[r - pad]) if r >= pad else 0
            out.append(fwd * (total - old) & _M64)
            fwd, inv, r = fwd * _B & _M64, inv * _B_INV & _M64, r + 1
        self.next, self.fwd, self.inv = r, fwd, inv
        return out


def _powers(base: int, count: int) -> np.ndarray:
    """``base^0 … base^(count-1)`` modulo 2^64."""
    out = np.full(count, base, dtype=np.uint64)
    out[0] = 1
    return np.cumprod(out, dtype=np.uint64)


def run(system: System, cap: int, limit: int, max_bytes: int) -> Run:
    """Rows ``X_0 …`` until a verified window repeat (certified) or ``limit`` (or the memory cap) is reached."""
    n, pad = system.n, system.order
    row_bytes = cap * ((n + 7) // 8)
    if (pad + 1) * row_bytes > max_bytes:
        raise PeriodSetTooLarge(f"the recurrence window ({pad} rows of {row_bytes} bytes) exceeds "
                                f"max_bytes = {max_bytes}; raise it or use smaller arc weights")
    fits = max_bytes // row_bytes if row_bytes else limit + pad + 1
    hist = np.zeros((pad + min(limit + 1, 1024, fits - pad), row_bytes), dtype=np.uint8)
    windows = _Windows(pad, int(_row_hashes(np.zeros((1, row_bytes), dtype=np.uint8))[0]), hist.shape[0])
    seen: dict[int, int] = {}  # window hash -> the first row ending such a window
    more: dict[int, list[int]] = {}  # later rows with a seen hash but another window (hash collisions)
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
        hashes = windows.append(_row_hashes(rows))
        for t in range(max(s, system.last_injection), s + count):
            h = hashes[t - s]
            m0 = seen.get(h)
            if m0 is None:
                seen[h] = t
                continue
            for m in [m0, *more.get(h, ())]:
                if np.array_equal(hist[m + 1: m + pad + 1], hist[t + 1: t + pad + 1]):
                    hist[pad + t + 1: pad + s + count] = 0  # the batch's rows past the horizon
                    return Run(system, cap, hist, t, True, start=m - pad + 1, period=t - m)
            more.setdefault(h, []).append(t)
        s += count
    return Run(system, cap, hist, limit, False, stopped_by="limit")
