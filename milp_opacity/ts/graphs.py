"""networkx graphs to instances and back.

Node naming (documented in docs/instance_format.md): a string node keeps its name; any other
node id (an int, a ``grid_2d_graph`` tuple ``(i, j)``, ...) is named ``str(node)`` and the
original id is kept in :attr:`Instance.node_ids`, so :meth:`Instance.node` and
:meth:`Instance.to_networkx` give the caller's ids back (also after a save and a load:
tuples are stored as lists and read back as tuples).
"""

from __future__ import annotations

import reprlib
from collections.abc import Iterable, Mapping
from typing import Any

import networkx as nx

from milp_opacity.errors import InstanceError


def state_name(node: Any) -> str:
    return node if isinstance(node, str) else str(node)


def state_names(nodes: Iterable[Any], where: str = "graph") -> dict[Any, str]:
    """node -> state name; two nodes with the same name (``1`` and ``"1"``) are refused, never merged."""
    names: dict[Any, str] = {}
    taken: dict[str, Any] = {}
    for node in nodes:
        q = state_name(node)
        if q in taken:
            raise InstanceError(f"{where}: nodes {taken[q]!r} and {node!r} would both be named state {q!r}; "
                                "relabel one (networkx.relabel_nodes)")
        taken[q] = node
        names[node] = q
    return names


def simple_edges(triples: Iterable[tuple[str, str, Any]], directed: bool, where: str = "graph"
                 ) -> list[tuple[str, str, Any]]:
    """The edges of a simple digraph: an undirected edge both ways; parallel edges refused unless equal.

    Parallel edges with equal weights are one edge (the same graph); with different weights the TS
    (one edge per ordered pair) cannot hold them, and keeping either would change the optimum.
    """
    weights: dict[tuple[str, str], Any] = {}
    for s, t, w in triples:
        for pair in [(s, t)] + ([(t, s)] if not directed and s != t else []):
            if pair in weights and not _same(weights[pair], w):
                how = "" if directed else " (an undirected edge goes both ways)"
                raise InstanceError(
                    f"{where}: parallel edges {pair[0]} -> {pair[1]} with weights {reprlib.repr(weights[pair])} "
                    f"and {reprlib.repr(w)}{how}: the transition system has one edge per ordered pair; keep one, "
                    "or route one through an extra state")
            weights[pair] = w
    return [(s, t, w) for (s, t), w in weights.items()]


def split_names(value: Any) -> Any:
    """Comma-separated text as the list of names it writes (GraphML's only way to hold a list); names hold no
    comma, so the split is exact.  Anything else is returned for :class:`Instance` to check."""
    if isinstance(value, str) and ("," in value or not value.strip()):
        return [a.strip() for a in value.split(",") if a.strip()]
    return value


def _multigraph_message(graph: nx.Graph) -> str:
    """Why a multigraph is refused, naming its first pair with parallel edges (if any)."""
    pair = next(((s, t) for s, t in graph.edges() if graph.number_of_edges(s, t) > 1), None)
    what = (f"it has parallel edges {pair[0]!r} -> {pair[1]!r}, and the transition system holds one edge per "
            "ordered pair" if pair else "it has no parallel edges, so networkx.DiGraph(g) (or Graph(g)) keeps it whole")
    return (f"from_networkx needs a DiGraph or Graph, not a {type(graph).__name__} multigraph: {what}; keep one "
            "edge per pair (or route one through an extra state)")


def _same(a: Any, b: Any) -> bool:
    try:
        return isinstance(a, bool) == isinstance(b, bool) and bool(a == b)
    except (TypeError, ValueError):  # an array weight: not comparable, so not equal (Instance refuses it)
        return False


LEGAL_OPTIONS = ("decoys", "observation", "name", "ap_attr", "weight_attr", "pos_attr", "pos", "default_weight",
                 "propositions", "mission_hoa")
"""Keywords of :func:`networkx_fields` beyond the mission (checked, so a typo is an error naming them)."""


def networkx_fields(
    graph: nx.Graph, *, initial: Any, formula: str, optimize: str, observable: Iterable[str],
    decoys: Iterable[str] | None = None, observation: str = "set", name: str | None = None,
    ap_attr: str = "aps", weight_attr: str = "weight", pos_attr: str = "pos",
    pos: Mapping[Any, Any] | None = None, default_weight: int | None = None,
    propositions: Iterable[str] | None = None, mission_hoa: str | None = None,
) -> dict[str, Any]:
    """The ``Instance`` keywords for a directed or undirected (simple) graph; see the module docstring for names.

    It returns keywords, not an ``Instance``, so this module sits below ``ts.instance`` (no import circle).

    ``pos`` (node -> (x, y)) overrides the nodes' ``pos_attr`` attribute; ``default_weight``
    is used for edges without ``weight_attr`` (otherwise such an edge is an error).
    """
    if not isinstance(graph, nx.Graph):
        raise InstanceError(f"from_networkx needs a networkx graph (DiGraph, Graph, MultiDiGraph or MultiGraph), "
                            f"got {type(graph).__name__}")
    if graph.is_multigraph():
        raise InstanceError(_multigraph_message(graph))
    names = state_names(graph.nodes, "from_networkx")
    try:
        known = initial in names
    except TypeError:  # an unhashable "node"
        known = False
    if not known:
        raise InstanceError(f"initial node {reprlib.repr(initial)} is not a node of the graph")
    states, positions = {}, {}
    for node, data in graph.nodes(data=True):
        states[names[node]] = split_names(data.get(ap_attr))  # a name, a list, GraphML's "a,b" or nothing
        xy = (pos or {}).get(node, data.get(pos_attr))
        if xy is None and "x" in data and "y" in data:  # GraphML's x, y (z) attributes
            xy = [data[k] for k in ("x", "y", "z") if k in data]
        if xy is not None:
            positions[names[node]] = xy  # a pair or triple of numbers (numpy's too), checked by Instance
    triples = []
    for s, t, data in graph.edges(data=True):
        w = data.get(weight_attr, default_weight)
        if w is None:
            raise InstanceError(f"edge {s} -> {t} has no {weight_attr!r} attribute; every edge needs a weight "
                                "(or pass default_weight=...)")
        triples.append((names[s], names[t], w))
    edges = simple_edges(triples, graph.is_directed(), "from_networkx")
    node_ids = {q: node for node, q in names.items() if not isinstance(node, str)}
    return dict(
        states=states, initial=names[initial], edges=edges, formula=formula, optimize=optimize,
        observable=split_names(observable), decoys=split_names(decoys),  # checked by Instance
        observation=observation, name=name or str(graph.graph.get("name") or "instance"),
        propositions=split_names(propositions), pos=positions or None, node_ids=node_ids or None, mission_hoa=mission_hoa,
    )

