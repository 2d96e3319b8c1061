"""Exact surveillance-optimal run for ``φ ∧ GF π`` without opacity (Smith, Tumova, Belta, Rus, IJRR 2011 style).

Works on the product ``P = T × B(φ ∧ GF π)``.  A product node is a *π-node* if
its TS label contains ``π``.  Every accepting closed walk of ``P`` visits a
π-node (it projects to a word satisfying ``GF π``), so it splits into
π-to-π segments whose intermediate nodes are not π-nodes; its cost ``J`` is
the longest segment.  Hence, with

* ``d(u, v)``: shortest u→v path (≥ 1 edge) through non-π nodes, and
* ``a(u, v)``: the same, but passing an accepting node (endpoints included),

``J* = min λ`` such that the graph ``H_λ`` on π-nodes with the arcs
``d(u, v) ≤ λ`` has a cycle through an arc with ``a(u, v) ≤ λ``: replacing
each segment of an optimal walk by a shortest one of the same kind never
lengthens a gap, and every such cycle of ``H_λ`` expands into an accepting
closed walk with gaps ``≤ λ``.  Every product node is reachable (the product
is built reachable), so a prefix always exists.  Polynomial, no bound: the
claim is global.

Ties at ``J*``: the lightest product cycles (total weight) through an
accepting arc are built; for each TS loop among them the cheapest accepted
prefix (over every rotation) is found exactly; among these runs the smallest
TS period, then the smallest prefix cost wins.  This is a
sensible tie-break, not a proven minimum of the period over all runs with
``J = J*`` (only ``J*`` itself is claimed optimal).
"""

from __future__ import annotations

import heapq
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import networkx as nx
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from milp_opacity import limits
from milp_opacity.buchi.translate import Buchi
from milp_opacity.product.product import Product, accepting_cycle_components, build_product
from milp_opacity.runs.lasso import Lasso, canonical, least_rotation, primitive_root_length
from milp_opacity.runs.semantics import period
from milp_opacity.solvers.options import VERBOSE, declare_options
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance

_log = logging.getLogger("milp_opacity.unconstrained")

METHOD = "unconstrained"


@dataclass
class _Segments:
    """Shortest π-to-π segments from one π-node ``u``: lengths and the paths that realize them."""

    d: dict[int, int]  # v -> d(u, v)
    a: dict[int, int]  # v -> a(u, v)
    parent: dict[tuple[int, bool], tuple[int, bool] | None]
    dist: dict[tuple[int, bool], int]

    def path(self, v: int, accepting: bool) -> list[int]:
        """Nodes of the realizing path ``u … v`` without ``u`` (so segments concatenate)."""
        want = self.a[v] if accepting else self.d[v]
        state = next(s for s in ((v, True), (v, False)) if (not accepting or s[1]) and self.dist.get(s) == want)
        out: list[int] = []
        cur: tuple[int, bool] | None = state
        while cur is not None:
            out.append(cur[0])
            cur = self.parent[cur]
        out.reverse()
        return out


def _segments(prod: Product, u: int, is_pi: list[bool], wsucc: list[list[tuple[int, int]]]) -> _Segments:
    """Dijkstra from ``u`` on (node, passed-accepting) states; π-nodes other than the start are not expanded."""
    acc = prod.accepting
    start_flag = u in acc
    dist: dict[tuple[int, bool], int] = {}
    parent: dict[tuple[int, bool], tuple[int, bool] | None] = {}
    heap: list[tuple[int, int, bool, int, bool]] = []  # (dist, node, flag, parent node, parent flag); -1 = from u
    for v, w in wsucc[u]:
        heapq.heappush(heap, (w, v, start_flag or v in acc, -1, start_flag))
    d: dict[int, int] = {}
    a: dict[int, int] = {}
    while heap:
        dv, v, flag, pu, pf = heapq.heappop(heap)
        if (v, flag) in dist:
            continue
        dist[(v, flag)] = dv
        parent[(v, flag)] = None if pu == -1 else (pu, pf)
        if is_pi[v]:
            d.setdefault(v, dv)
            if flag:
                a.setdefault(v, dv)
            continue
        for x, w in wsucc[v]:
            fx = flag or x in acc
            if (x, fx) not in dist:
                heapq.heappush(heap, (dv + w, x, fx, v, flag))
    return _Segments(d, a, parent, dist)


def _dijkstra(sources: list[int], arcs: Callable[[int], Iterable[tuple[int, int]]]) -> tuple[dict[int, int], dict[int, int]]:
    """Multi-source Dijkstra over ``arcs(v) -> (x, weight)``; returns distances and parents (-1 at a source)."""
    dist: dict[int, int] = {}
    par: dict[int, int] = {}
    heap = [(0, v, -1) for v in sources]
    heapq.heapify(heap)
    while heap:
        dv, v, p = heapq.heappop(heap)
        if v in dist:
            continue
        dist[v] = dv
        par[v] = p
        for x, w in arcs(v):
            if x not in dist:
                heapq.heappush(heap, (dv + w, x, v))
    return dist, par


