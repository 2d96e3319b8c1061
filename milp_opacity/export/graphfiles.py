"""Instances as GraphML and as networkx node-link JSON, both ways.

GraphML holds only scalar attributes (networkx's writer refuses lists), so lists are
written as comma-separated text: node ``aps`` (``"gather,upload"``), graph
``observable``, ``decoys``, ``propositions``; positions as ``x``, ``y`` (``z``); a
non-string original node id as JSON text in ``node_id``.  The mission travels as graph
attributes (``initial``, ``formula``, ``optimize``, ``observation``, ``mission_hoa``).
Node-link JSON (``networkx.node_link_data``) keeps lists as lists.  Both read back into
the same instance (:func:`milp_opacity.load_instance` recognises them); a GraphML or
node-link file written by another tool is read the same way, its mission given by the
caller when it has none.
"""

from __future__ import annotations

import difflib
import io
import json
import reprlib
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import networkx as nx

from milp_opacity.errors import InstanceFileError
from milp_opacity.ts.annotations import plain
from milp_opacity.ts.instance import Instance

LIST_ATTRS = ("observable", "decoys", "propositions")
SCALAR_ATTRS = ("initial", "formula", "optimize", "observation", "mission_hoa")


def _mission_attrs(instance: Instance) -> dict[str, Any]:
    d = instance.to_dict()
    out = {k: d[k] for k in SCALAR_ATTRS if d.get(k) is not None}
    out.update({k: sorted(d[k]) if k != "decoys" else list(d[k]) for k in LIST_ATTRS if k in d})
    out["name"] = instance.name
    return out


def _graph(instance: Instance, lists: bool) -> nx.DiGraph:
    """The TS on state names with the instance's data as attributes (``lists=False``: GraphML-safe)."""
    attrs = _mission_attrs(instance)
    if not lists:
        attrs = {k: ",".join(v) if isinstance(v, list) else v for k, v in attrs.items()}
    g = nx.DiGraph(**attrs)
    for q, aps in instance.labels.items():
        node: dict[str, Any] = {"aps": sorted(aps) if lists else ",".join(sorted(aps))}
        xy = (instance.pos or {}).get(q)
        if xy is not None:
            if lists:
                node["pos"] = list(xy)
            else:
                node.update({k: float(c) for k, c in zip("xyz", xy)})
        if instance.node_ids and q in instance.node_ids:
            original = plain(instance.node_ids[q])
            node["node_id"] = original if lists else json.dumps(original)
        g.add_node(q, **node)
    for (s, t), w in instance.edges.items():  # type: ignore[union-attr]
        g.add_edge(s, t, weight=int(w))
    return g


def graphml_text(instance: Instance) -> str:
    buf = io.BytesIO()
    nx.write_graphml(_graph(instance, lists=False), buf)
    return buf.getvalue().decode()


def node_link(instance: Instance) -> dict[str, Any]:
    return nx.node_link_data(_graph(instance, lists=True), edges="edges")


def write_graphml(instance: Instance, path: str | Path) -> None:
    from milp_opacity.outputs import atomic_write

    atomic_write(path, graphml_text(instance), what="the GraphML file", error=InstanceFileError)


def write_node_link(instance: Instance, path: str | Path) -> None:
    from milp_opacity.outputs import atomic_write

    atomic_write(path, json.dumps(node_link(instance), indent=2) + "\n", what="the node-link file",
                 error=InstanceFileError)


# ---- reading ---------------------------------------------------------------------------
# networkx's own readers merge what they cannot hold: parallel edges (the last weight wins), nodes 1 and "1"
# (one state "1"), and an edge to an undeclared node adds that node.  Each is refused here, naming it.

NODE_ID_KINDS = "strings, integers, or lists of them (a grid's [i, j])"


def _names(value: Any) -> list[Any]:
    """Proposition names: a list as is (checked by Instance), a comma-separated text split (names hold no comma)."""
    if value is None or value == "":
        return []
    if isinstance(value, str):
        return [x.strip() for x in value.split(",") if x.strip()]
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _node_id(raw: Any, source: str) -> Any:
    """A node-link id as networkx reads it (lists become tuples); ids that do not round-trip are refused."""
    if isinstance(raw, list):
        return tuple(_node_id(x, source) for x in raw)
    if isinstance(raw, str) or (isinstance(raw, int) and not isinstance(raw, bool)):
        return raw
    raise InstanceFileError(f"{source}: node id {_short(raw)} cannot be a state; node ids are {NODE_ID_KINDS}")


def _flag(data: dict[str, Any], key: str, default: bool, source: str) -> bool:
    value = data.get(key, default)
    if not isinstance(value, bool):
        raise InstanceFileError(f"{source}: {key!r} is {_short(value)}; it must be true or false (a JSON "
                                "boolean, not a string)")
    return value


