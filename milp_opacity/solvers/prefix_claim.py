"""Whether an optimal plan's prefix cost is proven minimal: the third level of the objective.

``optimal`` promises the lexicographic optimum ``(J_ρ, P, prefix cost)`` (docs/semantics.md).  The engines
prove ``J_ρ`` and ``P``; the prefix is proven here when it is 0, when the method searches prefixes in
objective order (``reference``), when the engine says so, or when it equals a cheap exact lower bound:

**Prefix lower bound.** The canonical prefix of ρ ends at the first state ``r_i`` of the periodic part; its
product path ends at ``(r_i, b_i)``, which (1) can reach an accepting loop component of ``T × B(φ ∧ GF π)``,
(2) projects to a TS state that some loop-component node projects to (the run's accepting product cycle goes
through ``r_i``), and (3) lies on a π-gap of weight ``≤ J_ρ``: ``d(π → r_i) + d(r_i → π) ≤ J_ρ``.  So the least
product distance from an initial node to a node with (1)-(3) is at most the prefix cost of every plan with that
``J_ρ`` — a valid lower bound; a plan whose prefix costs that much has the minimal prefix.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Iterable

from milp_opacity import limits
from milp_opacity.product.product import Product, build_product
from milp_opacity.solvers.result import Result, Status
from milp_opacity.ts.instance import Instance

GRACE = 0.2
"""Seconds the bound may take after a solve used its whole time limit (the product is usually cached)."""


def settle_prefix(instance: Instance, method: str, result: Result, deadline: limits.Deadline, scale: int = 1) -> None:
    """Set ``result.prefix_proven`` / ``prefix_bound`` for an optimality claim; a global claim whose prefix is
    not proven minimal becomes :attr:`Status.OPTIMAL_JP` (optimal in ``(J_ρ, P)`` over every run).

    ``instance`` may be the one the method solved, with weights divided by ``scale`` (its product is cached
    there); the result is in the original units (``scale`` times those)."""
    plan = result.plan
    if plan is None or not result.status.is_optimal or method == "unconstrained":
        return
    tie = result.stats.setdefault("tie_breaks", {})
    cost = int(plan.prefix_cost)
    if cost == 0 or method == "reference" or tie.get("prefix_cost") == "proven" or tie.get("prefix_proven") is True:
        result.prefix_proven, result.prefix_bound = True, cost
        tie["prefix_cost"] = "proven" if cost == 0 or method != "reference" else \
            "proven (prefixes searched in objective order, within the reference's bounds)"
        _scope(result)
        return
    left = deadline.left()
    grace = limits.Deadline.after(None if left is None else max(left, GRACE))
    try:
        with limits.active(grace):
            lb = prefix_lower_bound(instance, int(plan.J_rho) // scale, result.stats.get("prefix_observations"))
            lb = None if lb is None else lb * scale
    except limits.TimeLimitReached:
        lb = None
    engine_lb = tie.get("prefix_lower_bound")  # the engine's own valid bound (engines/stations/prefix_bound.py), in units of scale
    if isinstance(engine_lb, int) and not isinstance(engine_lb, bool):
        lb = engine_lb * scale if lb is None else max(lb, engine_lb * scale)
    result.prefix_bound = None if lb is None else min(lb, cost)
    result.prefix_proven = lb is not None and lb >= cost
    if result.prefix_proven:
        tie["prefix_cost"] = f"proven (equals the prefix lower bound {cost}: docs/semantics.md)"
    else:
        tie.setdefault("prefix_cost", "not proven minimal")
        tie["prefix_lower_bound"] = result.prefix_bound
        tie["prefix_margin"] = None if lb is None else cost - lb
    _scope(result)


def _scope(result: Result) -> None:
    if result.status.is_global:
        result.status = Status.OPTIMAL if result.prefix_proven else Status.OPTIMAL_JP


def prefix_lower_bound(instance: Instance, j_rho: int, observations: list[list[str]] | None = None) -> int | None:
    """The least prefix cost any run with ``J_ρ(π) ≤ j_rho`` satisfying ``φ ∧ GF π`` can have (module
    docstring), or None when no product node qualifies (then no such run exists).

    ``observations`` (set model): the observations ``E`` such a run can show (a superset, e.g. the station
    engine's candidates at the plan's level and period).  Then the prefix shows only what ``E`` holds, and
    what it does not show, a loop through its last state must: ``E \\ S ⊆`` what the states on π-gaps
    ``≤ j_rho`` of that state's loop components show — the bound is the least over ``E``."""
    prod = build_product(instance, instance.mission)
    deadline = limits.current()
    pis = [q for q in instance.states if instance.optimize in instance.label(q)]
    to_q = _ts_distances(instance, pis, forward=True)
    from_q = _ts_distances(instance, pis, forward=False)
    on_gap = {prod.ts_state(v) for v in prod.loop_components
              if to_q.get(prod.ts_state(v), math.inf) + from_q.get(prod.ts_state(v), math.inf) <= j_rho}
    deadline.check("prefix lower bound")
    live = _coreachable(prod, prod.loop_components)
    targets = {v for v in live if prod.ts_state(v) in on_gap}
    deadline.check("prefix lower bound")
    names = sorted(instance.observable)  # type: ignore[arg-type]
    if observations is None or len(names) > MAX_OBSERVABLES:
        return _product_distance(prod, targets, deadline)
    bits = {q: sum(1 << names.index(a) for a in instance.observed(q)) for q in instance.states}
    loop_shows = _loop_shows(prod, on_gap, bits)
    best = [d for e in observations
            if (d := _shown_distance(prod, targets, bits, loop_shows, sum(1 << names.index(a) for a in e),
                                     deadline)) is not None]
    return min(best, default=None)