def _shortest_in_h(segs: dict[int, _Segments], lam: int, src: int) -> tuple[dict[int, int], dict[int, int]]:
    """Dijkstra in ``H_λ`` (arcs with d ≤ λ, weight d) from ``src``; returns distances and parents."""
    return _dijkstra([src], lambda v: ((x, w) for x, w in segs[v].d.items() if w <= lam))


def _feasible(segs: dict[int, _Segments], lam: int) -> bool:
    """Does ``H_λ`` have a cycle through an accepting arc?  (The arc's ends lie in one SCC, since d ≤ a ≤ λ.)"""
    h = nx.DiGraph()
    h.add_nodes_from(segs)
    h.add_edges_from((u, v) for u, s in segs.items() for v, w in s.d.items() if w <= lam)
    comp = {v: i for i, c in enumerate(nx.strongly_connected_components(h)) for v in c}
    return any(w <= lam and comp[u] == comp[v] for u, s in segs.items() for v, w in s.a.items())


def _prefix_distances(prod: Product) -> tuple[dict[int, int], dict[int, int]]:
    """Multi-source Dijkstra from the initial product nodes (prefix cost to reach each node)."""
    return _dijkstra(list(prod.initial), lambda v: ((x, prod.weight(v, x)) for x in prod.succ[v]))


