"""``method="enumeration"``: the paper's Algorithm 1, an explicit-enumeration baseline.

For each decoy ``γ``: build ``B'`` for ``φ ∧ GF π ∧ GF γ``, the product and the
bipartite synthesizer; enumerate the synthesizer's simple cycles, thread each
through the product to get concrete decoy cycles, keep the accepting ones that
pass the ratio filter ``J_ξ(π) = k·J_ξ(γ)`` and project them to ``T`` (with a
prefix from ``q0``).  Then match ``ρ``: a run of ``φ ∧ GF π`` whose period is
the decoy's and whose observation equals the decoy's, searched as closed walks
of ``T`` of exactly that period, with the cheapest prefix that gives the right
observation.  It is a baseline: what it does not enumerate it cannot find
(see docs/algorithm1.md), so ``OPTIMAL`` here means "best among what it
explored", stated in ``Result.bounds`` and ``Result.message``.
"""

from __future__ import annotations

import time
from typing import Any

from milp_opacity.engines.enumeration.decoys import decoys_for_gamma
from milp_opacity.engines.enumeration.rho import match_rho
from milp_opacity.engines.enumeration.search import (
    Budget,
    Decoy,
    Search,
    Stop,
    Target,
)
from milp_opacity.errors import OptionError
from milp_opacity.product.product import build_product
from milp_opacity.solvers.options import TIME_LIMIT, VERBOSE, OptionSpec, declare_options
from milp_opacity.solvers.result import Result, Status, Termination
from milp_opacity.synthesizer.bipartite import build_synthesizer
from milp_opacity.ts.instance import Instance


