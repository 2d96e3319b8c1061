"""The clock-lifted product: where the order-dependent cost ``J`` becomes linear.

A lifted node ``(v, c)`` is a product node ``v`` reached ``c`` time units after
the last π-visit (``c = 0`` at π-nodes).  Every closed walk of the lifted graph
carries its π-gaps on its edges: an edge into a π-node from ``(v, c)`` closes
a gap of exactly ``c + w``.  So ``J ≥ gap·used(edge)`` is exact whatever order
the edges are traversed in, and a clock bound ``J_max`` simply drops edges.

Only what can host a loop is kept: product nodes in strongly connected
components with an accepting node, lifted nodes on a lifted cycle through an
accepting node, edges inside one component.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx

from milp_opacity.limits import BudgetRefused
from milp_opacity.product.product import Product


@dataclass
class LoopGraph:
    """A graph on which a loop is a circulation: nodes, edges, and how to map them back.

    ``node_product[i]`` is the product node of graph node ``i``; ``edge_gap[j]``
    the π-gap an edge closes (``None`` if it does not enter a π-node).
    """

    product: Product
    nodes: list[tuple[int, int]]  # (product node, clock) — clock 0 when not lifted
    edges: list[tuple[int, int]]  # indices into nodes
    edge_weight: list[int]
    edge_gap: list[int | None]
    lifted: bool
    clock_bound: int | None
    in_edges: list[list[int]] = field(default_factory=list)
    out_edges: list[list[int]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.in_edges = [[] for _ in self.nodes]
        self.out_edges = [[] for _ in self.nodes]
        for j, (a, b) in enumerate(self.edges):
            self.out_edges[a].append(j)
            self.in_edges[b].append(j)

    def node_product(self, i: int) -> int:
        return self.nodes[i][0]

    @property
    def num_nodes(self) -> int:
        return len(self.nodes)

    @property
    def num_edges(self) -> int:
        return len(self.edges)


def plain_loop_graph(prod: Product) -> LoopGraph:
    """The product restricted to accepting SCCs (no clock): loops of runs whose gaps need not be exact."""
    comp_of = prod.loop_components
    keep = sorted(comp_of)
    idx = {v: i for i, v in enumerate(keep)}
    edges, ws, gaps = [], [], []
    for v in keep:
        for u in prod.succ[v]:
            if u in idx and comp_of[u] == comp_of[v]:
                edges.append((idx[v], idx[u]))
                ws.append(prod.weight(v, u))
                gaps.append(None)
    return LoopGraph(prod, [(v, 0) for v in keep], edges, ws, gaps, lifted=False, clock_bound=None)


def lifted_loop_graph(prod: Product, clock_bound: int, ap: str | None = None, *,
                      max_edges: int | None = None) -> LoopGraph:
    """The product lifted by the clock "time since the last ``ap``" (default π), gaps ≤ ``clock_bound``.

    ``max_edges``: stop (:class:`~milp_opacity.limits.TimeLimitReached`) once the lift passes twice this many edges
    before pruning, the most a model built from it could afford (:func:`build_budget.affordable_edges`): on road
    maps a lift of millions of edges took 20 s to reach a model that would then be refused."""
    comp_of = prod.loop_components
    pi = prod.instance.optimize if ap is None else ap
    is_pi = {v: pi in prod.label(v) for v in comp_of}
    # distance (within the component) from each node to the nearest π-node: prunes dead clocks
    dist: dict[int, float] = {}
    rev = nx.DiGraph()
    for v in comp_of:
        rev.add_node(v)
        for u in prod.succ[v]:
            if u in comp_of and comp_of[u] == comp_of[v]:
                rev.add_edge(u, v, weight=prod.weight(v, u))
    sources = [v for v in comp_of if is_pi[v]]
    if sources:
        dist = nx.multi_source_dijkstra_path_length(rev, sources, weight="weight")
    nodes: list[tuple[int, int]] = []
    index: dict[tuple[int, int], int] = {}
    raw_edges: list[tuple[int, int, int, int | None]] = []
    stack = []
    for v in sources:
        index[(v, 0)] = len(nodes)
        nodes.append((v, 0))
        stack.append((v, 0))
    while stack:
        v, c = stack.pop()
        a = index[(v, c)]
        for u in prod.succ[v]:
            if u not in comp_of or comp_of[u] != comp_of[v]:
                continue
            w = prod.weight(v, u)
            if is_pi[u]:
                gap = c + w
                if gap > clock_bound:
                    continue
                key, g = (u, 0), gap
            else:
                c2 = c + w
                if u not in dist or c2 + dist[u] > clock_bound:
                    continue
                key, g = (u, c2), None
            if key not in index:
                index[key] = len(nodes)
                nodes.append(key)
                stack.append(key)
            raw_edges.append((a, index[key], w, g))
        if max_edges is not None and len(raw_edges) > 2 * max_edges:
            raise BudgetRefused(f"clock lift (bound {clock_bound}): more than {2 * max_edges} edges before "
                                   f"pruning, a model of at most {max_edges} can be built and solved in the time left")
    # keep lifted nodes on a cycle through an accepting node
    lg = nx.DiGraph()
    lg.add_nodes_from(range(len(nodes)))
    lg.add_edges_from((a, b) for a, b, _, _ in raw_edges)
    keep: set[int] = set()
    for comp in nx.strongly_connected_components(lg):
        if len(comp) == 1:
            (x,) = comp
            if not lg.has_edge(x, x):
                continue
        if any(nodes[x][0] in prod.accepting for x in comp):
            keep |= comp
    comp_id = {}
    for cid, comp in enumerate(nx.strongly_connected_components(lg)):
        for x in comp:
            comp_id[x] = cid
    order = sorted(keep)
    new = {x: i for i, x in enumerate(order)}
    edges, ws, gaps = [], [], []
    for a, b, w, g in raw_edges:
        if a in new and b in new and comp_id[a] == comp_id[b]:
            edges.append((new[a], new[b]))
            ws.append(w)
            gaps.append(g)
    return LoopGraph(prod, [nodes[x] for x in order], edges, ws, gaps, lifted=True, clock_bound=clock_bound)