def _cheapest_run_with_loop(prod: Product, pre_dist: dict[int, int], pre_par: dict[int, int],
                            z: list[str]) -> tuple[int, Lasso] | None:
    """The run ``p · (rotation of z)^ω`` satisfying the product's formula with the least prefix cost.

    ``(b, j)`` is *good* if ``B`` in state ``b`` (having read ``L(z_j)``) accepts ``(z_{j+1} … z_j)^ω``: it
    reaches an accepting cycle of the finite graph B × phases.  A run with loop ``z`` entered at phase ``j``
    is accepted iff its product path reaches a node ``(z_j, b)`` with ``(b, j)`` good, so the cheapest such
    product path gives the least prefix cost over all representations, the canonical one included.
    """
    aut = prod.automaton
    good = [(int(x) % aut.num_states, int(x) // aut.num_states) for x in _good_phases(aut, prod.instance, z)]
    targets = [(pre_dist[prod.index[(z[j], b)]], j, prod.index[(z[j], b)]) for b, j in good
               if (z[j], b) in prod.index and prod.index[(z[j], b)] in pre_dist]
    if not targets:
        return None
    cost, j, node = min(targets)
    lasso = canonical(Lasso([prod.ts_state(x) for x in _walk_to(pre_par, node)], z[j:] + z[:j]))
    return cost, lasso


def _good_phases(aut: Buchi, instance: Instance, z: list[str]) -> np.ndarray:
    """The good nodes ``j·|B| + b`` of B × phases: those that reach a non-trivial strongly connected component
    with an accepting state (sparse graph search: the loop of a map's optimum has 100,000 phases)."""
    nb, m = aut.num_states, len(z)
    src: list[int] = []
    dst: list[int] = []
    for j in range(m):
        nxt = (j + 1) % m
        label = instance.label(z[nxt])
        for b in range(nb):
            for b2 in aut.successors(b, label):
                src.append(j * nb + b)
                dst.append(nxt * nb + b2)
    n = nb * m
    a, b_ = np.array(src, dtype=np.int64), np.array(dst, dtype=np.int64)
    g = sp.csr_matrix((np.ones(a.size, dtype=np.int8), (a, b_)), shape=(n, n))
    acc = np.zeros(n, dtype=bool)
    acc[[j * nb + b for j in range(m) for b in aut.accepting]] = True
    seeds = np.flatnonzero(accepting_cycle_components(g, acc) >= 0)
    if not seeds.size:
        return seeds
    # everything that reaches a seed is good: one backward search from a virtual root pointing at the seeds
    back = sp.csr_matrix((np.ones(a.size + seeds.size, dtype=np.int8),
                          (np.concatenate([b_, np.full(seeds.size, n)]), np.concatenate([a, seeds]))),
                         shape=(n + 1, n + 1))
    order = breadth_first_order(back, n, directed=True, return_predecessors=False)
    return np.sort(order[order < n])


def _walk_to(par: dict[int, int], v: int) -> list[int]:
    """The product nodes of the shortest prefix before ``v`` (``v`` excluded)."""
    out: list[int] = []
    x = par[v]
    while x != -1:
        out.append(x)
        x = par[x]
    out.reverse()
    return out


@declare_options(verbose=VERBOSE)
def solve_unconstrained(instance: Instance, *, verbose: bool = False) -> Result:
    """The global optimum ``J*`` of ``φ ∧ GF π`` (no opacity) and a run that attains it."""
    t0 = time.perf_counter()
    prod = build_product(instance, instance.mission)
    t_build = time.perf_counter() - t0
    pi = instance.optimize
    is_pi = [pi in prod.label(v) for v in range(prod.num_states)]
    pi_nodes = [v for v in range(prod.num_states) if is_pi[v]]
    wsucc = [[(v, prod.weight(u, v)) for v in prod.succ[u]] for u in range(prod.num_states)]
    segs = {}
    for u in pi_nodes:  # one search per pi node: on a large product this is the long part
        limits.current().check("unconstrained planner")
        segs[u] = _segments(prod, u, is_pi, wsucc)
    stats = {"product_states": prod.num_states, "product_edges": prod.num_edges, "pi_nodes": len(pi_nodes),
             "h_arcs": sum(len(s.d) for s in segs.values())}

    def done(status: Status, plan: Plan | None = None, message: str = "", j: float | None = None) -> Result:
        elapsed = time.perf_counter() - t0
        return Result(method=METHOD, status=status, termination=Termination.COMPLETED, plan=plan, objective=j,
                      bound=j, J_star=j, bounds={}, wall_time=elapsed, build_time=t_build,
                      solve_time=elapsed - t_build, stats=stats, message=message)

    candidates = sorted({w for s in segs.values() for w in s.d.values()} | {w for s in segs.values() for w in s.a.values()})
    if not candidates or not _feasible(segs, candidates[-1]):
        return done(Status.INFEASIBLE, message=f"no run satisfies {instance.mission}: the product with "
                    f"B(φ ∧ GF π) has no accepting cycle through a {pi!r}-state reachable from the initial state")
    lo, hi = 0, len(candidates) - 1  # binary search for the smallest feasible threshold
    while lo < hi:
        mid = (lo + hi) // 2
        if _feasible(segs, candidates[mid]):
            hi = mid
        else:
            lo = mid + 1
    lam = candidates[lo]

    w_min, rho = _lightest_accepting_cycle_run(instance, prod, segs, pi_nodes, lam)
    plan = build_plan(instance, rho)
    if plan.J_rho != lam:  # pragma: no cover - would be a bug in the construction above
        raise AssertionError(f"unconstrained: built run has J = {plan.J_rho}, expected {lam}")
    stats["product_cycle_weight"] = w_min
    _log.log(logging.INFO if verbose else logging.DEBUG, "J* = %s; rho = %s; product %s", lam, plan.rho, prod.sizes())
    return done(Status.OPTIMAL, plan, j=lam)


def _lightest_accepting_cycle_run(instance: Instance, prod: Product, segs: dict[int, _Segments], pi_nodes: list[int],
                                  lam: int) -> tuple[int, Lasso]:
    """Among the lightest closed walks of ``H_λ`` through an accepting arc, the run with the smallest TS period,
    then the smallest prefix cost: ``(walk weight, run)``."""
    # The lightest closed walks of H_λ through an accepting arc (u, v): a(u, v) + dist_H(v, u), one Dijkstra
    # per arc head v.  For each of them (weight ties only): its TS loop z (primitive) and the cheapest run with
    # loop z; among those the smallest TS period, then the smallest run prefix cost wins.
    pre_dist, pre_par = _prefix_distances(prod)
    heads: dict[int, list[tuple[int, int]]] = {}
    for u in pi_nodes:
        for v, w in segs[u].a.items():
            if w <= lam:
                heads.setdefault(v, []).append((u, w))
    arcs: list[tuple[int, int, int]] = []  # (cycle weight, u, v)
    h_parents: dict[int, dict[int, int]] = {}
    for v, tails in sorted(heads.items()):
        hd, h_parents[v] = _shortest_in_h(segs, lam, v)
        arcs += [(w + hd[u], u, v) for u, w in tails if u in hd]
    w_min = min(a[0] for a in arcs)
    best: tuple[tuple[int, int, tuple[str, ...], tuple[str, ...]], Lasso] | None = None
    seen_loops: set[tuple[str, ...]] = set()
    for weight, u, v in sorted(arcs):
        if weight > w_min:
            break
        hpar = h_parents[v]
        hpath = [u]
        while hpath[-1] != v:
            hpath.append(hpar[hpath[-1]])
        hpath.reverse()  # v … u in H
        cycle = segs[u].path(v, accepting=True)  # u→v without u: n1 … v
        for x, y in zip(hpath, hpath[1:]):
            cycle += segs[x].path(y, accepting=False)
        # cycle = n1 … v … u, closed by the edge u → n1; its TS projection is z^m
        ts = [prod.ts_state(x) for x in cycle]
        z = ts[: primitive_root_length(ts)]
        k = least_rotation(z)
        z = z[k:] + z[:k]  # one representative per rotation class
        if tuple(z) in seen_loops:
            continue
        seen_loops.add(tuple(z))
        found = _cheapest_run_with_loop(prod, pre_dist, pre_par, z)
        assert found is not None, "the product cycle itself gives a run with this loop"
        cost, lasso = found
        key = (period(instance, lasso), cost, lasso.prefix, lasso.loop)
        if best is None or key < best[0]:
            best = (key, lasso)
    assert best is not None
    return w_min, best[1]
