"""The third tie-break (prefix cost) of the station engine: a valid lower bound, and a cheaper plan when one is near.

At the proven level ``(J, P)`` every opaque run ``ρ`` has some observation ``E`` with a decoy of period ``P``
(so ``P ∈ D⁺(E)``, docs/stations.md Lemma 2).  Let ``x`` be the first state of ``ρ``'s periodic part (its
canonical prefix ends there) and ``c`` the canonical prefix cost.  Then, in the TS restricted to the states that
show nothing outside ``E`` (``A_E``; the ``set`` model counts the prefix too):

* ``c ≥ d(x)``, the least weight of a walk ``q0 → x`` in ``A_E``;
* ``x`` lies on a closed walk of ``A_E`` through a π-state, in a segment of weight ``≤ J``: ``x`` shares a strongly
  connected component with a π-state and ``dπin(x) + dπout(x) ≤ J`` (least weights from / to a π-state);
* if the station MILP proved ``E*`` the least cost of a prefix entering a loop of the level with observation ``E``
  at a π-station (every model of that call solved), then ``c + t ≥ E*`` where ``t`` is the weight from ``x`` to the
  loop's next π-position (the same run, written to enter there): ``t = 0`` if ``x`` is a π-state, else
  ``t ≤ J − dπin(x)``.

So ``LB = min_E min_x max(d(x), E* − t_max(x))`` over the states ``x`` passing both tests is a lower bound on the
prefix cost of every run of the level; a plan whose prefix cost equals it is proven minimal (``prefix_proven``).
The same Dijkstra offers cheaper plans: the incumbent's loop rotated to start at one of its states ``x`` with the
cheapest walk to ``x`` as prefix (kept only if it certifies, with the same decoy).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse.csgraph import breadth_first_order

from milp_opacity.certify.checker import certify
from milp_opacity.engines.stations.run import PrefixBound, StationRun
from milp_opacity.product.product import Product, accepting_cycle_components, build_product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.plan import Plan
from milp_opacity.runs.semantics import observed_set
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.ts.instance import Instance

MAX_REPREFIX = 40
"""Rotations of the incumbent's loop tried as cheaper plans (each costs one certificate)."""


@dataclass
class ObservationBound:
    """The distances of one observation ``E`` (module docstring), on the product ``T × B(φ ∧ GF π)``."""

    prod: Product
    dist: dict[int, float]  # product node -> least prefix weight (walks inside A_E)
    parent: dict[int, int]
    viable: dict[int, int]  # product node (x, b) -> t_max(x): the heaviest walk from x to the next π-position
    bound: float = math.inf


def _dijkstra(succ: Callable[[Any], Iterable[tuple[Any, int]]], sources: Iterable[Any]
              ) -> tuple[dict[Any, float], dict[Any, Any]]:
    """Least walk weights from ``sources`` along ``succ`` (node -> (next, weight)), with parents."""
    dist: dict[Any, float] = dict.fromkeys(sources, 0)
    parent: dict[Any, Any] = {}
    heap = [(0, i, s) for i, s in enumerate(dist)]
    heapq.heapify(heap)
    tick = len(heap)
    while heap:
        d, _, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v, w in succ(u):
            if d + w < dist.get(v, math.inf):
                dist[v], parent[v] = d + w, u
                tick += 1
                heapq.heappush(heap, (d + w, tick, v))
    return dist, parent


def _ts_distances(inst: Instance, allowed: set[str], pis: list[str]) -> tuple[dict[str, float], dict[str, float]]:
    """Least weights from a π-state to each state and from each state to a π-state, inside ``allowed``."""
    fwd: dict[str, list[tuple[str, int]]] = {}
    bwd: dict[str, list[tuple[str, int]]] = {}
    for (s, t), w in inst.edges.items():  # type: ignore[union-attr]
        if s in allowed and t in allowed:
            fwd.setdefault(s, []).append((t, int(w)))
            bwd.setdefault(t, []).append((s, int(w)))
    d_in, _ = _dijkstra(lambda u: fwd.get(u, ()), pis)
    d_out, _ = _dijkstra(lambda u: bwd.get(u, ()), pis)
    return d_in, d_out


def _recurrent(prod: Product, keep: np.ndarray) -> tuple[np.ndarray, set[str]]:
    """Product nodes inside ``keep`` from which an accepting cycle inside ``keep`` is reachable (inside it), and
    the TS states of the nodes on such cycles' components (a state the run visits forever is one of them)."""
    idx = np.flatnonzero(keep)
    adj = prod.adjacency[idx][:, idx]
    accepting = np.zeros(len(idx), dtype=bool)
    pos = {v: i for i, v in enumerate(idx.tolist())}
    accepting[[pos[v] for v in prod.accepting if v in pos]] = True
    good = np.flatnonzero(accepting_cycle_components(adj, accepting) >= 0)
    out = np.zeros(len(prod.nodes), dtype=bool)
    if len(good):
        back = adj.T.tocsr()
        seen = np.zeros(len(idx), dtype=bool)
        for g in good.tolist():
            if not seen[g]:
                seen[breadth_first_order(back, g, directed=True, return_predecessors=False)] = True
        out[idx[seen]] = True
    return out, {prod.nodes[v][0] for v in idx[good].tolist()}


