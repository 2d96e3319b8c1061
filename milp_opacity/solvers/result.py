"""One result type for every solver.

``status`` says *what you got* (an optimal plan, a feasible one, a proof that
none exists, nothing); ``termination`` says *why the solver stopped*.  Bounds
under which an answer holds (loop lengths, periods, ...) travel with it in
``bounds``; an empty ``bounds`` means the claim is global.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from milp_opacity.errors import PlanError
from milp_opacity.runs.plan import Plan, json_number, number_from_json

__all__ = ["Plan", "Result", "Status", "Termination"]  # Plan lives in runs/plan.py; re-exported here


class Status(StrEnum):
    """What was found, and for proofs their scope (docs/semantics.md, "Status and termination")."""

    OPTIMAL = "optimal"  # a certified plan, the lexicographic optimum (J_rho, P, prefix cost) over every run
    OPTIMAL_JP = "optimal_jp"  # a certified plan, optimal in (J_rho, P) over every run; prefix cost not proven minimal
    OPTIMAL_WITHIN_BOUNDS = "optimal_within_bounds"  # a certified plan, optimal among the runs inside ``bounds``
    FEASIBLE = "feasible"  # a certified plan, optimality not proven (time, budget, mip_gap)
    INFEASIBLE = "infeasible"  # proven over every run: no opaque plan exists
    INFEASIBLE_WITHIN_BOUNDS = "infeasible_within_bounds"  # proven: no opaque plan inside ``bounds``
    UNKNOWN = "unknown"  # stopped (time, budget, interrupt) before a plan or a proof
    ERROR = "error"  # the solver failed, or its plan failed certification; see ``Result.message``

    @property
    def is_optimal(self) -> bool:
        """An optimality proof, global or within bounds."""
        return self in (Status.OPTIMAL, Status.OPTIMAL_JP, Status.OPTIMAL_WITHIN_BOUNDS)

    @property
    def is_infeasible(self) -> bool:
        """An infeasibility proof, global or within bounds."""
        return self in (Status.INFEASIBLE, Status.INFEASIBLE_WITHIN_BOUNDS)

    @property
    def is_global(self) -> bool:
        """A proof that holds over every run, whatever its period or length (``OPTIMAL_JP``: of ``J_rho`` and ``P``)."""
        return self in (Status.OPTIMAL, Status.OPTIMAL_JP, Status.INFEASIBLE)

    @property
    def is_bounded(self) -> bool:
        """A proof that holds only inside ``Result.bounds``."""
        return self in (Status.OPTIMAL_WITHIN_BOUNDS, Status.INFEASIBLE_WITHIN_BOUNDS)

    def scoped(self, bounded: bool) -> Status:
        """This status with the scope ``bounded`` (proofs only; other statuses are returned unchanged)."""
        if self.is_optimal:
            return Status.OPTIMAL_WITHIN_BOUNDS if bounded else Status.OPTIMAL_JP if self is Status.OPTIMAL_JP \
                else Status.OPTIMAL
        if self.is_infeasible:
            return Status.INFEASIBLE_WITHIN_BOUNDS if bounded else Status.INFEASIBLE
        return self


class Termination(StrEnum):
    """Why the solver stopped."""

    COMPLETED = "completed"
    TIME_LIMIT = "time_limit"
    BUDGET_LIMIT = "budget_limit"  # cycle/node/iteration budget exhausted
    INTERRUPTED = "interrupted"  # SIGINT (Ctrl-C): the best certified plan so far, if any
    ERROR = "error"


def _certificate_from(d: Any) -> Any:
    if not d:
        return None
    from milp_opacity.certify.checker import Certificate, Failure

    fails = [Failure(f["condition"], f["message"], f.get("values", {})) for f in d.get("failures", [])]
    flags = {k: d.get(k, default) for k, default in (("ok", False), ("opacity_checked", True))}
    for key, value in flags.items():  # bool("false") is True: a string is never read as a boolean
        if not isinstance(value, bool):
            raise PlanError(f"not a saved Result: certificate {key!r} is {value!r}; it must be true or false")
    return Certificate(flags["ok"], fails, d.get("computed", {}), flags["opacity_checked"])


@dataclass
class Result:
    """What every ``solve`` returns."""

    method: str
    status: Status
    termination: Termination
    plan: Plan | None = None
    objective: float | None = None  # J_rho(pi) of the plan
    bound: float | None = None  # lower bound on J_rho that holds over every run (global), e.g. J*
    gap: float | None = None
    J_star: float | None = None  # unconstrained optimum, a lower bound; price of opacity = objective / J_star
    bounds: dict[str, int] = field(default_factory=dict)  # what was proven: the claim holds within these; {} = global or nothing proven
    wall_time: float = 0.0
    build_time: float = 0.0
    solve_time: float = 0.0
    solver: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    message: str = ""
    log: str = ""
    certificate: Any = None
    # the third criterion of an optimality claim (None: no claim): is the plan's prefix cost proven minimal, and
    # a lower bound on it (milp_opacity.solvers.prefix_claim); the claim's scope is the status's
    prefix_proven: bool | None = None
    prefix_bound: float | None = None
    # what the result is about (set by milp_opacity.solve): lets `check` tell a result for another instance
    instance: str | None = None  # Instance.name
    instance_hash: str | None = None  # Instance.content_hash(): the problem's content, not its name or layout
    version: str | None = None  # milp_opacity.__version__ that produced it

    @property
    def price_of_opacity(self) -> float | None:
        if self.objective is None or not self.J_star or math.isinf(self.J_star):
            return None
        return self.objective / self.J_star

    @property
    def proven_global(self) -> bool:
        return self.status.is_global and not self.bounds

    @property
    def scope(self) -> str:
        """``"global"`` (a proof over every run), ``"bounded"`` (a proof inside ``bounds``) or ``"none"``."""
        if self.status.is_global:
            return "global"
        return "bounded" if self.status.is_bounded else "none"

    def settle_scope(self) -> Result:
        """Make the status say its scope: a proof with non-empty ``bounds`` is a bounded one (and vice versa).

        Solvers may set ``OPTIMAL``/``INFEASIBLE`` and the bounds they searched; this is the one place
        that turns that pair into the status users and scripts read.
        """
        self.status = self.status.scoped(bool(self.bounds))
        return self

    def stamp(self, instance: Any) -> None:
        """Record which instance (name, content hash) and which package version this result is for."""
        from milp_opacity.version import __version__

        self.instance, self.instance_hash, self.version = instance.name, instance.content_hash(), __version__

    def to_dict(self) -> dict[str, Any]:
        return {
            "instance": self.instance,
            "instance_hash": self.instance_hash,
            "version": self.version,
            "method": self.method,
            "status": self.status.value,
            "scope": self.scope,
            "termination": self.termination.value,
            "objective": json_number(self.objective),
            "bound": json_number(self.bound),
            "gap": self.gap,
            "J_star": json_number(self.J_star),
            "price_of_opacity": self.price_of_opacity,
            "bounds": dict(self.bounds),
            "prefix_proven": self.prefix_proven,
            "prefix_bound": json_number(self.prefix_bound),
            "wall_time": round(self.wall_time, 6),
            "build_time": round(self.build_time, 6),
            "solve_time": round(self.solve_time, 6),
            "solver": self.solver,
            "stats": self.stats,
            "message": self.message,
            "plan": self.plan.to_dict() if self.plan else None,
            "certificate": self.certificate.to_dict() if self.certificate is not None else None,
            "log": self.log,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Result:
        """A result from plain data (``Result.to_dict()``); incomplete or ill-typed data raises :class:`PlanError`."""
        if not isinstance(d, dict):
            raise PlanError("a saved Result is a JSON object with keys method, status, termination, plan, ...")
        missing = [k for k in ("method", "status", "termination") if k not in d]
        if missing:
            raise PlanError(f"not a saved Result: no {missing[0]!r} (a result has method, status, termination, ...)")
        try:
            status, termination = Status(d["status"]), Termination(d["termination"])
        except (ValueError, TypeError):
            raise PlanError(f"not a saved Result: status {d['status']!r} / termination {d['termination']!r} are not "
                            f"among {', '.join(Status)} / {', '.join(Termination)}") from None
        for key, kind in (("bounds", dict), ("stats", dict), ("message", str), ("log", str)):
            if key in d and not isinstance(d[key], kind):
                raise PlanError(f"not a saved Result: {key!r} is not a {kind.__name__}")
        try:
            return cls(
                method=str(d["method"]), status=status, termination=termination,
                plan=Plan.from_dict(d["plan"]) if d.get("plan") else None,
                objective=number_from_json(d.get("objective")), bound=number_from_json(d.get("bound")), gap=d.get("gap"),
                J_star=number_from_json(d.get("J_star")), bounds=d.get("bounds", {}), wall_time=d.get("wall_time", 0.0),
                build_time=d.get("build_time", 0.0), solve_time=d.get("solve_time", 0.0), solver=d.get("solver"),
                stats=d.get("stats", {}), message=d.get("message", ""), log=d.get("log", ""),
                certificate=_certificate_from(d.get("certificate")),
                prefix_proven=d.get("prefix_proven"), prefix_bound=number_from_json(d.get("prefix_bound")),
                instance=d.get("instance"), instance_hash=d.get("instance_hash"), version=d.get("version"),
            )
        except PlanError:
            raise
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise PlanError(f"not a saved Result: malformed {type(exc).__name__}: {str(exc)[:200]}") from None

    def save(self, path: str | Path) -> None:
        from milp_opacity.outputs import atomic_write

        atomic_write(path, json.dumps(self.to_dict(), indent=2) + "\n", what="the result file", error=PlanError)

    @classmethod
    def load(cls, path: str | Path) -> Result:
        from milp_opacity.files import parse, read_text

        data = parse(read_text(path, "result file", PlanError), f"result file {str(path)!r}", True, PlanError)
        if not isinstance(data, dict) or "status" not in data:
            raise PlanError(f"{str(path)!r} is not a saved Result (no 'status')")
        return cls.from_dict(data)

    def prefix_note(self) -> str:
        """What an optimality claim leaves open about the third criterion ("" when nothing)."""
        if self.plan is None or self.prefix_proven is not False:
            return ""
        lb = "unknown" if self.prefix_bound is None else f"{self.prefix_bound:g}"
        return f"prefix cost not proven minimal (best found {self.plan.prefix_cost:g}, lower bound {lb})"

    def claim(self) -> str:
        """The status line's claim: what is proven, and over which runs."""
        bounded = ", ".join(f"{k} = {v}" for k, v in self.bounds.items())
        if self.status is Status.OPTIMAL_JP:
            head = f"{self.status.value}: optimal in (J, P) over every run; {self.prefix_note()}"
        elif self.status.is_global:
            head = f"{self.status.value} (global: holds for every run, whatever its period)"
        elif self.status.is_bounded:
            what = "optimal" if self.status.is_optimal else "infeasible"
            head = f"{what} within {bounded or 'the bounds searched'}"
            if self.prefix_note():
                head += f" in (J, P); {self.prefix_note()}"
        else:
            head = self.status.value + (f" (proven so far: {bounded})" if bounded else "")
        return head

    def summary(self) -> str:
        head = f"status: {self.claim()}"
        lines = [f"method: {self.method}" + (f" ({self.solver})" if self.solver else ""),
                 f"{head} (stopped: {self.termination.value})"]
        if self.status.is_bounded and self.bounds and "raise the time limit" in self.message:
            lines.append("  not a global answer: the time limit ended the search (see the note)")
        elif self.status.is_bounded and self.bounds:
            lines.append("  not a global answer: raise option " + " / ".join(self.bounds) + " to search further")
        if self.message:
            lines.append(f"note: {self.message}")
        if self.plan:
            lines.append(self.plan.summary())
        if self.J_star is not None:
            poa = self.price_of_opacity
            lines.append(f"unconstrained optimum J* = {self.J_star}" + (f"   price of opacity = {poa:.3g}" if poa else ""))
        if self.bound is not None:
            gap = f"   gap = {self.gap:.3g}" if self.gap is not None and self.plan is not None else ""
            lines.append(f"lower bound on J_rho over every run (global) = {self.bound}{gap}")
        lines.append(f"time: {self.wall_time:.3f} s (build {self.build_time:.3f} s, solve {self.solve_time:.3f} s)")
        if self.certificate is not None:
            lines.append(str(self.certificate))
        return "\n".join(lines)
