"""Decoys with one π-position and several γ-positions in the synthesizer MILP (docs/synthesizer_milp.md §5).

Such a decoy has ``J_ξ(π) = P`` and ``J_ξ(γ) = μ`` its largest γ-gap, so condition (5) is ``P = k·μ`` with
``k ≥ 2``.  Rotated to start at a γ-position, its cycle splits at its γ-positions into *γ-segments*
(γ-station to γ-station, no γ between): each gap is one segment's weight, so ``μ`` is the largest segment
weight used — linear once every use has its own weight (each arc is used at one of its members ``≤ hi``,
no periodic tails here).  :class:`GammaSegments` gives the segments of one ``γ`` with their shown bits,
automaton relation, π-arrivals (0 or 1: a segment with more cannot be in a one-π cycle) and every weight;
:func:`gap_walks` the cycle graphs on them (one per entry γ-station, states (shown, relation), like ρ's);
:func:`gap_constraints` the rows that make ``μ`` the largest gap and ``P = k·μ``.
"""

from __future__ import annotations

from dataclasses import dataclass

import pyomo.environ as pyo

from milp_opacity.formulation.synthesizer_walks import Choice, Walks, WeightTerms, add_part
from milp_opacity.reduce.monitor import MonitorGraph, explore
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import StationPrefixes
from milp_opacity.reduce.relations import Relation
from milp_opacity.reduce.segments import stretches_to
from milp_opacity.reduce.stations import StationGraph
from milp_opacity.reduce.walks import WalkWeights

MAX_GAP_TERMS = 2_000
"""Above this many (segment arc, weight) pairs the several-γ cycles are left out of the model (each needs its
own count and two binaries); their candidates then go to the station oracle as before.  models/grid_n5_s0.yaml
has 9,061 (18,446 binaries): HiGHS did not finish its level model in 60 s."""


@dataclass(frozen=True)
class GammaSegment:
    src: int
    dst: int
    shown: int
    relation: Relation
    pi: int  # π-arrivals inside, the end included (0 or 1)
    weights: UPSet
    graph: int
    target: int


class GammaSegments:
    """The γ-segments of decoy proposition ``gamma`` on the station graph, with realisations."""

    def __init__(self, sg: StationGraph, obs_bits: list[int], pis: set[int], gamma: str) -> None:
        self.sg, self.gamma = sg, gamma
        self.holders = [s for s in range(len(sg.stations)) if gamma in sg.label(s)]
        hold = set(self.holders)
        n = sg.automaton.num_states
        self.graphs: list[tuple[MonitorGraph, WalkWeights]] = []
        self.segments: list[GammaSegment] = []

        def step(m: tuple, a: int) -> tuple | None:
            d = sg.arcs[a].dst
            npi = m[2] + (d in pis)
            return None if npi > 1 else (m[0] | obs_bits[d], m[1].then(sg.arcs[a].relation), npi)

        for h in self.holders:
            mg, answer, ends = stretches_to(sg, h, (0, Relation.identity(n), 0), step, hold)
            gi = len(self.graphs)
            self.graphs.append((mg, answer))
            for t, v, (shown, rel, npi), w in ends:
                self.segments.append(GammaSegment(h, v, shown, rel, npi, w, gi, t))
        self.out: dict[int, list[int]] = {h: [] for h in self.holders}
        for i, seg in enumerate(self.segments):
            self.out[seg.src].append(i)

    def realize(self, i: int, w: int) -> list[str]:
        """TS states of one walk of segment ``i`` with weight ``w`` (after its start, its end last)."""
        seg = self.segments[i]
        mg, answer = self.graphs[seg.graph]
        walk = answer.walks(seg.target, w, 1)[0]
        out: list[str] = []
        for a, x in walk.arcs:
            out += self.sg.realize(mg.base_arc[a], x)
        return out


