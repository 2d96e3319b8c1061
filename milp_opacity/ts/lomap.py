"""LOMAP's transition-system YAML (``!Ts`` files), read safely, as an instance-file layout.

LOMAP (the LTL Optimal Multi-agent Planner) stores a weighted transition system as a
YAML document tagged ``!Ts``::

    !Ts
    name: robot_1
    multi: true          # parallel edges allowed (a networkx MultiDiGraph)
    directed: true
    init: [u1]           # initial state(s)
    final: []
    graph:
      nodes:
        u1: {prop: !!set {upload: null}}    # the propositions true at the node
        '4': {}
      edges:
      - [u1, '4', {control: ufl, weight: 2}]

It carries no mission: the formula, ``π``, the observable propositions and the decoys come
from the caller (``load_instance(path, formula=..., ...)``, CLI ``--formula`` ...).  The file
is parsed with PyYAML's *safe* loader extended by exactly the tags such files use
(``!Ts``, ``!!set``, ``!!python/tuple``); nothing is executed and LOMAP is not needed.
Node positions (``location``/``position``/``pos`` node attributes) become ``pos``;
non-string node ids keep their original value in ``node_ids``.  The edge attribute
``control`` (LOMAP's action name) is not used.  Parallel edges with equal weights are one
edge; with different weights they cannot be represented (the TS is a simple digraph)
and are refused.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from pathlib import Path
from typing import Any

import yaml

from milp_opacity.errors import InstanceError, InstanceFileError
from milp_opacity.files import CheckedLoader
from milp_opacity.ts.annotations import plain

POSITION_ATTRS = ("location", "position", "pos")


class LomapDocument(dict):  # type: ignore[type-arg]
    """The mapping of a YAML document tagged ``!<tag>`` (LOMAP's ``!Ts``, ``!Markov``, ...)."""

    def __init__(self, tag: str, data: Mapping[Any, Any]) -> None:
        super().__init__(data)
        self.tag = tag


class Loader(CheckedLoader):
    """Safe YAML plus the tags LOMAP writes; every other ``!tag`` is kept as a :class:`LomapDocument`."""


def _tagged(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> Any:
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(None, None, f"the tag !{suffix} must mark a mapping", node.start_mark)
    return LomapDocument(suffix, loader.construct_mapping(node, deep=True))


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple[Any, ...]:
    return tuple(loader.construct_sequence(node, deep=True))  # type: ignore[arg-type]


Loader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)
Loader.add_multi_constructor("!", _tagged)


def yaml_load(text: str) -> Any:
    """``yaml.safe_load`` that also reads LOMAP's tags (and only those)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 - a SafeLoader subclass


def is_lomap(data: Any) -> bool:
    return isinstance(data, LomapDocument)


def _props(raw: Any, node: Any, source: str) -> list[str]:
    if raw is None:
        return []
    if isinstance(raw, str):
        return [raw]
    if isinstance(raw, (set, frozenset, list, tuple, Mapping)):
        names = list(raw)
        for n in names:
            if not isinstance(n, str):
                raise InstanceFileError(f"{source}: node {node!r}: proposition {n!r} is not a name")
        return sorted(names)
    raise InstanceFileError(f"{source}: node {node!r}: 'prop' is {raw!r}; expected a set of proposition names")


def _initial(doc: Mapping[str, Any], source: str) -> Any:
    init = doc.get("init")
    nodes = [init] if isinstance(init, (str, int)) else list(init or [])
    if len(nodes) != 1:
        raise InstanceFileError(f"{source}: 'init' lists {len(nodes)} states {nodes!r}; milp_opacity plans from "
                                "exactly one initial state (keep one in 'init')")
    return nodes[0]


def _edges(doc_edges: Any, names: Mapping[Any, str], directed: bool, source: str) -> list[list[Any]]:
    weights: dict[tuple[str, str], Any] = {}
    for i, e in enumerate(doc_edges or []):
        if not isinstance(e, (list, tuple)) or len(e) not in (2, 3):
            raise InstanceFileError(f"{source}: edge #{i} is {e!r}; LOMAP edges are [source, target, {{weight: w}}]")
        u, v = e[0], e[1]
        attrs = e[2] if len(e) == 3 and isinstance(e[2], Mapping) else {}
        for end in (u, v):
            if not isinstance(end, Hashable) or end not in names:
                raise InstanceFileError(f"{source}: edge {u!r} -> {v!r}: {end!r} is not a node of the graph")
        if "weight" not in attrs:
            raise InstanceFileError(f"{source}: edge {u!r} -> {v!r} has no weight; every edge needs one "
                                    "(travel time, a positive integer)")
        pairs = [(names[u], names[v])] + ([(names[v], names[u])] if not directed and u != v else [])
        for pair in pairs:
            w = attrs["weight"]
            if pair in weights and weights[pair] != w:
                raise InstanceFileError(
                    f"{source}: parallel edges {pair[0]} -> {pair[1]} with weights {weights[pair]!r} and {w!r}: "
                    "milp_opacity's transition system has one edge per pair; keep one, or route one through an "
                    "extra state")
            weights[pair] = w
    return [[s, t, w] for (s, t), w in weights.items()]


def _flag(doc: Mapping[str, Any], key: str, source: str) -> bool:
    """A boolean key: YAML's true/false only (the string "false" is truthy to ``bool``; never guess)."""
    value = doc.get(key, True)
    if not isinstance(value, bool):
        raise InstanceFileError(f"{source}: {key!r} is {value!r}; it must be true or false (a YAML boolean, "
                                "not a quoted string)")
    return value


def lomap_layout(doc: LomapDocument, source: str) -> dict[str, Any]:
    """The instance-file layout of a LOMAP ``!Ts`` document, without the mission keys."""
    from milp_opacity.ts.graphs import state_names

    if doc.tag != "Ts":
        raise InstanceFileError(f"{source}: a LOMAP !{doc.tag} document is not a transition system; "
                                "milp_opacity reads LOMAP's !Ts files")
    graph = doc.get("graph")
    if not isinstance(graph, Mapping) or not isinstance(graph.get("nodes", {}), Mapping):
        raise InstanceFileError(f"{source}: a LOMAP !Ts file needs 'graph: {{nodes: {{...}}, edges: [...]}}'")
    nodes: Mapping[Any, Any] = graph.get("nodes") or {}
    if not nodes:
        raise InstanceFileError(f"{source}: the LOMAP transition system has no nodes")
    try:
        names = state_names(nodes, source)
    except InstanceError as exc:
        raise InstanceFileError(str(exc)) from None
    states, pos = {}, {}
    for node, attrs in nodes.items():
        attrs = attrs or {}
        states[names[node]] = _props(attrs.get("prop"), node, source)
        xy = next((attrs[k] for k in POSITION_ATTRS if k in attrs), None)
        if xy is not None:
            pos[names[node]] = list(xy)
    _flag(doc, "multi", source)  # read for its check only: parallel edges are handled in _edges either way
    init = _initial(doc, source)
    if init not in names:
        raise InstanceFileError(f"{source}: initial state {init!r} is not a node of the graph")
    out: dict[str, Any] = {
        "name": str(doc.get("name") or Path(source).stem),
        "initial": names[init],
        "states": states,
        "edges": _edges(graph.get("edges"), names, _flag(doc, "directed", source), source),
    }
    if pos:
        out["pos"] = pos
    ids = {q: plain(node) for node, q in names.items() if not isinstance(node, str)}
    if ids:
        out["node_ids"] = ids
    return out
