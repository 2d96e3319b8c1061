"""The solve-decode-certify-cut loop shared by every model of the MILP engine.

Solve, add lazy connectivity cuts, decode each loop support (``decode/runs.py``),
cut what no ordering realises (``engines/lazy/cuts.py``), ask the decoy oracle
when rho decodes alone, certify, and cut a plan that fails — until a certified
plan, infeasibility or a limit.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

import pyomo.environ as pyo

from milp_opacity import progress
from milp_opacity.certify.checker import certify
from milp_opacity.decode.runs import decode_run
from milp_opacity.engines.lazy.cuts import apply_cut, failed_family, unrealisable_period_vector
from milp_opacity.engines.lazy.state import Cut, OracleAnswer, Proposal, State, edge_keys
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.milp_model import (
    add_connectivity_cuts,
    add_nogood,
    add_observation_period_nogood,
    add_period_nogood,
    add_proportional_counts_nogood,
    gap_above_terms,
    loop_solution,
    observation_period_terms,
    prefix_solution,
)
from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.plan import Plan
from milp_opacity.solvers.backends import SolveOutcome, run_solver
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.synthesizer.word import WordProduct
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")

RESERVE_SECONDS = 1.0
RESERVE_SHARE = 0.02
"""No (re-)solve starts with less than ``min(RESERVE_SECONDS, RESERVE_SHARE · time limit)`` left: handing a model to
HiGHS and back costs about a second before the solver reads its limit (measured: a 3,603-row master of
``case_copies_seq`` 16 started with 0.02 s left returned at +1.0 s; a re-solve of ``case_chain_seq`` 64's master
with well under a second left, at +2.4 s), so such a solve only ever ended past the limit."""


def out_of_time(t_start: float, time_limit: float | None) -> bool:
    """Whether too little of ``time_limit`` is left to start another solve (:data:`RESERVE_SECONDS`)."""
    if time_limit is None:
        return False
    left = time_limit - (time.perf_counter() - t_start)
    return left <= min(RESERVE_SECONDS, RESERVE_SHARE * time_limit)


def cut_loop(inst: Instance, prod: Product, model: pyo.ConcreteModel, mmap: Any, graphs: dict[str, LoopGraph],
              opt: Any, solver: str, st: State, verbose: bool, t_start: float, time_limit: float | None,
              max_iterations: int, decode_budget: int,
              oracle: Callable[[Proposal], OracleAnswer] | None = None,
              split: bool = False) -> tuple[str, Plan | None]:
    """Solve, decode, certify, cut; repeat until a certified plan, infeasibility or a limit.

    With an ``oracle`` (decomposed formulation) xi in the model is a relaxed decoy: when its
    support has no ordering with an integral ratio, the oracle decides whether *any* decoy has
    the model's ``(E, P)``; if none does, that pair is cut off (safe: no rho with it is opaque).
    (Lazy formulation: no xi in the model; the oracle is asked once rho decodes.)  The
    ``sequence`` oracle may instead find no opaque run on rho's whole support: then that
    support is cut.
    """
    keys = {r: {k: e for e, k in enumerate(edge_keys(g))} for r, g in graphs.items()}
    ekeys = {r: edge_keys(g) for r, g in graphs.items()}
    while True:
        if st.iterations >= max_iterations:
            return "iterations", None
        if out_of_time(t_start, time_limit):
            return "time_limit", None
        left = None if time_limit is None else time_limit - (time.perf_counter() - t_start)
        out = _solve_once(opt, solver, model, st, verbose, left, split)
        if out.status == "infeasible":
            return "infeasible", None
        if out.status in ("time_limit",):
            return "time_limit", None
        if out.status == "error" or out.objective is None:
            return "error", None
        conn_cuts = sum(add_connectivity_cuts(model, r, graphs[r]) for r in ("rho", "xi") if r in graphs)
        if conn_cuts:
            st.other_cuts += conn_cuts
            st.log.append(f"  {conn_cuts} connectivity cut(s): a loop support split into pieces")
            continue
        period = int(round(pyo.value(model.period)))
        runs = [r for r in ("rho", "xi") if r in graphs]
        observed = frozenset(a for a in model.observed if pyo.value(model.observed[a]) > 0.5)
        decoded, cut_now, cut_ts = _decode_loops(inst, prod, model, mmap, graphs, ekeys, runs, period, st,
                                                 decode_budget, oracle is not None)
        if cut_ts:
            continue  # a TS period vector was cut: re-solve
        oracle_used = False
        if oracle is not None and not cut_now and decoded.get("xi") is None:
            ans = oracle(_proposal(model, graphs, decoded, observed, period))
            if ans.outcome == "found":
                decoded["xi"], oracle_used = (ans.decoy, ans.gamma), True  # type: ignore[assignment]
                if ans.rho is not None:
                    decoded["rho"] = (ans.rho, None)  # another run of rho's support: the one the decoy serves
            elif ans.outcome in ("none", "no_support"):
                _cut_refuted(inst, model, graphs, keys, ekeys, st, ans, observed, period)
                continue
            else:
                return ans.outcome, None
        if cut_now:
            for c in cut_now:
                st.cuts.append([c])
                apply_cut(model, graphs, keys, [c])
            st.log.append(f"  cut {[c.run for c in cut_now]}: no circuit realises the support with period {period}")
            continue
        plan = _certified_or_cut(inst, model, graphs, keys, ekeys, runs, decoded, st, oracle_used, observed, period)
        if plan is None:
            continue
        if out.status == "optimal":
            return "optimal", plan
        return ("time_limit" if "time_limit" in out.status else "feasible"), plan


def _solve_once(opt: Any, solver: str, model: pyo.ConcreteModel, st: State, verbose: bool, left: float | None,
                split: bool) -> SolveOutcome:
    """One solve of the model (per multiplicity when ``split``), counted and logged."""
    st.iterations += 1
    ts = time.perf_counter()
    out = (solve_by_multiplicity(opt, solver, model, verbose, left) if split else
           run_solver(opt, solver, model, verbose=verbose, time_limit=left))
    st.solve_time += time.perf_counter() - ts
    st.mip_nodes += out.nodes or 0
    st.log.append(f"iteration {st.iterations}: {out.status} objective={out.objective} bound={out.bound}")
    if out.log:
        st.log.append(out.log)
    log.info(st.log[-1] if not out.log else st.log[-2])
    progress.report("milp", iteration=st.iterations, cuts=sum(len(c) for c in st.cuts) + st.other_cuts)
    return out


def _decode_loops(inst: Instance, prod: Product, model: pyo.ConcreteModel, mmap: Any, graphs: dict[str, LoopGraph],
                  ekeys: dict[str, list[Any]], runs: list[str], period: int, st: State, decode_budget: int,
                  lazy_decoy: bool) -> tuple[dict[str, tuple[Lasso, str | None] | None], list[Cut], bool]:
    """Decode each run's loop; a support no ordering realises becomes a cut (TS period vector first).

    Returns the decoded runs, the support cuts to add and whether a TS period vector was cut
    (then the model is re-solved at once).  With ``lazy_decoy`` an undecodable xi is left to
    the oracle.
    """
    decoded: dict[str, tuple[Lasso, str | None] | None] = {}
    cut_now: list[Cut] = []
    cut_ts = False
    for run in runs:
        if run == "xi" and lazy_decoy and cut_now:
            break  # rho's support is cut first; the decoy is looked at once rho decodes
        g = graphs[run]
        counts, mult = loop_solution(model, run, g)
        entry, shown = prefix_solution(model, run)
        lasso, gamma, exhausted, steps = decode_run(inst, prod, g, counts, mult, period, mmap.prefixes.walk(entry, shown),
                                                     run, model, decode_budget)
        st.decode_steps += steps
        if lasso is None and run == "xi" and lazy_decoy:
            break  # the oracle looks for any decoy with this (E, P)
        z = unrealisable_period_vector(inst, model, run, period, decode_budget, st) if lasso is None else None
        local = False
        if z is None and lasso is None and run == "xi" and isinstance(prod, WordProduct):
            # valid everywhere, yet no ordering reads this word product's loop word: cut here only
            z = unrealisable_period_vector(inst, model, run, period, decode_budget, st, prod.loop_class)
            local = z is not None
        if z is not None:
            add_period_nogood(model, run, z)
            if not local:
                st.period_cuts.append((run, period, z))
            st.other_cuts += 1
            st.log.append(f"  cut {run}'s TS period vector: no ordering of it is a valid period {period}"
                          + (" with this loop word" if local else ""))
            cut_ts = True
            continue
        if lasso is None:
            if exhausted:
                st.undecided += 1
                cut_now.append(Cut(run, {ekeys[run][e]: c for e, c in counts.items()}, mult))
            else:
                for cc, mm in failed_family(inst, prod, g, counts, mult, period, run,
                                             mmap.bounds.max_multiplicity, decode_budget, st):
                    cut_now.append(Cut(run, {ekeys[run][e]: c for e, c in cc.items()}, mm))
        decoded[run] = None if lasso is None else (lasso, gamma)
    return decoded, cut_now, cut_ts


def _proposal(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph],
              decoded: dict[str, tuple[Lasso, str | None] | None], observed: frozenset[str], period: int) -> Proposal:
    """What the oracle is asked: the model's (E, P) and, when the model has one, rho's decoded run and support."""
    prop = Proposal(observed, period, int(model.period.ub))
    got = decoded.get("rho")
    if got is not None:
        prop.rho, prop.graph = got[0], graphs["rho"]
        prop.counts, prop.mult = loop_solution(model, "rho", graphs["rho"])
        prop.max_gap = int(round(pyo.value(model.J_rho)))
    return prop


def _cut_refuted(inst: Instance, model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
                 ekeys: dict[str, list[Any]], st: State, ans: OracleAnswer, observed: frozenset[str],
                 period: int) -> None:
    """The oracle's "none" / "no_support": the cut it proves (kept in ``st`` for later models)."""
    if ans.outcome == "none":
        _cut_no_decoy(model, st, ans, observed, period)
    elif ans.letter_counts is not None:
        hi = ans.upto if ans.upto is not None else period
        add_proportional_counts_nogood(model, "rho", inst, ans.letter_counts, period, min(hi, int(model.period.ub)))
        st.rho_count_cuts.append((period, hi, ans.letter_counts))
        st.other_cuts += 1
        st.log.append(f"  cut {period} ≤ P ≤ {hi} with letter counts ∝ those of rho: no decoy has such counts")
    elif ans.period_vector is not None:
        j = ans.max_gap
        add_period_nogood(model, "rho", ans.period_vector, extra=None if j is None else gap_above_terms(model, j))
        st.rho_word_cuts.append((period, ans.period_vector, j))
        st.other_cuts += 1
        st.log.append(f"  cut rho's TS period vector{'' if j is None else f' for J ≤ {j}'}: no ordering of "
                      "it, from any prefix, has a decoy with its word")
    else:
        _cut_support(model, graphs, keys, ekeys, st, ans.undecided)


