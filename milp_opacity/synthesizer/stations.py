"""The station graph read as the exact synthesizer of the ``set`` intruder.

The paper's synthesizer (Definition 2, :mod:`milp_opacity.synthesizer.bipartite`) alternates Y-states (entered on
an observable letter) and Z-states (the unobservable reach in between), over ``T × B`` with one node per
information state.  It forgets the one thing the opacity conditions are about: *how long* the unobservable
stretches take.  The station graph of the default engine (:func:`milp_opacity.reduce.stations.build_station_graph`,
docs/stations.md §1) keeps it:

* its nodes are the **stations**, the states whose label any part of the problem can see, plus ``q0``; a
  station whose label meets ``Π_o`` is a **Y-state** (the intruder sees a letter there), every other station is
  a **Z-state** (π, decoys or the formula's propositions see it, the intruder does not);
* an **arc** ``(s, t, c)`` stands for every stretch from ``s`` to ``t`` through unlabelled states (which the
  intruder and the automaton read as the empty letter) whose number of unlabelled states is in class ``c`` of
  :class:`~milp_opacity.reduce.relations.EmptyWordClasses`, with the set of **every** weight such a stretch
  can have (an ultimately periodic :class:`~milp_opacity.reduce.periods.UPSet`, exact for every weight, not
  just the shortest) and the automaton relation of reading it.

So it is Definition 2 made exact for weights: in the ``set`` model a run's observation is the set of the
Y-states' letters it shows, its periods are sums of arc weights, and nothing else of a stretch matters.  The
station engine (``method="milp"``, ``formulation="stations"``, the default) decides on exactly this graph: its
π-segments (:class:`~milp_opacity.reduce.segments.SegmentGraph`), decoy period sets
(:class:`~milp_opacity.reduce.decoys.DecoySets`) and prefix table are walks on it, and every plan it returns
is one of its walks realised back on the map (:meth:`StationGraph.realize`).

The decoys need no second graph: the engine builds one for ``φ ∧ GF π`` and the decoy questions walk it counting
visits to γ-stations (the ``GF γ`` of ``φ ∧ GF π ∧ GF γ``), so ``gamma`` only marks those stations.  The engine
sees the weights divided by their common factor; this view shows them as the instance gives them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from milp_opacity.buchi.translate import buchi
from milp_opacity.errors import OptionError
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.stations import StationGraph, build_station_graph
from milp_opacity.ts.instance import Instance

ARCS_IN_JSON = 1000
""":meth:`StationSynthesizer.to_dict` lists the arcs only up to this many (maps where nearly every state is a
station have tens of thousands); the sizes are always complete."""


def weight_set_terms(ws: UPSet) -> int:
    """How many terms the readable form of ``ws`` has: its finite members below the threshold plus one
    progression per residue of its periodic tail (the size of the exact description, not of the set)."""
    return ws.head.bit_count() + ws.tail.bit_count()


@dataclass(frozen=True)
class StationArc:
    """Every stretch from station ``src`` to station ``dst`` through unlabelled states whose number of unlabelled
    states is in class ``cls``, with every weight it can have (``index``: the arc's number in the graph)."""

    index: int
    src: str
    dst: str
    cls: int
    weights: UPSet

    @property
    def cheapest(self) -> int:
        least = self.weights.min()
        assert least is not None, "the station graph keeps only arcs with a weight"
        return least

    def to_dict(self) -> dict[str, Any]:
        return {"src": self.src, "dst": self.dst, "class": self.cls, "weights": str(self.weights),
                "cheapest": self.cheapest, "finite": self.weights.is_finite(), "terms": weight_set_terms(self.weights)}


@dataclass(frozen=True)
class StationSynthesizer:
    """A read-only view of the station graph as a Y/Z synthesizer (module docstring).  ``graph`` is the
    engine's own :class:`StationGraph` (for :meth:`StationGraph.realize`); do not change it."""

    y_states: tuple[str, ...]
    z_states: tuple[str, ...]
    arcs: tuple[StationArc, ...]
    unlabelled: int
    empty_word_classes: int
    gamma: str | None = None
    gamma_stations: tuple[str, ...] = ()
    graph: StationGraph | None = field(default=None, repr=False, compare=False)

    @property
    def stations(self) -> tuple[str, ...]:
        return self.y_states + self.z_states

    def kind(self, q: str) -> str:
        """``"Y"``, ``"Z"``, or ``""`` for an unlabelled state (inside the arcs)."""
        return "Y" if q in self.y_states else "Z" if q in self.z_states else ""

    def arcs_between(self, src: str, dst: str) -> list[StationArc]:
        return [a for a in self.arcs if a.src == src and a.dst == dst]

    def sizes(self) -> dict[str, int]:
        out = {"Y": len(self.y_states), "Z": len(self.z_states), "arcs": len(self.arcs),
               "weight_set_terms": sum(weight_set_terms(a.weights) for a in self.arcs),
               "weight_set_bits": sum(a.weights.threshold + a.weights.period for a in self.arcs),
               "infinite_weight_sets": sum(not a.weights.is_finite() for a in self.arcs),
               "unlabelled_states": self.unlabelled, "empty_word_classes": self.empty_word_classes}
        if self.gamma is not None:
            out["gamma_stations"] = len(self.gamma_stations)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: sizes, the Y- and Z-states, and the arcs with their weight sets in readable form (at most
        :data:`ARCS_IN_JSON` of them; ``arcs_complete`` says whether all are listed)."""
        shown = self.arcs[:ARCS_IN_JSON]
        return {"gamma": self.gamma, "sizes": self.sizes(), "Y": list(self.y_states), "Z": list(self.z_states),
                "gamma_stations": list(self.gamma_stations), "arcs": [a.to_dict() for a in shown],
                "arcs_complete": len(shown) == len(self.arcs)}


def station_synthesizer(instance: Instance, gamma: str | None = None, *,
                        graph: StationGraph | None = None) -> StationSynthesizer:
    """The station graph of ``instance`` for ``φ ∧ GF π`` (the one the station engine builds) as a Y/Z
    synthesizer; ``gamma`` (a decoy candidate) marks the stations carrying it.  ``graph``: an already built
    station graph of the same instance.  Raises what the reduction raises (UnsupportedError, PeriodSetTooLarge)
    where the station engine gives way."""
    if gamma is not None and gamma not in instance.decoys:  # type: ignore[operator]
        raise OptionError(f"gamma {gamma!r} is not a decoy candidate of the instance; candidates: "
                          + ", ".join(instance.decoys))  # type: ignore[arg-type]
    sg = graph if graph is not None else build_station_graph(instance, buchi(instance.mission))
    ys = tuple(q for q in sg.stations if instance.observed(q))
    zs = tuple(q for q in sg.stations if not instance.observed(q))
    arcs = tuple(StationArc(i, sg.stations[a.src], sg.stations[a.dst], a.cls, a.weights) for i, a in enumerate(sg.arcs))
    marked = () if gamma is None else tuple(q for q in sg.stations if gamma in instance.label(q))
    return StationSynthesizer(ys, zs, arcs, len(sg.unlabelled), len(sg.classes), gamma, marked, sg)
