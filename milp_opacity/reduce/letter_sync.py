"""Letter-synchronised pairs: ``J_rho ≤ λ`` refuted for every period at once (``sequence`` model).

The ``sequence`` intruder sees rho's word and period.  Walk rho and a decoy xi side by side, one
observable letter at a time: between two letters each crosses a *stretch* (a walk whose inner states
show nothing).  If rho's primitive loop reads its word's root once (``m = 1``) and xi's loop reads it
``n`` times, then ``n`` turns of rho's loop and one of xi's read the same letters, and their weights are
``n·P`` and ``P``: rho's side weighs **at least** xi's.  So if every such side-by-side closed walk in
which xi passes a decoy has rho's side strictly lighter, no opaque plan has ``J_rho ≤ λ``, whatever
its period (docs/formulation.md, step 0 (g)).

``m = 1`` is not true of every run (two upload stations, two equal-weight roads: a primitive loop can
read a power of its root), so it is *checked*: rho's walks at level ``λ`` must be determined by their
words.  The states of rho's side are ``(letter state, time since π)`` (a loop with ``J_rho ≤ λ``
keeps that time ``≤ λ``); within each strongly connected part of that graph every state must have at
most one way (one stretch, one TS walk) to show each next letter, and each letter containing ``π``
must be shown by one state only.  Then a loop is fixed by its word and the state it is in at a
``π``, so a loop whose word is ``r^m`` is the ``m``-th power of the walk of ``r``: primitive only if
``m = 1``.  Where the check fails the level is simply not refuted (``applicable = False``).

xi's side needs only each pair of letter states' lightest stretch, and lightest through a decoy.
Then "a closed walk through a decoy arc whose weight ``a − b`` sums to ``≥ 0``" is decided with
longest-path potentials: with no positive cycle such a walk must be tight on every arc.

Nothing here is a heuristic: every fact dropped (acceptance, the prefix, the integer ratio,
primitivity of xi) only widens what is searched, so "no such walk" is a proof.
"""

from __future__ import annotations

import heapq
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from milp_opacity import limits
from milp_opacity.ts.instance import Instance

MAX_WORK = 2_000_000
"""(state, weight) pairs rho's stretch enumeration may visit before the check gives up (large maps: their many
equal-weight roads make rho's walks ambiguous anyway, and the check would not apply)."""
MAX_NODES = 200_000
"""States of rho's side (letter state, time since π) or of the joint graph before the check gives up."""

EARLY_EXIT = True
"""Give up at a π state's first second way to show a letter (before the whole graph is built); off only in tests."""

Node = tuple[str, int]  # rho's side: (letter state, time since the last π)


@dataclass
class SyncRefutation:
    """What the side-by-side check says about ``J_rho ≤ level``."""

    level: int
    refuted: bool = False  # True: no sequence-opaque plan has J_rho <= level, for any period
    applicable: bool = False  # False: rho's walks are not fixed by their words here (nothing is claimed)
    reason: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {"level": self.level, "refuted": self.refuted, "applicable": self.applicable, "reason": self.reason,
                **self.stats}


class _GiveUp(Exception):
    """The check does not apply (the message says why); nothing is claimed."""


def refute_level(inst: Instance, level: int, *, deadline: limits.Deadline | None = None) -> SyncRefutation:
    """Is ``J_rho ≤ level`` impossible for every sequence-opaque plan?  (See the module docstring.)

    Raises :class:`milp_opacity.limits.TimeLimitReached` when ``deadline`` passes.
    """
    t0 = time.perf_counter()
    out = SyncRefutation(level=level)
    dl = deadline if deadline is not None else limits.current()
    try:
        _check(inst, level, dl, out)
    except _GiveUp as exc:
        out.applicable, out.refuted, out.reason = False, False, str(exc)
    out.stats["time"] = round(time.perf_counter() - t0, 3)
    return out


