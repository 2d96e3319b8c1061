"""Turn runs found by any solver into a :class:`Plan` whose numbers are recomputed, not copied."""

from __future__ import annotations

import math

from milp_opacity.runs.lasso import Lasso, canonical
from milp_opacity.runs.semantics import observation, period, run_prefix_cost, surveillance_cost, surveillance_costs
from milp_opacity.solvers.result import Plan
from milp_opacity.ts.instance import Instance


def build_plan(inst: Instance, rho: Lasso, xi: Lasso | None = None, gamma: str | None = None) -> Plan:
    """Canonical lassos plus every cost recomputed from the TS.

    A run that is its own decoy (``xi == rho``) is measured once: on map-sized loops each pass costs
    a noticeable fraction of a second, and equal runs have equal numbers.
    """
    same = xi is not None and (xi is rho or xi == rho)
    rho = canonical(rho)
    pi = inst.optimize
    k = jxp = jxg = None
    if xi is None:
        j_rho = surveillance_cost(inst, rho, pi)
    else:
        xi = rho if same else canonical(xi)
        assert gamma is not None
        if same:
            j_rho, jxg = surveillance_costs(inst, rho, (pi, gamma))
            jxp = j_rho
        else:
            j_rho = surveillance_cost(inst, rho, pi)
            jxp, jxg = surveillance_costs(inst, xi, (pi, gamma))
        if not (math.isinf(jxp) or math.isinf(jxg)) and jxp % jxg == 0:
            k = int(jxp // jxg)
    p = period(inst, rho)
    return Plan(
        rho=rho, xi=xi, gamma=gamma, k=k, J_rho=j_rho, J_xi_pi=jxp, J_xi_gamma=jxg,
        period=p, observation=observation(inst, rho), prefix_cost=run_prefix_cost(inst, rho),
        xi_period=None if xi is None else p if same else period(inst, xi),
    )


def plan_key(inst: Instance, plan: Plan) -> tuple[float, int, int]:
    """The lexicographic objective of docs/semantics.md: J_rho, then period, then prefix cost."""
    return (plan.J_rho, plan.period, plan.prefix_cost)
