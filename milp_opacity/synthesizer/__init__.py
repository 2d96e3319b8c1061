"""Synthesizers: the paper's bipartite one (Definition 2): information states of ``T × B'`` for one decoy; and the
station graph read as the exact synthesizer of the ``set`` intruder (:mod:`milp_opacity.synthesizer.stations`)."""

from milp_opacity.synthesizer.bipartite import (
    SynthCycle,
    Synthesizer,
    build_synthesizer,
    observable_reach,
    unobservable_reach,
)
from milp_opacity.synthesizer.stations import StationArc, StationSynthesizer, station_synthesizer

__all__ = ["StationArc", "StationSynthesizer", "SynthCycle", "Synthesizer", "build_synthesizer", "observable_reach",
           "station_synthesizer", "unobservable_reach"]