def _check(inst: Instance, level: int, dl: limits.Deadline, out: SyncRefutation) -> None:
    if inst.observation != "sequence":
        raise _GiveUp("the instance is not in the sequence observation model")
    pi = inst.optimize
    if pi not in inst.observable:  # type: ignore[operator]
        raise _GiveUp(f"π = {pi!r} is unobservable: rho's loop may show no letter")
    if level < 1:
        raise _GiveUp("level below 1")
    letter = {q: inst.observed(q) for q in inst.states}
    decoys = frozenset(inst.decoys)  # type: ignore[arg-type]
    succ: dict[str, list[tuple[str, int]]] = defaultdict(list)
    for (s, t), w in inst.edges.items():  # type: ignore[union-attr]
        succ[s].append((t, w))
    is_pi = {q: pi in inst.label(q) for q in inst.states}
    rho = _RhoSide(letter, succ, level, dl)
    arcs, nodes = rho.graph([q for q in inst.states if is_pi[q]], is_pi)
    out.stats.update(rho_nodes=len(nodes), rho_arcs=len(arcs), stretch_work=rho.work)
    keep = _deterministic_parts(arcs, nodes, letter, is_pi)
    out.stats["rho_cyclic_nodes"] = len({x for a in keep for x in (a[0], a[1])})
    out.applicable = True
    if not keep:
        out.refuted, out.reason = True, f"no loop with J_rho ≤ {level} shows a word (rho's side has no cycle)"
        return
    xi = _XiSide(letter, succ, {q: bool(inst.label(q) & decoys) for q in inst.states}, dl)
    joint = nx.DiGraph()
    flagged: list[tuple[Any, Any, int]] = []
    for (x, y, a) in keep:
        for s2 in xi.by_letter(letter[x[0]]):
            light, dark = xi.stretches(s2)
            u = (x, s2)
            for t2, b in light.items():
                if letter[t2] == letter[y[0]]:
                    _add(joint, u, (y, t2), a - b)
            for t2, b in dark.items():  # its arc is there already, as heavy (light[t2] <= b)
                if letter[t2] == letter[y[0]]:
                    flagged.append((u, (y, t2), a - b))
        if joint.number_of_nodes() > MAX_NODES:
            raise _GiveUp(f"the side-by-side graph exceeds {MAX_NODES} states")
    dl.check("letter-synchronised pairs")
    out.stats.update(joint_nodes=joint.number_of_nodes(), joint_arcs=joint.number_of_edges(),
                     decoy_arcs=len(flagged))
    witness = _nonnegative_decoy_cycle(joint, flagged, dl)
    if witness is None:
        out.refuted = True
        out.reason = (f"every side-by-side closed walk in which the decoy meets γ has rho's side lighter: no "
                      f"sequence-opaque plan has J_rho ≤ {level}, for any period")
    else:
        out.reason = f"not refuted: {witness}"


def _parts(g: nx.DiGraph) -> dict[Any, int]:
    """Node -> index of its strongly connected part."""
    return {x: i for i, comp in enumerate(nx.strongly_connected_components(g)) for x in comp}


def _add(g: nx.DiGraph, u: Any, v: Any, w: int) -> None:
    """Keep the heaviest ``a − b`` per arc (the check asks for a walk of weight ≥ 0)."""
    old = g.get_edge_data(u, v)
    if old is None or old["w"] < w:
        g.add_edge(u, v, w=w)


