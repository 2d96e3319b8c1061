"""ρ on the stations: π-segments, and the periods of loops whose every segment weighs at most λ.

A loop visits π infinitely often, so it splits at its π-positions into *segments*: stretches from a
π-station to the next one through other stations only.  ``J_ρ(π)`` is the largest segment weight, so
"``J_ρ ≤ λ``" is "every segment weighs ≤ λ" — no clock needed.  Of a segment the rest of the problem sees
only what it shows (observable propositions of the stations after its start), what it does to the
automaton (its :class:`~milp_opacity.reduce.relations.Relation`) and its weight; :class:`SegmentGraph`
has one :class:`Segment` per (start, end, shown, relation) with **every** weight it can have.

:class:`RhoLoops` then gives, for a threshold ``λ`` and an observation ``E``, the exact set of weights of
closed walks on the segments ``≤ λ`` that can be the loop of a run accepted by the mission automaton and
showing exactly ``E`` with some prefix (:mod:`milp_opacity.reduce.prefixes`).  Every period of a run with
``J_ρ ≤ λ`` and observation ``E`` is in it (a primitive loop is such a walk); a weight in it is a period
when some walk of that weight is primitive, which :meth:`RhoLoops.build` checks on the decoded run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from milp_opacity.reduce.monitor import MonitorGraph, explore
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import StationPrefixes
from milp_opacity.reduce.relations import Relation
from milp_opacity.reduce.stations import StationGraph
from milp_opacity.reduce.walks import WalkWeights
from milp_opacity.runs.lasso import Lasso, primitive_root_length


def stretches_to(sg: StationGraph, source: int, summary: tuple, step: Callable[[tuple, int], tuple | None],
                 stops: set[int]) -> tuple[MonitorGraph, WalkWeights, list[tuple[int, int, tuple, UPSet]]]:
    """The walks from station ``source`` (carrying ``summary``, advanced by ``step`` per arc; ``None`` drops a
    walk) up to the first station in ``stops``: their monitor graph, the weights from the start, and each end
    reached with some weight as (monitor state, station, summary, weights)."""
    start = (source, summary)
    mg = explore([start], lambda v: sg.out_arcs[v], lambda a: sg.arcs[a].dst, lambda a: sg.arcs[a].weights,
                 step, expand=lambda st: st[0] not in stops)
    targets = [i for i, (v, _) in enumerate(mg.states) if v in stops]
    answer = mg.weights_from(mg.index[start], targets, min_arcs=1)
    ends = []
    for t in targets:
        w = answer.weights(t)
        if w:
            v, m = mg.states[t]
            ends.append((t, v, m, w))
    return mg, answer, ends


@dataclass(frozen=True)
class Segment:
    """Stretches from π-station ``src`` to π-station ``dst`` (no π in between) by what they show and do."""

    src: int
    dst: int
    shown: int  # observable bits of the stations after src, dst included
    relation: Relation
    weights: UPSet
    source: int  # index of the monitor graph it was read from
    target: int  # its state in that graph


class SegmentGraph:
    """Every segment of the station graph (see the module docstring), with realisations."""

    def __init__(self, sg: StationGraph, obs_bits: list[int], pi_stations: list[int]) -> None:
        self.sg, self.obs_bits, self.pi = sg, obs_bits, pi_stations
        is_pi = set(pi_stations)
        n = sg.automaton.num_states
        self.graphs: list[tuple[MonitorGraph, WalkWeights]] = []
        self.segments: list[Segment] = []
        def step(m: tuple, a: int) -> tuple:
            return m[0] | obs_bits[sg.arcs[a].dst], m[1].then(sg.arcs[a].relation)

        for s in pi_stations:
            mg, answer, ends = stretches_to(sg, s, (0, Relation.identity(n)), step, is_pi)
            gi = len(self.graphs)
            self.graphs.append((mg, answer))
            for t, v, (shown, rel), w in ends:
                self.segments.append(Segment(s, v, shown, rel, w, gi, t))
        self.out: dict[int, list[int]] = {s: [] for s in pi_stations}
        for i, seg in enumerate(self.segments):
            self.out[seg.src].append(i)

    def all_weights(self) -> UPSet:
        out = UPSet.empty()
        for seg in self.segments:
            out = out | seg.weights
        return out

    def station_walks(self, i: int, w: int, k: int = 1) -> list[list[tuple[int, int]]]:
        """Up to ``k`` different station-arc sequences ``[(arc, weight)]`` of segment ``i`` with weight ``w``."""
        seg = self.segments[i]
        mg, answer = self.graphs[seg.source]
        out = [[(mg.base_arc[a], x) for a, x in walk.arcs] for walk in answer.walks(seg.target, w, k)]
        assert out, (i, w)
        return out

    def realize(self, i: int, w: int, alt: bool = False) -> list[str]:
        """TS states of one walk of segment ``i`` with weight ``w`` (after its start, its end last); with
        ``alt`` a different one (another station sequence, or another walk of one of its stretches)."""
        walks = self.station_walks(i, w, 2 if alt else 1)
        if alt and len(walks) == 1:
            out: list[str] = []
            switched = False
            for arc, x in walks[0]:
                if not switched and self.sg.has_two_realizations(arc, x):
                    out += self.sg.realize(arc, x, alt=True)
                    switched = True
                else:
                    out += self.sg.realize(arc, x)
            return out
        out = []
        for arc, x in walks[-1]:
            out += self.sg.realize(arc, x)
        return out

    def has_two_realizations(self, i: int, w: int) -> bool:
        walks = self.station_walks(i, w, 2)
        return len(walks) >= 2 or any(self.sg.has_two_realizations(a, x) for a, x in walks[0])


def single_cycle(s: int, out: dict[int, list[int]] | list[list[int]], weights: list[UPSet],
                 head: Callable[[int], int], two_ways: Callable[[int, int], bool]) -> int | None:
    """The weight of the one loop at ``s`` if every closed walk at ``s`` is a power of it, else None.

    That is the case when, in the strongly connected component of ``s``, every node has exactly one way
    on (one arc, with one weight) and no stretch of that loop has a second realisation (which would make
    a power primitive).  Its powers then describe the same run: the only period at ``s`` is the loop's.
    """
    def arcs_of(v: int) -> list[int]:
        return [a for a in (out.get(v, []) if isinstance(out, dict) else out[v]) if weights[a]]

    def closure(x: int, forward: bool) -> set[int]:
        seen, todo = {x}, [x]
        while todo:
            v = todo.pop()
            nxt = [head(a) for a in arcs_of(v)] if forward else preds.get(v, ())
            for y in nxt:
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
        return seen

    preds: dict[int, list[int]] = {}
    nodes = closure(s, True)
    for u in nodes:  # predecessors inside the forward closure (an SCC of s lies in it)
        for a in arcs_of(u):
            preds.setdefault(head(a), []).append(u)
    scc = nodes & closure(s, False)
    v, total, seen = s, 0, set()
    while v not in seen:
        seen.add(v)
        inside = [a for a in arcs_of(v) if head(a) in scc]
        if len(inside) != 1 or not weights[inside[0]].is_finite():
            return None
        ws = weights[inside[0]].elements(1, weights[inside[0]].max() or 0)
        if len(ws) != 1 or two_ways(inside[0], ws[0]):
            return None
        total += ws[0]
        v = head(inside[0])
    return total if v == s and seen == scc else None


@dataclass(frozen=True)
class LoopEnd:
    """A way to close ρ's loop at an entry π-station: what the loop shows and does, and the prefixes that fit."""

    station: int
    state: int  # target state in the entry station's monitor graph
    shown: int
    relation: Relation
    weights: UPSet
    rows: tuple[tuple[int, int, int], ...]  # prefix rows (b, shown, cost) at the station under which it is accepted


