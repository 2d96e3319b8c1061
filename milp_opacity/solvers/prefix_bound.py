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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import networkx as nx

from milp_opacity.certify.checker import certify
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.plan import Plan
from milp_opacity.runs.semantics import observed_set
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.ts.instance import Instance

if TYPE_CHECKING:
    from milp_opacity.solvers.stations import _Run

MAX_REPREFIX = 40
"""Rotations of the incumbent's loop tried as cheaper plans (each costs one certificate)."""


@dataclass
class ObservationBound:
    """The distances of one observation ``E`` (module docstring)."""

    allowed: frozenset[str]
    dist: dict[str, float]
    parent: dict[str, str]
    viable: dict[str, int]  # x -> t_max(x): the heaviest walk from x to the next π-position
    bound: float = math.inf


@dataclass
class PrefixBound:
    """What :func:`prefix_pass` proved: ``lower_bound`` on every run's prefix cost at the level."""

    lower_bound: float
    observations: int
    entry_bounds: int  # observations whose station-MILP entry cost entered the bound
    improved_from: int | None = None
    notes: list[str] = field(default_factory=list)

    def tie_breaks(self, prefix_cost: int) -> dict[str, Any]:
        proven = prefix_cost == 0 or (not math.isinf(self.lower_bound) and prefix_cost <= self.lower_bound)
        lb = 0 if math.isinf(self.lower_bound) else int(self.lower_bound)
        return {"prefix_proven": bool(proven), "prefix_lower_bound": prefix_cost if proven else lb,
                "prefix_margin": 0 if proven else prefix_cost - lb,
                "prefix_bound_how": {"observations": self.observations, "entry_costs_used": self.entry_bounds,
                                     "improved_from": self.improved_from}}


def _dijkstra(inst: Instance, sources: list[str], allowed: set[str], reverse: bool = False
              ) -> tuple[dict[str, float], dict[str, str]]:
    """Least walk weights from ``sources`` inside ``allowed`` (to them, if ``reverse``), with parents."""
    adj: dict[str, list[tuple[str, int]]] = {}
    for (s, t), w in inst.edges.items():  # type: ignore[union-attr]
        if s in allowed and t in allowed:
            a, b = (t, s) if reverse else (s, t)
            adj.setdefault(a, []).append((b, int(w)))
    dist: dict[str, float] = {s: 0 for s in sources if s in allowed}
    parent: dict[str, str] = {}
    heap = [(0, s) for s in dist]
    heapq.heapify(heap)
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        for v, w in adj.get(u, ()):
            if d + w < dist.get(v, math.inf):
                dist[v], parent[v] = d + w, u
                heapq.heappush(heap, (d + w, v))
    return dist, parent


def observation_bound(inst: Instance, shown: frozenset[str], lam: int, entry: int | None,
                      hidden: frozenset[str] = frozenset()) -> ObservationBound:
    """The bound for runs with observation ``shown`` (module docstring); ``entry``: the proven ``E*`` or None.
    ``hidden``: observables the prefix may show freely (the loop-counted semantics)."""
    in_loop = {q for q in inst.states if inst.observed(q) <= shown}
    in_prefix = in_loop | {q for q in inst.states if inst.observed(q) - hidden <= shown} if hidden else in_loop
    dist, parent = _dijkstra(inst, [inst.initial], in_prefix)
    pis = [q for q in in_loop if inst.optimize in inst.label(q)]
    d_in, _ = _dijkstra(inst, pis, in_loop)
    d_out, _ = _dijkstra(inst, pis, in_loop, reverse=True)
    sub = inst.graph().subgraph(in_loop)
    pi_set = set(pis)
    comps = [c for c in nx.strongly_connected_components(sub)
             if c & pi_set and (len(c) > 1 or any(sub.has_edge(q, q) for q in c))]
    viable: dict[str, int] = {}
    for comp in comps:
        for x in comp:
            if x in dist and d_in.get(x, math.inf) + d_out.get(x, math.inf) <= lam:
                viable[x] = 0 if x in pi_set else int(lam - d_in[x])
    ob = ObservationBound(frozenset(in_prefix), dist, parent, viable)
    ob.bound = min((max(dist[x], 0 if entry is None else entry - t) for x, t in viable.items()), default=math.inf)
    return ob


def _walk_to(ob: ObservationBound, x: str, q0: str) -> list[str]:
    path = [x]
    while path[-1] != q0:
        path.append(ob.parent[path[-1]])
    return path[::-1]


def reprefix(inst: Instance, plan: Plan, ob: ObservationBound) -> Plan | None:
    """The incumbent's loop entered at one of its own states by the cheapest walk there, if that certifies with
    the same decoy and is cheaper (the rotations tried cheapest first, at most :data:`MAX_REPREFIX`)."""
    loop = list(plan.rho.loop)
    order = sorted((ob.dist[x], i) for i, x in enumerate(loop) if x in ob.dist and ob.dist[x] < plan.prefix_cost)
    for _, i in order[:MAX_REPREFIX]:
        walk = _walk_to(ob, loop[i], inst.initial)
        lasso = Lasso(walk[:-1], loop[i:] + loop[:i])
        cand = build_plan(inst, lasso, plan.xi, plan.gamma)
        if cand.prefix_cost < plan.prefix_cost and certify(inst, cand).ok:
            return cand
    return None


def prefix_pass(run: _Run, observations: list[int]) -> PrefixBound | None:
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