class _RhoSide:
    """rho's stretches from each letter state (weight ≤ level, TS walks counted up to 2) and its clock graph."""

    def __init__(self, letter: dict[str, frozenset[str]], succ: dict[str, list[tuple[str, int]]], level: int,
                 dl: limits.Deadline) -> None:
        self.letter, self.succ, self.level, self.dl = letter, succ, level, dl
        self.work = 0
        self._memo: dict[str, dict[str, dict[int, int]]] = {}

    def stretches(self, s: str, root: bool = False) -> dict[str, dict[int, int]]:
        """Letter state t -> weight -> number of TS walks (1 or 2 = "two or more") from s to t, inner states blank.

        ``root`` (s is a π state, met at time 0): give up at the first second way to show a letter.  That is
        where maps fail the check (equal-weight roads, two stations of a kind), and finding it after the whole
        graph cost seconds; giving up early only ever claims less."""
        got = self._memo.get(s)
        if got is not None:
            return got
        out: dict[str, dict[int, int]] = defaultdict(dict)
        layers: dict[int, dict[str, int]] = {}
        heap: list[int] = []
        shown: dict[frozenset[str], str] = {}

        def push(u: str, w: int, k: int) -> None:
            if w > self.level:
                return
            if self.letter[u]:
                out[u][w] = min(2, out[u].get(w, 0) + k)
                if root and (out[u][w] > 1 or len(out[u]) > 1 or shown.setdefault(self.letter[u], u) != u):
                    raise _GiveUp(f"rho's word may not fix its walk: from {s} (a π state) two walks show "
                                  f"{sorted(self.letter[u])} next (checked before the whole graph is built)")
                return
            layer = layers.get(w)
            if layer is None:
                layers[w] = layer = {}
                heapq.heappush(heap, w)
            layer[u] = min(2, layer.get(u, 0) + k)

        for t, w in self.succ[s]:
            push(t, w, 1)
        while heap:
            w = heapq.heappop(heap)
            layer = layers.pop(w)
            self.work += len(layer)
            if self.work > MAX_WORK:
                raise _GiveUp(f"rho's stretches visit more than {MAX_WORK} (state, weight) pairs")
            if self.work % 4096 < len(layer):
                self.dl.check("letter-synchronised pairs")
            for u, k in layer.items():
                for v, e in self.succ[u]:
                    push(v, w + e, k)
        self._memo[s] = dict(out)
        return self._memo[s]

    def graph(self, pi_states: list[str], is_pi: dict[str, bool]) -> tuple[list[tuple[Node, Node, int, int]],
                                                                            set[Node]]:
        """Arcs (x, y, weight, walks) of rho's side reachable from every (π state, 0)."""
        start = [(p, 0) for p in pi_states if self.letter[p]]
        seen: set[Node] = set(start)
        todo = list(start)
        arcs: list[tuple[Node, Node, int, int]] = []
        while todo:
            x = todo.pop()
            s, c = x
            for t, ws in self.stretches(s, root=EARLY_EXIT and c == 0 and is_pi[s]).items():
                for w, k in ws.items():
                    if c + w > self.level:
                        continue
                    y = (t, 0 if is_pi[t] else c + w)
                    arcs.append((x, y, w, k))
                    if y not in seen:
                        seen.add(y)
                        todo.append(y)
                        if len(seen) > MAX_NODES:
                            raise _GiveUp(f"rho's side exceeds {MAX_NODES} states")
        return arcs, seen


def _deterministic_parts(arcs: list[tuple[Node, Node, int, int]], nodes: set[Node],
                         letter: dict[str, frozenset[str]], is_pi: dict[str, bool]) -> list[tuple[Node, Node, int]]:
    """rho's arcs inside its cyclic strongly connected parts; gives up unless every part fixes loops by words."""
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from((x, y) for x, y, _, _ in arcs)
    part = _parts(g)
    inner = [(x, y, w, k) for x, y, w, k in arcs if part[x] == part[y]]
    ways: dict[tuple[Node, frozenset[str]], int] = defaultdict(int)
    for x, y, _, k in inner:
        key = (x, letter[y[0]])
        ways[key] += k
        if ways[key] > 1:
            raise _GiveUp(f"rho's word does not fix its walk: from {x[0]} (time {x[1]} since π) two walks show "
                          f"{sorted(letter[y[0]])} next")
    shown: dict[tuple[int, frozenset[str]], str] = {}
    for x, y, _, _ in inner:
        for s, c in (x, y):
            if is_pi[s] and c == 0:
                other = shown.setdefault((part[s, c], letter[s]), s)
                if other != s:
                    raise _GiveUp(f"the letter {sorted(letter[s])} (with π) is shown by {other} and {s} on one "
                                  "part of rho's side: a primitive loop may read a power of its word")
    return [(x, y, w) for x, y, w, _ in inner]


