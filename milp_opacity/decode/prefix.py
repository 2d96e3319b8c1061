"""Cheapest prefix for a fixed loop: the third tie-break (prefix cost) made exact for that loop.

The MILP prices its prefix on the product, where the prefix may have to run
into the periodic part until the automaton settles; the run's own prefix cost
(docs/semantics.md) is that of its canonical lasso.  Given the loop ``z`` and the
observed set ``E``, the cheapest-prefix table (Dijkstra over (product state, observations
so far), :mod:`milp_opacity.formulation.prefix_table`) gives the cheapest TS prefix ``u``
from ``q0`` to some rotation of ``z`` such that ``u·z^ω`` is accepted and shows exactly ``E``.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Sequence

import networkx as nx

from milp_opacity.formulation.prefix_table import prefix_table
from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import ObsWord
from milp_opacity.synthesizer.word import LoopFutures, WordTracker


def _accepting_from(prod: Product, start: int, loop: Sequence[str]) -> bool:
    """Does the product, from ``start`` (at ``loop[0]``), have an accepting run along ``loop^ω``?"""
    n = len(loop)
    g = nx.DiGraph()
    seen = {(0, start)}
    todo = [(0, start)]
    while todo:
        i, v = todo.pop()
        j = (i + 1) % n
        for u in prod.succ[v]:
            if prod.ts_state(u) == loop[j]:
                g.add_edge((i, v), (j, u))
                if (j, u) not in seen:
                    seen.add((j, u))
                    todo.append((j, u))
    return bool(_accepting_cycles(prod, g))


def _accepting_cycles(prod: Product, g: nx.DiGraph) -> set[tuple[int, int]]:
    """The nodes ``(position, product state)`` of ``g`` on a cycle through an accepting product state."""
    out: set[tuple[int, int]] = set()
    for comp in nx.strongly_connected_components(g):
        if len(comp) == 1:
            (x,) = comp
            if not g.has_edge(x, x):
                continue
        if any(v in prod.accepting for _, v in comp):
            out |= comp
    return out


def accepting_positions(prod: Product, loop: Sequence[str]) -> dict[int, list[int]]:
    """For every position ``i`` of ``loop``: the product states over ``loop[i]`` from which the product has an
    accepting run along ``rot_i(loop)^ω`` — :func:`_accepting_from` for every start at once (one graph over
    (position, product state), its accepting cycles, and what reaches them), where asking it per start was
    quadratic in the loop's length."""
    n = len(loop)
    g = nx.DiGraph()
    buchi = range(prod.automaton.num_states)
    for i, q in enumerate(loop):
        nxt = loop[(i + 1) % n]
        for v in (prod.index[(q, b)] for b in buchi if (q, b) in prod.index):
            g.add_node((i, v))
            for u in prod.succ[v]:
                if prod.ts_state(u) == nxt:
                    g.add_edge((i, v), ((i + 1) % n, u))
    good = _accepting_cycles(prod, g)
    todo = list(good)
    while todo:  # everything that reaches an accepting cycle
        x = todo.pop()
        for y in g.predecessors(x):
            if y not in good:
                good.add(y)
                todo.append(y)
    out: dict[int, list[int]] = {i: [] for i in range(n)}
    for i, v in sorted(good):
        out[i].append(v)
    return out


def cheapest_prefix(prod: Product, loop: Sequence[str], observed: frozenset[str] | None) -> tuple[Lasso, int] | None:
    """The cheapest lasso ``u · rot(loop)^ω`` accepted by ``prod``'s automaton whose run shows exactly ``observed``
    (any observation if None)."""
    inst = prod.instance
    loop_obs = frozenset().union(*(inst.observed(q) for q in loop))
    if observed is not None and not loop_obs <= observed:
        return None
    n = len(loop)
    rotations: dict[str, list[int]] = {}
    for r in range(n):
        rotations.setdefault(loop[r], []).append(r)
    ok_cache: dict[tuple[int, int], bool] = {}

    def target(v: int) -> int | None:
        for r in rotations.get(prod.ts_state(v), []):
            key = (v, r)
            if key not in ok_cache:
                ok_cache[key] = _accepting_from(prod, v, list(loop[r:]) + list(loop[:r]))
            if ok_cache[key]:
                return r
        return None

    # the cheapest-prefix table already holds, per (product state, shown set), the cheapest walk
    table = prefix_table(prod)
    rows = sorted((c, v, sorted(shown)) for (v, shown), c in table.cost.items()
                  if observed is None or (shown <= observed and shown | loop_obs == observed))
    for cost, v, shown in rows:
        r = target(v)
        if r is not None:
            prefix = [prod.ts_state(x) for x in table.walk(v, frozenset(shown))[:-1]]
            return Lasso(prefix, list(loop[r:]) + list(loop[:r])), cost
    return None


def cheapest_prefix_for_word(prod: Product, loop: Sequence[str], word: ObsWord) -> tuple[Lasso, int] | None:
    """The cheapest lasso ``u · rot(loop)^ω`` accepted by ``prod``'s automaton whose observed word is ``word``.

    The ``sequence`` model's counterpart of :func:`cheapest_prefix`: Dijkstra over (product
    state, position in ``word``) from the initial states; a rotation of ``loop`` entered at
    ``v`` qualifies when the tracker's remaining word equals what the loop reads after ``v``
    (same primitive loop word at the same phase) and the automaton accepts ``loop^ω`` from ``v``.
    """
    inst = prod.instance
    tracker = WordTracker(word)
    n = len(loop)
    letters = [inst.observed(q) for q in loop]
    rotations: dict[str, list[int]] = {}
    for r in range(n):
        rotations.setdefault(loop[r], []).append(r)
    futures = LoopFutures(letters)
    ok_cache: dict[tuple[int, int], bool] = {}
    tie = itertools.count()
    heap: list[tuple[int, int, int, int, tuple[int, int] | None]] = []
    for v in prod.initial:
        for t in tracker.start(inst.observed(prod.ts_state(v))):
            heapq.heappush(heap, (0, next(tie), v, int(t), None))  # type: ignore[call-overload]
    parent: dict[tuple[int, int], tuple[int, int] | None] = {}
    while heap:
        cost, _, v, t, par = heapq.heappop(heap)
        if (v, t) in parent:
            continue
        parent[(v, t)] = par
        fut = tracker.future(t)
        for r in rotations.get(prod.ts_state(v), []) if fut is not None else []:
            if futures.at(r) != fut:
                continue
            key = (v, r)
            if key not in ok_cache:
                ok_cache[key] = _accepting_from(prod, v, list(loop[r:]) + list(loop[:r]))
            if ok_cache[key]:
                walk = [v]
                node = par
                while node is not None:
                    walk.append(node[0])
                    node = parent[node]
                prefix = [prod.ts_state(x) for x in walk[::-1][:-1]]
                return Lasso(prefix, list(loop[r:]) + list(loop[:r])), cost
        for u in prod.succ[v]:
            for t2 in tracker.step(t, inst.observed(prod.ts_state(u))):
                if (u, t2) not in parent:
                    heapq.heappush(heap, (cost + prod.weight(v, u), next(tie), u, int(t2), (v, t)))  # type: ignore[call-overload]
    return None
