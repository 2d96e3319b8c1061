"""A first incumbent for the sequence model's lazy engine: a short bounded reference search.

The lazy engine's plans come from its masters and the set relaxation's own-decoy runs.  Where the
optimal loops are short (a handful of states) but the product is wide, the exhaustive reference with
its default bounds finds a sequence-opaque plan in seconds while the masters find none in a minute
(``case_copies_seq``: ``J = 5`` in about 2 s at every size to k = 64; the engine alone had no plan
at k ≥ 16 within 60 s).  Its plan only *seeds* the engine: optimal within the reference's bounds is
not a claim about every run, so the engine still proves it or improves on it, and the result says
where the plan came from.  The search gets a small share of the time and a cap on the runs it holds.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

from milp_opacity import progress
from milp_opacity.certify.checker import certify
from milp_opacity.runs.plan import Plan
from milp_opacity.solvers.plan_builder import plan_key
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")

SEED_SHARE = 0.1
"""Share of the solve's time limit the search may take (and never more than half of what is left)."""
SEED_CAP = 5.0
"""Seconds the search may take at most (also without a time limit)."""
SEED_RUNS = 200_000
"""Runs and loops the search may hold (about 1 kB each): past it, it stops with no plan."""
SEED_LOOP_STEPS, SEED_PREFIX_STEPS = 8, 4
"""The reference's default bounds: canonical loops of at most 8 states, prefixes of at most 4."""
SEED_FROM = (f"the bounded reference search (loops of at most {SEED_LOOP_STEPS} states, prefixes of at most "
             f"{SEED_PREFIX_STEPS}), as the lazy engine's first incumbent")


@dataclass
class ReferenceSeed:
    """What the search gave: a certified plan (or None) and what to report of it."""

    plan: Plan | None = None
    stats: dict[str, Any] = field(default_factory=dict)


def reference_seed(instance: Instance, time_limit: float | None, t_start: float) -> ReferenceSeed:
    """The bounded reference's plan for ``instance`` (sequence model), certified, within its small budget."""
    from milp_opacity.engines.reference import solve_reference

    budget = SEED_CAP if time_limit is None else min(
        SEED_CAP, SEED_SHARE * time_limit, 0.5 * (time_limit - (time.perf_counter() - t_start)))
    if budget < 0.05:
        return ReferenceSeed(stats={"skipped": "no time left"})
    t0 = time.perf_counter()
    r = solve_reference(instance, max_prefix_steps=SEED_PREFIX_STEPS, max_loop_steps=SEED_LOOP_STEPS,
                        time_limit=budget, max_runs=SEED_RUNS)
    stats: dict[str, Any] = {"status": r.status.value, "time": round(time.perf_counter() - t0, 3),
                             "budget": round(budget, 3)}
    plan = r.plan if r.plan is not None and certify(instance, r.plan).ok else None
    if plan is not None:
        stats["J_rho"], stats["period"] = plan.J_rho, plan.period
    log.info("bounded reference seed: %s", stats)
    return ReferenceSeed(plan, stats)


def better_seed(instance: Instance, seed: Plan | None, candidate: Plan | None, max_period: int | None = None) -> bool:
    """Does ``candidate`` beat ``seed`` (objective order: J_rho, then P, then the prefix cost) inside a user's
    ``max_period`` (a seed outside it is not used, so it must not replace one inside)?"""
    if candidate is None or (max_period is not None and candidate.period > max_period):
        return False
    return seed is None or plan_key(instance, candidate) < plan_key(instance, seed)


def offer_reference_seed(instance: Instance, seed: Plan | None, seed_from: str, floor: float | None,
                         max_period: int | None, time_limit: float | None,
                         t_start: float) -> tuple[Plan | None, str, dict[str, Any] | None]:
    """The lazy engine's seed after the search: its plan if better (``seed``, its origin, and the search's stats;
    no search, ``None`` stats, when ``seed`` already sits at the global lower bound ``floor``: no plan beats its J)."""
    if seed is not None and floor is not None and seed.J_rho <= floor:
        return seed, seed_from, None
    progress.report("reference seed", best=None if seed is None else seed.J_rho)
    found = reference_seed(instance, time_limit, t_start)
    if better_seed(instance, seed, found.plan, max_period):
        progress.report("reference seed", best=found.plan.J_rho, period=found.plan.period)
        return found.plan, SEED_FROM, found.stats
    return seed, seed_from, found.stats
