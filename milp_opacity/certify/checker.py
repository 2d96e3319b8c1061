"""The certificate checker (docs/semantics.md): trusts no solver.

It recomputes every number of a claimed plan from the transition system and
Spot (word acceptance of the lassos, costs, periods, observations, the ratio)
and names each opacity condition (docs/semantics.md) that fails, with the numbers involved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from milp_opacity.errors import InstanceError, PlanError
from milp_opacity.runs.plan import Plan
from milp_opacity.runs.semantics import (
    observation,
    observed_set,
    period,
    run_prefix_cost,
    satisfies,
    structural_problems,
    surveillance_cost,
    surveillance_costs,
)
from milp_opacity.ts.instance import Instance

CONDITIONS = {
    "rho_is_run": "rho is a lasso of the transition system from the initial state",
    "xi_is_run": "xi is a lasso of the transition system from the initial state",
    "rho_satisfies_mission": "(1) rho satisfies phi & GF pi",
    "gamma_is_decoy": "gamma is one of the decoy candidates",
    "xi_satisfies_decoy_mission": "(2) xi satisfies phi & GF pi & GF gamma",
    "same_observation": "(3) rho and xi look the same to the intruder",
    "equal_period": "(4) P(rho) = P(xi)",
    "harmonic_decoy": "(5) J_xi(pi) = k * J_xi(gamma) for an integer k >= 1",
    "claimed_values": "the numbers the plan states are the recomputed ones",
}


@dataclass
class Failure:
    condition: str
    message: str
    values: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"condition": self.condition, "message": self.message, "values": _jsonable(self.values)}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, frozenset):
        return sorted(v)
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    if hasattr(v, "to_dict"):
        return v.to_dict()
    return v


@dataclass
class Certificate:
    ok: bool
    failures: list[Failure]
    computed: dict[str, Any]
    opacity_checked: bool = True

    @property
    def failed_conditions(self) -> list[str]:
        return [f.condition for f in self.failures]

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "opacity_checked": self.opacity_checked,
            "failures": [f.to_dict() for f in self.failures],
            "computed": _jsonable(self.computed),
        }

    def __str__(self) -> str:
        if self.ok:
            what = "opaque plan" if self.opacity_checked else "run (no opacity claimed)"
            return f"certificate: OK ({what}: every condition recomputed from the TS and Spot)"
        return "certificate: FAILED\n" + "\n".join(f"  - [{f.condition}] {f.message}" for f in self.failures)


def certify(instance: Instance, plan: Plan, *, opacity: bool | None = None, **unknown: Any) -> Certificate:
    """Recompute everything about ``plan`` and list the opacity conditions it fails.

    ``opacity=False`` checks only the run ``rho`` (for the unconstrained planner);
    by default opacity is checked whenever the plan carries a decoy and always
    required otherwise.
    """
    if unknown:
        from milp_opacity.keywords import check_keywords

        check_keywords("certify", unknown, ("opacity",), PlanError)
    if not isinstance(instance, Instance):
        raise InstanceError(f"certify needs an Instance, got {type(instance).__name__}")
    if not isinstance(plan, Plan):
        raise PlanError(f"certify needs a Plan (Plan.from_dict / Plan.load), got {type(plan).__name__}")
    if opacity is None:
        opacity = True
    fails: list[Failure] = []
    comp: dict[str, Any] = {}
    pi = instance.optimize

    probs = structural_problems(instance, plan.rho, "rho")
    if probs:
        fails.append(Failure("rho_is_run", "; ".join(probs)))
        return Certificate(False, fails, comp, opacity)
    rho = plan.rho
    comp["J_rho"] = surveillance_cost(instance, rho, pi)
    comp["period"] = period(instance, rho)
    comp["prefix_cost"] = run_prefix_cost(instance, rho)
    comp["observation"] = observation(instance, rho)
    if not satisfies(instance, instance.mission, rho):
        fails.append(
            Failure("rho_satisfies_mission", f"rho does not satisfy {instance.mission} (Spot word acceptance)",
                    {"J_rho": comp["J_rho"]})
        )
    claims = [("J_rho", plan.J_rho, comp["J_rho"]), ("period", plan.period, comp["period"])]
    if plan.prefix_cost is not None:
        claims.append(("prefix_cost", plan.prefix_cost, comp["prefix_cost"]))

    if opacity:
        if plan.xi is None:
            fails.append(Failure("xi_is_run", "the plan has no decoy run xi, so opacity cannot hold"))
        else:
            same = plan.xi == rho  # a run that is its own decoy: its lasso's checks are rho's (measured once)
            xprobs = [] if same else structural_problems(instance, plan.xi, "xi")
            if xprobs:
                fails.append(Failure("xi_is_run", "; ".join(xprobs)))
            else:
                _check_decoy(instance, plan, comp, fails, claims)
    for name, claimed, real in claims:
        if claimed is None and (plan.stated is None or name not in plan.stated or real is None):
            continue  # not stated (a null is a statement only in a plan file that wrote it, and only if wrong)
        if not _same(claimed, real):
            fails.append(Failure("claimed_values", f"the plan says {name} = {_jsonable(claimed)}, recomputed "
                                                   f"{_jsonable(real)}", {"claimed": claimed, "computed": real}))
    return Certificate(not fails, fails, comp, opacity)


def _same(a: Any, b: Any) -> bool:
    try:
        return a == b or (isinstance(a, (int, float)) and isinstance(b, (int, float)) and float(a) == float(b))
    except Exception:  # pragma: no cover - defensive
        return False


def _check_decoy(instance: Instance, plan: Plan, comp: dict[str, Any], fails: list[Failure],
                 claims: list[tuple[str, Any, Any]]) -> None:
    pi, xi, gamma = instance.optimize, plan.xi, plan.gamma
    assert xi is not None
    if gamma not in instance.decoys:  # type: ignore[operator]
        fails.append(Failure("gamma_is_decoy", f"gamma = {gamma!r} is not a decoy candidate; candidates: "
                                               f"{sorted(instance.decoys)}", {"gamma": gamma}))  # type: ignore[arg-type]
        return
    same = xi == plan.rho  # the same lasso: the same numbers (rho's are in ``comp``; no second pass over it)
    if same:
        jp, jg = comp["J_rho"], surveillance_cost(instance, xi, gamma)
    else:
        jp, jg = surveillance_costs(instance, xi, (pi, gamma))
    comp["J_xi_pi"], comp["J_xi_gamma"] = jp, jg
    comp["xi_period"] = comp["period"] if same else period(instance, xi)
    comp["xi_observation"] = comp["observation"] if same else observation(instance, xi)
    mission = instance.decoy_mission(gamma)
    if not satisfies(instance, mission, xi):
        fails.append(Failure("xi_satisfies_decoy_mission", f"xi does not satisfy {mission} (Spot word acceptance)"
                             + (f"; xi never visits {gamma!r} in its loop" if math.isinf(jg) else ""),
                             {"J_xi_gamma": jg}))
    if comp["observation"] != comp["xi_observation"]:
        fails.append(Failure("same_observation", "the intruder can tell rho from xi: "
                             f"rho shows {_show(comp['observation'])}, xi shows {_show(comp['xi_observation'])}",
                             {"rho": comp["observation"], "xi": comp["xi_observation"]}))
    if comp["period"] != comp["xi_period"]:
        fails.append(Failure("equal_period", f"P(rho) = {comp['period']} but P(xi) = {comp['xi_period']} "
                             "(periods of the primitive loops)", {"P_rho": comp["period"], "P_xi": comp["xi_period"]}))
    k = None
    if math.isinf(jp) or math.isinf(jg):
        fails.append(Failure("harmonic_decoy", f"J_xi(pi) = {jp}, J_xi(gamma) = {jg}: not both finite",
                             {"J_xi_pi": jp, "J_xi_gamma": jg}))
    elif jp % jg != 0:
        fails.append(Failure("harmonic_decoy", f"J_xi(pi) = {jp} is not an integer multiple of J_xi(gamma) = {jg} "
                             f"(ratio {jp / jg:.4g})", {"J_xi_pi": jp, "J_xi_gamma": jg}))
    else:
        k = int(jp // jg)
    comp["k"] = k
    claims += [("J_xi_pi", plan.J_xi_pi, jp), ("J_xi_gamma", plan.J_xi_gamma, jg),
               ("observation", plan.observation, comp["observation"])]
    claims.append(("xi_period", plan.xi_period, comp["xi_period"]))
    if k is not None:
        claims.append(("k", plan.k, k))


def _show(obs: Any) -> str:
    if isinstance(obs, frozenset):
        return "{" + ", ".join(sorted(obs)) + "}"
    return str(obs)


def certify_loop_counted(instance: Instance, plan: Plan, loop_only: frozenset[str]) -> Certificate:
    """:func:`certify` for a ``set`` intruder that counts ``loop_only`` propositions only on the loops.

    The letter-history relaxation of the sequence model (:mod:`milp_opacity.reduce.letter_history`)
    asks its plans this; condition 3 is decided on the observations with those propositions counted
    where they recur, every other condition as :func:`certify` decides it.
    """
    cert = certify(instance, plan)
    if plan.xi is None:
        return cert
    fails = [f for f in cert.failures if f.condition not in ("same_observation", "claimed_values")
             or (f.condition == "claimed_values" and "observation" not in f.message)]
    seen = observed_set(instance, plan.rho, loop_only=loop_only)
    seen_xi = observed_set(instance, plan.xi, loop_only=loop_only)
    if seen != seen_xi:
        fails.append(Failure("same_observation", f"the intruder can tell rho from xi: rho shows {_show(seen)}, "
                             f"xi shows {_show(seen_xi)} (counting {_show(loop_only)} on the loops only)",
                             {"rho": seen, "xi": seen_xi}))
    return Certificate(not fails, fails, cert.computed | {"observation": seen, "xi_observation": seen_xi},
                       cert.opacity_checked)
