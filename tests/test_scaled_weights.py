"""Metamorphic: multiplying every travel time by ``g`` multiplies every answer by ``g`` (both models).

Costs, periods and bounds are linear in the weights and the opacity conditions (same observation, equal
periods, ``J_xi(pi) = k·J_xi(gamma)``) are invariant under the scaling, so ``milp`` must give the same status
and ``g`` times the numbers.  It exercises the recurrences' division by the weights' common factor
(``reduce/query.py``) end to end, where map weights in milliseconds would meet it.
"""

from __future__ import annotations

import random

import pytest

import milp_opacity as mo
from milp_opacity.ts.generators import random_instance


def _scaled(inst: mo.Instance, g: int) -> mo.Instance:
    d = inst.to_dict()
    d["edges"] = [[s, t, g * w] for s, t, w in d["edges"]]
    d["name"] = f"{inst.name}_x{g}"
    return mo.Instance(**d)


def _numbers(r: mo.Result) -> tuple[object, ...]:
    plan = r.plan
    return (r.status, r.bound, r.objective, None if plan is None else plan.period, bool(r.bounds))


@pytest.mark.parametrize("observation", ["set", "sequence"])
def test_scaling_every_weight_scales_every_answer(observation: str) -> None:
    compared = 0
    for seed in range(30):
        rng = random.Random(seed)
        inst = random_instance(seed, rng.randrange(3, 7), observation=observation)
        g = rng.choice([3, 10])
        a = mo.solve(inst, time_limit=10, price_of_opacity=False)
        b = mo.solve(_scaled(inst, g), time_limit=10, price_of_opacity=False)
        if mo.Termination.COMPLETED not in (a.termination, b.termination) or a.termination != b.termination:
            continue  # a time limit decides nothing here
        compared += 1
        sa, sb = _numbers(a), _numbers(b)
        assert sb[0] == sa[0] and sb[4] == sa[4], (seed, a.summary(), b.summary())
        assert sb[1:4] == tuple(None if x is None else g * x for x in sa[1:4]), (seed, g, sa, sb)
    assert compared >= 25, compared
