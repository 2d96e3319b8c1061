"""Benchmark sweeps for milp_opacity: ``python -m benchmarks.run`` and ``python -m benchmarks.report`` (see README.md)."""
