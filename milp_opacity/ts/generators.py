"""Seeded random instances for tests and benchmarks.

Deterministic given the seed (one :class:`random.Random` per call, no global
state), always valid (the :class:`Instance` constructor is the judge), and
small enough by default for the exhaustive reference solver.

Conventions shared by every generator:

* the proposition pool is ``a, b, c, …`` (``n_aps`` of them), all declared even
  if no state carries them, so missions may mention any of them;
* ``π`` is drawn from the pool and placed on at least one state;
* at least one proposition other than ``π`` is unobservable and is a decoy
  candidate, and one decoy is placed on at least one state; the remaining
  propositions are observable or not at random;
* the mission comes from :data:`MISSION_TEMPLATES` (see :func:`random_mission`);
* ``observation`` is ``"set"``, ``"sequence"`` or ``"random"`` (drawn per seed); the TS, labels and
  mission depend on the seed only, so one seed gives the same instance under both models.
"""

from __future__ import annotations

import random
import string
from collections.abc import Sequence

from milp_opacity.ts.instance import OBSERVATION_MODELS, Instance

MISSION_TEMPLATES: tuple[str, ...] = (
    "true",
    "GF {a}",
    "GF {a} & GF {b}",
    "GF {a} & G({b} -> F {c})",
    "G !{c} & GF {a}",
    "F {a}",
    "G({a} -> X !{a}) & GF {b}",
)
"""The fixed LTL family; ``{a}``, ``{b}``, ``{c}`` are filled with distinct propositions."""


def random_mission(rng: random.Random, aps: Sequence[str]) -> str:
    """One mission from :data:`MISSION_TEMPLATES` over ``aps`` (placeholders get distinct APs when possible)."""
    aps = list(aps)
    if not aps:
        return "true"
    template = rng.choice(MISSION_TEMPLATES)
    if len(aps) >= 3:
        a, b, c = rng.sample(aps, 3)
    else:
        a, b, c = (rng.choice(aps) for _ in range(3))
    return template.format(a=a, b=b, c=c)


def _ap_pool(n_aps: int) -> list[str]:
    if not 2 <= n_aps <= 26:
        raise ValueError(f"n_aps must be between 2 and 26 (π plus at least one decoy), got {n_aps}")
    return list(string.ascii_lowercase[:n_aps])


def _mission_setup(
    rng: random.Random, states: list[str], n_aps: int, p_unlabelled: float, p_two_labels: float,
) -> tuple[dict[str, list[str]], str, list[str], list[str], list[str]]:
    """Labels, π, observable set, decoys and the pool: shared by all generators."""
    pool = _ap_pool(n_aps)
    pi = rng.choice(pool)
    others = [p for p in pool if p != pi]
    decoy = rng.choice(others)
    observable = [p for p in others if p != decoy and rng.random() < 0.6]
    if rng.random() < 0.5:
        observable.append(pi)
    unobservable = [p for p in pool if p not in observable]
    decoys = [p for p in unobservable if p != pi]
    labels: dict[str, list[str]] = {}
    for q in states:
        r = rng.random()
        if r < p_unlabelled:
            labels[q] = []
        elif r < p_unlabelled + p_two_labels:
            labels[q] = sorted(rng.sample(pool, 2))
        else:
            labels[q] = [rng.choice(pool)]
    for ap in (pi, decoy):  # π and one decoy must occur somewhere
        if not any(ap in labels[q] for q in states):
            q = rng.choice(states)
            labels[q] = sorted(set(labels[q]) | {ap})
    return labels, pi, sorted(observable), decoys, pool


def _observation(seed: int, observation: str) -> str:
    """The model to use; ``"random"`` draws one per seed, from its own stream so the TS does not change."""
    if observation == "random":
        return random.Random(f"observation-{seed}").choice(OBSERVATION_MODELS)
    if observation not in OBSERVATION_MODELS:
        raise ValueError(f"observation must be one of {OBSERVATION_MODELS} or 'random', got {observation!r}")
    return observation


