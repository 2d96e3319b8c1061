"""The map compressed to its stations, with every achievable travel time between them.

A *station* is a state whose label carries a proposition the problem can see (the formula's, ``π``, the
observable ones, the decoys), plus the initial state; every other state is *unlabelled*: the automaton
reads the empty letter there, the intruder sees nothing, no gap opens or closes.  So a run is a sequence
of stations joined by unlabelled stretches, and of a stretch only three things matter: its ends, its
weight, and what it does to the automaton — which depends only on the *class* of its number of
unlabelled states (:class:`~milp_opacity.reduce.relations.EmptyWordClasses`).  An :class:`Arc`
``(s, t, c)`` carries the set of **every** weight of such a stretch (a
:class:`~milp_opacity.reduce.periods.UPSet`, exact for every weight: equal periods need padding, not
only shortest paths) and the automaton relation of reading it and then ``t``'s label.

This is a reduction with its inverse: :meth:`StationGraph.realize` turns an arc and one of its weights
back into a concrete walk of the transition system of exactly that weight, which is how every plan the
station engine finds becomes a TS run (certified on the original TS).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from milp_opacity.buchi.translate import Buchi
from milp_opacity.errors import UnsupportedError
from milp_opacity.reduce.digraph import WeightedDigraph
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.relations import EmptyWordClasses, Relation
from milp_opacity.reduce.walks import MAX_LIMIT, WalkWeights, walk_weights_until_certified
from milp_opacity.ts.instance import Instance

DEFAULT_LIMIT = 200_000
"""First horizon of the unlabelled-stretch recurrences (they stop as soon as they have certified their periodic
tails, on maps near the map's diameter); one not certified below it runs again with four times the horizon, up to
:data:`~milp_opacity.reduce.walks.MAX_LIMIT`, before the station engine gives way."""


@dataclass(frozen=True)
class Arc:
    """Unlabelled stretches from station ``src`` to station ``dst`` whose number of unlabelled states is in
    class ``cls`` (0: a direct edge, when ``ε`` is not the identity), with every weight they can have."""

    src: int
    dst: int
    cls: int
    weights: UPSet
    relation: Relation  # reading the stretch, then dst's label


def relevant_propositions(inst: Instance, aut: Buchi) -> frozenset[str]:
    """Propositions any part of the problem can see: the automaton's, π, the observable ones, the decoys."""
    return frozenset(aut.aps) | {inst.optimize} | frozenset(inst.observable) | frozenset(inst.decoys)  # type: ignore[arg-type]


@dataclass
class StationGraph:
    """Stations, arcs between them, and the walks behind each arc (see the module docstring)."""

    instance: Instance
    automaton: Buchi
    stations: list[str]
    index: dict[str, int]
    arcs: list[Arc]
    out_arcs: list[list[int]]
    classes: EmptyWordClasses
    step: list[Relation]  # step[t]: reading station t's label
    initial_states: int  # automaton states after reading L(q0) (bitmask)
    unlabelled: list[str]
    exact_upto: int | None  # None: every weight set is exact; else only up to this weight
    _walks: dict[int, WalkWeights] = field(default_factory=dict, repr=False)
    _layer: dict[tuple[str, int], int] = field(default_factory=dict, repr=False)
    _direct: dict[tuple[int, int], int] = field(default_factory=dict, repr=False)

    @property
    def initial(self) -> int:
        return self.index[self.instance.initial]

    def label(self, s: int) -> frozenset[str]:
        return self.instance.label(self.stations[s])

    def sizes(self) -> dict[str, int]:
        return {"stations": len(self.stations), "arcs": len(self.arcs), "unlabelled_states": len(self.unlabelled),
                "empty_word_classes": len(self.classes)}

    def realizations(self, arc: int, w: int, k: int = 1) -> list[list[str]]:
        """Up to ``k`` different TS walks for ``arc`` of weight exactly ``w``: their states after ``src``, ``dst`` last."""
        a = self.arcs[arc]
        if w not in a.weights:
            raise ValueError(f"weight {w} is not achievable on arc {arc}")
        out: list[list[str]] = []
        if a.cls == 0 and self._direct.get((a.src, a.dst)) == w:
            out.append([self.stations[a.dst]])
        ww = self._walks.get(a.src)
        t = self.stations[a.dst]
        if ww is not None:
            for u in self._preds_unlabelled(t):
                if len(out) >= k:
                    break
                node = self._layer.get((u, a.cls))
                rest = w - self.instance.weight(u, t)
                if node is None or rest < 0 or node not in ww.targets:
                    continue
                for walk in ww.walks(node, rest, k - len(out)):
                    out.append([self._layer_state(x) for x in walk.nodes] + [t])
        if not out:  # pragma: no cover - the weight set says some walk exists
            raise AssertionError(f"arc {arc} has weight {w} but no walk realises it")
        return out[:k]

    def realize(self, arc: int, w: int, alt: bool = False) -> list[str]:
        """One TS walk for ``arc`` of weight ``w`` (``alt``: a second, different one, if there is one)."""
        walks = self.realizations(arc, w, 2 if alt else 1)
        return walks[-1]

    def has_two_realizations(self, arc: int, w: int) -> bool:
        """Are there two different TS walks for ``arc`` with weight ``w``? (Loops can then be made primitive.)"""
        return len(self.realizations(arc, w, 2)) >= 2

    def _direct_class(self) -> int:
        return 0

    def _preds_unlabelled(self, t: str) -> list[str]:
        return [u for u in self._pred.get(t, [])]

    def _layer_state(self, node: int) -> str:
        return self.unlabelled[node // len(self.classes)]

    @property
    def _pred(self) -> dict[str, list[str]]:
        cached = getattr(self, "_pred_cache", None)
        if cached is None:
            unl = set(self.unlabelled)
            cached = {}
            for (u, v) in self.instance.edges:  # type: ignore[union-attr]
                if u in unl and v in self.index:
                    cached.setdefault(v, []).append(u)
            self._pred_cache = cached
        return cached


def build_station_graph(inst: Instance, aut: Buchi, *, limit: int | None = None) -> StationGraph:
    """Compress ``inst`` to its stations for the automaton ``aut`` (see the module docstring)."""
    horizon0 = DEFAULT_LIMIT if limit is None else limit
    relevant = relevant_propositions(inst, aut)
    stations = [q for q in inst.states if q == inst.initial or inst.label(q) & relevant]
    index = {q: i for i, q in enumerate(stations)}
    unlabelled = [q for q in inst.states if q not in index]
    uidx = {q: i for i, q in enumerate(unlabelled)}
    classes = EmptyWordClasses.of(aut)
    k = len(classes)
    step = [Relation.letter(aut, inst.label(q) & frozenset(aut.aps)) for q in stations]
    init = 0
    for b in aut.successors(aut.initial, inst.label(inst.initial) & frozenset(aut.aps)):
        init |= 1 << b
    # the unlabelled part, layered by the class of the number of unlabelled states passed so far
    layer: dict[tuple[str, int], int] = {(q, c): uidx[q] * k + c for q in unlabelled for c in range(k)}
    g = WeightedDigraph(len(unlabelled) * k)
    succ = inst.successors
    for u in unlabelled:
        for v in succ[u]:
            if v in uidx:
                w = inst.weight(u, v)
                for c in range(k):
                    g.add_arc(layer[(u, c)], layer[(v, classes.next(c))], w)
    into: dict[int, list[tuple[str, int]]] = {}  # station t -> [(unlabelled predecessor, weight into t)]
    for (u, v), w in inst.edges.items():  # type: ignore[union-attr]
        if u in uidx and v in index:
            into.setdefault(index[v], []).append((u, w))
    targets = sorted({layer[(u, c)] for lst in into.values() for u, _ in lst for c in range(k)})
    weights: dict[tuple[int, int, int], UPSet] = {}
    direct: dict[tuple[int, int], int] = {}
    walks: dict[int, WalkWeights] = {}
    exact: int | None = None
    first = classes.of_length(1)
    for s, q in enumerate(stations):
        for v in succ[q]:
            if v in index:
                direct[(s, index[v])] = inst.weight(q, v)
                key = (s, index[v], 0)
                weights[key] = weights.get(key, UPSet.empty()) | UPSet.finite([inst.weight(q, v)])
        sources = {layer[(v, first)]: inst.weight(q, v) for v in succ[q] if v in uidx}
        if not sources or not targets:
            continue
        ww = walk_weights_until_certified(g, sources, limit=horizon0, max_limit=max(horizon0, MAX_LIMIT), targets=targets)
        walks[s] = ww
        if ww.exact_upto is not None:
            exact = ww.exact_upto if exact is None else min(exact, ww.exact_upto)
        for t, lst in into.items():
            for u, w_in in lst:
                for c in range(k):
                    got = ww.weights(layer[(u, c)])
                    if got:
                        key = (s, t, c)
                        weights[key] = weights.get(key, UPSet.empty()) | got.shift(w_in)
    if exact is not None:
        raise UnsupportedError(f"the unlabelled stretches of this map did not become periodic below weight {exact}; "
                               "the station engine cannot certify them (use formulation='lazy')")
    arcs = [Arc(s, t, c, ws, classes.classes[c].then(step[t])) for (s, t, c), ws in sorted(weights.items()) if ws]
    out_arcs: list[list[int]] = [[] for _ in stations]
    for i, a in enumerate(arcs):
        out_arcs[a.src].append(i)
    return StationGraph(inst, aut, stations, index, arcs, out_arcs, classes, step, init, unlabelled, exact,
                        walks, layer, direct)
