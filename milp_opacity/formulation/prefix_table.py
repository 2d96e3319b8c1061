"""Cheapest prefixes per (loop entry, observed set): the prefix's whole part in the MILP.

In the ``set`` model a prefix matters only through three things: the product state
where it enters the loop, the observable propositions it shows, and its cost.  For
each pair (entry ``v``, shown set ``S``) the cheapest such walk dominates every
other one, so one Dijkstra search over (product state, observations so far) from
the initial states gives an exact table, and the model picks one row
(``prefix_choice[v, S]``) instead of carrying a walk on the whole product (edge
counts, visit binaries, a connectivity flow and a repeat bound).  The table also
holds each row's walk: decoding a prefix is a lookup.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

from milp_opacity.product.product import Product


@dataclass(frozen=True)
class PrefixTable:
    """``cost[(v, S)]``: cheapest walk from an initial product state to ``v`` showing exactly ``S``."""

    cost: dict[tuple[int, frozenset[str]], int]
    parent: dict[tuple[int, frozenset[str]], tuple[int, frozenset[str]] | None]

    def rows(self, entries: set[int] | list[int]) -> list[tuple[int, frozenset[str]]]:
        """The table's rows whose entry is one of ``entries`` (sorted, so models are deterministic)."""
        want = set(entries)
        return sorted((k for k in self.cost if k[0] in want), key=lambda k: (k[0], sorted(k[1])))

    def walk(self, v: int, shown: frozenset[str]) -> list[int]:
        """The row's product walk, initial state first, ``v`` last."""
        out: list[int] = []
        key: tuple[int, frozenset[str]] | None = (v, shown)
        while key is not None:
            out.append(key[0])
            key = self.parent[key]
        return out[::-1]

    @property
    def max_cost(self) -> int:
        return max(self.cost.values(), default=0)


def prefix_table(prod: Product) -> PrefixTable:
    """The table of ``prod`` (computed once per product: every model built on it shares it)."""
    table = prod._extra.get("prefix_table")
    if not isinstance(table, PrefixTable):
        table = prod._extra["prefix_table"] = _search(prod)
    return table


def _search(prod: Product) -> PrefixTable:
    """Dijkstra over (product state, observable propositions shown so far); weights are positive."""
    inst = prod.instance
    cost: dict[tuple[int, frozenset[str]], int] = {}
    parent: dict[tuple[int, frozenset[str]], tuple[int, frozenset[str]] | None] = {}
    tie = itertools.count()
    heap: list[tuple[int, int, int, frozenset[str], tuple[int, frozenset[str]] | None]] = []
    for v in prod.initial:
        heapq.heappush(heap, (0, next(tie), v, inst.observed(prod.ts_state(v)), None))
    while heap:
        c, _, v, shown, par = heapq.heappop(heap)
        if (v, shown) in cost:
            continue
        cost[(v, shown)] = c
        parent[(v, shown)] = par
        for u in prod.succ[v]:
            s2 = shown | inst.observed(prod.ts_state(u))
            if (u, s2) not in cost:
                heapq.heappush(heap, (c + prod.weight(v, u), next(tie), u, s2, (v, shown)))
    return PrefixTable(cost, parent)
