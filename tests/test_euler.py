"""find_circuit (the decoder's circuit search) against every Euler circuit, enumerated by brute force."""

from __future__ import annotations

import itertools
import random

import pytest

from milp_opacity.decode.euler import find_circuit
from milp_opacity.runs.lasso import primitive_root_length


def _circuits(edges: list[tuple[int, int]], counts: dict[int, int], start: int) -> list[list[int]]:
    """Every closed walk from ``start`` using edge ``e`` exactly ``counts[e]`` times, as (nodes, edges)."""
    out: list[list[int]] = []
    total = sum(counts.values())
    left = dict(counts)

    def go(v: int, used: list[int]) -> None:
        if len(used) == total:
            if v == start:
                out.append(list(used))
            return
        for e, c in left.items():
            if c > 0 and edges[e][0] == v:
                left[e] -= 1
                used.append(e)
                go(edges[e][1], used)
                used.pop()
                left[e] += 1

    go(start, [])
    return out


def _ok(edges: list[tuple[int, int]], used: list[int], start: int, ts: dict[int, str], w: dict[int, int],
        period: int, m: int) -> bool:
    nodes = [start] + [edges[e][1] for e in used][:-1]
    states = [ts[v] for v in nodes]
    return (sum(w[e] for e in used) == m * period and len(states) % m == 0
            and primitive_root_length(states) == len(states) // m)


@pytest.mark.parametrize("seed", range(150))
def test_a_circuit_is_found_iff_one_exists(seed: int) -> None:
    rng = random.Random(seed)
    n = rng.randint(2, 4)
    # a random closed walk gives balanced counts; a few extra cycles make several orderings
    walk = [0] + [rng.randrange(n) for _ in range(rng.randint(1, 5))] + [0]
    edges: list[tuple[int, int]] = []
    index: dict[tuple[int, int, int], int] = {}
    counts: dict[int, int] = {}
    for a, b in itertools.pairwise(walk):
        key = (a, b, rng.randint(0, 1))  # sometimes two parallel edges with different weights
        if key not in index:
            index[key] = len(edges)
            edges.append((a, b))
        counts[index[key]] = counts.get(index[key], 0) + 1
    ts = {v: rng.choice("ab") if rng.random() < 0.6 else f"s{v}" for v in range(n)}  # shared TS states: powers
    tw: dict[tuple[str, str], int] = {}  # a TS edge has one weight, whichever graph nodes project onto it
    w = {e: tw.setdefault((ts[a], ts[b]), rng.randint(1, 3)) for e, (a, b) in enumerate(edges)}
    total_w = sum(w[e] * c for e, c in counts.items())
    for m in (1, 2, 3):
        if total_w % m:
            continue
        period = total_w // m
        got = find_circuit(edges, counts, 0, ts.__getitem__, w.__getitem__, period, m, budget=10**6)
        assert not got.exhausted
        exists = any(_ok(edges, c, 0, ts, w, period, m) for c in _circuits(edges, counts, 0))
        assert (got.circuit is not None) == exists, (edges, counts, m)
        if got.circuit is not None:
            states = [ts[v] for v in got.circuit]
            assert got.circuit[0] == 0 and primitive_root_length(states) == len(states) // m
