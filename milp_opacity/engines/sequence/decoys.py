"""Sequence-opaque plans from the set relaxation's answers: a decoy showing a plan's own word and period
(single-visit or exact, on the word product), the best of the runs that are their own decoys, and the
prefix-cost claim of a plan proven by ``J`` and ``P`` alone (used by :mod:`milp_opacity.engines.sequence.relaxation`).
"""

from __future__ import annotations

import time

from milp_opacity.certify.checker import certify
from milp_opacity.engines.decoy_search import single_visit_decoy
from milp_opacity.engines.lazy.oracle import decoy_at_period
from milp_opacity.engines.lazy.state import State
from milp_opacity.formulation.lifted import plain_loop_graph
from milp_opacity.product.product import build_product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import observation, observed_word
from milp_opacity.solvers.backends import make_solver
from milp_opacity.solvers.plan_builder import build_plan, plan_key
from milp_opacity.solvers.result import Plan
from milp_opacity.synthesizer.word import plan_word_product
from milp_opacity.ts.instance import Instance


def prefix_claim(plan: Plan, found: str) -> str:
    """The prefix-cost tie-break of a plan proven by J and P alone: proven only when the prefix costs nothing."""
    return "proven" if plan.prefix_cost == 0 else f"{found}: not proven minimal (docs/semantics.md)"


def word_decoy(inst: Instance, plan: Plan, solver: str, threads: int | None, cap: float, t0: float) -> Plan | None:
    """A single-visit or exact decoy on the word product of rho's word (within the relaxation's cap)."""
    rho, period, decoys = plan.rho, plan.period, list(inst.decoys)
    word = observed_word(inst, rho)
    xw = plan_word_product(inst, word)
    graph = plain_loop_graph(xw)
    if graph.num_nodes == 0:
        return None
    observed = plan.observation if isinstance(plan.observation, frozenset) else None
    found = single_visit_decoy(xw, graph, observed, period, decoys)
    if found is not None:
        got = certified_plan(inst, rho, found[0], found[1])
        if got is not None:
            return got
    left = max(0.0, cap - (time.perf_counter() - t0))
    if left <= 0:
        return None
    # its models are refused under the cap's deadline when their build would outlast it (formulation/build_budget.py)
    opt = make_solver(solver, time_limit=left, mip_gap=0.0, threads=threads, verbose=False)
    ans = decoy_at_period(inst, xw, build_product(inst, "true"), period, opt, solver, State(), connectivity="mixed",
                          verbose=False, t_start=time.perf_counter(), time_limit=left, max_iterations=50,
                          decode_budget=20_000, graph=graph)
    if ans.outcome == "found" and ans.decoy is not None and ans.gamma is not None:
        return certified_plan(inst, rho, ans.decoy, ans.gamma)
    return None


def best_own_decoy(inst: Instance, own: list[tuple[Lasso, str | None]]) -> Plan | None:
    """The best of the set engine's runs that are their own decoys, rebuilt and certified in ``inst``'s model."""
    best: Plan | None = None
    for rho, gamma in own:
        assert gamma is not None
        got = certified_plan(inst, rho, rho, gamma)
        if got is not None and (best is None or plan_key(inst, got) < plan_key(inst, best)):
            best = got
    return best


def certified_plan(inst: Instance, rho: Lasso, xi: Lasso, gamma: str) -> Plan | None:
    """The plan ``(rho, xi, gamma)`` if the certificate checker passes it, else None.

    Two runs the intruder tells apart fail before any plan is built (one pass over each loop instead of
    the checker's dozen: a relaxation's decoy usually shows another word, and map-sized loops are long)."""
    if xi != rho and observation(inst, rho) != observation(inst, xi):
        return None
    p = build_plan(inst, rho, xi, gamma)
    return p if certify(inst, p).ok else None
