"""Seeded, reproducible instance families for benchmarks: one ``size`` knob each.

Every generator is deterministic given ``(size, seed)`` (one private
:class:`random.Random`, no global state), returns a validated
:class:`Instance` in the ``set`` observation model (the one the MILP encodes;
``observation="sequence"`` gives the same member for the ``sequence``
intruder, and the ``*_seq`` names are those members) and grows the TS
monotonically with ``size``, so a sweep over sizes measures scaling and
nothing else.

The map families (``gridmap*``, ``roadmap*``: grid worlds and road networks
with thousands of unlabelled cells and 4 or 6 stations) live in
:mod:`milp_opacity.ts.map_families` and are registered here.

The grid and road families tell the paper's story: a robot that must keep
uploading data (``upload`` = π, observable), gathers data (``gather``,
observable), passes surveillance points (``surveil``, observable) and wants to
hide where it recharges (``recharge``, unobservable: the decoy).  Missions are
:data:`milp_opacity.ts.generators.MISSION_TEMPLATES` with the placeholders
bound to :data:`STORY_SLOTS`; the default is the paper's ``GF gather & GF
upload``, fixed across sizes so that the mission does not vary with the size.

The case-study families scale the paper's Fig. 1 (docs/semantics.md, "The case study") in ways whose
optimum is known in closed form, which makes them a correctness check too:

* ``case_chain`` (k): every edge of weight ``w`` becomes a chain through ``k``
  fresh unlabelled states with ``k + 1`` hops of weight ``w``.  Runs map one to
  one and every cost is multiplied by ``k + 1``: ``J* = J_ρ = 4(k+1)``,
  ``P = 8(k+1)``.
* ``case_copies`` (k): ``k`` copies of Fig. 1, their ``q0`` states joined in a
  bidirectional ring of weight-1 edges.  One copy's optimal plan stays
  available and ``J*`` stays 4, so ``J* = J_ρ = 4``, ``P = 8``; what grows is
  the number of cycles (the enumeration's work).
"""

from __future__ import annotations

import functools
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import networkx as nx

from milp_opacity.ts.generators import MISSION_TEMPLATES, random_instance
from milp_opacity.ts.instance import Instance
from milp_opacity.ts.map_families import (
    GRID_PLACEMENTS,
    ROAD_PLACEMENTS,
    STATION_SETS,
    grid_map,
    make_one_way,
    road_map,
)

STORY_SLOTS: dict[str, str] = {"a": "gather", "b": "upload", "c": "surveil"}
"""How the template placeholders ``{a}``, ``{b}``, ``{c}`` are bound in the grid and road families."""

STORY_APS: tuple[str, ...] = ("upload", "gather", "surveil", "recharge")
STORY_OBSERVABLE: tuple[str, ...] = ("upload", "gather", "surveil")
DEFAULT_TEMPLATE = 2  # "GF {a} & GF {b}": the paper's mission

CASE_STUDY_STATES: dict[str, list[str]] = {"q0": [], "q1": ["upload"], "q2": ["gather"], "q3": ["recharge"]}
CASE_STUDY_EDGES: tuple[tuple[str, str, int], ...] = (
    ("q0", "q1", 1), ("q1", "q0", 1), ("q0", "q2", 2), ("q2", "q1", 1), ("q2", "q3", 2), ("q3", "q0", 2),
)
"""The reconstruction (docs/semantics.md) of the paper's Fig. 1 (the same TS as models/case_study.yaml)."""


def story_mission(template: int | str | None, rng: random.Random | None = None) -> str:
    """A mission from :data:`MISSION_TEMPLATES`: by index, by the template text itself, or ``"random"`` (seeded).

    ``None`` means the paper's mission.  Templates are bound to :data:`STORY_SLOTS`.
    """
    if template is None:
        template = DEFAULT_TEMPLATE
    if template == "random":
        if rng is None:
            raise ValueError("template='random' needs the generator's rng")
        text = rng.choice(MISSION_TEMPLATES)
    elif isinstance(template, int) and not isinstance(template, bool):
        if not 0 <= template < len(MISSION_TEMPLATES):
            raise ValueError(f"template index must be in 0..{len(MISSION_TEMPLATES) - 1}, got {template}")
        text = MISSION_TEMPLATES[template]
    elif isinstance(template, str) and template in MISSION_TEMPLATES:
        text = template
    else:
        raise ValueError(f"template must be an index, one of {MISSION_TEMPLATES} or 'random', got {template!r}")
    return text.format(**STORY_SLOTS)