def random_instance(
    seed: int,
    n_states: int = 5,
    *,
    extra_edges: int | None = None,
    n_aps: int = 3,
    max_weight: int = 3,
    p_unlabelled: float = 0.35,
    p_two_labels: float = 0.1,
    observation: str = "set",
    formula: str | None = None,
) -> Instance:
    """A small strongly connected TS: a random Hamiltonian cycle plus ``extra_edges`` random edges.

    ``extra_edges`` defaults to ``n_states // 2 + 1``; weights are integers in
    ``1..max_weight``; ``formula`` defaults to a :func:`random_mission`.
    """
    if n_states < 1:
        raise ValueError(f"n_states must be at least 1, got {n_states}")
    rng = random.Random(seed)
    observation = _observation(seed, observation)
    states = [f"q{i}" for i in range(n_states)]
    order = states[:1] + rng.sample(states[1:], n_states - 1)
    edges: dict[tuple[str, str], int] = {}
    for i in range(n_states):
        edges[(order[i], order[(i + 1) % n_states])] = rng.randint(1, max_weight)
    missing = [(s, t) for s in states for t in states if s != t and (s, t) not in edges]
    n_extra = n_states // 2 + 1 if extra_edges is None else extra_edges
    for s, t in rng.sample(missing, min(n_extra, len(missing))):
        edges[(s, t)] = rng.randint(1, max_weight)
    labels, pi, observable, decoys, pool = _mission_setup(rng, states, n_aps, p_unlabelled, p_two_labels)
    mission = formula if formula is not None else random_mission(rng, pool)
    return Instance(
        states=labels, initial="q0", edges=[(s, t, w) for (s, t), w in sorted(edges.items())], formula=mission,
        optimize=pi, observable=observable, decoys=decoys, observation=observation,
        name=f"random_n{n_states}_s{seed}", propositions=pool,
    )


def grid_instance(
    rows: int,
    cols: int,
    seed: int,
    *,
    n_aps: int = 3,
    max_weight: int = 3,
    p_unlabelled: float = 0.6,
    p_two_labels: float = 0.05,
    symmetric: bool = True,
    observation: str = "set",
    formula: str | None = None,
) -> Instance:
    """A ``rows × cols`` 4-neighbour grid, edges in both directions, random labels and weights.

    States are ``r{i}c{j}``; the initial state is ``r0c0``.  With ``symmetric``
    both directions of a road share one weight.
    """
    if rows < 1 or cols < 1 or rows * cols < 2:
        raise ValueError(f"a grid needs at least 2 cells, got {rows} x {cols}")
    rng = random.Random(seed)
    observation = _observation(seed, observation)
    states = [f"r{i}c{j}" for i in range(rows) for j in range(cols)]
    edges: dict[tuple[str, str], int] = {}
    for i in range(rows):
        for j in range(cols):
            for di, dj in ((0, 1), (1, 0)):
                if i + di < rows and j + dj < cols:
                    s, t = f"r{i}c{j}", f"r{i + di}c{j + dj}"
                    w = rng.randint(1, max_weight)
                    edges[(s, t)] = w
                    edges[(t, s)] = w if symmetric else rng.randint(1, max_weight)
    labels, pi, observable, decoys, pool = _mission_setup(rng, states, n_aps, p_unlabelled, p_two_labels)
    mission = formula if formula is not None else random_mission(rng, pool)
    return Instance(
        states=labels, initial="r0c0", edges=[(s, t, w) for (s, t), w in edges.items()], formula=mission,
        optimize=pi, observable=observable, decoys=decoys, observation=observation,
        name=f"grid_{rows}x{cols}_s{seed}", propositions=pool,
    )


# ---------------------------------------------------------------------------------------------
# small maps for differential tests: many unlabelled states, a few stations
# ---------------------------------------------------------------------------------------------
MAP_MISSION_TEMPLATES: tuple[str, ...] = (
    "true",
    "GF {a}",
    "GF {a} & GF {b}",
    "F {a}",
    "G !{c}",
    "G !{c} & GF {a}",
    "!{c} U {a}",
    "G({a} -> F {b})",
    "G({a} -> X(!{a} U {b}))",
    "G({a} -> X !{a}) & GF {b}",
    "X X !{a} & F {b}",
    "GF({a} | X {b})",
)
"""Missions over station propositions for :func:`random_map_instance`: ``X``, ``U``, ``G !x``, ``F``,
``G(a -> F b)`` and ``G(a -> X(!a U b))`` among them (all valid Spot LTL)."""
MAP_KINDS = ("grid", "road")
MAP_REFERENCE_BOUNDS: dict[str, int] = {"max_prefix_steps": 3, "max_loop_steps": 6}
"""Bounds at which ``reference`` stays well under a second on :func:`random_map_instance` at its default sizes
(seeds 0..39: median 0.04–0.09 s, slowest 0.34 s; at its own defaults, 4 and 8, median ~0.5–1 s but up to 10 s)."""