def observation_bound(inst: Instance, shown: frozenset[str], lam: int, entry: int | None,
                      hidden: frozenset[str] = frozenset()) -> ObservationBound:
    """The bound for runs with observation ``shown`` (module docstring); ``entry``: the proven ``E*`` or None.
    ``hidden``: observables the prefix may show freely (the loop-counted semantics)."""
    prod = build_product(inst, inst.mission)
    in_loop = {q for q in inst.states if inst.observed(q) <= shown}
    in_prefix = in_loop | {q for q in inst.states if inst.observed(q) - hidden <= shown} if hidden else in_loop
    pis = [q for q in in_loop if inst.optimize in inst.label(q)]
    d_in, d_out = _ts_distances(inst, in_loop, pis)
    keep = np.fromiter((q in in_loop for q, _ in prod.nodes), dtype=bool, count=len(prod.nodes))
    recurrent, loop_states = _recurrent(prod, keep)
    dist, parent = _dijkstra(
        lambda u: ((v, prod.weight(u, v)) for v in prod.succ[u] if prod.nodes[v][0] in in_prefix),
        [v for v in prod.initial if prod.nodes[v][0] in in_prefix])
    viable: dict[int, int] = {}
    for v in dist:
        x = prod.nodes[v][0]
        if recurrent[v] and x in loop_states and d_in.get(x, math.inf) + d_out.get(x, math.inf) <= lam:
            viable[v] = 0 if inst.optimize in inst.label(x) else int(lam - d_in[x])
    ob = ObservationBound(prod, dist, parent, viable)
    ob.bound = min((max(dist[v], 0 if entry is None else entry - t) for v, t in viable.items()), default=math.inf)
    return ob


def _walk_to(ob: ObservationBound, v: int) -> list[str]:
    path = [v]
    while path[-1] in ob.parent:
        path.append(ob.parent[path[-1]])
    return [ob.prod.nodes[u][0] for u in reversed(path)]


def reprefix(inst: Instance, plan: Plan, ob: ObservationBound) -> Plan | None:
    """The incumbent's loop entered at one of its own states by a cheapest product walk there, if that certifies
    with the same decoy and is cheaper (tried cheapest first, at most :data:`MAX_REPREFIX`)."""
    loop = list(plan.rho.loop)
    at: dict[str, list[int]] = {}
    for i, x in enumerate(loop):
        at.setdefault(x, []).append(i)
    order = sorted((d, v) for v, d in ob.dist.items() if d < plan.prefix_cost and ob.prod.nodes[v][0] in at
                   and v in ob.viable)
    tried = 0
    for _, v in order:
        walk = _walk_to(ob, v)
        for i in at[walk[-1]]:
            tried += 1
            if tried > MAX_REPREFIX:
                return None
            cand = build_plan(inst, Lasso(walk[:-1], loop[i:] + loop[:i]), plan.xi, plan.gamma)
            if cand.prefix_cost < plan.prefix_cost and certify(inst, cand).ok:
                return cand
    return None


def prefix_pass(run: StationRun, observations: list[int]) -> PrefixBound | None:
    """The lower bound at the incumbent's level and, first, a cheaper plan by re-entering its loop earlier."""
    inc = run.incumbent
    if inc is None or inc.xi is None:
        return None
    lam, p = int(inc.J_rho), int(inc.period)
    rec = run.milp_levels.get((lam, p))
    own = run.bits(observed_set(run.instance, inc.rho, loop_only=run.prefix_hidden))
    before = inc.prefix_cost
    obs_bounds: dict[int, ObservationBound] = {}
    used = 0
    for e in observations:
        if p not in run.oracle.upper_set(e):
            continue  # no decoy of period P shows E: no run of the level does
        entry = None if rec is None or run.prefix_hidden else rec.by_observation.get(e)
        if entry is not None and math.isinf(entry):
            continue  # every model of this E solved and none had a loop: no run of the level shows E
        used += entry is not None
        obs_bounds[e] = observation_bound(run.instance, run.oracle.names_of(e), lam, entry, run.prefix_hidden)
        if run.out_of_time():
            return None
    if own in obs_bounds and inc.prefix_cost > obs_bounds[own].bound and not run.prefix_hidden:
        cand = reprefix(run.instance, inc, obs_bounds[own])
        if cand is not None:
            run.offer(cand, "the loop entered earlier (prefix tie-break)")
    lb = min((ob.bound for ob in obs_bounds.values()), default=math.inf)
    improved = before if run.incumbent is not None and run.incumbent.prefix_cost < before else None
    return PrefixBound(lb, len(obs_bounds), used, improved)
