"""The enumeration baseline's rho side: closed walks of T with exactly a decoy's period and its observation."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import networkx as nx

from milp_opacity.certify.checker import certify
from milp_opacity.engines.enumeration.search import (
    Budget,
    Decoy,
    Search,
    SetTracker,
    Target,
    WordTracker,
    min_rotation,
    path_to,
    prefix_search,
)
from milp_opacity.product.product import Product, build_product
from milp_opacity.runs.lasso import Lasso, primitive_root_length
from milp_opacity.runs.semantics import surveillance_cost
from milp_opacity.solvers.plan_builder import build_plan, plan_key
from milp_opacity.ts.instance import Instance


def _closed_walks(inst: Instance, period: int, allowed: set[str], order: list[str], max_len: int | None,
                  limit_j: Callable[[], float], budget: Budget, search: Search,
                  words: list[tuple[frozenset[str], ...]] | None = None) -> Iterator[tuple[str, ...]]:
    """Closed walks of weight exactly ``period`` over ``allowed`` states, each starting at its smallest state.

    Callers keep one rotation per class and the primitive walks.  Walks whose
    π-gap already exceeds ``limit_j()`` are cut: they cannot beat the best plan.
    ``words`` (sequence model): the target loop words; a walk's observed letters
    must follow a rotation of one of them, lap after whole lap.
    """
    rank = {q: i for i, q in enumerate(order)}
    for s in order:
        if s in allowed:
            sub = {q for q in allowed if rank[q] >= rank[s]}
            yield from _walks_from(inst, s, sub, period, max_len, limit_j, budget, search, words)


def _follow(words: list[tuple[frozenset[str], ...]], cands: frozenset[tuple[int, int]], k: int,
            letter: frozenset[str]) -> frozenset[tuple[int, int]]:
    """The (word, offset) pairs still consistent after reading ``letter`` as the ``k``-th observed letter."""
    return frozenset((t, r) for t, r in cands if words[t] and words[t][(r + k) % len(words[t])] == letter)


def _walks_from(inst: Instance, s: str, sub: set[str], period: int, max_len: int | None,
                limit_j: Callable[[], float], budget: Budget, search: Search,
                words: list[tuple[frozenset[str], ...]] | None) -> Iterator[tuple[str, ...]]:
    """Iterative DFS (walks can be long) over walks from ``s`` inside ``sub``, pruned by the distance back to ``s``."""
    pi = inst.optimize
    rev = nx.DiGraph()
    rev.add_nodes_from(sub)
    for (a, b), w in inst.edges.items():  # type: ignore[union-attr]
        if a in sub and b in sub:
            rev.add_edge(b, a, weight=w)
    back: dict[str, int] = nx.single_source_dijkstra_path_length(rev, s)
    succ = {q: [y for y in inst.successors[q] if y in sub] for q in sub}
    path = [s]
    # frame: state, time, time of last pi, time of first pi (None: not yet), largest closed pi-gap,
    # next successor index, observed letters so far, (word, offset) candidates (sequence model)
    first0 = 0 if pi in inst.label(s) else None
    cands0: frozenset[tuple[int, int]] = frozenset()
    k0 = 0
    if words is not None:
        cands0 = frozenset((t, r) for t, wd in enumerate(words) for r in range(max(len(wd), 1)))
        if inst.observed(s):
            cands0, k0 = _follow(words, cands0, 0, inst.observed(s)), 1
        if not cands0:
            return
    stack: list[list[Any]] = [[s, 0, 0, first0, 0, 0, k0, cands0]]
    steps = 0
    while stack:
        frame = stack[-1]
        x, w, last, first, gap, i, k, cands = frame
        if i >= len(succ[x]):
            stack.pop()
            path.pop()
            continue
        frame[5] = i + 1
        steps += 1
        if steps % 4096 == 0:
            budget.check_time()
        y = succ[x][i]
        w2 = w + inst.weight(x, y)
        if w2 > period:
            continue
        lim = limit_j()
        if y == s and w2 == period:
            wrap = period - last + first if first is not None else math.inf
            laps_ok = words is None or any((len(words[t]) == 0 and k == 0) or (len(words[t]) and k % len(words[t]) == 0)
                                           for t, _ in cands)
            if max(gap, wrap) <= lim and laps_ok:
                yield tuple(path)
            continue
        if w2 == period or w2 + back.get(y, math.inf) > period or (max_len is not None and len(path) >= max_len):
            continue
        if pi in inst.label(y):
            g2, f2, l2 = (max(gap, w2 - last) if first is not None else gap), (w2 if first is None else first), w2
        else:
            g2, f2, l2 = gap, first, last
        if g2 > lim or (w2 - l2 if f2 is not None else w2) > lim:
            continue
        k2, c2 = k, cands
        if words is not None and inst.observed(y):
            c2, k2 = _follow(words, cands, k, inst.observed(y)), k + 1
            if not c2:
                continue
        path.append(y)
        stack.append([y, w2, l2, f2, g2, 0, k2, c2])
    search.bump("rho_dfs_steps", steps)


def _min_pi_gap(inst: Instance) -> float:
    """A lower bound on any ``J_r(π)``: the cheapest walk from a π-state to a π-state (one step at least)."""
    pi = inst.optimize
    g = inst.graph()
    best = math.inf
    for q in inst.states:
        if pi in inst.label(q):
            for t in inst.successors[q]:
                d = nx.single_source_dijkstra_path_length(g, t)
                best = min([best] + [inst.weight(q, t) + d[x] for x in d if pi in inst.label(x)])
    return best


def _accepting_entries(prod: Product, by_ts: dict[str, list[int]], walk: tuple[str, ...]) -> list[list[int]]:
    """For each position ``j`` of the loop, the product states at ``walk[j]`` from which looping is accepted.

    The loop is unrolled against the automaton (positions × Büchi states): an
    entry is good iff it reaches a cycle of that graph through an accepting state.
    """
    n = len(walk)
    g = nx.DiGraph()
    for j in range(n):
        nxt = walk[(j + 1) % n]
        for u in by_ts[walk[j]]:
            g.add_node((j, u))
            for v in prod.succ[u]:
                if prod.nodes[v][0] == nxt:
                    g.add_edge((j, u), ((j + 1) % n, v))
    good: set[tuple[int, int]] = set()
    for comp in nx.strongly_connected_components(g):
        cyclic = len(comp) > 1 or any(g.has_edge(x, x) for x in comp)
        if cyclic and any(u in prod.accepting for _, u in comp):
            good |= comp
    rev = g.reverse(copy=False)
    frontier = list(good)
    while frontier:
        for x in rev.successors(frontier.pop()):
            if x not in good:
                good.add(x)
                frontier.append(x)
    out: list[list[int]] = [[] for _ in range(n)]
    for j, u in sorted(good):
        out[j].append(u)
    return out


def match_rho(inst: Instance, index: dict[tuple[int, Target], list[Decoy]], budget: Budget, search: Search,
               max_len: int | None) -> None:
    prod = build_product(inst, inst.mission)
    search.stats["rho_product"] = prod.sizes()
    obs_of = {q: inst.observed(q) for q in inst.states}
    by_ts: dict[str, list[int]] = {q: [] for q in inst.states}
    for v, (q, _) in enumerate(prod.nodes):
        by_ts[q].append(v)
    live = {prod.ts_state(v) for v in prod.accepting_scc_nodes}
    order = list(inst.states)
    rank = {q: i for i, q in enumerate(order)}
    by_period: dict[int, list[Target]] = {}
    for per, target in index:
        by_period.setdefault(per, []).append(target)
    trackers = _Trackers(inst, prod)
    j_floor = _min_pi_gap(inst)
    current = {"per": 0}

    def limit_j() -> float:
        """Largest J_rho that can still improve the incumbent at the current period (J and P are integers)."""
        b = search.best
        if b is None:
            return math.inf
        return b.J_rho if current["per"] <= b.period else b.J_rho - 1

    for per in sorted(by_period):
        current["per"] = per
        if limit_j() < j_floor:
            search.log(f"periods >= {per} skipped: no run has a pi-gap below {j_floor}")
            break
        targets = by_period[per]
        if inst.observation == "set":
            union = frozenset().union(*targets)  # type: ignore[arg-type]
            allowed = {q for q in live if obs_of[q] <= union}
        else:
            letters = {x for t in targets for x in t.loop}  # type: ignore[attr-defined]
            allowed = {q for q in live if not obs_of[q] or obs_of[q] in letters}
        words = None if inst.observation == "set" else sorted({t.loop for t in targets}, key=repr)  # type: ignore[attr-defined]
        for walk in _closed_walks(inst, per, allowed, order, max_len, limit_j, budget, search, words):
            if primitive_root_length(walk) != len(walk) or not _is_min_rotation(walk, rank):
                continue
            if inst.optimize not in set().union(*(inst.label(q) for q in walk)):
                continue
            budget.tick()
            search.bump("rho_walks")
            j_rho = surveillance_cost(inst, walk, inst.optimize)
            if search.best is not None and (j_rho, per) > (search.best.J_rho, search.best.period):
                continue
            entries = _accepting_entries(prod, by_ts, walk)
            if not any(entries):
                continue
            search.bump("rho_walks_accepted")
            for target in sorted(targets, key=repr):
                tr, at, parent = trackers.get(target)
                loop_obs_all = [obs_of[q] for q in walk]
                if inst.observation == "set" and not frozenset().union(*loop_obs_all) <= target:  # type: ignore[operator]
                    continue
                best_entry = _cheapest_entry(tr, at, entries, loop_obs_all)
                if best_entry is None:
                    continue
                search.bump("candidates")
                _, j, key = best_entry
                path = path_to(parent, key)
                rho = Lasso([prod.ts_state(u) for u in path[:-1]], walk[j:] + walk[:j])
                _offer(inst, search, rho, index[(per, target)])


class _Trackers:
    """Per target (a set or a word the intruder must see): its tracker, and per product state the (cost, tracker
    state) pairs a cheapest prefix reaches, sorted by cost; built on first use."""

    def __init__(self, inst: Instance, prod: Any) -> None:
        self.inst, self.prod = inst, prod
        self.cache: dict[Target, tuple[Any, dict[int, list[tuple[int, Any]]], dict[tuple[int, Any], Any]]] = {}

    def get(self, target: Target) -> tuple[Any, dict[int, list[tuple[int, Any]]], dict[tuple[int, Any], Any]]:
        if target not in self.cache:
            tr = SetTracker(target) if self.inst.observation == "set" else WordTracker(target)  # type: ignore[arg-type]
            dist, parent = prefix_search(self.inst, self.prod, tr)
            at: dict[int, list[tuple[int, Any]]] = {}
            for (v, t), d in dist.items():
                at.setdefault(v, []).append((d, t))
            for lst in at.values():
                lst.sort(key=lambda dt: (dt[0], repr(dt[1])))
            self.cache[target] = (tr, at, parent)
        return self.cache[target]


def _cheapest_entry(tr: Any, at: dict[int, list[tuple[int, Any]]], entries: list[Any],
                    loop_obs: list[Any]) -> tuple[int, int, tuple[int, Any]] | None:
    """The cheapest prefix ending at an accepting entry ``u`` of rotation ``j`` of the loop whose tracker state the
    rotated loop closes: ``(cost, j, (u, tracker state))``, or None."""
    best: tuple[int, int, tuple[int, Any]] | None = None
    for j in range(len(loop_obs)):
        rot_obs = loop_obs[j + 1:] + loop_obs[:j + 1]
        for u in entries[j]:
            for d, t in at.get(u, []):
                if best is not None and d >= best[0]:
                    break
                if tr.closes(t, rot_obs):
                    best = (d, j, (u, t))
                    break
    return best


def _is_min_rotation(walk: tuple[str, ...], rank: dict[str, int]) -> bool:
    idx = tuple(rank[q] for q in walk)
    return min_rotation(idx) == idx


def _offer(inst: Instance, search: Search, rho: Lasso, decoys: list[Decoy]) -> None:
    """Turn a match into a plan; keep it if it beats the best and passes the checker."""
    for dec in decoys:
        plan = build_plan(inst, rho, dec.xi, dec.gamma)
        key = plan_key(inst, plan)
        if search.best_key is not None and key >= search.best_key:
            return
        cert = certify(inst, plan, opacity=True)
        if cert.ok:
            search.bump("certified")
            search.best, search.best_key = plan, key
            search.log(f"new best J_rho={plan.J_rho} P={plan.period} prefix={plan.prefix_cost} gamma={dec.gamma}")
            return
        search.bump("certificate_failures")
        search.log("dropped a candidate that failed certification: " + "; ".join(f.message for f in cert.failures))