class RhoLoops:
    """ρ's loops with every segment ``≤ lam`` (see the module docstring)."""

    def __init__(self, segs: SegmentGraph, prefixes: StationPrefixes, lam: int) -> None:
        self.segs, self.prefixes, self.lam = segs, prefixes, lam
        self._multi: dict[tuple[int, int], bool] = {}
        n = segs.sg.automaton.num_states
        capped = [seg.weights.restrict(1, lam) for seg in segs.segments]
        self.graphs: dict[int, tuple[MonitorGraph, WalkWeights]] = {}
        self.ends: list[LoopEnd] = []
        for s in segs.pi:
            start = (s, (0, Relation.identity(n)))
            mg = explore([start], lambda v: [i for i in segs.out.get(v, []) if capped[i]],
                         lambda i: segs.segments[i].dst, lambda i: capped[i],
                         lambda m, i: (m[0] | segs.segments[i].shown, m[1].then(segs.segments[i].relation)))
            ends = mg.at(s)
            answer = mg.weights_from(mg.index[start], ends, min_arcs=1)
            self.graphs[s] = (mg, answer)
            rows = prefixes.rows_at(s)
            only = single_cycle(s, segs.out, capped, lambda i: segs.segments[i].dst, segs.has_two_realizations)
            for t in ends:
                w = answer.weights(t)
                if only is not None:  # every loop at s is a power of one loop: only its weight is a period
                    w = w & UPSet.finite([only])
                if not w:
                    continue
                _, (shown, rel) = mg.states[t]
                fit = tuple(r for r in rows if rel.accepts_from(r[0]))
                if fit:
                    self.ends.append(LoopEnd(s, t, shown, rel, w, fit))

    def periods(self, observed: int) -> UPSet:
        """Weights of loops that can show exactly ``observed`` (with a fitting prefix): ρ's period candidates."""
        out = UPSet.empty()
        for end in self.ends:
            if any(end.shown | sh == observed for _, sh, _ in end.rows):
                out = out | end.weights
        return out

    def observations(self) -> set[int]:
        return {end.shown | sh for end in self.ends for _, sh, _ in end.rows}

    def candidates(self, observed: int, period: int) -> Iterator[tuple[int, LoopEnd, tuple[int, int, int]]]:
        """(prefix cost, loop end, row) for loops of weight ``period`` showing ``observed``, cheapest first."""
        found = []
        for end in self.ends:
            if period not in end.weights:
                continue
            for row in end.rows:
                if end.shown | row[1] == observed:
                    found.append((row[2], end, row))
                    break
        found.sort(key=lambda x: (x[0], x[1].station, x[1].state))
        yield from found

    def build(self, end: LoopEnd, row: tuple[int, int, int], period: int) -> Lasso | None:
        """The run ``prefix · loop^ω`` for one loop of weight ``period`` closing at ``end``; None if that
        loop is not primitive (its period would be smaller)."""
        mg, answer = self.graphs[end.station]
        steps = mg.arcs_of(answer, end.state, period)
        if steps is None:
            return None
        return self._lasso(end, row, [(seg, w, False) for seg, w in steps], check=True)

    def lasso_of(self, end: LoopEnd, row: tuple[int, int, int], steps: list[tuple[int, int]]) -> Lasso | None:
        """The run ``prefix · loop^ω`` of the segment walk ``steps = [(segment, weight)]`` closing at ``end``
        under prefix ``row``; None when the loop is a proper power (its period would be smaller)."""
        return self._lasso(end, row, [(seg, w, False) for seg, w in steps], check=True)

    def fitting_row(self, end: LoopEnd, observed: int) -> tuple[int, int, int] | None:
        """The cheapest prefix row under which ``end``'s loop shows exactly ``observed`` (None: none does)."""
        return self._row(end, observed)

    def _lasso(self, end: LoopEnd, row: tuple[int, int, int], steps: list[tuple[int, int, bool]],
               check: bool) -> Lasso | None:
        s = end.station
        loop = [self.segs.sg.stations[s]]
        for seg, w, alt in steps:
            loop += self.segs.realize(seg, w, alt)
        loop = loop[:-1]
        if check and primitive_root_length(loop) != len(loop):
            return None
        return Lasso(self.prefixes.states((s, row[0], row[1])), loop)

    def build_exact(self, observed: int, period: int) -> tuple[str, Lasso | None]:
        """Decide exactly whether a primitive loop of weight ``period`` showing ``observed`` exists, and build one.

        Returns ``("found", run)``, ``("none", None)`` (proven: every such loop is a proper power, and no
        stretch of any root has a second realisation that would break the power), or ``("undecided", None)``.
        Counting and Möbius inversion (:mod:`milp_opacity.reduce.primitive`) on each entry station's graph.
        """
        undecided = False
        for s in self.graphs:
            ends = {e.state: e for e in self.ends if e.station == s and self._row(e, observed) is not None}
            if not ends:
                continue
            outcome, run = self._exact_at(s, ends, observed, period)
            if outcome == "found":
                return outcome, run
            undecided = undecided or outcome == "undecided"
        return ("undecided" if undecided else "none"), None

    def _exact_at(self, s: int, ends: dict[int, LoopEnd], observed: int, period: int) -> tuple[str, Lasso | None]:
        from milp_opacity.reduce.primitive import WalkCounter, divisors, find_primitive

        mg, _ = self.graphs[s]
        targets = set(ends)
        start = mg.index[(s, (0, Relation.identity(self.segs.sg.automaton.num_states)))]

        def key(steps: list[tuple[int, int]]) -> list[tuple[int, int]]:
            return [(mg.base_arc[i], w) for i, w in steps]

        def marked(i: int, w: int) -> bool:
            return self._two_ways(mg.base_arc[i], w)

        def build(steps: list[tuple[int, int]], flags: list[tuple[int, int, bool]]) -> Lasso | None:
            end = ends[_walk_end(mg, start, steps)]
            row = self._row(end, observed)
            assert row is not None
            return self._lasso(end, row, flags, check=True)

        counter = WalkCounter(mg, start, period)
        steps = find_primitive(counter, period, targets, key)
        if steps is not None:
            return "found", build(steps, [(g, w, False) for g, w in key(steps)])
        if counter.primitive(period, targets) > 0:
            return "undecided", None  # primitive walks exist but the draws missed them
        # every valid walk is a proper power y^r: a second realisation of one stretch of y breaks it
        mcounter = WalkCounter(mg, start, period, marked=marked)
        for d in divisors(period):
            if d == period or mcounter.primitive(d, targets, marked=True) <= 0:
                continue
            ysteps = find_primitive(mcounter, d, targets, key, marked=True)
            if ysteps is None:
                return "undecided", None
            root = key(ysteps)
            flip = next(j for j, (i, w) in enumerate(ysteps) if marked(i, w))
            flags = [(g, w, r == 0 and j == flip) for r in range(period // d) for j, (g, w) in enumerate(root)]
            run = build(ysteps, flags)
            if run is not None:
                return "found", run
            return "undecided", None  # pragma: no cover - a second realisation always breaks the power
        return "none", None

    def _two_ways(self, seg: int, w: int) -> bool:
        key = (seg, w)
        if key not in self._multi:
            self._multi[key] = self.segs.has_two_realizations(seg, w)
        return self._multi[key]

    @staticmethod
    def _row(end: LoopEnd, observed: int) -> tuple[int, int, int] | None:
        return next((r for r in end.rows if end.shown | r[1] == observed), None)


def _walk_end(mg: MonitorGraph, start: int, steps: list[tuple[int, int]]) -> int:
    """The state a walk of digraph arcs from ``start`` ends in."""
    node = start
    for i, _ in steps:
        u, v, _ = mg.digraph.arc(i)
        assert u == node
        node = v
    return node