def _cut_support(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
                 ekeys: dict[str, list[Any]], st: State, undecided: bool) -> None:
    """No run of rho's loop support has a decoy (sequence oracle): cut that support, in this and later models."""
    counts, mult = loop_solution(model, "rho", graphs["rho"])
    cut = Cut("rho", {ekeys["rho"][e]: c for e, c in counts.items()}, mult)
    st.cuts.append([cut])
    apply_cut(model, graphs, keys, [cut])
    if undecided:
        st.undecided += 1
    st.log.append("  cut rho's support: no ordering of it, from any prefix, has a decoy with its word"
                  + (" (undecided: the orderings were not all enumerated)" if undecided else ""))


def _cut_no_decoy(model: pyo.ConcreteModel, st: State, ans: OracleAnswer, observed: frozenset[str],
                  period: int) -> None:
    """The oracle found no decoy: cut its ``(E, P)`` range (every ``E`` with ``any_observation``)."""
    hi = ans.upto if ans.upto is not None else period
    cut_e = None if ans.any_observation else observed
    add_observation_period_nogood(model, cut_e, period, min(hi, int(model.period.ub)))
    st.other_cuts += 1
    if (cut_e, period, hi) not in st.ep_cuts:
        st.ep_cuts.append((cut_e, period, hi))
    st.log.append(f"  cut {'any E' if cut_e is None else 'E = {' + ', '.join(sorted(observed)) + '}'}, "
                  f"{period} ≤ P ≤ {hi}: no decoy has them")


