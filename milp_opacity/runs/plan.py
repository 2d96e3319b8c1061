"""A plan: the run ``rho``, its decoy ``xi`` and the numbers that make it opaque.

A run-level object (two lassos and their costs), so the certificate checker and the
solvers both look down at it (``solvers/result.py`` re-exports it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from milp_opacity.errors import PlanError
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import ObsWord


def json_number(x: Any) -> Any:
    """A number as JSON holds it: infinity as the string "inf" (JSON has no infinity)."""
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return x


def number_from_json(x: Any) -> Any:
    """The inverse of :func:`json_number`."""
    return math.inf if x == "inf" else x


@dataclass
class Plan:
    """An opaque plan: the run ``rho``, its decoy ``xi`` and the numbers that make it opaque.

    For the unconstrained planner ``xi``, ``gamma``, ``k`` and the decoy costs are ``None``.
    """

    rho: Lasso
    xi: Lasso | None
    gamma: str | None
    k: int | None
    J_rho: float
    J_xi_pi: float | None
    J_xi_gamma: float | None
    period: int
    observation: frozenset[str] | ObsWord
    prefix_cost: int = 0
    xi_period: int | None = None
    # the fields a plan file stated (None: a plan built in code states them all); the checker compares each
    stated: frozenset[str] | None = field(default=None, compare=False, repr=False)

    @property
    def opaque(self) -> bool:
        return self.xi is not None

    def to_dict(self) -> dict[str, Any]:
        obs: Any = (
            sorted(self.observation) if isinstance(self.observation, frozenset) else self.observation.to_dict()
        )
        return {
            "rho": self.rho.to_dict(),
            "xi": self.xi.to_dict() if self.xi else None,
            "gamma": self.gamma,
            "k": self.k,
            "J_rho": json_number(self.J_rho),
            "J_xi_pi": json_number(self.J_xi_pi),
            "J_xi_gamma": json_number(self.J_xi_gamma),
            "period": self.period,
            "observation": obs,
            "prefix_cost": self.prefix_cost,
            "xi_period": self.xi_period,
        }

    @classmethod
    def from_dict(cls, d: Any) -> Plan:
        """A plan from plain data (a plan file, or a saved Result's ``plan``); bad data raises :class:`PlanError`."""
        if not isinstance(d, dict):
            raise PlanError(f"a plan is a JSON object with keys rho, xi, gamma, k, J_rho, ...; got {_short(d)}")
        if "plan" in d and "rho" not in d:  # a saved Result
            d = d["plan"]
            if d is None:
                raise PlanError("this result file holds no plan (the solver found none)")
            if not isinstance(d, dict):
                raise PlanError(f"the result's 'plan' is {_short(d)}, not a plan object {{rho, xi, gamma, ...}}")
        if "rho" not in d:
            raise PlanError("the plan has no 'rho' (the run to certify)")
        _check_fields(d)
        obs_raw = d.get("observation", [])
        obs: frozenset[str] | ObsWord
        obs = ObsWord.from_dict(obs_raw) if isinstance(obs_raw, dict) else frozenset(obs_raw)
        return cls(
            rho=Lasso.from_dict(d["rho"]),
            xi=Lasso.from_dict(d["xi"]) if d.get("xi") else None,
            gamma=d.get("gamma"),
            k=d.get("k"),
            J_rho=number_from_json(d.get("J_rho")),
            J_xi_pi=number_from_json(d.get("J_xi_pi")),
            J_xi_gamma=number_from_json(d.get("J_xi_gamma")),
            period=d.get("period"),
            observation=obs,
            prefix_cost=d.get("prefix_cost", 0),
            xi_period=d.get("xi_period"),
            stated=frozenset(k for k in d if isinstance(k, str)),
        )

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON, atomically (:func:`milp_opacity.outputs.atomic_write`)."""
        from milp_opacity.outputs import atomic_write

        atomic_write(path, json.dumps(self.to_dict(), indent=2) + "\n", what="the plan file", error=PlanError)

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        from milp_opacity.files import parse, read_text

        text = read_text(path, "plan file", PlanError)
        return cls.from_dict(parse(text, f"plan file {str(path)!r}", True, PlanError))

    def summary(self) -> str:
        lines = [f"rho   = {self.rho}", f"J_rho(pi) = {self.J_rho}   period P = {self.period}   prefix cost = {self.prefix_cost}"]
        if self.xi is not None:
            lines += [
                f"gamma = {self.gamma}   k = {self.k}",
                f"xi    = {self.xi}",
                f"J_xi(pi) = {self.J_xi_pi}   J_xi(gamma) = {self.J_xi_gamma}",
            ]
        obs = self.observation
        lines.append("observation = " + ("{" + ", ".join(sorted(obs)) + "}" if isinstance(obs, frozenset) else str(obs)))
        return "\n".join(lines)


def _is_count(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_cost(x: Any) -> bool:
    return x is None or x == "inf" or (isinstance(x, (int, float)) and not isinstance(x, bool) and not math.isnan(x))


def _is_letters(x: Any) -> bool:
    return isinstance(x, list) and all(isinstance(a, list) and all(isinstance(n, str) for n in a) for a in x)


def _check_fields(d: dict[str, Any]) -> None:
    """Every field of a plan has its type (the checker then recomputes the values)."""
    checks: list[tuple[str, Any, str]] = [
        ("gamma", lambda x: x is None or isinstance(x, str), "a proposition name or null"),
        ("k", lambda x: x is None or _is_count(x), "an integer or null"),
        ("period", lambda x: x is None or _is_count(x), "an integer"),
        ("prefix_cost", lambda x: x is None or _is_count(x), "an integer"),
        ("xi_period", lambda x: x is None or _is_count(x), "an integer or null"),
        ("J_rho", _is_cost, 'a number or "inf"'),
        ("J_xi_pi", _is_cost, 'a number, "inf" or null'),
        ("J_xi_gamma", _is_cost, 'a number, "inf" or null'),
        ("observation", lambda x: (isinstance(x, list) and all(isinstance(a, str) for a in x)) or (
            isinstance(x, dict) and set(x) <= {"prefix", "loop"} and all(_is_letters(v) for v in x.values())),
         "a list of propositions (set model) or {prefix, loop} of lists of propositions (sequence model)"),
    ]
    for key, ok, allowed in checks:
        if key in d and not ok(d[key]):
            raise PlanError(f"the plan's {key!r} is {_short(d[key])}; expected {allowed}")


def _short(value: Any) -> str:
    import reprlib

    return reprlib.repr(value)
