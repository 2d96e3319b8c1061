"""The bipartite synthesizer (the paper's Definition 2): information states of ``T × B'`` for one decoy."""

from milp_opacity.synthesizer.bipartite import (
    SynthCycle,
    Synthesizer,
    build_synthesizer,
    observable_reach,
    unobservable_reach,
)

__all__ = ["SynthCycle", "Synthesizer", "build_synthesizer", "observable_reach", "unobservable_reach"]