def _certified_or_cut(inst: Instance, model: pyo.ConcreteModel, graphs: dict[str, LoopGraph],
                      keys: dict[str, dict[Any, int]], ekeys: dict[str, list[Any]], runs: list[str],
                      decoded: dict[str, tuple[Lasso, str | None] | None], st: State, oracle_used: bool,
                      observed: frozenset[str], period: int) -> Plan | None:
    """The decoded plan if it certifies; otherwise it is cut (never returned) and None."""
    xi, gamma = decoded["xi"]  # type: ignore[misc]
    rho = decoded["rho"][0] if "rho" in decoded else xi  # type: ignore[index]
    plan = build_plan(inst, rho, xi, gamma)
    cert = certify(inst, plan)
    if cert.ok:
        return plan
    if oracle_used:
        counts, mult = loop_solution(model, "rho", graphs["rho"])
        add_nogood(model, [("rho", graphs["rho"], counts, mult)], extra=observation_period_terms(model, observed, period))
        st.other_cuts += 1
        if inst.observation == "sequence":
            st.undecided += 1  # other runs of this support might be opaque: the cut is not proven safe
        st.log.append(f"  certificate failed ({cert.failed_conditions}): rho's support cut for this (E, P), re-solve")
        return None
    joint = []
    for run in runs:
        counts, mult = loop_solution(model, run, graphs[run])
        joint.append(Cut(run, {ekeys[run][e]: c for e, c in counts.items()}, mult))
    st.cuts.append(joint)
    apply_cut(model, graphs, keys, joint)
    st.log.append(f"  certificate failed ({cert.failed_conditions}): joint cut, re-solve")
    return None


