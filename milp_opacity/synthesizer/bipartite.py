"""The bipartite synthesizer of the paper's Definition 2, over ``P = T × B'``.

``B'`` is the Büchi automaton of the decoy mission ``φ ∧ GF π ∧ GF γ``.  The
synthesizer is an observer of ``P``: its states are *information states*, sets
of product states the robot may be in given what the intruder has seen.

* A **Y-state** is entered right after an observable label: every member ``v``
  has the same observation ``o(v) = L(q) ∩ Π_o ≠ ∅`` (the letter just seen).
* A **Z-state** is entered after unobservable (or empty) labels: it is the
  unobservable reach ``UR(y)`` of a Y-state, i.e. ``y`` closed under product
  transitions into states whose observation is empty.
* ``y --ε--> UR(y)`` and ``z --o--> NX(z, o)``, where ``NX(z, o)`` is the set of
  successors of members of ``z`` whose observation is exactly ``o``.
* The initial Y-states come from the π-states (the paper starts the observer
  at π so that a cycle of the synthesizer is a surveillance round): the
  reachable product states whose TS state carries ``π``, grouped by their
  observation.  When ``π`` is unobservable such a group may carry the empty
  observation; that is the only way a Y-state has an empty letter.

Information states are sets, so a synthesizer cycle stands for an
*observation pattern*, not for one run; :meth:`Synthesizer.threaded_cycles`
recovers the concrete product cycles that follow a pattern (every synthesizer
edge carries the product transitions, with their weights, that realise it).
All interpretations of the paper are listed in ``docs/algorithm1.md``.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import networkx as nx

from milp_opacity.errors import OptionError
from milp_opacity.product.product import Product, build_product
from milp_opacity.ts.instance import Instance

Transition = tuple[int, int, int]  # (product source, product target, TS weight)
Node = tuple[str, int]  # ("Y", i) or ("Z", j): a node of the synthesizer graph


@dataclass(frozen=True)
class SynthCycle:
    """A cycle of the synthesizer, given by its Y-states in order.

    ``letters[i]`` is the observation on the edge ``UR(ys[i]) --letters[i]--> ys[i+1]``
    (indices mod ``len(ys)``).  Z-states may repeat along a cycle (two Y-states
    can have the same unobservable reach), which is why cycles are taken over
    Y-states: ``zs[i] = UR(ys[i])``.
    """

    ys: tuple[int, ...]
    zs: tuple[int, ...]
    letters: tuple[frozenset[str], ...]

    def __len__(self) -> int:
        return len(self.ys)

    def nodes(self) -> list[Node]:
        """The alternating Y/Z walk ``y0 z0 y1 z1 …`` of the bipartite graph."""
        out: list[Node] = []
        for y, z in zip(self.ys, self.zs):
            out += [("Y", y), ("Z", z)]
        return out


@dataclass
class Synthesizer:
    """The bipartite synthesizer for one decoy ``γ``: Y/Z information states and the edges between them.

    ``y_states[i]`` / ``z_states[j]`` are frozensets of product-state ids of
    ``product`` (``product.nodes[v] = (q, b)``).  ``yz[i] = j`` is the ε-edge
    ``y_i → UR(y_i) = z_j`` and ``yz_transitions[i]`` the unobservable product
    transitions inside ``z_j``; ``zy[j]`` maps each letter ``o`` to the Y-state
    ``NX(z_j, o)`` and ``zy_transitions[(j, o)]`` lists the product transitions
    that realise it.
    """

    instance: Instance
    gamma: str
    product: Product
    y_states: list[frozenset[int]]
    y_letters: list[frozenset[str]]
    z_states: list[frozenset[int]]
    initial: list[int]
    yz: list[int]
    zy: list[dict[frozenset[str], int]]
    yz_transitions: list[list[Transition]]
    zy_transitions: dict[tuple[int, frozenset[str]], list[Transition]]
    _extra: dict[str, Any] = field(default_factory=dict, repr=False)

    # ---- sizes and views ---------------------------------------------------
    @property
    def num_edges(self) -> int:
        return len(self.yz) + sum(len(d) for d in self.zy)

    def sizes(self) -> dict[str, int]:
        return {"Y": len(self.y_states), "Z": len(self.z_states), "edges": self.num_edges}

    def observation(self, v: int) -> frozenset[str]:
        """``o(v) = L(q) ∩ Π_o`` of a product state."""
        return self.instance.observed(self.product.ts_state(v))

    def state_name(self, v: int) -> str:
        q, b = self.product.nodes[v]
        return f"({q},{b})"

    def members(self, node: Node) -> frozenset[int]:
        kind, i = node
        return self.y_states[i] if kind == "Y" else self.z_states[i]

    def members_named(self, node: Node) -> set[tuple[str, int]]:
        """The members of an information state as ``(TS state, Büchi state)`` pairs (handy in tests)."""
        return {self.product.nodes[v] for v in self.members(node)}

    @cached_property
    def graph(self) -> nx.DiGraph:
        """The bipartite graph: nodes ``("Y", i)`` / ``("Z", j)``; edges carry kind, letter and transitions."""
        g = nx.DiGraph(gamma=self.gamma)
        for i, ys in enumerate(self.y_states):
            g.add_node(("Y", i), kind="Y", states=sorted(ys), observation=sorted(self.y_letters[i]),
                       initial=i in self.initial)
        for j, zs in enumerate(self.z_states):
            g.add_node(("Z", j), kind="Z", states=sorted(zs))
        for i, j in enumerate(self.yz):
            g.add_edge(("Y", i), ("Z", j), kind="UR", observation=[], transitions=self.yz_transitions[i])
        for j, d in enumerate(self.zy):
            for o, i in d.items():
                tr = self.zy_transitions[(j, o)]
                g.add_edge(("Z", j), ("Y", i), kind="NX", observation=sorted(o), transitions=tr,
                           min_weight=min(w for _, _, w in tr), max_weight=max(w for _, _, w in tr))
        return g

    @cached_property
    def y_graph(self) -> nx.DiGraph:
        """Y-states only: ``y_i → y_k`` iff ``NX(UR(y_i), o) = y_k`` for some letter ``o`` (edge attr ``observation``)."""
        g = nx.DiGraph()
        g.add_nodes_from(range(len(self.y_states)))
        for i, j in enumerate(self.yz):
            for o, k in self.zy[j].items():
                g.add_edge(i, k, observation=o)
        return g

    # ---- export -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        def named(states: frozenset[int]) -> list[list[Any]]:
            return [list(self.product.nodes[v]) for v in sorted(states)]

        def tr(ts: list[Transition]) -> list[list[Any]]:
            return [[list(self.product.nodes[u]), list(self.product.nodes[v]), w] for u, v, w in ts]

        return {
            "gamma": self.gamma,
            "formula": self.instance.decoy_mission(self.gamma),
            "sizes": self.sizes(),
            "product_sizes": self.product.sizes(),
            "initial": [f"Y{i}" for i in self.initial],
            "Y": {f"Y{i}": {"states": named(s), "observation": sorted(self.y_letters[i])}
                  for i, s in enumerate(self.y_states)},
            "Z": {f"Z{j}": {"states": named(s)} for j, s in enumerate(self.z_states)},
            "edges": [{"source": f"Y{i}", "target": f"Z{j}", "kind": "UR", "observation": [],
                       "transitions": tr(self.yz_transitions[i])} for i, j in enumerate(self.yz)]
            + [{"source": f"Z{j}", "target": f"Y{i}", "kind": "NX", "observation": sorted(o),
                "transitions": tr(self.zy_transitions[(j, o)])}
               for j, d in enumerate(self.zy) for o, i in d.items()],
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    def to_dot(self) -> str:
        """Graphviz text: Y-states as boxes, Z-states as ellipses, members as ``(q,b)``."""
        lines = [f'digraph synthesizer_{_dot_id(self.gamma)} {{', "  rankdir=LR;"]
        for i, ys in enumerate(self.y_states):
            members = "\\n".join(self.state_name(v) for v in sorted(ys))
            obs = "{" + ",".join(sorted(self.y_letters[i])) + "}"
            style = ", style=bold" if i in self.initial else ""
            lines.append(f'  Y{i} [shape=box{style}, label="Y{i} {obs}\\n{members}"];')
        for j, zs in enumerate(self.z_states):
            members = "\\n".join(self.state_name(v) for v in sorted(zs))
            lines.append(f'  Z{j} [shape=ellipse, label="Z{j}\\n{members}"];')
        for i in self.initial:
            lines.append(f"  init{i} [shape=point]; init{i} -> Y{i};")
        for i, j in enumerate(self.yz):
            lines.append(f'  Y{i} -> Z{j} [label="UR", style=dashed];')
        for j, d in enumerate(self.zy):
            for o, i in d.items():
                lines.append(f'  Z{j} -> Y{i} [label="{",".join(sorted(o))}"];')
        lines.append("}")
        return "\n".join(lines)

    # ---- cycles ---------------------------------------------------------------
    def cycles(self, length_bound: int | None = None) -> Iterator[SynthCycle]:
        """Simple cycles of the synthesizer (over its Y-states), lazily, shortest-first is *not* guaranteed."""
        g = self.y_graph
        for cyc in nx.simple_cycles(g, length_bound=length_bound):
            ys = tuple(cyc)
            n = len(ys)
            letters = tuple(g.edges[ys[i], ys[(i + 1) % n]]["observation"] for i in range(n))
            yield SynthCycle(ys, tuple(self.yz[y] for y in ys), letters)

    def lifted_graph(self, cycle: SynthCycle, laps: int = 1) -> nx.DiGraph:
        """The product states threaded along ``cycle``: node ``(i, v)`` with ``v ∈ UR(ys[i mod n])``.

        Edges: unobservable product transitions inside position ``i`` and the
        transitions of the ``i``-th NX edge into position ``i + 1``.  A cycle of
        this graph that crosses positions is a product cycle whose observation
        word is ``letters`` repeated.  ``laps > 1`` unrolls the pattern, so that a
        product state may occur once per lap (a simple cycle of the unrolled
        graph can be a non-simple closed walk of the product).
        """
        g = nx.DiGraph()
        n = len(cycle)
        m = n * laps
        for i in range(m):
            y, z, o = cycle.ys[i % n], cycle.zs[i % n], cycle.letters[i % n]
            for u, v, w in self.yz_transitions[y]:
                g.add_edge((i, u), (i, v), weight=w)
            for v in self.z_states[z]:
                g.add_node((i, v))
            for u, v, w in self.zy_transitions[(z, o)]:
                g.add_edge((i, u), ((i + 1) % m, v), weight=w)
        return g

    def threaded_cycles(self, cycle: SynthCycle, length_bound: int | None = None, *, laps: int = 1,
                        include_silent: bool = False) -> Iterator[tuple[int, ...]]:
        """Concrete product cycles that follow ``cycle`` (simple cycles of :meth:`lifted_graph` that cross it).

        A product cycle is given as the tuple of its product states (a closed
        walk of the product: a state may occur twice at different positions of
        the pattern).  Cycles that stay inside one Z-state (no observable
        letter at all) are skipped unless ``include_silent`` (see
        :meth:`silent_cycles`).  The same product cycle may come back rotated
        or from another synthesizer cycle: callers deduplicate.
        """
        g = self.lifted_graph(cycle, laps)
        for cyc in nx.simple_cycles(g, length_bound=length_bound):
            # Only NX edges enter observable states, so a cycle with no observable state never left its Z-state.
            if include_silent or any(self.observation(v) for _, v in cyc):
                yield tuple(v for _, v in cyc)

    def silent_cycles(self, length_bound: int | None = None) -> Iterator[tuple[int, ...]]:
        """Product cycles with no observable state that lie inside some Z-state (unobservable loops)."""
        inside = frozenset().union(*self.z_states) if self.z_states else frozenset()
        g = nx.DiGraph()
        for v in inside:
            if not self.observation(v):
                for w in self.product.succ[v]:
                    if w in inside and not self.observation(w):
                        g.add_edge(v, w)
        for cyc in nx.simple_cycles(g, length_bound=length_bound):
            yield tuple(cyc)


def _dot_id(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text)


def unobservable_reach(product: Product, states: frozenset[int], observed: list[frozenset[str]]) -> tuple[
        frozenset[int], list[Transition]]:
    """``UR(S)``: ``S`` closed under transitions into states with empty observation, and those transitions."""
    seen = set(states)
    queue = deque(sorted(states))
    trans: list[Transition] = []
    while queue:
        u = queue.popleft()
        for v in product.succ[u]:
            if observed[v]:
                continue
            trans.append((u, v, product.weight(u, v)))
            if v not in seen:
                seen.add(v)
                queue.append(v)
    return frozenset(seen), trans


def observable_reach(product: Product, states: frozenset[int], observed: list[frozenset[str]]) -> dict[
        frozenset[str], list[Transition]]:
    """``NX(S, o)`` for every letter ``o ≠ ∅``: the transitions out of ``S`` into states observed as ``o``."""
    out: dict[frozenset[str], list[Transition]] = {}
    for u in sorted(states):
        for v in product.succ[u]:
            o = observed[v]
            if o:
                out.setdefault(o, []).append((u, v, product.weight(u, v)))
    return out


def build_synthesizer(instance: Instance, gamma: str) -> Synthesizer:
    """The synthesizer over ``T × B(φ ∧ GF π ∧ GF γ)``, explored from the π-states (cached on the instance)."""
    if gamma not in instance.decoys:  # type: ignore[operator]
        raise OptionError(f"gamma {gamma!r} is not a decoy candidate of the instance; candidates: "
                          + ", ".join(instance.decoys))  # type: ignore[arg-type]
    return instance.cached(f"synthesizer:{gamma}", lambda: _explore(instance, gamma))  # type: ignore[no-any-return]


def _explore(instance: Instance, gamma: str) -> Synthesizer:
    product = build_product(instance, instance.decoy_mission(gamma))
    observed = [instance.observed(q) for q, _ in product.nodes]
    pi = instance.optimize

    y_states: list[frozenset[int]] = []
    y_letters: list[frozenset[str]] = []
    y_index: dict[frozenset[int], int] = {}
    z_states: list[frozenset[int]] = []
    z_index: dict[frozenset[int], int] = {}
    yz: list[int] = []
    yz_tr: list[list[Transition]] = []
    zy: list[dict[frozenset[str], int]] = []
    zy_tr: dict[tuple[int, frozenset[str]], list[Transition]] = {}
    todo: deque[int] = deque()

    def add_y(states: frozenset[int], letter: frozenset[str]) -> int:
        if states not in y_index:
            y_index[states] = len(y_states)
            y_states.append(states)
            y_letters.append(letter)
            todo.append(y_index[states])
        return y_index[states]

    groups: dict[frozenset[str], set[int]] = {}
    for v, (q, _) in enumerate(product.nodes):
        if pi in instance.label(q):
            groups.setdefault(observed[v], set()).add(v)
    initial = [add_y(frozenset(s), o) for o, s in sorted(groups.items(), key=lambda kv: sorted(kv[0]))]

    while todo:
        i = todo.popleft()
        z, trans = unobservable_reach(product, y_states[i], observed)
        if z not in z_index:
            z_index[z] = len(z_states)
            z_states.append(z)
            zy.append({})
            j = z_index[z]
            for o, tr in sorted(observable_reach(product, z, observed).items(), key=lambda kv: sorted(kv[0])):
                target = frozenset(v for _, v, _ in tr)
                k = add_y(target, o)
                zy[j][o] = k
                zy_tr[(j, o)] = tr
        assert len(yz) == i, "Y-states are expanded in index order"
        yz.append(z_index[z])
        yz_tr.append(trans)
    return Synthesizer(instance, gamma, product, y_states, y_letters, z_states, initial, yz, zy, yz_tr, zy_tr)
