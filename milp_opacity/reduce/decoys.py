"""The decoy on the stations: for every observation ``E``, which periods a decoy can have.

A decoy loop of period ``P`` is a closed walk of weight ``P`` through a π-station ``x`` (rotate it there)
that visits some ``γ``, shows only propositions of ``E`` (a prefix shows the rest) and is accepted by the
mission automaton from the state a prefix leaves at ``x``.  :class:`DecoySets` computes, exactly and for
every weight, the set of such weights — an **upper** set: every decoy's period is in it, since the
ratio condition (5) and primitivity are not asked — and the **single-visit** set: loops with one
π-position and one γ-position per period, for which ``J_ξ(π) = J_ξ(γ) = P`` (``k = 1``) and primitivity
hold by construction, so every weight in it *is* a decoy period (:meth:`DecoySets.witness` builds one).
Between the two the engine must decide exactly (docs/formulation.md, "Station engine").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from milp_opacity.errors import UnsupportedError
from milp_opacity.reduce.monitor import MonitorGraph, explore
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.prefixes import StationPrefixes
from milp_opacity.reduce.relations import Relation
from milp_opacity.reduce.segments import single_cycle
from milp_opacity.reduce.stations import StationGraph
from milp_opacity.reduce.walks import WalkWeights
from milp_opacity.runs.lasso import Lasso

MAX_DECOY_ARCS = 800_000
"""Above this many (projected) monitor arcs the station engine gives way to the lifted formulation: the
monitors grow with (stations)² × summaries, and where nearly every state is a station (e.g. ``case_copies``,
dense ``grid`` worlds) they are larger than the lifted model they were meant to avoid (docs/stations.md §5)."""


class DecoyPeriods(Protocol):
    """What another engine may ask of the station engine's decoy oracle: every period a decoy showing ``E``
    can have (an upper set, exact for every period), ``E`` given as bits over ``names``.  The lazy engine
    types its station floor cuts against this, so it depends on no engine's module."""

    names: list[str]

    def upper_set(self, observed: int) -> UPSet: ...

    def bits_of(self, observed: frozenset[str]) -> int: ...


@dataclass(frozen=True)
class DecoyEnd:
    station: int
    state: int
    shown: int
    relation: Relation
    pi_visits: int  # 1, or 2 meaning "two or more"
    gamma_visits: tuple[int, ...]  # per decoy candidate: 0, 1, or 2 meaning "two or more"
    weights: UPSet
    rows: tuple[tuple[int, int, int], ...]  # fitting prefix rows (b, shown, cost), cheapest first