def _place_stations(rng: random.Random, cells: list[str], counts: dict[str, int]) -> dict[str, list[str]]:
    """Each station type on ``counts[ap]`` distinct cells (one station per cell, so regions stay separate)."""
    need = sum(counts.values())
    if need > len(cells):
        raise ValueError(f"{need} stations do not fit on {len(cells)} free cells")
    chosen = rng.sample(cells, need)
    labels: dict[str, list[str]] = {c: [] for c in cells}
    i = 0
    for ap, n in counts.items():
        for c in chosen[i:i + n]:
            labels[c] = [ap]
        i += n
    return labels


def _story_instance(labels: dict[str, list[str]], initial: str, edges: dict[tuple[str, str], int], mission: str,
                    name: str, observation: str) -> Instance:
    return Instance(
        states=labels, initial=initial, edges=[(s, t, w) for (s, t), w in sorted(edges.items())], formula=mission,
        optimize="upload", observable=list(STORY_OBSERVABLE), decoys=["recharge"], observation=observation,
        name=name, propositions=list(STORY_APS),
    )


def _stations_for(n_free: int, per_cells: int) -> dict[str, int]:
    """Station counts that grow slowly with the map (1 of each on small maps)."""
    k = max(1, n_free // per_cells)
    return {"upload": k, "gather": k, "recharge": k, "surveil": max(1, k // 2)}


# ---------------------------------------------------------------------------------------------
def grid_world(
    size: int,
    seed: int,
    *,
    obstacle_density: float = 0.15,
    max_weight: int = 2,
    per_cells: int = 40,
    template: int | str | None = None,
    observation: str = "set",
) -> Instance:
    """A ``size × size`` 4-neighbour grid with obstacle cells removed and labelled station regions.

    Obstacles are drawn one by one and kept only if the free cells stay
    connected (every move is two-way, so the TS is strongly connected) and
    ``r0c0``, the robot's base and initial state, stays free.  Travel times are
    ``1..max_weight`` per move, equal in both directions.  Stations: about one
    of each type per ``per_cells`` free cells (surveillance points half as many).
    """
    if size < 3:
        raise ValueError(f"a grid world needs size >= 3 (room for the base and four stations), got {size}")
    if not 0 <= obstacle_density < 1:
        raise ValueError(f"obstacle_density must be in [0, 1), got {obstacle_density}")
    rng = random.Random(f"grid_world-{size}-{seed}")
    g = nx.grid_2d_graph(size, size)
    target = int(obstacle_density * size * size)
    candidates = [c for c in sorted(g.nodes) if c != (0, 0)]
    rng.shuffle(candidates)
    removed = 0
    for cell in candidates:
        if removed >= target:
            break
        nbrs = list(g.neighbors(cell))
        g.remove_node(cell)
        if nx.is_connected(g):
            removed += 1
        else:  # would cut the map: put it back
            g.add_node(cell)
            g.add_edges_from((cell, n) for n in nbrs)

    def name(c: tuple[int, int]) -> str:
        return f"r{c[0]}c{c[1]}"

    edges: dict[tuple[str, str], int] = {}
    for u, v in sorted(g.edges):
        w = rng.randint(1, max_weight)
        edges[(name(u), name(v))] = w
        edges[(name(v), name(u))] = w
    cells = [name(c) for c in sorted(g.nodes)]
    base = name((0, 0))
    labels = _place_stations(rng, [c for c in cells if c != base], _stations_for(len(cells), per_cells))
    labels[base] = []
    return _story_instance(labels, base, edges, story_mission(template, rng), f"grid_world_n{size}_s{seed}",
                           observation)


def road_network(
    size: int,
    seed: int,
    *,
    mean_degree: float = 4.0,
    max_weight: int = 4,
    p_oneway: float = 0.2,
    per_cells: int = 40,
    template: int | str | None = None,
    observation: str = "set",
) -> Instance:
    """A random geometric road network of ``size`` junctions in the unit square.

    Junctions closer than the radius (chosen for about ``mean_degree`` roads per
    junction) are joined; disconnected pieces are then joined by their closest
    pair, and a fraction ``p_oneway`` of roads become one-way where strong
    connectivity survives.  Travel time ``ceil(max_weight · d / radius)`` for a
    road of length ``d`` (at least 1).  Most junctions carry no proposition.
    """
    if size < 5:
        raise ValueError(f"a road network needs size >= 5 junctions (the base and four stations), got {size}")
    rng = random.Random(f"road_network-{size}-{seed}")
    radius = min(math.sqrt(2), math.sqrt(mean_degree / (math.pi * size)))
    g = nx.random_geometric_graph(size, radius, seed=rng.randrange(2**32))
    pos: dict[int, tuple[float, float]] = nx.get_node_attributes(g, "pos")
    comps = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: (-len(c), c[0]))
    while len(comps) > 1:  # join the largest piece to its nearest neighbour piece, by the closest pair
        main = comps[0]
        best = min(((math.dist(pos[u], pos[v]), u, v, i) for i, comp in enumerate(comps[1:], start=1)
                    for u in main for v in comp))
        _, u, v, i = best
        g.add_edge(u, v)
        comps[0] = sorted(main + comps.pop(i))

    def name(v: int) -> str:
        return f"j{v}"

    arcs: dict[tuple[int, int], int] = {}
    for u, v in sorted(g.edges):
        w = max(1, math.ceil(max_weight * math.dist(pos[u], pos[v]) / radius))
        arcs[(u, v)] = w
        arcs[(v, u)] = w
    make_one_way(arcs, sorted(g.edges), rng, p_oneway)
    edges = {(name(u), name(v)): w for (u, v), w in arcs.items()}
    nodes = [name(v) for v in sorted(g.nodes)]
    labels = _place_stations(rng, nodes[1:], _stations_for(size, per_cells))
    labels[nodes[0]] = []
    return _story_instance(labels, nodes[0], edges, story_mission(template, rng), f"road_network_n{size}_s{seed}",
                           observation)


def case_study_instance(name: str = "case_study", observation: str = "set") -> Instance:
    """The paper's Fig. 1 as reconstructed in docs/semantics.md, built in code (no file needed)."""
    return Instance(
        states=dict(CASE_STUDY_STATES), initial="q0", edges=list(CASE_STUDY_EDGES), formula="GF gather & GF upload",
        optimize="upload", observable=["gather", "upload"], decoys=["recharge"], observation=observation, name=name,
    )


def case_chain(size: int, seed: int = 0, *, observation: str = "set") -> Instance:
    """Fig. 1 with every edge stretched into ``k = size`` unlabelled states (``k + 1`` hops of the edge's weight).

    Known optimum: ``J* = J_ρ = 4(k+1)``, ``P = 8(k+1)``, ``γ = recharge``.  ``seed`` is
    accepted for a uniform signature and ignored (the family has one member per size).
    """
    del seed
    if size < 0:
        raise ValueError(f"case_chain needs size k >= 0, got {size}")
    if size == 0:
        return case_study_instance("case_chain_k0", observation)
    states = {q: list(aps) for q, aps in CASE_STUDY_STATES.items()}
    edges: list[tuple[str, str, int]] = []
    for s, t, w in CASE_STUDY_EDGES:
        hops = [s] + [f"{s}_{t}_{i}" for i in range(1, size + 1)] + [t]
        for mid in hops[1:-1]:
            states[mid] = []
        edges += [(a, b, w) for a, b in zip(hops, hops[1:])]
    return Instance(
        states=states, initial="q0", edges=edges, formula="GF gather & GF upload", optimize="upload",
        observable=["gather", "upload"], decoys=["recharge"], observation=observation, name=f"case_chain_k{size}",
    )


def case_copies(size: int, seed: int = 0, *, observation: str = "set") -> Instance:
    """``k = size`` copies of Fig. 1 whose ``q0`` states form a two-way ring of weight-1 roads.

    Known optimum: ``J* = J_ρ = 4``, ``P = 8`` (one copy's plan).  ``seed`` is ignored.
    """
    del seed
    if size < 1:
        raise ValueError(f"case_copies needs size k >= 1, got {size}")
    states: dict[str, list[str]] = {}
    edges: dict[tuple[str, str], int] = {}
    for i in range(size):
        for q, aps in CASE_STUDY_STATES.items():
            states[f"{q}_{i}"] = list(aps)
        for s, t, w in CASE_STUDY_EDGES:
            edges[(f"{s}_{i}", f"{t}_{i}")] = w
    for i in range(size if size > 2 else size - 1):
        a, b = f"q0_{i}", f"q0_{(i + 1) % size}"
        edges[(a, b)] = 1
        edges[(b, a)] = 1
    return Instance(
        states=states, initial="q0_0", edges=[(s, t, w) for (s, t), w in edges.items()],
        formula="GF gather & GF upload", optimize="upload", observable=["gather", "upload"], decoys=["recharge"],
        observation=observation, name=f"case_copies_k{size}",
    )


def random_ts(size: int, seed: int, *, observation: str = "set") -> Instance:
    """:func:`milp_opacity.ts.generators.random_instance` (Hamiltonian cycle plus chords, random labels and mission)."""
    return random_instance(seed, size, observation=observation)


@dataclass(frozen=True)
class Family:
    """A named family: its generator, what ``size`` means, and the optimum where it is known in closed form."""

    name: str
    make: Callable[..., Instance]
    size_meaning: str
    known_optimum: Callable[[int], dict[str, int]] | None = None


def _sequence(make: Callable[..., Instance]) -> Callable[..., Instance]:
    return functools.partial(make, observation="sequence")


FAMILIES: dict[str, Family] = {
    "grid": Family("grid", grid_world, "side length n of the n×n grid (before obstacles)"),
    "road": Family("road", road_network, "number of junctions"),
    "case_chain": Family("case_chain", case_chain, "unlabelled states per case-study edge",
                         lambda k: {"J_star": 4 * (k + 1), "J_rho": 4 * (k + 1), "period": 8 * (k + 1)}),
    "case_copies": Family("case_copies", case_copies, "copies of the case study",
                          lambda k: {"J_star": 4, "J_rho": 4, "period": 8}),
    "random": Family("random", random_ts, "number of states"),
}
# The sequence suite: the scaling families in the sequence model (same TS, labels and mission per member; the
# set-model closed forms do not carry over).  case_chain's does, scaled from the case study's sequence answer
# (J = P = 8, loop q0 q1 q0 q2 q3: runs map one to one, costs times k + 1, words unchanged), proven for every
# period by the letter-synchronised pairs (docs/formulation.md step 0 (g)).
for _base in ("grid", "road", "case_chain", "case_copies"):
    FAMILIES[f"{_base}_seq"] = Family(f"{_base}_seq", _sequence(FAMILIES[_base].make),
                                      FAMILIES[_base].size_meaning + ", sequence observation model")
FAMILIES["case_chain_seq"] = Family(
    "case_chain_seq", _sequence(case_chain), FAMILIES["case_chain"].size_meaning + ", sequence observation model",
    lambda k: {"J_star": 4 * (k + 1), "J_rho": 8 * (k + 1), "period": 8 * (k + 1), "loop_states": 5 * (k + 1)})
# The maps suite's maps (ts/map_families.py): one name per preset, so that a benchmark row's family says what it is.
FAMILIES["gridmap"] = Family("gridmap", grid_map, "side n of the n×n grid map (keyword options: placement, "
                             "stations, obstacles, weights, formula, observation)")
FAMILIES["roadmap"] = Family("roadmap", road_map, "junctions of the road map (keyword options: placement, "
                             "stations, mean_degree, formula, observation)")
for _n_st in STATION_SETS:
    for _pl in GRID_PLACEMENTS:
        _name = f"gridmap{'' if _n_st == 4 else _n_st}_{_pl}"
        FAMILIES[_name] = Family(_name, functools.partial(grid_map, placement=_pl, stations=_n_st),
                                 f"side n of the n×n grid map, {_n_st} stations placed {_pl}")
    for _pl in ROAD_PLACEMENTS:
        _name = f"roadmap{'' if _n_st == 4 else _n_st}_{_pl}"
        FAMILIES[_name] = Family(_name, functools.partial(road_map, placement=_pl, stations=_n_st),
                                 f"junctions of the road map, {_n_st} stations placed {_pl}")
FAMILY_NAMES: tuple[str, ...] = tuple(FAMILIES)


def family(name: str, size: int, seed: int = 0, **kwargs: Any) -> Instance:
    """Member ``(size, seed)`` of family ``name``; ``kwargs`` go to the generator.

    Every family takes ``observation`` (``"set"`` by default, or ``"sequence"``);
    the map families take their options too (:func:`grid_map`, :func:`road_map`).
    """
    if name not in FAMILIES:
        raise ValueError(f"unknown family {name!r}; families: {', '.join(FAMILY_NAMES)}")
    return FAMILIES[name].make(size, seed, **kwargs)


def known_optimum(name: str, size: int) -> dict[str, int] | None:
    """The closed-form optimum of a family member, or None where it is not known."""
    fam = FAMILIES.get(name)
    return fam.known_optimum(size) if fam is not None and fam.known_optimum is not None else None