def gap_walks(segsets: list[GammaSegments], prefixes: StationPrefixes, hi: int) -> tuple[Walks, list[tuple[int, int]]]:
    """The several-γ cycle graphs of every decoy proposition (parts ``(γ index, entry station)``) and the
    segment each walk arc stands for (``base`` indexes the returned list of ``(γ index, segment)``)."""
    walks = Walks("xi_gaps")
    bases: list[tuple[int, int]] = []
    n = prefixes.graph.automaton.num_states
    for gi, gs in enumerate(segsets):
        base0 = len(bases)
        bases += [(gi, i) for i in range(len(gs.segments))]
        for h in gs.holders:
            start = (h, (0, Relation.identity(n)))
            mg = explore([start], lambda v, gs=gs: gs.out.get(v, []), lambda i, gs=gs: gs.segments[i].dst,
                         lambda i, gs=gs: gs.segments[i].weights,
                         lambda m, i, gs=gs: (m[0] | gs.segments[i].shown, m[1].then(gs.segments[i].relation)))
            part = gi * len(prefixes.graph.stations) + h
            ends: dict[int, list[Choice]] = {}
            for t in mg.at(h):
                shown, rel = mg.states[t][1]
                best: dict[int, tuple[int, int, int]] = {}
                for row in prefixes.rows_at(h):
                    if rel.accepts_from(row[0]):
                        best.setdefault(shown | row[1], row)
                if best and t != mg.index[start]:
                    ends[t] = [Choice(part, -1, sh, row, t) for sh, row in best.items()]
            # a γ-gap is at most μ = P/k ≤ P/2 (k ≥ 2): weights above hi/2 cannot be used
            terms = [WeightTerms(tuple(mg.digraph.arc(i)[2].elements(1, hi // 2)), (), 1)
                     for i in range(mg.digraph.num_arcs)]
            first = len(walks.arcs)
            add_part(walks, part, mg, mg.index[start], ends, terms, [st[0] for st in mg.states])
            for arc in walks.arcs[first:]:
                arc.base += base0  # segment index within its γ -> index into ``bases``
            if part in walks.starts:
                walks.labels[part] = (gs.gamma, h)
    return walks, bases


def gap_terms(walks: Walks) -> int:
    return sum(len(a.terms.plain) for a in walks.arcs)


def gap_constraints(m: pyo.ConcreteModel, w: Walks, bases: list[tuple[int, int]], segsets: list[GammaSegments],
                    hi: int, active: pyo.Var) -> pyo.Var:
    """``μ`` = the largest γ-segment weight used, one π-position, ``P = k·μ`` for one ``k ≥ 2``; returns ``μ``."""
    x = m.xi_gaps_uses
    keys = list(x.keys())
    wt = {(a, j): w.arcs[a].terms.plain[j] for a, j in keys}
    m.gap_mu = pyo.Var(within=pyo.NonNegativeIntegers, bounds=(0, hi), doc="xi's largest gamma-gap (several)")
    m.gap_taken = pyo.Var(keys, within=pyo.Binary, doc="segment arc a is used at weight j")
    m.gap_tight = pyo.Var(keys, within=pyo.Binary, doc="this use is a largest gamma-gap")
    m.gap_use_needs_taken = pyo.Constraint(keys, rule=lambda m, a, j: x[a, j] <= (hi // wt[a, j]) * m.gap_taken[a, j])
    m.gap_at_most_mu = pyo.Constraint(keys, rule=lambda m, a, j: wt[a, j] * m.gap_taken[a, j] <= m.gap_mu)
    m.gap_taken_needs_use = pyo.Constraint(keys, rule=lambda m, a, j: m.gap_taken[a, j] <= x[a, j])
    m.gap_tight_is_taken = pyo.Constraint(keys, rule=lambda m, a, j: m.gap_tight[a, j] <= m.gap_taken[a, j])
    m.gap_tight_is_mu = pyo.Constraint(keys, rule=lambda m, a, j: m.gap_mu <= wt[a, j] + hi * (1 - m.gap_tight[a, j]))
    m.gap_some_tight = pyo.Constraint(expr=sum(m.gap_tight[k] for k in keys) >= active)
    with_pi = [k for k in keys if segsets[bases[w.arcs[k[0]].base][0]].segments[bases[w.arcs[k[0]].base][1]].pi]
    m.visit_pi_several_gamma = pyo.Constraint(expr=sum(x[k] for k in with_pi) == active)
    least = min((wt[k] for k in keys), default=1)
    K = range(2, max(2, hi // max(1, least)) + 1)
    m.gap_k = pyo.Var(K, within=pyo.Binary, doc="the harmonic ratio is k (several gamma-positions: k >= 2)")
    m.gap_one_k = pyo.Constraint(expr=sum(m.gap_k[k] for k in K) == active)
    m.ratio_several_gamma = pyo.Constraint(
        [(k, s) for k in K for s in ("le", "ge")],
        rule=lambda m, k, s: (m.P - k * m.gap_mu <= hi * k * (1 - m.gap_k[k])) if s == "le" else (
            k * m.gap_mu - m.P <= hi * k * (1 - m.gap_k[k])))
    return m.gap_mu