def _station_labels(rng: random.Random, nodes: list[str], n_stations: int
                    ) -> tuple[dict[str, list[str]], str, list[str], list[str], list[str]]:
    """Labels (``n_stations`` labelled nodes, the rest unlabelled), π, observable set, decoys (1–2) and the pool."""
    n_decoys = rng.choice((1, 2)) if n_stations >= 3 else 1
    pool = _ap_pool(rng.randint(1 + n_decoys, max(1 + n_decoys, min(4, n_stations + 1))))
    pi = rng.choice(pool)
    decoys = rng.sample([p for p in pool if p != pi], n_decoys)
    observable = sorted(p for p in pool if p not in decoys and p != pi and rng.random() < 0.7)
    if rng.random() < 0.5:
        observable = sorted([*observable, pi])
    cells = rng.sample(nodes, n_stations)
    aps = [pi, *decoys] + [rng.choice(pool) for _ in range(n_stations - 1 - n_decoys)]
    labels: dict[str, list[str]] = {q: [] for q in nodes}
    for q, ap in zip(cells, aps):
        labels[q] = [ap]
        if rng.random() < 0.1:  # now and then a station with two propositions
            labels[q] = sorted({ap, rng.choice(pool)})
    return labels, pi, observable, decoys, pool


def _small_grid(rng: random.Random, max_side: int) -> tuple[list[str], dict[tuple[str, str], int]]:
    """A rows × cols grid (3..max_side each) with seeded obstacles (kept connected), weights 1 or 1–3."""
    import networkx as nx

    from milp_opacity.ts.map_families import add_obstacles

    rows, cols = rng.randint(3, max_side), rng.randint(3, max_side)
    g = nx.grid_2d_graph(rows, cols)
    add_obstacles(g, rng, rng.choice((0.0, 0.1, 0.2, 0.3)))
    top = rng.choice((1, 1, 2, 3))
    symmetric = rng.random() < 0.8
    edges: dict[tuple[str, str], int] = {}
    for u, v in sorted(g.edges):
        s, t = f"r{u[0]}c{u[1]}", f"r{v[0]}c{v[1]}"
        edges[(s, t)] = rng.randint(1, top)
        edges[(t, s)] = edges[(s, t)] if symmetric else rng.randint(1, top)
    return sorted(f"r{i}c{j}" for i, j in g.nodes), edges


def _small_road(rng: random.Random, max_nodes: int) -> tuple[list[str], dict[tuple[str, str], int]]:
    """A geometric road network of 8..max_nodes junctions, travel times 1–3, a few one-way roads."""
    import math

    from milp_opacity.ts.map_families import geometric_roads, make_one_way

    n = rng.randint(8, max_nodes)
    g, pos, radius = geometric_roads(n, rng, rng.uniform(2.2, 3.5))
    arcs: dict[tuple[int, int], int] = {}
    for u, v in sorted(g.edges):
        arcs[(u, v)] = arcs[(v, u)] = min(3, max(1, round(3 * math.dist(pos[u], pos[v]) / radius)))
    make_one_way(arcs, sorted(g.edges), rng, 0.25)
    return [f"j{v}" for v in sorted(g.nodes)], {(f"j{u}", f"j{v}"): w for (u, v), w in arcs.items()}