class _XiSide:
    """The decoy's lightest stretches between letter states: any, and through a decoy state."""

    def __init__(self, letter: dict[str, frozenset[str]], succ: dict[str, list[tuple[str, int]]],
                 is_decoy: dict[str, bool], dl: limits.Deadline) -> None:
        self.letter, self.succ, self.is_decoy, self.dl = letter, succ, is_decoy, dl
        self._memo: dict[str, tuple[dict[str, int], dict[str, int]]] = {}
        self._groups: dict[frozenset[str], list[str]] = defaultdict(list)
        for q, ell in letter.items():
            if ell:
                self._groups[ell].append(q)

    def by_letter(self, ell: frozenset[str]) -> list[str]:
        return self._groups.get(ell, [])

    def stretches(self, s: str) -> tuple[dict[str, int], dict[str, int]]:
        """(lightest weight to each letter state, lightest weight through a decoy state), inner states blank.

        Meeting the decoy at the stretch's end counts (its start is the previous stretch's end)."""
        got = self._memo.get(s)
        if got is not None:
            return got
        light: dict[str, int] = {}
        dark: dict[str, int] = {}
        done: set[tuple[str, bool]] = set()
        heap: list[tuple[int, str, bool]] = [(w, t, self.is_decoy[t]) for t, w in self.succ[s]]
        heapq.heapify(heap)
        while heap:
            w, u, f = heapq.heappop(heap)
            if (u, f) in done:
                continue
            done.add((u, f))
            if self.letter[u]:  # popped in weight order: the first pop is the lightest
                light.setdefault(u, w)
                if f:
                    dark.setdefault(u, w)
                continue
            for v, e in self.succ[u]:
                g = f or self.is_decoy[v]
                if (v, g) not in done:
                    heapq.heappush(heap, (w + e, v, g))
        self.dl.check("letter-synchronised pairs")
        self._memo[s] = (light, dark)
        return light, dark


def _nonnegative_decoy_cycle(g: nx.DiGraph, flagged: list[tuple[Any, Any, int]],
                             dl: limits.Deadline) -> str | None:
    """A description of a closed walk through a flagged arc of weight ≥ 0, or None if there is none."""
    if not flagged:
        return None
    part = _parts(g)
    live = [(u, v, w) for u, v, w in flagged if part[u] == part[v]]
    if not live:
        return None
    pot: dict[Any, int] = {}
    for i in sorted({part[u] for u, _, _ in live}):
        comp = [x for x, j in part.items() if j == i]
        sub = g.subgraph(comp)
        p = _potentials(sub, dl)
        if p is None:
            return "a side-by-side cycle with rho's side heavier exists"
        pot.update(p)
    tight = nx.DiGraph()
    for u, v, d in g.edges(data=True):
        if part[u] == part[v] and u in pot and pot[v] - pot[u] == d["w"]:
            tight.add_edge(u, v)
    tpart = _parts(tight)
    for u, v, w in live:
        if pot[v] - pot[u] == w and u in tpart and v in tpart and tpart[u] == tpart[v]:
            return "a side-by-side cycle with equal weights in which the decoy meets γ exists"
    return None


def _potentials(sub: nx.DiGraph, dl: limits.Deadline) -> dict[Any, int] | None:
    """Longest-path potentials (``p(v) ≥ p(u) + w``) of a strongly connected graph, or None on a positive cycle."""
    dl.check("letter-synchronised pairs")
    g = nx.DiGraph()
    g.add_weighted_edges_from(((u, v, -d["w"]) for u, v, d in sub.edges(data=True)), weight="c")
    src = ("source",)  # not a node of the joint graph (those are pairs of pairs)
    g.add_weighted_edges_from(((src, x, 0) for x in sub.nodes), weight="c")
    try:
        dist = nx.single_source_bellman_ford_path_length(g, src, weight="c")
    except nx.NetworkXUnbounded:
        return None
    return {x: -d for x, d in dist.items() if x != src}
