"""Differential checks of the reference and unconstrained solvers on seeded random instances.

Everything the reference claims is recomputed here by a second, deliberately
naive implementation: its own lasso enumeration (all representations,
deduplicated by ``canonical``), Spot on every run, eager evaluation of the opacity conditions (docs/semantics.md).
The unconstrained ``J*`` is compared with a brute-force minimum over the same
runs: ``J* ≤ brute`` always, with equality whenever the unconstrained run fits
the bounds (then brute force sees it too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

import milp_opacity as mo
from milp_opacity.engines.reference import enumerate_runs
from milp_opacity.runs.lasso import Lasso, canonical
from milp_opacity.runs.semantics import observation, period, run_prefix_cost, satisfies, surveillance_cost
from milp_opacity.ts.generators import grid_instance, random_instance


def naive_runs(inst: mo.Instance, max_prefix: int, max_loop: int) -> set[Lasso]:
    """Every lasso representation within the bounds, reduced to canonical form."""
    succ: dict[str, list[str]] = {q: [] for q in inst.states}
    for s, t in inst.edges:
        succ[s].append(t)

    def walks(start: str, n: int) -> list[tuple[str, ...]]:
        out = [(start,)]
        for _ in range(n - 1):
            out = [w + (t,) for w in out for t in succ[w[-1]]]
        return out

    runs: set[Lasso] = set()
    for p in range(max_prefix + 1):
        for pre in [()] if p == 0 else walks(inst.initial, p):
            for s0 in [inst.initial] if not pre else succ[pre[-1]]:
                for n in range(1, max_loop + 1):
                    for lp in walks(s0, n):
                        if lp[0] in succ[lp[-1]]:
                            runs.add(canonical(Lasso(pre, lp)))
    return runs


@dataclass
class Naive:
    best_key: tuple | None  # (J_rho, period, prefix cost) of the opaque optimum
    brute_j: float | None  # min J over runs satisfying the mission
    runs: set[Lasso]


def naive_solve(inst: mo.Instance, max_prefix: int, max_loop: int) -> Naive:
    """The opacity conditions of docs/semantics.md evaluated eagerly on every run: no ordering tricks, no laziness."""
    runs = naive_runs(inst, max_prefix, max_loop)
    pi = inst.optimize
    mission_ok = {r for r in runs if satisfies(inst, inst.mission, r)}
    looks = set()
    for xi in runs:
        jp = surveillance_cost(inst, xi, pi)
        for g in inst.decoys:
            jg = surveillance_cost(inst, xi, g)
            if math.isinf(jp) or math.isinf(jg) or jp % jg or jp < jg:
                continue
            if satisfies(inst, inst.decoy_mission(g), xi):
                looks.add((observation(inst, xi), period(inst, xi)))
    keys = [
        (surveillance_cost(inst, r, pi), period(inst, r), run_prefix_cost(inst, r))
        for r in mission_ok if (observation(inst, r), period(inst, r)) in looks
    ]
    brute = min((surveillance_cost(inst, r, pi) for r in mission_ok), default=None)
    return Naive(min(keys) if keys else None, brute, runs)


def fits(lasso: Lasso, max_prefix: int, max_loop: int) -> bool:
    c = canonical(lasso)
    return len(c.prefix) <= max_prefix and len(c.loop) <= max_loop


def check_instance(inst: mo.Instance, max_prefix: int, max_loop: int, tally: dict[str, int]) -> None:
    ref = mo.solve(inst, method="reference", price_of_opacity=False, max_prefix_steps=max_prefix,
                   max_loop_steps=max_loop)
    unc = mo.solve(inst, method="unconstrained", price_of_opacity=False)
    naive = naive_solve(inst, max_prefix, max_loop)
    tag = f"{inst.name} ({inst.observation}, {inst.formula!r})"

    # the reference enumerates exactly the naive runs, each once
    mine = list(enumerate_runs(inst, max_prefix, max_loop))
    assert len(mine) == len(set(mine)) and set(mine) == naive.runs, tag
    assert ref.stats["runs_enumerated"] == len(naive.runs), tag

    # reference == naive evaluation of the opacity conditions
    assert ref.bounds == {"max_prefix_steps": max_prefix, "max_loop_steps": max_loop}
    if naive.best_key is None:
        assert ref.status is mo.Status.INFEASIBLE_WITHIN_BOUNDS and ref.plan is None and ref.message, tag
        tally["infeasible"] += 1
    else:
        assert ref.status is mo.Status.OPTIMAL_WITHIN_BOUNDS, (tag, ref.message)
        assert ref.certificate is not None and ref.certificate.ok, (tag, str(ref.certificate))
        p = ref.plan
        assert (p.J_rho, p.period, p.prefix_cost) == naive.best_key, tag
        assert fits(p.rho, max_prefix, max_loop) and fits(p.xi, max_prefix, max_loop), tag
        tally["opaque"] += 1

    # unconstrained J* versus brute force
    if unc.status is mo.Status.INFEASIBLE:
        assert naive.brute_j is None, tag
        assert naive.best_key is None, tag
        tally["mission_unsat"] += 1
        return
    assert unc.status is mo.Status.OPTIMAL and unc.bounds == {}, tag
    assert unc.certificate.ok and unc.objective == unc.plan.J_rho == unc.J_star, tag
    if naive.brute_j is not None:
        assert unc.objective <= naive.brute_j, tag
        if fits(unc.plan.rho, max_prefix, max_loop):
            assert unc.objective == naive.brute_j, tag
            tally["J*_equal_brute"] += 1
        else:
            tally["J*_run_outside_bounds"] += 1
            if unc.objective < naive.brute_j:
                tally["J*_below_brute"] += 1
    if naive.best_key is not None:
        assert unc.objective <= naive.best_key[0], tag  # J* is a lower bound for the opaque optimum
        if unc.objective == naive.best_key[0]:
            tally["price_of_opacity_1"] += 1


def instances(count: int, start: int = 0) -> list[mo.Instance]:
    """4–6 states, 3–4 propositions, 0–4 extra edges, both observation models, all varied by seed."""
    return [
        random_instance(seed, 4 + seed % 3, n_aps=3 + (seed // 3) % 2, extra_edges=(seed // 2) % 5,
                        observation="random")
        for seed in range(start, start + count)
    ]


def _run(insts: list[mo.Instance], max_prefix: int, max_loop: int) -> dict[str, int]:
    tally: dict[str, int] = {k: 0 for k in ("opaque", "infeasible", "mission_unsat", "J*_equal_brute",
                                             "J*_run_outside_bounds", "J*_below_brute", "price_of_opacity_1")}
    for inst in insts:
        check_instance(inst, max_prefix, max_loop, tally)
    print(tally)
    return tally


def test_differential_fast() -> None:
    """36 instances, small bounds: the unmarked, always-run part."""
    tally = _run(instances(36), 3, 6)
    assert tally["opaque"] > 0 and tally["infeasible"] > 0 and tally["J*_equal_brute"] > 0


@pytest.mark.slow
def test_differential_slow() -> None:
    """80 further random instances and 20 small grids, with larger bounds (220, then 120 before: CI's 20 minutes)."""
    grids = [grid_instance(2, 2 + seed % 2, seed, observation="random") for seed in range(20)]
    tally = _run(instances(80, start=1000) + grids, 4, 8)
    assert tally["opaque"] >= 30 and tally["J*_equal_brute"] >= 30


@pytest.mark.slow
def test_reference_monotone_in_bounds() -> None:
    """Larger bounds see more runs: the optimum can only improve, and feasibility is kept."""
    for inst in instances(40, start=5000):
        small = mo.solve(inst, method="reference", price_of_opacity=False, max_prefix_steps=2, max_loop_steps=5)
        big = mo.solve(inst, method="reference", price_of_opacity=False, max_prefix_steps=4, max_loop_steps=8)
        if small.plan is not None:
            assert big.plan is not None
            key = (small.plan.J_rho, small.plan.period, small.plan.prefix_cost)
            assert (big.plan.J_rho, big.plan.period, big.plan.prefix_cost) <= key, inst.name