MAX_OBSERVABLES = 12
"""Above this many observable propositions the prefix bound ignores observations (its states would be too many)."""


def _loop_shows(prod: Product, on_gap: set[str], bits: dict[str, int]) -> dict[str, int]:
    """Per TS state: what the states on short π-gaps of the loop components through it can show."""
    comp_shows: dict[int, int] = {}
    for v, c in prod.loop_components.items():
        if prod.ts_state(v) in on_gap:
            comp_shows[c] = comp_shows.get(c, 0) | bits[prod.ts_state(v)]
    out: dict[str, int] = {}
    for v, c in prod.loop_components.items():
        q = prod.ts_state(v)
        out[q] = out.get(q, 0) | comp_shows.get(c, 0)
    return out


def _shown_distance(prod: Product, targets: set[int], bits: dict[str, int], loop_shows: dict[str, int], e: int,
                    deadline: limits.Deadline) -> int | None:
    """Dijkstra over (product node, what the prefix showed so far ⊆ ``e``) to a target whose loop can show the rest."""
    done: set[tuple[int, int]] = set()
    heap = [(0, v, bits[prod.ts_state(v)]) for v in prod.initial if bits[prod.ts_state(v)] & ~e == 0]
    heapq.heapify(heap)
    while heap:
        d, v, shown = heapq.heappop(heap)
        if (v, shown) in done:
            continue
        q = prod.ts_state(v)
        if v in targets and e & ~shown & ~loop_shows.get(q, 0) == 0:
            return d
        done.add((v, shown))
        if len(done) % 4096 == 0:
            deadline.check("prefix lower bound")
        for u in prod.succ[v]:
            nxt = shown | bits[prod.ts_state(u)]
            if nxt & ~e == 0 and (u, nxt) not in done:
                heapq.heappush(heap, (d + prod.weight(v, u), u, nxt))
    return None


def _ts_distances(instance: Instance, sources: Iterable[str], forward: bool) -> dict[str, float]:
    """Least weight of a TS walk from a source to each state (``forward``) or from each state to a source."""
    adj: dict[str, list[tuple[str, int]]] = {q: [] for q in instance.states}
    for (s, t), w in instance.edges.items():  # type: ignore[union-attr]
        if forward:
            adj[s].append((t, w))
        else:
            adj[t].append((s, w))
    dist: dict[str, float] = {}
    heap = [(0, q) for q in sources]
    while heap:
        d, q = heapq.heappop(heap)
        if q in dist:
            continue
        dist[q] = d
        for r, w in adj[q]:
            if r not in dist:
                heapq.heappush(heap, (d + w, r))
    return dist


def _coreachable(prod: Product, goal: Iterable[int]) -> set[int]:
    """Product nodes from which some node of ``goal`` can be reached."""
    seen = set(goal)
    queue = deque(seen)
    while queue:
        v = queue.popleft()
        for u in prod.pred[v]:
            if u not in seen:
                seen.add(u)
                queue.append(u)
    return seen


def _product_distance(prod: Product, targets: set[int], deadline: limits.Deadline) -> int | None:
    """Least weight of a product path from an initial node to a node of ``targets`` (Dijkstra)."""
    if not targets:
        return None
    done: set[int] = set()
    heap = [(0, v) for v in prod.initial]
    while heap:
        d, v = heapq.heappop(heap)
        if v in done:
            continue
        if v in targets:
            return d
        done.add(v)
        if len(done) % 4096 == 0:
            deadline.check("prefix lower bound")
        for u in prod.succ[v]:
            if u not in done:
                heapq.heappush(heap, (d + prod.weight(v, u), u))
    return None
