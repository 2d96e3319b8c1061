"""The lifted MILP engine (``formulation="lazy"``, also ``"decomposed"``/``"monolithic"``; docs/engines/lazy.md).

It decides the opaque-optimal plan within a period bound (globally when the plan reaches a global lower bound):
a master MILP over the plan ρ on the clock-lifted product proposes the lexicographically best ρ, a decoy oracle
(:mod:`.oracle`) decides exactly whether a decoy with ρ's ``(E, P)`` exists, and what none has is cut
(:mod:`.cuts`, :mod:`.floor_cuts`) and the master solved again (:mod:`.loop`), period level by period level
(:mod:`.levels`).  :mod:`.engine` and :mod:`.state` hold what one solve shares; :mod:`.report` says what it proved.

Entry: :func:`milp_opacity.engines.lazy.levels.search_levels`, on an :class:`~.engine.Engine` that
``engines/milp.py`` assembles.  The station engine's exact fallback uses :func:`.oracle.decoy_oracle`.
"""
