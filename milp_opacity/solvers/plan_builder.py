"""Turn runs found by any solver into a :class:`Plan` whose numbers are recomputed, not copied."""

from __future__ import annotations

import math

from milp_opacity.runs.lasso import Lasso, canonical
from milp_opacity.runs.semantics import observation, period, run_prefix_cost, surveillance_cost, surveillance_costs
from milp_opacity.solvers.result import Plan
from milp_opacity.ts.instance import Instance


def build_plan(inst: Instance, rho: Lasso, xi: Lasso | None = None, gamma: str | None = None) -> Plan:
    """Canonical lassos plus every cost recomputed from the TS."""
    rho = canonical(rho)
    pi = inst.optimize
    j_rho = surveillance_cost(inst, rho, pi)
    k = jxp = jxg = None
    if xi is not None:
        xi = canonical(xi)
        assert gamma is not None
        jxp, jxg = surveillance_costs(inst, xi, (pi, gamma))
        if not (math.isinf(jxp) or math.isinf(jxg)) and jxp % jxg == 0:
            k = int(jxp // jxg)
    return Plan(
        rho=rho, xi=xi, gamma=gamma, k=k, J_rho=j_rho, J_xi_pi=jxp, J_xi_gamma=jxg,
        period=period(inst, rho), observation=observation(inst, rho), prefix_cost=run_prefix_cost(inst, rho),
        xi_period=period(inst, xi) if xi is not None else None,
    )


def plan_key(inst: Instance, plan: Plan) -> tuple[float, int, int]:
    """The lexicographic objective of docs/semantics.md: J_rho, then period, then prefix cost."""
    return (plan.J_rho, plan.period, plan.prefix_cost)
