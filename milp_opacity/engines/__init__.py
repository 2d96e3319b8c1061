"""The engines behind :func:`milp_opacity.solve`, one package or module each; what they all share (results,
options, backends, plan building, the method registry) is in :mod:`milp_opacity.solvers`.

Which runs when (``solvers/registry.py::METHODS`` names the entry of each method):

- ``milp.py``: ``method="milp"`` (the default), the entry: checks the options and dispatches the formulation.
- ``stations/``: ``milp`` on a ``set`` instance, ``formulation="stations"`` (default) or ``"synthesizer"``.
- ``lazy/``: ``milp`` with ``formulation="lazy"``/``"decomposed"``/``"monolithic"``, when the map does not
  compress to stations, and as the last step of every ``sequence`` instance.
- ``sequence/``: ``milp`` on a ``sequence`` instance: the set relaxation first, then ``lazy`` with a word oracle.
- ``enumeration/``: ``method="enumeration"``, the paper's Algorithm 1 (a baseline).
- ``reference.py``: ``method="reference"``, exhaustive within explicit bounds (the arbiter of the tests).
- ``unconstrained.py``: ``method="unconstrained"``, the optimum without opacity (``J*``, every engine's floor).
- ``decoy_search.py``: weight-bitset decoy screens that the ``lazy`` and ``sequence`` engines share.

Imports between engines name public functions only, of modules that import nothing back: ``sequence`` builds
on ``stations`` and ``lazy``; the station oracle falls back on the lazy engine's exact decoy oracle
(``lazy/oracle.py``), and the lazy levels take the set relaxation's station oracle in the ``sequence`` model.
"""
