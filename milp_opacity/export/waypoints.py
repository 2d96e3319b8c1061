"""Robot-ready plans: the timed waypoints of a run, for the prefix and N periods of its loop.

A plan's run is a lasso ``u · v^ω``; a robot executes it as a schedule: go through the
prefix, then repeat the loop.  :func:`waypoints` unrolls it: one row per state reached,
with the time ``t`` it is reached (``t = 0`` at ``q0``, then the edge weights added up,
docs/semantics.md), the propositions true there, what the intruder observes there, and
the node's position when the instance has one.  The loop is taken in its primitive form,
so one lap is one period ``P``.  ``lap`` numbers the period a row belongs to: the loop's
first state starts lap k, so the last row, the return to it after N laps, has ``lap = N``
and the rows cover ``[0, prefix cost + N·P]`` exactly.
"""

from __future__ import annotations

import csv
import io
import json
import numbers
from dataclasses import dataclass
from typing import Any

from milp_opacity.errors import PlanError
from milp_opacity.keywords import check_keywords
from milp_opacity.runs.lasso import Lasso, canonical
from milp_opacity.runs.semantics import period, run_prefix_cost, structural_problems, surveillance_cost
from milp_opacity.solvers.result import Plan
from milp_opacity.ts.annotations import plain
from milp_opacity.ts.instance import Instance

MAX_WAYPOINTS = 1_000_000  # rows of one schedule: far beyond any robot's plan, and a few hundred MB at most
COLUMNS = ("t", "state", "node", "propositions", "observed", "observable", "phase", "lap", "x", "y", "z")


@dataclass(frozen=True)
class Waypoint:
    """One state of the schedule: reached at time ``t``; ``lap`` is ``None`` in the prefix."""

    t: int
    state: str
    node: Any
    propositions: tuple[str, ...]
    observed: tuple[str, ...]
    phase: str  # "prefix" | "loop"
    lap: int | None
    pos: tuple[float, ...] | None = None

    @property
    def observable(self) -> bool:
        """Does the intruder see anything here (an observable proposition holds)?"""
        return bool(self.observed)

    def to_dict(self) -> dict[str, Any]:
        xyz = dict(zip("xyz", self.pos)) if self.pos else {}
        return {"t": self.t, "state": self.state, "node": plain(self.node), "propositions": list(self.propositions),
                "observed": list(self.observed), "observable": self.observable, "phase": self.phase,
                "lap": self.lap, **{k: xyz.get(k) for k in "xyz"}}


def _run_of(plan: Plan | Lasso, run: str) -> Lasso:
    if isinstance(plan, Lasso):
        return plan
    if not isinstance(plan, Plan):
        raise PlanError(f"waypoints needs a Plan (Result.plan, Plan.load) or a Lasso, got {type(plan).__name__}")
    if run == "rho":
        return plan.rho
    if run == "xi":
        if plan.xi is None:
            raise PlanError("the plan has no decoy run xi (an unconstrained plan?); export --run rho")
        return plan.xi
    raise PlanError(f"run must be 'rho' or 'xi', got {run!r}")


def waypoints(instance: Instance, plan: Plan | Lasso, *, periods: int = 1, run: str = "rho",
              **unknown: Any) -> list[Waypoint]:
    """The schedule of ``run`` (``"rho"`` or ``"xi"``) of ``plan``: the prefix, then ``periods`` laps."""
    check_keywords("waypoints", unknown, ("periods", "run"), PlanError)
    if not isinstance(periods, numbers.Integral) or isinstance(periods, bool) or periods < 1:
        raise PlanError(f"periods must be a positive integer, got {periods!r}")
    periods = int(periods)  # numpy's integers too
    lasso = _run_of(plan, run)
    problems = structural_problems(instance, lasso, run)
    if problems:
        raise PlanError("; ".join(problems))
    lasso = canonical(lasso)  # primitive loop: one lap = one period
    most = max(1, (MAX_WAYPOINTS - len(lasso.prefix) - 1) // len(lasso.loop))
    if periods > most:  # refused before a row is built: 10^8 periods would exhaust memory
        raise PlanError(f"periods={periods}: at most {MAX_WAYPOINTS:,} waypoints are written, so periods must be "
                        f"between 1 and {most:,} for this run (a loop of {len(lasso.loop)} states)")

    def row(t: int, q: str, phase: str, lap: int | None) -> Waypoint:
        return Waypoint(t, q, instance.node(q), tuple(sorted(instance.label(q))), tuple(sorted(instance.observed(q))),
                        phase, lap, (instance.pos or {}).get(q))

    path = list(lasso.prefix) + [lasso.loop[0]]
    out = [row(0, path[0], "prefix", None) if lasso.prefix else row(0, path[0], "loop", 0)]
    t = 0
    for i in range(1, len(path)):  # the prefix, up to the loop's first state (which starts lap 0)
        t += instance.weight(path[i - 1], path[i])
        out.append(row(t, path[i], "loop", 0) if i == len(path) - 1 else row(t, path[i], "prefix", None))
    n = len(lasso.loop)
    for lap in range(periods):
        for i in range(n):
            t += instance.weight(lasso.loop[i], lasso.loop[(i + 1) % n])
            out.append(row(t, lasso.loop[(i + 1) % n], "loop", lap + 1 if i == n - 1 else lap))
    return out


def summary(instance: Instance, plan: Plan | Lasso, run: str = "rho") -> dict[str, Any]:
    """The numbers a schedule must reproduce: period, J of π (and of γ for ξ), prefix cost."""
    lasso = _run_of(plan, run)
    out: dict[str, Any] = {"period": period(instance, lasso), "prefix_cost": run_prefix_cost(instance, lasso),
                           "J": surveillance_cost(instance, lasso, instance.optimize), "optimize": instance.optimize}
    if run == "xi" and isinstance(plan, Plan) and plan.gamma:
        out["gamma"], out["J_gamma"] = plan.gamma, surveillance_cost(instance, lasso, plan.gamma)
    return out


def to_csv(rows: list[Waypoint]) -> str:
    """One line per waypoint; list cells joined by ``;``, booleans as ``true``/``false``."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        d = r.to_dict()
        d.update(propositions=";".join(r.propositions), observed=";".join(r.observed),
                 observable="true" if r.observable else "false", node=json.dumps(d["node"]) if not isinstance(
                     d["node"], str) else d["node"])
        w.writerow({k: "" if d[k] is None else d[k] for k in COLUMNS})
    return buf.getvalue()


def to_json(instance: Instance, plan: Plan | Lasso, *, periods: int = 1, run: str = "rho") -> str:
    """The waypoints with the instance name, the run, its period, J and prefix cost."""
    rows = waypoints(instance, plan, periods=periods, run=run)
    doc = {"instance": instance.name, "instance_hash": instance.content_hash(), "run": run, "periods": periods,
           **summary(instance, plan, run), "waypoints": [r.to_dict() for r in rows]}
    return json.dumps(doc, indent=2, default=str) + "\n"
