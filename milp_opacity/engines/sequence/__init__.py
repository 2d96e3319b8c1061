"""The ``sequence`` observation model under ``method="milp"`` (docs/engines/sequence.md).

The intruder sees the word of observations, not only its set.  Step 0 (:mod:`.relaxation`) solves the ``set``
model with the station engine as a relaxation: its global answers settle or bound the sequence answer
(:mod:`.decoys` checks its plans against the word).  Then a short bounded reference search may give a first
plan (:mod:`.seed`), and the lazy engine runs with the word oracle (:mod:`.oracle`), which decides whether rho's
loop support has a decoy showing the same word.

Entries (called by ``engines/milp.py``): :func:`milp_opacity.engines.sequence.relaxation.set_relaxation`,
:func:`milp_opacity.engines.sequence.seed.offer_reference_seed` and
:class:`milp_opacity.engines.sequence.oracle.SequenceOracle`.
"""
