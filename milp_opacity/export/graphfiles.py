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

import io
import json
from pathlib import Path
from typing import Any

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


def _names(value: Any) -> list[str]:
    if value is None or value == "":
        return []
    if isinstance(value, str):
        return [x.strip() for x in value.split(",") if x.strip()]
    return [str(x) for x in value]


def _layout_from_graph(g: nx.Graph, source: str) -> dict[str, Any]:
    from milp_opacity.ts.graphs import state_name

    if g.is_multigraph():
        g = nx.DiGraph(g) if g.is_directed() else nx.Graph(g)
    states, pos, ids = {}, {}, {}
    for n, data in g.nodes(data=True):
        q = state_name(n)
        states[q] = _names(data.get("aps"))
        xy = data.get("pos") or [data[k] for k in ("x", "y", "z") if k in data]
        if len(xy) >= 2:
            pos[q] = list(xy)
        if "node_id" in data:
            raw = data["node_id"]
            ids[q] = json.loads(raw) if isinstance(raw, str) else raw
    edges = []
    for s, t, data in g.edges(data=True):
        if "weight" not in data:
            raise InstanceFileError(f"{source}: edge {s} -> {t} has no 'weight' attribute; every edge needs one")
        edges.append([state_name(s), state_name(t), data["weight"]])
        if not g.is_directed() and s != t:
            edges.append([state_name(t), state_name(s), data["weight"]])
    out: dict[str, Any] = {"states": states, "edges": edges}
    for k in SCALAR_ATTRS + ("name",):
        if g.graph.get(k) not in (None, ""):
            out[k] = g.graph[k]
    for k in LIST_ATTRS:
        if k in g.graph:
            out[k] = _names(g.graph[k])
    if pos:
        out["pos"] = pos
    if ids:
        out["node_ids"] = ids
    return out


def layout_from_graphml(text: str, source: str) -> dict[str, Any]:
    try:
        g = nx.parse_graphml(text)
    except Exception as exc:  # networkx raises several types (XML errors, NetworkXError)
        raise InstanceFileError(f"{source}: not a readable GraphML file: {exc}") from None
    return _layout_from_graph(g, source)


def is_node_link(data: Any) -> bool:
    return (isinstance(data, dict) and isinstance(data.get("nodes"), list) and "directed" in data
            and isinstance(data.get("edges", data.get("links")), list))


def layout_from_node_link(data: dict[str, Any], source: str) -> dict[str, Any]:
    key = "edges" if "edges" in data else "links"
    try:
        g = nx.node_link_graph(data, edges=key)
    except Exception as exc:
        raise InstanceFileError(f"{source}: not a readable node-link graph: {exc}") from None
    return _layout_from_graph(g, source)
