"""What a lazy solve proved, in words: status, scope, bounds, message and statistics.

The claim shrinks to what was proven (docs/semantics.md, "Status and termination"): a stop keeps
the last completed period level; a global claim needs the optimum to equal the global lower bound.
"""

from __future__ import annotations

import time

from milp_opacity.certify.checker import certify
from milp_opacity.decode.prefix import cheapest_prefix, cheapest_prefix_for_word
from milp_opacity.engines.lazy.engine import Engine, Search, plan_key
from milp_opacity.engines.lazy.state import State
from milp_opacity.product.product import Product
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance


def report_result(eng: Engine, srch: Search, result: Result, mip_gap: float, max_gap: int | None) -> None:
    """Status, bounds, message and statistics: the claim shrinks to what was proven."""
    st, pmax, j_star, termination = eng.st, eng.pmax, eng.j_star, srch.termination
    # On a stop, the claim shrinks to the last period level that was completed (reported in bounds).
    claim_period = pmax if termination == Termination.COMPLETED else srch.proven_level
    incumbent = srch.incumbent
    unproven = bool(st.undecided) and incumbent is None  # supports cut unproven (decode_budget): nothing proven
    if unproven:
        claim_period = 0
        if termination == Termination.COMPLETED:
            termination = Termination.BUDGET_LIMIT
    if incumbent is None:
        # an early stop proves only "nothing with P <= claim_period": infeasible within that bound, never
        # globally (a completed level is a proof: unknown must not hide it), and nothing at all below one level
        done = termination == Termination.COMPLETED or (claim_period > 0 and not unproven)
        status = Status.INFEASIBLE if done else Status.UNKNOWN
    elif claim_period >= incumbent.period and srch.incumbent_exact and st.undecided == 0 and mip_gap == 0:
        status = Status.OPTIMAL
    else:
        status = Status.FEASIBLE
    if incumbent is not None:
        incumbent = _polish_prefix(eng.instance, eng.prod, incumbent, st)
    result.plan = incumbent
    result.status, result.termination = status, termination
    global_claim = incumbent is not None and status == Status.OPTIMAL and incumbent.J_rho == j_star
    if incumbent is not None:
        result.objective = incumbent.J_rho
        # bound holds over every run: J* unless the optimum itself is global (then it is J* anyway)
        result.bound = incumbent.J_rho if global_claim else j_star
        result.gap = (incumbent.J_rho - result.bound) / incumbent.J_rho if incumbent.J_rho else 0.0
    else:
        result.bound = j_star
    # bounds carry only what was proven: a bounded optimality/infeasibility claim; nothing otherwise
    if incumbent is not None and status == Status.OPTIMAL:  # what each level of the objective's key is
        result.stats["tie_breaks"] = {
            "J_rho": "proven", "period": "proven",
            "prefix_cost": "proven" if incumbent.prefix_cost == 0 else
            "cheapest prefix for the loop found (and its decoy's observation); another loop of the same "
            "(J_rho, P) may have a cheaper one: not proven minimal (docs/semantics.md)"}
    if not global_claim and status in (Status.OPTIMAL, Status.INFEASIBLE):
        result.bounds = {"max_period": claim_period or pmax}
        if max_gap is not None and max_gap < pmax:
            result.bounds["max_gap"] = max_gap
    result.stats["proven_period"] = claim_period
    if st.undecided and termination == Termination.COMPLETED:
        result.termination = Termination.BUDGET_LIMIT  # a plan, but the proof stopped at decode_budget
    if incumbent is None and claim_period:
        result.message = (f"no opaque plan with period ≤ {claim_period}"
                          + (f" and J_rho ≤ {max_gap}" if max_gap is not None and max_gap < pmax else "")
                          + " (every MILP level infeasible after safe cuts)")
    if termination != Termination.COMPLETED and claim_period < pmax and not unproven:
        scope = (f"the claim holds for P ≤ {claim_period}" if claim_period else
                 "no period level was completed, so nothing is proven beyond the plan's certificate")
        result.message += (("; " if result.message else "") + f"stopped ({termination.value}) before periods up to "
                           f"{pmax} were searched: {scope}")
        if incumbent is not None and incumbent.J_rho == j_star:
            result.message += ("; J_rho equals its global lower bound, so it is optimal; the period and prefix "
                               "tie-breaks are not proven")
    if st.undecided:
        what = "optimality" if incumbent is not None else "infeasibility"
        result.message += (("; " if result.message else "") + f"{st.undecided} support(s) cut after the circuit "
                           f"search hit decode_budget={eng.decode_budget}: {what} not proven")
    _report_stats(eng, result)


def _report_stats(eng: Engine, result: Result) -> None:
    st = eng.st
    result.build_time, result.solve_time = st.build_time, st.solve_time
    result.stats.update({
        "iterations": st.iterations, "cuts": sum(len(c) for c in st.cuts) + st.other_cuts,
        "undecided_cuts": st.undecided,
        "mip_nodes": st.mip_nodes, "decode_steps": st.decode_steps, "model": st.deciding_model or st.model_stats,
        "last_model": st.model_stats, "levels": st.levels,
        "bounds_used": {"max_period": eng.pmax, **eng.bounds_base},
        "formulation": eng.formulation,
        "oracle": {"calls": st.oracle_calls, "time": st.oracle_time, "no_decoy_cuts": len(st.ep_cuts),
                   "decoys_found": sum(v is not None for v in st.decoys.values()),
                   "station_answers": st.station_answers},
    })
    if eng.sequence is not None:
        result.stats["sequence"] = dict(eng.sequence.stats, observer=eng.sequence.observer.sizes())
    result.log = "\n".join(st.log)
    result.wall_time = time.perf_counter() - eng.t_start
    result.settle_scope()


def _polish_prefix(inst: Instance, prod: Product, plan: Plan, st: State) -> Plan:
    """Keep the loops, replace rho's prefix by the cheapest one with the same observations (if cheaper)."""
    assert plan.xi is not None and plan.gamma is not None
    if isinstance(plan.observation, frozenset):
        found = cheapest_prefix(prod, plan.rho.loop, plan.observation)
    else:  # sequence: the cheapest prefix that keeps rho's word (the decoy's)
        found = cheapest_prefix_for_word(prod, plan.rho.loop, plan.observation)
    if found is None:
        return plan
    better = build_plan(inst, found[0], plan.xi, plan.gamma)
    if plan_key(better) < plan_key(plan) and certify(inst, better).ok:
        st.log.append(f"prefix polished: cost {plan.prefix_cost} -> {better.prefix_cost}")
        return better
    return plan
