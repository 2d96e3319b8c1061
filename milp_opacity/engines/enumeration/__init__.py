"""``method="enumeration"``: the paper's Algorithm 1, an explicit-enumeration baseline (docs/algorithm1.md).

It decides the best plan among what it enumerates: decoys from the synthesizer's simple cycles threaded through
the product and the ratio filter (:mod:`.decoys`), then plans ρ with a decoy's period and observation as closed
walks of the map (:mod:`.rho`), under the budgets of :mod:`.search`.  ``optimal`` means "best among what it
explored", stated in ``Result.bounds``.

Entry: :func:`milp_opacity.engines.enumeration.solve.solve_enumeration`.
"""