# ---------------------------------------------------------------------------------------------
def _check_options(max_cycles: int | None, time_limit: float | None, max_cycle_length: int | None,
                   synthesizer_laps: int) -> None:
    if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(max_cycles, int) or max_cycles < 1):
        raise OptionError(f"max_cycles must be a positive integer or None (no budget), got {max_cycles!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0):
        raise OptionError(f"time_limit must be a positive number of seconds or None, got {time_limit!r}")
    if max_cycle_length is not None and (isinstance(max_cycle_length, bool) or not isinstance(max_cycle_length, int)
                                         or max_cycle_length < 1):
        raise OptionError(f"max_cycle_length must be a positive integer or None, got {max_cycle_length!r}")
    if isinstance(synthesizer_laps, bool) or not isinstance(synthesizer_laps, int) or synthesizer_laps < 1:
        raise OptionError(f"synthesizer_laps must be a positive integer (1 = the paper), got {synthesizer_laps!r}")


@declare_options(
    max_cycles=OptionSpec(int, "cycles enumerated on each side (decoys, rho); none: no budget", min=1, none_ok=True),
    time_limit=TIME_LIMIT,
    max_cycle_length=OptionSpec(int, "longest enumerated cycle, in states; none: no bound", min=1, none_ok=True),
    synthesizer_laps=OptionSpec(int, "laps of each synthesizer cycle threaded through the product (1: the paper)",
                                min=1, max=64),
    verbose=VERBOSE,
)
def solve_enumeration(instance: Instance, *, max_cycles: int | None = 100000, time_limit: float | None = 60.0,
                      max_cycle_length: int | None = None, synthesizer_laps: int = 1,
                      verbose: bool = False) -> Result:
    """Algorithm 1 of the paper (see docs/algorithm1.md for every interpretation).

    ``max_cycles`` bounds the cycles enumerated on each side (synthesizer
    cycles and the product cycles threaded through them for the decoys; closed
    walks for ``ρ``); ``max_cycle_length`` bounds the length (in states) of
    every enumerated cycle; ``time_limit`` is wall-clock seconds.
    ``synthesizer_laps`` threads the product through each synthesizer cycle
    unrolled that many times (1, the paper: only product cycles that are simple
    along one lap of the pattern are found; more laps find more decoys).
    """
    _check_options(max_cycles, time_limit, max_cycle_length, synthesizer_laps)
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + float(time_limit)
    inst = instance
    search = Search(inst, verbose)
    search.stats.update(per_gamma={g: {} for g in inst.decoys}, rho_walks=0, rho_walks_accepted=0,  # type: ignore[union-attr]
                        rho_dfs_steps=0, candidates=0, certified=0, certificate_failures=0)
    index: dict[tuple[int, Target], list[Decoy]] = {}
    xi_budget = Budget(max_cycles, deadline)
    rho_budget = Budget(max_cycles, deadline)
    stop: Termination | None = None
    stop_side = ""
    build_time = 0.0
    try:
        tb = time.perf_counter()
        build_product(inst, inst.mission)
        for gamma in inst.decoys:  # type: ignore[union-attr]
            build_synthesizer(inst, gamma)
        build_time = time.perf_counter() - tb
        search.log(f"built products and synthesizers in {build_time:.3f} s")
        try:
            for gamma in inst.decoys:  # type: ignore[union-attr]
                decoys_for_gamma(inst, gamma, xi_budget, search, max_cycle_length, synthesizer_laps, index)
                search.log(f"gamma={gamma}: {search.stats['per_gamma'][gamma]}")
        except Stop as s:
            if s.termination == Termination.TIME_LIMIT:
                raise
            stop, stop_side = s.termination, "decoy"  # go on with the decoys found so far
            search.log("decoy enumeration stopped by the cycle budget; matching the decoys found so far")
        match_rho(inst, index, rho_budget, search, max_cycle_length)
    except Stop as s:
        if s.termination == Termination.BUDGET_LIMIT:
            stop_side = "decoy and rho" if stop_side else "rho"
        stop = s.termination
    except KeyboardInterrupt:  # SIGINT: keep the best certified plan so far
        stop = Termination.INTERRUPTED
    return _result(search, index, xi_budget, rho_budget, stop, stop_side, t0, build_time, max_cycles, time_limit,
                   max_cycle_length, synthesizer_laps)


def _result(search: Search, index: dict[tuple[int, Target], list[Decoy]], xi_budget: Budget, rho_budget: Budget,
            stop: Termination | None, stop_side: str, t0: float, build_time: float, max_cycles: int | None,
            time_limit: float | None, max_cycle_length: int | None, synthesizer_laps: int) -> Result:
    """The enumeration's Result: its statistics, what it explored (the scope of any claim) and why it stopped."""
    total = xi_budget.used + rho_budget.used
    stats = search.stats
    stats.update(cycles_enumerated=total, decoy_side_cycles=xi_budget.used, rho_side_cycles=rho_budget.used,
                 decoy_targets=len(index), complete=stop is None,
                 decoy_periods=sorted({p for p, _ in index}))
    bounds: dict[str, int] = {"cycles_enumerated": total}
    if max_cycle_length is not None:
        bounds["max_cycle_length"] = max_cycle_length
    bounds["synthesizer_laps"] = synthesizer_laps
    scope = ("what Algorithm 1 explores: decoys threaded through simple synthesizer cycles"
             + (f" unrolled {synthesizer_laps} times" if synthesizer_laps > 1 else "")
             + ", rho as closed walks with a decoy's period; a baseline that can miss solutions, "
             "not a global optimality claim")
    plan = search.best
    wall = time.perf_counter() - t0
    if stop is not None:
        why = {Termination.BUDGET_LIMIT: f"cycle budget max_cycles={max_cycles} exhausted on the {stop_side} side",
               Termination.TIME_LIMIT: f"time limit {time_limit} s reached",
               Termination.INTERRUPTED: "interrupted"}[stop]
        status = Status.FEASIBLE if plan is not None else Status.UNKNOWN
        message = (f"stopped early ({why}): "
                   + ("best certified plan found so far, optimality not proven" if plan else "no plan found")
                   + f"; search space: {scope}")
    elif plan is not None:
        status = Status.OPTIMAL
        message = f"optimal among {scope}"
    else:
        status = Status.INFEASIBLE
        message = f"no opaque plan among {scope}: " + _infeasibility_reason(stats, index)
    search.log(message)
    return Result(
        method="enumeration", status=status, termination=stop or Termination.COMPLETED, plan=plan,
        objective=plan.J_rho if plan else None, bounds=bounds if stop is None else {}, wall_time=wall,
        build_time=build_time, solve_time=wall - build_time, solver="algorithm1", stats=stats, message=message,
        log="\n".join(search.log_lines),
    ).settle_scope()


def _infeasibility_reason(stats: dict[str, Any], index: dict[tuple[int, Target], list[Decoy]]) -> str:
    per = stats["per_gamma"].values()
    if not any(s.get("accepting_decoy_loops") for s in per):
        return ("no accepting product cycle follows a synthesizer cycle for any gamma "
                "(no decoy run of phi & GF pi & GF gamma was found)")
    if not any(s.get("ratio_filter_passed") for s in per):
        return "decoy loops exist but none passes the ratio filter J_xi(pi) = k * J_xi(gamma)"
    if not index:
        return "no decoy loop admits a prefix from the initial state"
    return (f"no run of phi & GF pi has the period and observation of a decoy (decoy periods "
            f"{stats['decoy_periods']}; {stats['rho_walks']} rho walks examined)")
