"""The station engine (``formulation="stations"``, the default for ``set`` instances; docs/stations.md).

It decides the opaque-optimal plan for every period, not within a bound: the map is compressed to its stations,
the periods a plan and a decoy can have become ultimately periodic sets, and the levels of ``J_ρ`` are walked
upwards, each candidate ``(E, P)`` decided exactly (the decoy by :mod:`.oracle`, the plan's cheapest prefix by
the loop MILP of :mod:`.milp`, the third tie-break by :mod:`.prefix_bound`).  ``formulation="synthesizer"``
scans each level with one MILP instead (:mod:`.synthesizer_milp`).  :mod:`.run` holds the state every phase
shares.

Entry: :func:`milp_opacity.engines.stations.solve.solve_stations` (called by ``engines/milp.py``).
"""
