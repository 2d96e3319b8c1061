"""Global claims on instances from a generator unlike ours: the default solve against the exhaustive reference.

``random_instance`` and the map generators always build strongly connected graphs with one label family;
this one (written for this test, sharing nothing with ``milp_opacity.ts``) draws sparse random digraphs with
self-loops, dead ends and unreachable parts, two labels on some states, π sometimes observable, and missions
with until, next and persistence.  The default ``solve`` (no period bound, a time limit) claims answers for
every period; the reference enumerates every lasso within small bounds.  A global optimum must be at least as
good as every plan the reference finds, a global infeasibility must leave the reference without a plan, and
the reported lower bound must not exceed the reference's ``J``.  Seeds: some of those of 0–149 where a plan
exists (most draws are infeasible at once), and a few infeasible ones (a scratch run of all 150 in both models
found no violation; these keep the suite within CI's time).
"""

from __future__ import annotations

import random

import pytest

import milp_opacity as mo
from milp_opacity.solvers.plan_builder import plan_key

FORMULAS = ("GF pi", "GF pi & GF o1", "GF o1 & GF o2", "G(o1 -> X !o1)", "GF o1 -> GF o2", "F G !u",
            "G F (o1 | o2)", "(!o1 U o2) & GF pi", "GF (o1 & X o2)", "FG (pi | o1 | u) | GF o2")
WITH_PLANS = (10, 15, 18, 32, 38, 45, 46, 48, 50, 51, 52, 56, 59, 67, 75, 76, 82, 85, 86, 94, 95, 103, 108, 112)
WITHOUT = (0, 2, 3, 4)


def draw(seed: int, observation: str) -> mo.Instance:
    rng = random.Random(f"gfuzz-{seed}")
    n = rng.randint(3, 6)
    states = [f"s{i}" for i in range(n)]
    p = rng.uniform(0.15, 0.4)
    edges: dict[tuple[str, str], int] = {}
    for a in states:
        for b in states:
            if (a != b or rng.random() < 0.15) and rng.random() < p:
                edges[(a, b)] = rng.randint(1, rng.choice([2, 4, 7]))
    for i in range(n):
        if rng.random() < 0.8:
            edges.setdefault((states[i], states[(i + 1) % n]), rng.randint(1, 5))
    aps = ["pi", "o1", "o2", "g1", "g2", "u"][: rng.randint(3, 6)]
    labels: dict[str, list[str]] = {}
    for s in states:
        r = rng.random()
        labels[s] = [] if r < 0.3 else [rng.choice(aps)] if r < 0.85 else sorted(rng.sample(aps, 2))
    observable = [a for a in aps if a != "pi" and not a.startswith("g") and rng.random() < 0.8]
    if rng.random() < 0.3:
        observable.append("pi")
    decoys = [a for a in aps if a not in observable and a != "pi"]
    if not decoys:  # every proposition but pi observable: hide the last one and make it the decoy
        last = aps[-1] if aps[-1] != "pi" else aps[1]
        observable = [a for a in observable if a != aps[-1] and a != last]
        decoys = [last]
    formula = rng.choice(FORMULAS)
    for t in ("o1", "o2", "u"):
        if t in formula and t not in aps:
            formula = formula.replace(t, aps[1])
    return mo.Instance(states=labels, initial="s0", edges=[(a, b, w) for (a, b), w in sorted(edges.items())],
                       formula=formula, optimize="pi", observable=observable, decoys=decoys,
                       observation=observation, name=f"other_{seed}", propositions=aps)


def check(seed: int, observation: str) -> None:
    inst = draw(seed, observation)
    got = mo.solve(inst, time_limit=20, price_of_opacity=False)
    ref = mo.solve(inst, method="reference", max_prefix_steps=4, max_loop_steps=8, price_of_opacity=False)
    assert got.status is not mo.Status.ERROR, got.message
    if got.plan is not None:
        assert mo.certify(inst, got.plan).ok
    if ref.plan is None:
        return
    rk = plan_key(inst, ref.plan)[:2]
    assert got.status is not mo.Status.INFEASIBLE, "a global infeasibility the reference refutes"
    if got.status is mo.Status.OPTIMAL:
        assert plan_key(inst, got.plan)[:2] <= rk, "a global optimum the reference beats"
    if got.bound is not None:
        assert got.bound <= rk[0], "a lower bound above a plan the reference found"


@pytest.mark.slow
@pytest.mark.parametrize("seed", WITH_PLANS[:7] + WITHOUT[:1])
def test_sequence_global_claims_hold(seed: int) -> None:
    check(seed, "sequence")


@pytest.mark.slow
@pytest.mark.parametrize("seed", WITH_PLANS[12:15] + WITHOUT[2:3])
def test_set_global_claims_hold(seed: int) -> None:
    check(seed, "set")