def solve_by_multiplicity(opt: Any, solver: str, model: pyo.ConcreteModel, verbose: bool,
                           time_limit: float | None) -> SolveOutcome:
    """Solve once per choice of the loops' multiplicities ``m`` (fixed), keep the best.

    With ``m`` fixed the projection "loop = m·z" is an equality instead of a big-M
    disjunction; HiGHS solves the pieces much faster than the disjunction (measured:
    docs/formulation.md).  Each later piece must beat the best objective so far by 1
    (objectives are integers at integer points); the union of the pieces is the model.
    """
    # a block whose multiplicity the caller fixed keeps it
    blocks = [getattr(model, r) for r in ("rho", "xi") if hasattr(model, r)]
    blocks = [b for b in blocks if not any(b.multiplicity[k].fixed for k in b.multiplicity)]
    choices = [list(b.multiplicity) for b in blocks]
    combos = [()] if not blocks else list(itertools.product(*choices))
    if len(combos) == 1:
        return run_solver(opt, solver, model, verbose=verbose, time_limit=time_limit)
    t0 = time.perf_counter()
    obj = next(o for o in model.component_data_objects(pyo.Objective, active=True))
    best: SolveOutcome | None = None
    best_values: list[tuple[Any, Any]] | None = None
    logs, statuses, nodes = [], [], 0
    cutoff = None
    for combo in combos:
        left = None if time_limit is None else time_limit - (time.perf_counter() - t0)
        if left is not None and left <= 0:
            statuses.append("time_limit")
            break
        for b, k in zip(blocks, combo, strict=True):
            for j in b.multiplicity:
                b.multiplicity[j].fix(1 if j == k else 0)
        if best is not None and best.objective is not None:
            cutoff = pyo.Constraint(expr=obj.expr <= best.objective - 1)
            model.add_component("multiplicity_cutoff", cutoff)
        out = run_solver(opt, solver, model, verbose=verbose, time_limit=left)
        if cutoff is not None:
            model.del_component("multiplicity_cutoff")
            cutoff = None
        nodes += out.nodes or 0
        logs.append(out.log)
        statuses.append(out.status)
        if out.objective is not None and out.status != "infeasible" and (best is None or best.objective is None
                                                                       or out.objective < best.objective):
            best = out
            best_values = [(v, v.value) for v in model.component_data_objects(pyo.Var)]
    for b in blocks:
        for j in b.multiplicity:
            b.multiplicity[j].unfix()
    if best_values is not None:
        for v, val in best_values:
            v.set_value(val, skip_validation=True)
    log_text = "\n".join(x for x in logs if x)
    if any(x in ("time_limit", "feasible_time_limit", "feasible") for x in statuses):
        status = "feasible_time_limit" if best is not None else "time_limit"
    elif "error" in statuses:
        status = "error"
    elif best is None:
        status = "infeasible"
    else:
        status = "optimal"
    return SolveOutcome(status, None if best is None else best.objective,
                        None if best is None else best.bound, nodes, log_text)
