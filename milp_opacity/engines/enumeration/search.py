"""The enumeration baseline's search state: its budget, the best plan so far, and the prefix trackers that say what a
prefix must have shown for a run to show its target observation (shared by the decoy and the rho side)."""

from __future__ import annotations

import heapq
import logging
import math
import time
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any

from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso, least_rotation
from milp_opacity.runs.semantics import ObsWord
from milp_opacity.solvers.result import Plan, Termination
from milp_opacity.ts.instance import Instance

_log = logging.getLogger("milp_opacity.enumeration")

Target = Hashable  # frozenset[str] (set model) or ObsWord (sequence model)
MAX_DECOYS_PER_TARGET = 3  # spare witnesses in case one fails certification (it should not)


class Stop(Exception):
    def __init__(self, termination: Termination) -> None:
        super().__init__(termination.value)
        self.termination = termination


@dataclass
class Budget:
    """Counts enumerated cycles against ``max_cycles`` and watches the wall clock."""

    limit: int | None
    deadline: float | None
    used: int = 0

    def tick(self) -> None:
        if self.limit is not None and self.used >= self.limit:
            raise Stop(Termination.BUDGET_LIMIT)
        self.used += 1
        self.check_time()

    def check_time(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise Stop(Termination.TIME_LIMIT)


@dataclass
class Decoy:
    gamma: str
    xi: Lasso
    period: int
    k: int


@dataclass
class Search:
    """Mutable state of one run: the best certified plan, counters and the log."""

    inst: Instance
    verbose: bool
    best: Plan | None = None
    best_key: tuple[float, int, int] | None = None
    log_lines: list[str] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)

    def log(self, msg: str) -> None:
        self.log_lines.append(msg)
        _log.log(logging.INFO if self.verbose else logging.DEBUG, "%s", msg)

    def bump(self, key: str, n: int = 1) -> None:
        self.stats[key] = self.stats.get(key, 0) + n


# ---------------------------------------------------------------------------------------------
# observation trackers: what a prefix must have shown so that the run shows the target
# ---------------------------------------------------------------------------------------------
class SetTracker:
    """Set model: the observable propositions seen so far, never outside ``target`` (``None``: unconstrained)."""

    def __init__(self, target: frozenset[str] | None) -> None:
        self.target = target

    def start(self, obs: frozenset[str]) -> frozenset[str] | None:
        return self.step(frozenset(), obs)

    def step(self, t: frozenset[str], obs: frozenset[str]) -> frozenset[str] | None:
        s = t | obs
        return s if self.target is None or s <= self.target else None

    def closes(self, t: frozenset[str], loop_obs: list[frozenset[str]]) -> bool:
        assert self.target is not None
        return t.union(*loop_obs) == self.target


class NoTracker:
    """No observation constraint: plain cheapest prefixes."""

    def start(self, obs: frozenset[str]) -> int:
        return 0

    def step(self, t: int, obs: frozenset[str]) -> int:
        return 0


class WordTracker:
    """Sequence model: how many letters of the target word ``u·v^ω`` (positions wrap in ``v``) were read."""

    def __init__(self, target: ObsWord) -> None:
        self.pre, self.loop = target.prefix, target.loop
        self.a, self.c = len(target.prefix), len(target.loop)

    def letter(self, t: int) -> frozenset[str] | None:
        if t < self.a:
            return self.pre[t]
        return self.loop[t - self.a] if self.c else None

    def next(self, t: int) -> int:
        return t + 1 if t + 1 < self.a + self.c else self.a

    def start(self, obs: frozenset[str]) -> int | None:
        return self.step(0, obs)

    def step(self, t: int, obs: frozenset[str]) -> int | None:
        if not obs:
            return t
        return self.next(t) if self.letter(t) == obs else None

    def closes(self, t: int, loop_obs: list[frozenset[str]]) -> bool:
        word = [x for x in loop_obs if x]
        if not word:
            return self.c == 0 and t == self.a
        if self.c == 0:
            return False
        seen: set[tuple[int, int]] = set()
        i = 0
        while (t, i) not in seen:
            seen.add((t, i))
            if self.letter(t) != word[i]:
                return False
            t, i = self.next(t), (i + 1) % len(word)
        return True


def prefix_search(inst: Instance, prod: Product, tracker: Any) -> tuple[dict[tuple[int, Any], int],
                                                                          dict[tuple[int, Any], tuple[int, Any] | None]]:
    """Cheapest product paths from the initial states to every ``(product state, tracker state)``."""
    obs = [inst.observed(q) for q, _ in prod.nodes]
    dist: dict[tuple[int, Any], int] = {}
    parent: dict[tuple[int, Any], tuple[int, Any] | None] = {}
    heap: list[tuple[int, int, int, Any]] = []
    count = 0
    for v in prod.initial:
        t = tracker.start(obs[v])
        if t is not None and (v, t) not in dist:
            dist[(v, t)] = 0
            parent[(v, t)] = None
            heapq.heappush(heap, (0, count, v, t))
            count += 1
    done: set[tuple[int, Any]] = set()
    while heap:
        d, _, u, t = heapq.heappop(heap)
        if (u, t) in done:
            continue
        done.add((u, t))
        for v in prod.succ[u]:
            t2 = tracker.step(t, obs[v])
            if t2 is None:
                continue
            d2 = d + prod.weight(u, v)
            if d2 < dist.get((v, t2), math.inf):
                dist[(v, t2)] = d2
                parent[(v, t2)] = (u, t)
                heapq.heappush(heap, (d2, count, v, t2))
                count += 1
    return dist, parent


def path_to(parent: dict[tuple[int, Any], tuple[int, Any] | None], key: tuple[int, Any]) -> list[int]:
    out = []
    cur: tuple[int, Any] | None = key
    while cur is not None:
        out.append(cur[0])
        cur = parent[cur]
    return out[::-1]


def min_rotation(seq: tuple[int, ...]) -> tuple[int, ...]:
    k = least_rotation(seq)
    return seq[k:] + seq[:k]
