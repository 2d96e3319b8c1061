"""The product ``P = T × B`` of the transition system with a Büchi automaton.

Labelling convention (docs/semantics.md): the automaton reads ``L(q)`` when the
run *enters* ``q``, the initial state included.  Product state ``(q, b)`` means
"the TS is at ``q`` and ``B`` is in ``b`` after reading ``L(r_0) … L(q)``".
Initial states: ``(q0, b)`` with ``b0 --L(q0)--> b``.  Edges:
``(q, b) -> (q', b')`` iff ``q -> q'`` in ``T`` and ``b --L(q')--> b'``; the
edge weight is ``w(q, q')``.  ``(q, b)`` is accepting iff ``b`` is.  Only the
part reachable from the initial states is built.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from milp_opacity import limits
from milp_opacity.buchi.translate import Buchi, buchi
from milp_opacity.ts.instance import Instance


@dataclass
class Product:
    instance: Instance
    automaton: Buchi
    nodes: list[tuple[str, int]]
    index: dict[tuple[str, int], int]
    initial: list[int]
    succ: list[list[int]]
    accepting: frozenset[int]
    _extra: dict[str, object] = field(default_factory=dict, repr=False)

    @property
    def num_states(self) -> int:
        return len(self.nodes)

    @property
    def num_edges(self) -> int:
        return sum(len(s) for s in self.succ)

    def ts_state(self, v: int) -> str:
        return self.nodes[v][0]

    def weight(self, u: int, v: int) -> int:
        return self.instance.weight(self.nodes[u][0], self.nodes[v][0])

    def label(self, v: int) -> frozenset[str]:
        return self.instance.label(self.nodes[v][0])

    def edges(self) -> list[tuple[int, int]]:
        return [(u, v) for u, vs in enumerate(self.succ) for v in vs]

    @cached_property
    def graph(self) -> nx.DiGraph:
        g = nx.DiGraph()
        for v, (q, b) in enumerate(self.nodes):
            g.add_node(v, ts=q, buchi=b, accepting=v in self.accepting, initial=v in self.initial)
        for u, v in self.edges():
            g.add_edge(u, v, weight=self.weight(u, v))
        return g

    @cached_property
    def pred(self) -> list[list[int]]:
        p: list[list[int]] = [[] for _ in self.nodes]
        for u, vs in enumerate(self.succ):
            for v in vs:
                p[v].append(u)
        return p

    @cached_property
    def adjacency(self) -> csr_matrix:
        """The successor lists as a sparse 0/1 matrix (row ``u``, column ``v`` for each arc), for scipy's graph routines."""
        n = len(self.nodes)
        lengths = np.fromiter((len(s) for s in self.succ), dtype=np.int64, count=n)
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lengths, out=indptr[1:])
        indices = np.fromiter((v for s in self.succ for v in s), dtype=np.int64, count=int(indptr[-1]))
        return csr_matrix((np.ones(len(indices), dtype=np.int8), indices, indptr), shape=(n, n))

    @cached_property
    def loop_components(self) -> dict[int, int]:
        """Node -> id of its strongly connected component, for components holding a cycle and an accepting node.

        Where every accepting loop lives.  Computed with scipy on :attr:`adjacency` (a networkx graph of a
        map-sized product took seconds to build); ids only tell components apart.  Nodes in increasing order.
        """
        accepting = np.zeros(len(self.nodes), dtype=bool)
        accepting[list(self.accepting)] = True
        labels = accepting_cycle_components(self.adjacency, accepting)
        keep = np.flatnonzero(labels >= 0)
        return dict(zip(keep.tolist(), labels[keep].tolist()))

    @cached_property
    def accepting_scc_nodes(self) -> frozenset[int]:
        """Nodes lying on some cycle through an accepting node (where any accepting loop lives)."""
        return frozenset(self.loop_components)

    @cached_property
    def reachable(self) -> frozenset[int]:
        """Nodes reachable from the initial nodes (all of them in a product built here; a guard for others)."""
        if not self.initial:
            return frozenset()
        seen = np.zeros(len(self.nodes), dtype=bool)
        for v in self.initial:
            if not seen[v]:
                seen[breadth_first_order(self.adjacency, v, directed=True, return_predecessors=False)] = True
        return frozenset(np.flatnonzero(seen).tolist())

    def sizes(self) -> dict[str, int]:
        return {
            "states": self.num_states,
            "edges": self.num_edges,
            "accepting": len(self.accepting),
            "initial": len(self.initial),
        }

    def dot_node(self, v: int) -> tuple[str, str]:
        """(label, extra attributes) of node ``v`` in :meth:`to_dot` (products built on this one refine it)."""
        q, b = self.nodes[v]
        return f"({q},{b})\\n{','.join(sorted(self.label(v)))}", ""

    def to_dot(self) -> str:
        lines = ["digraph product {", "  rankdir=LR;"]
        for v in range(self.num_states):
            shape = "doublecircle" if v in self.accepting else "circle"
            label, extra = self.dot_node(v)
            lines.append(f'  n{v} [label="{label}", shape={shape}{extra}];')
        for v in self.initial:
            lines.append(f"  init{v} [shape=point]; init{v} -> n{v};")
        for u, v in self.edges():
            lines.append(f'  n{u} -> n{v} [label="{self.weight(u, v)}"];')
        lines.append("}")
        return "\n".join(lines)


def accepting_cycle_components(adj: csr_matrix, accepting: np.ndarray) -> np.ndarray:
    """Per node of the digraph ``adj``: its strongly connected component's id if that component holds a cycle
    (two nodes or more, or a self-loop) and an ``accepting`` node, else -1 (scipy; linear in the graph)."""
    n = adj.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    ncomp, labels = connected_components(adj, directed=True, connection="strong")
    rows = np.repeat(np.arange(n), np.diff(adj.indptr))
    cyclic = np.bincount(labels, minlength=ncomp) >= 2
    cyclic[labels[rows[adj.indices == rows]]] = True  # a self-loop is a cycle
    hit = np.zeros(ncomp, dtype=bool)
    hit[labels[accepting]] = True
    return np.where((cyclic & hit)[labels], labels, -1)


def build_product(instance: Instance, formula: str) -> Product:
    """``T × B(formula)``, reachable part, cached on the instance (solvers and the checker share it; built once
    when several threads ask)."""
    return instance.cached(f"product:{formula}", lambda: _explore(instance, formula))  # type: ignore[no-any-return]


def _explore(instance: Instance, formula: str) -> Product:
    aut = buchi(formula)
    nodes: list[tuple[str, int]] = []
    index: dict[tuple[str, int], int] = {}

    def node(q: str, b: int) -> int:
        key2 = (q, b)
        if key2 not in index:
            index[key2] = len(nodes)
            nodes.append(key2)
            queue.append(index[key2])
        return index[key2]

    def step(b: int, q: str) -> tuple[int, ...]:
        return aut.moves(b, instance.label(q))

    queue: deque[int] = deque()
    initial = [node(instance.initial, b) for b in step(aut.initial, instance.initial)]
    succ: list[list[int]] = []
    deadline = limits.current()
    while queue:
        u = queue.popleft()
        if u % 1024 == 0:
            deadline.check("product construction")
        q, b = nodes[u]
        while len(succ) <= u:
            succ.append([])
        outs = []
        for q2 in instance.successors[q]:
            for b2 in step(b, q2):
                outs.append(node(q2, b2))
        succ[u] = outs
    while len(succ) < len(nodes):
        succ.append([])
    acc = frozenset(v for v, (_, b) in enumerate(nodes) if b in aut.accepting)
    return Product(instance, aut, nodes, index, initial, succ, acc)
