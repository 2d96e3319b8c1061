"""Map families: grid worlds and road networks where a handful of stations carry every proposition.

Real maps are large and almost entirely unlabelled: thousands of cells or
junctions, four to six of which are stations.  These generators make such
maps reproducibly (one private :class:`random.Random` per call, seeded by the
family name, size and seed), so a benchmark measures how a solver scales with
the *map* while the station graph stays the same size.

Stations (one proposition per station cell, the paper's story):

* 4 stations: ``upload`` (π), ``gather``, ``surveil`` (observable) and
  ``recharge`` (unobservable: the decoy γ the robot hides);
* 6 stations: a second ``gather`` cell (the mission is served by either) and a
  second unobservable decoy candidate ``dock``, so that Γ = {recharge, dock}.

The mission is ``GF gather & GF upload`` unless ``formula`` says otherwise;
every move is two-way with the same travel time both ways (a time belongs to
the stretch of floor or road, not to the direction), so the TS is strongly
connected and every station is reachable from the start and can return.

Grid placements (``placement``): ``far`` (greedy farthest-point sampling: the
stations are spread over the map), ``close`` (all within a BFS ball of radius
1–2 around a seeded centre), ``spur`` (π = upload at the closed end of a
straight one-cell-wide dead-end corridor of 2 to max(2, n//4) cells, walled
off on both sides; the other stations at random outside it) and ``random``.
Road placements: ``far`` and ``random``; the start is the junction farthest
(by travel time) from its nearest station.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Hashable, Iterable, Sequence

import networkx as nx

from milp_opacity.ts.instance import Instance

MAP_MISSION = "GF gather & GF upload"
MAP_OBSERVABLE: tuple[str, ...] = ("gather", "surveil", "upload")
STATION_SETS: dict[int, tuple[str, ...]] = {
    4: ("upload", "gather", "surveil", "recharge"),
    6: ("upload", "gather", "gather", "surveil", "recharge", "dock"),
}
"""Station kinds per station count (a kind listed twice sits on two cells)."""
MAP_DECOYS: dict[int, tuple[str, ...]] = {4: ("recharge",), 6: ("recharge", "dock")}
GRID_PLACEMENTS: tuple[str, ...] = ("far", "close", "spur", "random")
ROAD_PLACEMENTS: tuple[str, ...] = ("far", "random")
WEIGHT_MODES: tuple[str, ...] = ("unit", "random")
GRID_OBSTACLE_DENSITY = 0.15
"""Share of cells turned into obstacles with ``obstacles=True`` (fewer where a removal would cut the map)."""
ROAD_MAX_WEIGHT = 10

Node = Hashable


def _choice(value: object, allowed: Sequence[object], what: str) -> None:
    if value not in allowed:
        raise ValueError(f"{what} must be one of {', '.join(map(str, allowed))}, got {value!r}")


# ---------------------------------------------------------------------------------------------
# graph pieces shared by the families and by generators.random_map_instance
# ---------------------------------------------------------------------------------------------
def _still_connected_without(g: nx.Graph, v: Node) -> bool:
    """Would ``g - v`` stay connected?  Its neighbours must reach each other (BFS that stops once they do)."""
    nbrs = list(g.adj[v])
    if len(nbrs) <= 1:
        return True
    todo, seen, queue = set(nbrs[1:]), {v, nbrs[0]}, deque([nbrs[0]])
    while queue and todo:
        for w in g.adj[queue.popleft()]:
            if w not in seen:
                seen.add(w)
                todo.discard(w)
                queue.append(w)
    return not todo


def add_obstacles(g: nx.Graph, rng: random.Random, density: float, keep: Iterable[Node] = ()) -> list[Node]:
    """Remove up to ``density · |V|`` seeded nodes outside ``keep``, each only if the graph stays connected."""
    if not 0 <= density < 1:
        raise ValueError(f"obstacle density must be in [0, 1), got {density}")
    keep = set(keep)
    target = int(density * g.number_of_nodes())
    candidates = [v for v in sorted(g.nodes) if v not in keep]
    rng.shuffle(candidates)
    removed: list[Node] = []
    for v in candidates:
        if len(removed) >= target:
            break
        if _still_connected_without(g, v):
            g.remove_node(v)
            removed.append(v)
    return removed


def carve_spur(g: nx.Graph, rng: random.Random, length: int, avoid: Iterable[Node] = (),
               attempts: int = 200) -> list[tuple[int, int]]:
    """Wall off a straight one-cell-wide dead-end corridor of ``length`` cells in grid graph ``g`` (in place).

    Returns the corridor from its entrance side to its closed end.  Every
    4-neighbour of a corridor cell other than the corridor itself and the
    entrance cell is removed, so the end cell has exactly one neighbour and the
    others exactly two; an attempt that would cut the map, or wall in a cell
    of ``avoid``, is undone and another place is drawn.
    """
    avoid = set(avoid)
    cells = sorted(g.nodes)
    for _ in range(attempts):
        (i, j), (di, dj) = rng.choice(cells), rng.choice(((0, 1), (0, -1), (1, 0), (-1, 0)))
        corridor = [(i + k * di, j + k * dj) for k in range(length)]
        entrance = (i - di, j - dj)
        if entrance not in g or any(c not in g or c in avoid for c in corridor) or entrance in avoid:
            continue
        walls = {w for c in corridor for w in g.adj[c]} - set(corridor) - {entrance}
        if walls & avoid:
            continue
        h = g.copy()
        h.remove_nodes_from(walls)
        if nx.is_connected(h):
            g.remove_nodes_from(walls)
            return corridor
    raise ValueError(f"no room for a dead-end corridor of {length} cells on this grid (tried {attempts} places)")


def _distances(g: nx.Graph, src: Node, weight: str | None) -> dict[Node, float]:
    if weight is None:
        return nx.single_source_shortest_path_length(g, src)
    return nx.single_source_dijkstra_path_length(g, src, weight=weight)


def farthest_points(g: nx.Graph, rng: random.Random, k: int, candidates: Sequence[Node],
                    weight: str | None = None) -> list[Node]:
    """``k`` candidates spread out: greedy farthest-point sampling from a seeded first point, then one pass that
    re-picks each point as the farthest from the others (so a central first draw moves out).  Ties are seeded."""
    if k > len(candidates):
        raise ValueError(f"{k} stations do not fit on {len(candidates)} free cells")
    cand = sorted(candidates)
    dist: dict[Node, dict[Node, float]] = {}

    def d(v: Node) -> dict[Node, float]:
        if v not in dist:
            dist[v] = _distances(g, v, weight)
        return dist[v]

    def farthest_from(chosen: list[Node]) -> Node:
        score = {c: min(d(p)[c] for p in chosen) for c in cand if c not in chosen}
        best = max(score.values())
        return rng.choice([c for c, s in score.items() if s == best])

    chosen = [rng.choice(cand)]
    while len(chosen) < k:
        chosen.append(farthest_from(chosen))
    for i in range(k if k > 1 else 0):
        rest = chosen[:i] + chosen[i + 1:]
        chosen[i] = farthest_from(rest)
    return chosen


def close_points(g: nx.Graph, rng: random.Random, k: int, candidates: Sequence[Node]) -> list[Node]:
    """``k`` candidates inside the smallest BFS ball around a seeded centre that holds them."""
    if k > len(candidates):
        raise ValueError(f"{k} stations do not fit on {len(candidates)} free cells")
    cand = set(candidates)
    centre = rng.choice(sorted(cand))
    hops = nx.single_source_shortest_path_length(g, centre)
    radius = 0
    while True:
        ball = sorted(v for v, h in hops.items() if h <= radius and v in cand)
        if len(ball) >= k:
            return rng.sample(ball, k)
        radius += 1


def place_stations(g: nx.Graph, rng: random.Random, kinds: Sequence[str], placement: str,
                   candidates: Sequence[Node], weight: str | None = None) -> dict[Node, str]:
    """Station cell -> kind, for ``far``, ``close`` or ``random`` (kinds are shuffled onto the chosen cells)."""
    k = len(kinds)
    if placement == "far":
        cells = farthest_points(g, rng, k, candidates, weight)
    elif placement == "close":
        cells = close_points(g, rng, k, candidates)
    elif placement == "random":
        if k > len(candidates):
            raise ValueError(f"{k} stations do not fit on {len(candidates)} free cells")
        cells = rng.sample(sorted(candidates), k)
    else:
        raise ValueError(f"placement must be one of far, close, random here, got {placement!r}")
    order = list(kinds)
    rng.shuffle(order)
    return dict(zip(cells, order))


def geometric_roads(n: int, rng: random.Random, mean_degree: float) -> tuple[nx.Graph, dict[Node, tuple[float, float]],
                                                                              float]:
    """A connected random geometric graph on ``n`` junctions in the unit square, its positions and radius.

    The radius gives about ``mean_degree`` roads per junction
    (``π r² n = mean_degree``); pieces are then joined, smallest index first,
    to the growing main piece by their closest pair, so the node count stays ``n``.
    """
    radius = min(math.sqrt(2), math.sqrt(mean_degree / (math.pi * n)))
    g = nx.random_geometric_graph(n, radius, seed=rng.randrange(2**32))
    pos: dict[Node, tuple[float, float]] = nx.get_node_attributes(g, "pos")
    comps = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: (-len(c), c[0]))
    main = list(comps[0])
    for comp in comps[1:]:
        _, u, v = min((math.dist(pos[u], pos[v]), u, v) for u in comp for v in main)
        g.add_edge(u, v)
        main += comp
    return g, pos, radius


def make_one_way(arcs: dict[tuple[Node, Node], int], roads: Iterable[tuple[Node, Node]], rng: random.Random,
                 p_oneway: float) -> None:
    """Drop one direction of each road with probability ``p_oneway`` (a seeded direction), where the arcs stay
    strongly connected; ``arcs`` is changed in place and ``roads`` are its undirected pairs, in a fixed order."""
    dg = nx.DiGraph(list(arcs))
    for u, v in roads:
        if rng.random() < p_oneway:
            a, b = (u, v) if rng.random() < 0.5 else (v, u)
            dg.remove_edge(a, b)
            if nx.is_strongly_connected(dg):
                del arcs[(a, b)]
            else:
                dg.add_edge(a, b)


# ---------------------------------------------------------------------------------------------
# the families
# ---------------------------------------------------------------------------------------------
def _map_instance(g: nx.Graph, name_of: dict[Node, str], start: Node, stations: dict[Node, str],
                  weights: dict[tuple[Node, Node], int], n_stations: int, formula: str | None, observation: str,
                  name: str) -> Instance:
    kinds = sorted(set(STATION_SETS[n_stations]))
    labels = {name_of[v]: ([stations[v]] if v in stations else []) for v in sorted(g.nodes)}
    edges = []
    for u, v in sorted(g.edges):
        w = weights[(u, v)]
        edges += [(name_of[u], name_of[v], w), (name_of[v], name_of[u], w)]
    return Instance(
        states=labels, initial=name_of[start], edges=edges, formula=formula or MAP_MISSION, optimize="upload",
        observable=list(MAP_OBSERVABLE), decoys=list(MAP_DECOYS[n_stations]), observation=observation, name=name,
        propositions=kinds,
    )


def _grid_layout(n: int, rng: random.Random, placement: str, kinds: Sequence[str],
                 obstacles: bool) -> tuple[nx.Graph, dict[Node, str]]:
    """The grid after corridor and obstacles, and its station cells (start ``(0, 0)`` never carries one)."""
    g = nx.grid_2d_graph(n, n)
    start = (0, 0)
    corridor: list[tuple[int, int]] = []
    if placement == "spur":
        corridor = carve_spur(g, rng, rng.randint(2, max(2, n // 4)), avoid=[start])
    entrance = [(2 * corridor[0][0] - corridor[1][0], 2 * corridor[0][1] - corridor[1][1])] if corridor else []
    if obstacles:
        add_obstacles(g, rng, GRID_OBSTACLE_DENSITY, keep=[start, *corridor, *entrance])
    free = [c for c in sorted(g.nodes) if c != start and c not in corridor]
    if placement == "spur":
        stations = {corridor[-1]: "upload"}
        rest = list(kinds)
        rest.remove("upload")
        stations |= place_stations(g, rng, rest, "random", free)
    else:
        stations = place_stations(g, rng, kinds, placement, free)
    return g, stations


def grid_map(size: int, seed: int, *, placement: str = "far", stations: int = 4, obstacles: bool = False,
             weights: str = "unit", formula: str | None = None, observation: str = "set") -> Instance:
    """An ``n × n`` 4-neighbour grid world (``n = size``), start in the corner ``r0c0``, 4 or 6 stations.

    ``placement``: far, close, spur or random (module docstring);
    ``obstacles``: about 15 % of the cells removed, seeded, keeping the map
    connected (and the corridor, its entrance and the start free);
    ``weights``: ``unit`` (every move 1) or ``random`` (1–3 per pair of cells,
    the same both ways).  Generates a 50 × 50 map in well under a second.
    """
    _choice(placement, GRID_PLACEMENTS, "placement")
    _choice(stations, tuple(STATION_SETS), "stations")
    _choice(weights, WEIGHT_MODES, "weights")
    if size < 3 or (placement == "spur" and size < 4):
        raise ValueError(f"a grid map needs size >= 3 (>= 4 with a spur), got {size}")
    rng = random.Random(f"grid_map-{size}-{seed}-{placement}-{stations}-{obstacles}-{weights}")
    g, station_at = _grid_layout(size, rng, placement, STATION_SETS[stations], obstacles)
    w = {e: (1 if weights == "unit" else rng.randint(1, 3)) for e in sorted(g.edges)}
    name_of = {c: f"r{c[0]}c{c[1]}" for c in g.nodes}
    tag = f"gridmap{'' if stations == 4 else stations}_{placement}{'_obst' if obstacles else ''}" \
          f"{'_w3' if weights == 'random' else ''}"
    return _map_instance(g, name_of, (0, 0), station_at, w, stations, formula, observation,
                         f"{tag}_n{size}_s{seed}")


def road_map(size: int, seed: int, *, placement: str = "far", stations: int = 4, mean_degree: float = 5.0,
             formula: str | None = None, observation: str = "set") -> Instance:
    """A random geometric road network of ``size`` junctions (networkx), 4 or 6 stations, start far from them.

    Travel time of a road of length ``d``: ``round(10 · d / r)`` clipped to
    1..10, ``r`` the connection radius (a road as long as ``r`` takes 10; the
    few longer roads that join pieces take 10 too), the same both ways.
    """
    _choice(placement, ROAD_PLACEMENTS, "placement")
    _choice(stations, tuple(STATION_SETS), "stations")
    if size < stations + 1:
        raise ValueError(f"a road map with {stations} stations needs size >= {stations + 1} junctions, got {size}")
    if not mean_degree > 0:
        raise ValueError(f"mean_degree must be positive, got {mean_degree}")
    rng = random.Random(f"road_map-{size}-{seed}-{placement}-{stations}-{mean_degree}")
    g, pos, radius = geometric_roads(size, rng, mean_degree)
    w = {(u, v): min(ROAD_MAX_WEIGHT, max(1, round(ROAD_MAX_WEIGHT * math.dist(pos[u], pos[v]) / radius)))
         for u, v in sorted(g.edges)}
    nx.set_edge_attributes(g, w, "w")
    station_at = place_stations(g, rng, STATION_SETS[stations], placement, sorted(g.nodes), weight="w")
    near = nx.multi_source_dijkstra_path_length(g, set(station_at), weight="w")
    start = max((v for v in sorted(g.nodes) if v not in station_at), key=lambda v: near[v])
    tag = f"roadmap{'' if stations == 4 else stations}_{placement}"
    return _map_instance(g, {v: f"j{v}" for v in g.nodes}, start, station_at, w, stations, formula, observation,
                         f"{tag}_n{size}_s{seed}")
