"""The walks of the synthesizer MILP: each role's arcs, with every achievable weight, over the station graph.

ρ walks the monitor graph of its π-segments (:func:`rho_walks`), ξ the single-visit graphs from a π-station
(:func:`xi_walks`, :func:`single_visit_graphs`); several-γ decoys add gap walks
(:mod:`milp_opacity.formulation.synthesizer_gaps`).  Arc uses are counted per achievable weight, exactly
(:func:`weight_terms`).  :mod:`milp_opacity.formulation.synthesizer_model` turns them into the level model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from milp_opacity.reduce import bitsets
from milp_opacity.reduce.monitor import MonitorGraph, explore
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import StationPrefixes
from milp_opacity.reduce.relations import Relation
from milp_opacity.reduce.segments import RhoLoops
from milp_opacity.reduce.stations import StationGraph


@dataclass(frozen=True)
class WeightTerms:
    """The weights one arc use may have, up to a horizon: ``plain`` members, and tail starts ``t`` with ``t + per·j``."""

    plain: tuple[int, ...]
    tails: tuple[int, ...]
    per: int


def weight_terms(ws: UPSet | int, hi: int) -> WeightTerms:
    """The members of ``ws`` a single use may take in a cycle of weight ``≤ hi`` (exact: every member ``≤ hi``
    is ``plain`` or ``t + per·j`` for a listed ``t``, and every such number is a member)."""
    if isinstance(ws, int):
        return WeightTerms((ws,) if ws <= hi else (), (), 1)
    plain = tuple(w for w in ws.elements(1, min(hi, ws.threshold - 1)))
    if ws.is_finite():
        return WeightTerms(plain, (), 1)
    starts = [ws.threshold + int(r) for r in np.flatnonzero(bitsets.to_array(ws.tail, ws.period))]
    return WeightTerms(plain, tuple(t for t in starts if 1 <= t <= hi), ws.period)


@dataclass
class WalkArc:
    part: int  # the entry (station) whose graph holds it
    u: int  # global node ids
    v: int
    base: int  # ρ: segment index; ξ: station arc index
    terms: WeightTerms


@dataclass
class Choice:
    """One (end, prefix row) pair a walk may close with: where, what the whole run shows, and which row."""

    part: int
    node: int
    shown: int  # observable bits of the whole run (prefix row's and the cycle's)
    row: tuple[int, int, int]
    end: object  # ρ: the LoopEnd; ξ: the monitor state index


@dataclass
class Walks:
    """One role's graphs (ρ or ξ) merged: nodes ``(part, state)`` numbered globally, arcs, starts, choices."""

    role: str
    starts: dict[int, int] = field(default_factory=dict)  # part -> start node
    node_part: list[int] = field(default_factory=list)
    node_station: list[int] = field(default_factory=list)
    arcs: list[WalkArc] = field(default_factory=list)
    choices: list[Choice] = field(default_factory=list)
    graphs: dict[int, MonitorGraph] = field(default_factory=dict)
    local: dict[int, int] = field(default_factory=dict)  # global node -> state index in its part's graph
    labels: dict[int, tuple[str, int]] = field(default_factory=dict)  # part -> (decoy, station), where parts differ


def single_visit_graphs(sg: StationGraph, obs_bits: list[int], pis: list[int]) -> dict[int, MonitorGraph]:
    """Per π-station ``x``: the walks from ``x`` that stop at the first π-station, by (shown, relation)."""
    n = sg.automaton.num_states
    is_pi = set(pis)
    out = {}
    for x in pis:
        out[x] = explore([(x, (0, Relation.identity(n)))], lambda v: sg.out_arcs[v], lambda a: sg.arcs[a].dst,
                         lambda a: sg.arcs[a].weights,
                         lambda m, a: (m[0] | obs_bits[sg.arcs[a].dst], m[1].then(sg.arcs[a].relation)),
                         expand=lambda st: st[0] not in is_pi)
    return out