def random_map_instance(
    seed: int,
    *,
    kind: str | None = None,
    n_stations: int | None = None,
    max_side: int = 5,
    max_nodes: int = 16,
    observation: str = "set",
    formula: str | None = None,
) -> Instance:
    """A small map for differential tests: mostly unlabelled states, 2–5 stations, a map-style mission.

    ``kind``: ``grid`` (rows × cols in 3..``max_side``, up to 30 % obstacles,
    weights 1 or 1–3, now and then different per direction) or ``road``
    (8..``max_nodes`` junctions, travel times 1–3, some one-way roads);
    ``None`` draws one per seed.  At most a third of the states are stations
    (``n_stations`` overrides).  The initial state is any node (a station
    now and then).  One to two decoy candidates (unobservable), π observable
    or not, the mission from :data:`MAP_MISSION_TEMPLATES`.  Strongly
    connected, so every station can be reached and left; feasibility is not
    promised (that is what the tests compare).
    """
    rng = random.Random(f"random_map-{seed}")
    observation = _observation(seed, observation)
    kind = rng.choice(MAP_KINDS) if kind is None else kind
    if kind not in MAP_KINDS:
        raise ValueError(f"kind must be one of {MAP_KINDS} or None, got {kind!r}")
    if not 3 <= max_side <= 8 or not 8 <= max_nodes <= 40:
        raise ValueError(f"max_side must be in 3..8 and max_nodes in 8..40, got {max_side} and {max_nodes}")
    nodes, edges = _small_grid(rng, max_side) if kind == "grid" else _small_road(rng, max_nodes)
    n_st = rng.randint(2, min(5, max(2, len(nodes) // 3))) if n_stations is None else n_stations
    if not 2 <= n_st <= min(5, len(nodes) - 1):
        raise ValueError(f"n_stations must be in 2..5 (and leave an unlabelled state), got {n_st}")
    labels, pi, observable, decoys, pool = _station_labels(rng, nodes, n_st)
    if formula is None:
        a, b, c = rng.sample(pool, 3) if len(pool) >= 3 else (rng.choice(pool) for _ in range(3))
        formula = rng.choice(MAP_MISSION_TEMPLATES).format(a=a, b=b, c=c)
    return Instance(
        states=labels, initial=rng.choice(nodes), edges=[(s, t, w) for (s, t), w in sorted(edges.items())],
        formula=formula, optimize=pi, observable=observable, decoys=decoys, observation=observation,
        name=f"random_map_{kind}_s{seed}", propositions=pool,
    )


CYCLE_KINDS = ("star", "ring", "spur")


def random_cycle_instance(seed: int, kind: str | None = None) -> Instance:
    """Small instances whose optimal periods are long: stars of spokes and rings with chords whose cycle
    weights have a large lcm, and loops with dead-end spurs (out and back).  For tests of answers that
    must hold for every period (docs/stations.md); ``kind`` None draws one per seed."""
    rng = random.Random(f"cycles-{seed}")
    kind = rng.choice(CYCLE_KINDS) if kind is None else kind
    if kind not in CYCLE_KINDS:
        raise ValueError(f"kind must be one of {CYCLE_KINDS} or None, got {kind!r}")
    states: dict[str, list[str]] = {}
    edges: list[tuple[str, str, int]] = []
    if kind == "star":
        states["h"] = []
        for i in range(rng.randint(2, 4)):
            prev = "h"
            for j in range(rng.randint(1, 3)):
                q = f"s{i}_{j}"
                states[q] = []
                edges.append((prev, q, rng.randint(1, 5)))
                prev = q
            edges.append((prev, "h", rng.randint(1, 5)))
    elif kind == "ring":
        n = rng.randint(4, 8)
        for i in range(n):
            states[f"r{i}"] = []
            edges.append((f"r{i}", f"r{(i + 1) % n}", rng.randint(1, 4)))
        for _ in range(rng.randint(0, 2)):
            a, b = rng.sample(range(n), 2)
            if all((x, y) != (f"r{a}", f"r{b}") for x, y, _ in edges):
                edges.append((f"r{a}", f"r{b}", rng.randint(1, 6)))
    else:
        n = rng.randint(3, 5)
        for i in range(n):
            states[f"r{i}"] = []
            edges.append((f"r{i}", f"r{(i + 1) % n}", rng.randint(1, 3)))
        for k in range(rng.randint(1, 2)):
            prev = f"r{rng.randrange(n)}"
            for j in range(rng.randint(1, 3)):
                q = f"p{k}_{j}"
                states[q] = []
                w = rng.randint(1, 4)
                edges += [(prev, q, w), (q, prev, w)]
                prev = q
    names = list(states)
    aps = ["a", "b", "c", "d"]
    for ap in aps:
        for q in rng.sample(names, rng.randint(1, 2)):
            states[q] = sorted(set(states[q]) | {ap})
    formula = rng.choice(["GF a & GF b", "GF b", "G(b -> F a)", "GF a & GF b & G !d", "G(a -> X !a) & GF b"])
    observable = rng.choice([["a", "b"], ["b"], ["b", "d"]])
    decoys = ["c"] + (["d"] if "d" not in observable and rng.random() < 0.4 else [])
    return Instance(states=states, initial=names[0], edges=edges, formula=formula, optimize="a",
                    observable=observable, decoys=decoys, name=f"cycles_{kind}_s{seed}", propositions=aps)