def _layout(nodes: list[tuple[Any, dict[str, Any]]], edges: list[tuple[Any, Any, dict[str, Any]]],
            directed: bool, attrs: dict[str, Any], source: str) -> dict[str, Any]:
    """The instance-file layout of a graph given as declared nodes and edges (both checked, nothing merged)."""
    from milp_opacity.ts.graphs import simple_edges, state_names

    names = state_names([n for n, _ in nodes], source)
    states, pos, ids = {}, {}, {}
    for n, data in nodes:
        q = names[n]
        states[q] = _names(data.get("aps"))
        xy = data.get("pos")
        if xy is None and "x" in data and "y" in data:
            xy = [data[k] for k in ("x", "y", "z") if k in data]  # GraphML's scalar coordinates
        if xy is not None:
            pos[q] = xy  # checked by Instance: [x, y] or [x, y, z], finite numbers
        if "node_id" in data:
            raw = data["node_id"]
            try:
                ids[q] = json.loads(raw) if isinstance(raw, str) else raw
            except ValueError:
                raise InstanceFileError(f"{source}: node {q!r}: node_id {_short(raw)} is not JSON text") from None
        elif not isinstance(n, str):
            ids[q] = plain(n)
    triples = []
    for s, t, data in edges:
        for end in (s, t):
            if end not in names:
                raise InstanceFileError(f"{source}: edge {_short(s)} -> {_short(t)}: {_short(end)} is not a declared "
                                        f"node{_suggest(end, names)}; every edge end must be a declared node")
        if "weight" not in data:
            raise InstanceFileError(f"{source}: edge {names[s]} -> {names[t]} has no 'weight' attribute; every edge "
                                    "needs one")
        triples.append((names[s], names[t], data["weight"]))
    out: dict[str, Any] = {"states": states, "edges": [list(e) for e in simple_edges(triples, directed, source)]}
    for k in SCALAR_ATTRS + ("name",):
        if attrs.get(k) not in (None, ""):
            out[k] = attrs[k]
    for k in LIST_ATTRS:
        if k in attrs:
            out[k] = _names(attrs[k])
    if pos:
        out["pos"] = pos
    if ids:
        out["node_ids"] = ids
    return out


def _short(value: Any) -> str:
    return reprlib.repr(value)


def _suggest(end: Any, names: dict[Any, str]) -> str:
    if not isinstance(end, str):
        return ""
    close = difflib.get_close_matches(end, [n for n in names if isinstance(n, str)], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _declared_graphml_nodes(text: str, source: str) -> list[str]:
    """The ``<node id=...>`` elements in document order (networkx adds undeclared edge ends silently)."""
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise InstanceFileError(f"{source}: not a readable GraphML file: {exc}") from None
    return [el.get("id", "") for el in root.iter() if el.tag == "node" or el.tag.endswith("}node")]


def layout_from_graphml(text: str, source: str) -> dict[str, Any]:
    try:
        g = nx.parse_graphml(text, force_multigraph=True)  # every edge, parallel ones included
    except Exception as exc:  # networkx raises several types (XML errors, NetworkXError)
        raise InstanceFileError(f"{source}: not a readable GraphML file: {exc}") from None
    declared = _declared_graphml_nodes(text, source)
    seen: set[str] = set()
    for n in declared:
        if n in seen:
            raise InstanceFileError(f"{source}: node {n!r} is declared twice; each <node> id must be unique")
        seen.add(n)
    nodes = [(n, dict(g.nodes[n])) for n in declared if n in g]
    edges = [(s, t, dict(d)) for s, t, d in g.edges(data=True)]
    return _layout(nodes, edges, g.is_directed(), dict(g.graph), source)


def is_node_link(data: Any) -> bool:
    return (isinstance(data, dict) and isinstance(data.get("nodes"), list) and "directed" in data
            and isinstance(data.get("edges", data.get("links")), list))


def layout_from_node_link(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Node-link JSON read directly (not through networkx, which merges parallel edges and ids 1 and "1")."""
    directed = _flag(data, "directed", False, source)
    _flag(data, "multigraph", False, source)
    attrs = data.get("graph") or {}
    if not isinstance(attrs, dict):
        raise InstanceFileError(f"{source}: 'graph' must be a mapping of graph attributes")
    nodes: list[tuple[Any, dict[str, Any]]] = []
    seen: set[Any] = set()
    for i, node in enumerate(data["nodes"]):
        if not isinstance(node, dict) or "id" not in node:
            raise InstanceFileError(f"{source}: node #{i} is {_short(node)}; each node is a mapping with an 'id'")
        n = _node_id(node["id"], source)
        if n in seen:
            raise InstanceFileError(f"{source}: node {_short(node['id'])} is declared twice; each id must be unique")
        seen.add(n)
        nodes.append((n, {k: v for k, v in node.items() if k != "id"}))
    edges = []
    for i, edge in enumerate(data["edges"] if "edges" in data else data["links"]):
        if not isinstance(edge, dict) or "source" not in edge or "target" not in edge:
            raise InstanceFileError(f"{source}: edge #{i} is {_short(edge)}; each edge is a mapping with 'source', "
                                    "'target' and 'weight'")
        s, t = _node_id(edge["source"], source), _node_id(edge["target"], source)
        edges.append((s, t, {k: v for k, v in edge.items() if k not in ("source", "target", "key")}))
    return _layout(nodes, edges, directed, attrs, source)