def _useful(mg: MonitorGraph, start: int, ends: set[int], usable: list[bool]) -> set[int]:
    """States on some start-to-end walk through usable arcs (the rest can carry no flow of a valid cycle)."""
    succ: dict[int, list[int]] = {}
    pred: dict[int, list[int]] = {}
    for i in range(mg.digraph.num_arcs):
        if usable[i]:
            u, v, _ = mg.digraph.arc(i)
            succ.setdefault(u, []).append(v)
            pred.setdefault(v, []).append(u)

    def closure(seeds: set[int], nxt: dict[int, list[int]]) -> set[int]:
        seen, todo = set(seeds), list(seeds)
        while todo:
            for y in nxt.get(todo.pop(), ()):
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
        return seen

    fwd = closure({start}, succ)
    return fwd & (closure(ends & fwd, pred) | {start})


def add_part(walks: Walks, part: int, mg: MonitorGraph, start: int, ends: dict[int, list[Choice]],
              terms: list[WeightTerms], station_of: list[int]) -> None:
    usable = [bool(t.plain or t.tails) for t in terms]
    keep = _useful(mg, start, set(ends), usable)
    if not set(ends) & keep:
        return
    gid: dict[int, int] = {}
    for s in sorted(keep):
        gid[s] = len(walks.node_part)
        walks.node_part.append(part)
        walks.node_station.append(station_of[s])
        walks.local[gid[s]] = s
    walks.starts[part] = gid[start]
    walks.graphs[part] = mg
    for i in range(mg.digraph.num_arcs):
        u, v, _ = mg.digraph.arc(i)
        if usable[i] and u in keep and v in keep:
            walks.arcs.append(WalkArc(part, gid[u], gid[v], mg.base_arc[i], terms[i]))
    for s, chs in ends.items():
        if s in keep:
            for c in chs:
                c.node = gid[s]
                walks.choices.append(c)


def rho_walks(rl: RhoLoops, hi: int, domain: UPSet) -> Walks:
    """ρ's graphs at level ``rl.lam``: one per entry π-station, ends whose weight set meets ``domain``."""
    walks = Walks("rho")
    for s, (mg, _) in rl.graphs.items():
        ends: dict[int, list[Choice]] = {}
        for e in rl.ends:
            if e.station != s or not (e.weights & domain):
                continue
            best: dict[int, tuple[int, int, int]] = {}
            for row in e.rows:  # the cheapest row per shown set (rows are sorted cheapest first)
                best.setdefault(e.shown | row[1], row)
            ends[e.state] = [Choice(s, -1, shown, row, e) for shown, row in best.items()]
        terms = [weight_terms(mg.digraph.arc(i)[2], min(hi, rl.lam)) for i in range(mg.digraph.num_arcs)]
        add_part(walks, s, mg, mg.index[(s, (0, Relation.identity(rl.segs.sg.automaton.num_states)))], ends,
                  terms, [st[0] for st in mg.states])
    return walks


def xi_walks(graphs: dict[int, MonitorGraph], prefixes: StationPrefixes, hi: int) -> Walks:
    """ξ's graphs (:func:`single_visit_graphs`) with the accepted (end, row) pairs at each π-station."""
    walks = Walks("xi")
    for x, mg in graphs.items():
        n = prefixes.graph.automaton.num_states
        start = mg.index[(x, (0, Relation.identity(n)))]
        rows = prefixes.rows_at(x)
        ends: dict[int, list[Choice]] = {}
        for t in mg.at(x):
            if t == start:
                continue
            shown, rel = mg.states[t][1]
            best: dict[int, tuple[int, int, int]] = {}
            for row in rows:
                if rel.accepts_from(row[0]):
                    best.setdefault(shown | row[1], row)
            if best:
                ends[t] = [Choice(x, -1, sh, row, t) for sh, row in best.items()]
        terms = [weight_terms(mg.digraph.arc(i)[2], hi) for i in range(mg.digraph.num_arcs)]
        add_part(walks, x, mg, start, ends, terms, [st[0] for st in mg.states])
    return walks
