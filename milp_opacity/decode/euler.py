"""Decoding: from edge counts to closed walks and trails — the one place a MILP solution becomes a TS run.

A circulation has many Euler circuits; some project to a primitive TS loop with
the claimed period (and, for the decoy, an integral ratio), others not.  The
search here looks through the circuits (depth-first, pruned by the period
claim) until one satisfies every order-dependent condition, so a support is
declared unusable only when *no* ordering works — or the search budget ran out,
which is reported (``exhausted``) so the caller never claims more than it knows.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

from milp_opacity import limits
from milp_opacity.runs.lasso import primitive_root_length


@dataclass
class CircuitSearch:
    circuit: list[int] | None  # node sequence (closed: the last node steps back to the first)
    exhausted: bool  # True if the budget ran out before the search was complete
    steps: int


def euler_trail(edges: Sequence[tuple[int, int]], counts: dict[int, int], start: int, end: int) -> list[int]:
    """Hierholzer: an Euler trail from ``start`` to ``end`` using each edge ``counts[e]`` times.

    Returns the node sequence (``[start]`` when there are no edges).  The caller
    guarantees degrees balance and the support is connected from ``start``.
    """
    adj: dict[int, list[int]] = {}
    for e, c in counts.items():
        a, b = edges[e]
        adj.setdefault(a, []).extend([b] * c)
    stack, out = [start], []
    while stack:
        v = stack[-1]
        if adj.get(v):
            stack.append(adj[v].pop())
        else:
            out.append(stack.pop())
    out.reverse()
    if out[-1] != end or sum(counts.values()) != len(out) - 1:
        raise ValueError("counts do not form one trail from start to end")
    return out


def find_circuit(
    edges: Sequence[tuple[int, int]],
    counts: dict[int, int],
    start: int,
    ts_of: Callable[[int], Hashable],
    weight_of: Callable[[int], int],
    period: int,
    multiplicity: int,
    accept: Callable[[list[int]], bool] | None = None,
    budget: int = 200_000,
) -> CircuitSearch:
    """Search an Euler circuit from ``start`` whose TS projection is ``z^multiplicity`` with ``z`` primitive of weight ``period``.

    ``ts_of`` maps a graph node to its TS state; ``weight_of`` maps an edge index
    to its weight; ``accept`` (optional) is a further test on the TS-state loop of
    one period (e.g. the decoy's ratio).
    """
    return _CircuitDFS(edges, counts, start, ts_of, weight_of, period, multiplicity, accept).run(budget)


class _CircuitDFS:
    """The depth-first search of :func:`find_circuit`: one edge per step, undone on backtracking.

    The walk so far is ``path`` (graph nodes), ``ts_path`` (their TS states) and ``times`` (weights from the start);
    ``choices[i]`` holds the edges not yet tried after ``path[i]``; ``z_len`` is the number of steps of one period
    once the walk has reached weight ``period`` (with ``multiplicity > 1`` every later step must repeat it)."""

    def __init__(self, edges: Sequence[tuple[int, int]], counts: dict[int, int], start: int,
                 ts_of: Callable[[int], Hashable], weight_of: Callable[[int], int], period: int, multiplicity: int,
                 accept: Callable[[list[int]], bool] | None) -> None:
        self.edges, self.start, self.ts_of, self.weight_of = edges, start, ts_of, weight_of
        self.period, self.multiplicity, self.accept = period, multiplicity, accept
        self.out: dict[int, list[int]] = {}
        self.remaining = dict(counts)
        for e in counts:
            self.out.setdefault(edges[e][0], []).append(e)
        self.total = sum(counts.values())
        self.path, self.ts_path, self.times = [start], [ts_of(start)], [0]
        self.choices: list[list[int]] = [self.candidates(start)]
        self.used: list[int] = []
        self.z_len: int | None = None

    def candidates(self, v: int) -> list[int]:
        return [e for e in self.out.get(v, []) if self.remaining[e] > 0]

    def reachable_ok(self, v: int) -> bool:
        """Is every edge still to use reachable from ``v`` over the remaining edges?"""
        seen, todo = {v}, [v]
        while todo:
            x = todo.pop()
            for e in self.out.get(x, []):
                if self.remaining[e] > 0:
                    y = self.edges[e][1]
                    if y not in seen:
                        seen.add(y)
                        todo.append(y)
        return all(self.edges[e][0] in seen for e, r in self.remaining.items() if r > 0)

    def closes(self) -> bool:
        """Every edge used: is the walk a circuit projecting onto ``z^multiplicity``, ``z`` primitive of ``period``?"""
        if self.path[-1] != self.start:
            return False
        loop_states = self.ts_path[:-1]
        n_steps = len(loop_states)
        return (self.times[-1] == self.multiplicity * self.period and n_steps % self.multiplicity == 0
                and primitive_root_length(loop_states) == n_steps // self.multiplicity
                and (self.accept is None or self.accept(self.path[:-1])))

    def backtrack(self) -> None:
        self.choices.pop()
        if self.used:
            self.remaining[self.used.pop()] += 1
            self.path.pop()
            self.ts_path.pop()
            self.times.pop()
            if self.z_len is not None and len(self.path) <= self.z_len:
                self.z_len = None

    def advance(self, e: int) -> None:
        """Take edge ``e`` if the period claim and the reachability of the unused edges allow it."""
        v2 = self.edges[e][1]
        t2 = self.times[-1] + self.weight_of(e)
        pos = len(self.path)  # index of the new node in path
        new_z = self.z_len
        if self.multiplicity > 1:
            if self.z_len is None:
                if t2 > self.period:
                    return
                if t2 == self.period:
                    new_z = pos
            elif self.ts_of(v2) != self.ts_path[pos - self.z_len]:
                return
        self.remaining[e] -= 1
        if len(self.used) + 1 < self.total and not self.reachable_ok(v2):
            self.remaining[e] += 1
            return
        self.used.append(e)
        self.path.append(v2)
        self.ts_path.append(self.ts_of(v2))
        self.times.append(t2)
        self.z_len = new_z
        self.choices.append(self.candidates(v2))

    def run(self, budget: int) -> CircuitSearch:
        steps = 0
        deadline = limits.current()  # a large decode_budget must not outlive the time limit
        while self.choices:
            steps += 1
            if steps > budget:
                return CircuitSearch(None, True, steps)
            if steps % 4096 == 0:
                deadline.check("circuit search")
            opts = self.choices[-1]
            if len(self.used) == self.total:
                if self.closes():
                    return CircuitSearch(self.path[:-1], False, steps)
                opts.clear()
            if not opts:
                self.backtrack()
                continue
            self.advance(opts.pop())
        return CircuitSearch(None, False, steps)