class DecoySets:
    """Upper and single-visit decoy period sets per observation (see the module docstring)."""

    def __init__(self, sg: StationGraph, prefixes: StationPrefixes, obs_bits: list[int], pi_stations: list[int],
                 decoys: list[str]) -> None:
        self.sg, self.prefixes, self.decoys = sg, prefixes, decoys
        n = sg.automaton.num_states
        pi = sg.instance.optimize
        is_pi = [pi in sg.label(s) for s in range(len(sg.stations))]
        gam = [tuple(int(g in sg.label(s)) for g in decoys) for s in range(len(sg.stations))]

        def step(m: tuple, a: int) -> tuple:
            arc = sg.arcs[a]
            d = arc.dst
            return (m[0] | obs_bits[d], m[1].then(arc.relation), min(2, m[2] + is_pi[d]),
                    tuple(min(2, c + x) for c, x in zip(m[3], gam[d], strict=True)))

        self.graphs: dict[int, tuple[MonitorGraph, WalkWeights]] = {}
        self.ends: list[DecoyEnd] = []
        arcs = 0
        for done, x in enumerate(pi_stations):
            start = (x, (0, Relation.identity(n), 0, (0,) * len(decoys)))
            mg = explore([start], lambda v: sg.out_arcs[v], lambda a: sg.arcs[a].dst, lambda a: sg.arcs[a].weights,
                         step)
            arcs += len(mg.base_arc)
            projected = arcs * len(pi_stations) // (done + 1)
            if projected > MAX_DECOY_ARCS:
                raise UnsupportedError(
                    f"the decoy monitor graphs of the station engine would hold about {projected:,} arcs (cap "
                    f"{MAX_DECOY_ARCS:,}: {len(sg.stations)} stations, {len(pi_stations)} of them π-stations); the station "
                    "reduction does not compress this instance enough (formulation='lazy' does not build them)")
            ends = mg.at(x)
            answer = mg.weights_from(mg.index[start], ends, min_arcs=1)
            self.graphs[x] = (mg, answer)
            rows = prefixes.rows_at(x)
            only = single_cycle(x, sg.out_arcs, [a.weights for a in sg.arcs], lambda a: sg.arcs[a].dst,
                                sg.has_two_realizations)
            for t in ends:
                _, (shown, rel, npi, ngam) = mg.states[t]
                if not any(ngam):
                    continue
                w = answer.weights(t)
                if only is not None:  # every loop at x is a power of one loop: only its weight is a period
                    w = w & UPSet.finite([only])
                fit = tuple(r for r in rows if rel.accepts_from(r[0]))
                if w and fit:
                    self.ends.append(DecoyEnd(x, t, shown, rel, npi, ngam, w, fit))

    def _fits(self, end: DecoyEnd, observed: int) -> tuple[int, int, int] | None:
        return next((r for r in end.rows if end.shown | r[1] == observed), None)

    def upper(self, observed: int) -> UPSet:
        """Every decoy period with observation ``observed`` is in this set.

        A loop with a single ``γ``-position has ``J_ξ(γ) = P ≥ J_ξ(π)``, so ``k ≥ 1`` forces ``J_ξ(π) = P``,
        i.e. a single ``π``-position too: loops with one ``γ`` and several ``π`` are no decoys for that ``γ``.
        """
        out = UPSet.empty()
        for end in self.ends:
            fits_gamma = any(c == 2 or (c == 1 and end.pi_visits == 1) for c in end.gamma_visits)
            if fits_gamma and self._fits(end, observed) is not None:
                out = out | end.weights
        return out

    def several_pi(self, observed: int) -> UPSet:
        """Every period of a decoy with two or more π-positions per period and observation ``observed`` is here
        (such a loop has ``J_ξ(π) < P``, so ``k ≥ 1`` needs two or more γ-positions too)."""
        out = UPSet.empty()
        for end in self.ends:
            if end.pi_visits == 2 and 2 in end.gamma_visits and self._fits(end, observed) is not None:
                out = out | end.weights
        return out

    def single_visit(self, observed: int) -> UPSet:
        """Every weight in this set is the period of a (single-visit) decoy with observation ``observed``."""
        out = UPSet.empty()
        for end in self.ends:
            if end.pi_visits == 1 and 1 in end.gamma_visits and self._fits(end, observed) is not None:
                out = out | end.weights
        return out

    def observations(self) -> set[int]:
        return {end.shown | r[1] for end in self.ends for r in end.rows}

    def witness(self, observed: int, period: int) -> tuple[Lasso, str] | None:
        """A single-visit decoy with observation ``observed`` and period ``period`` (None if there is none)."""
        for end in self.ends:
            if end.pi_visits != 1 or 1 not in end.gamma_visits or period not in end.weights:
                continue
            row = self._fits(end, observed)
            if row is None:
                continue
            mg, answer = self.graphs[end.station]
            steps = mg.arcs_of(answer, end.state, period)
            assert steps is not None
            loop = [self.sg.stations[end.station]]
            for arc, w in steps:
                loop += self.sg.realize(arc, w)
            prefix = self.prefixes.states((end.station, row[0], row[1]))
            gamma = self.decoys[end.gamma_visits.index(1)]
            return Lasso(prefix, loop[:-1]), gamma
        return None
