"""What every engine shares: the method registry behind :func:`milp_opacity.solve` (``registry.py``), declared
options (``options.py``), MILP backends (``backends.py``), weight scaling (``scaling.py``), plan building
(``plan_builder.py``), the one result type (``result.py``) and the prefix-cost claim (``prefix_claim.py``).

The engines themselves live in :mod:`milp_opacity.engines`, one package or module each.
"""
