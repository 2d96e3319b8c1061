"""Solver comparisons on your own files: every instance × method × MILP backend × formulation.

``milp-opacity compare FILES… [--solvers highs,cbc,glpk] [--methods milp,reference]
[--formulations lazy,monolithic] [--time-limit T] [--threads N] [--csv OUT]`` runs each combination
once, in this process, and prints one table row per run: status, termination, objective ``J_rho``,
period ``P`` and prefix cost of the plan, the proven lower bound and gap, wall time, the time spent
in the MILP backend, and the size of the model that decided the answer (the station engine: the loop
model of the plan's level).  Backends are detected at run time; one that is not installed is reported
in one line and left out.  A run is a *failure* when it ends in status or termination ``error`` (a
backend that crashed or refused the model, e.g. a size-limited licence, never shows as ``optimal``).
Proven optima of one file that differ in ``J`` or ``P``, or (between backends of one method and
formulation) in the prefix cost, are flagged: the command then exits 1 with a line saying which, as it
does on a failure.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

from milp_opacity.errors import OpacityError
from milp_opacity.ts.instance import Instance

MODEL_KEYS = ("binary_vars", "integer_vars", "continuous_vars", "constraints")


@dataclass
class CompareRow:
    """One run of the comparison (``solver``/``formulation`` empty where the method has none)."""

    file: str
    instance: str
    states: int
    edges: int
    method: str
    solver: str
    formulation: str
    status: str
    termination: str
    objective: float | None
    period: int | None
    prefix_cost: int | None
    bound: float | None
    gap: float | None
    bounds: str
    wall_time: float
    milp_time: float
    binary_vars: int | None
    integer_vars: int | None
    continuous_vars: int | None
    constraints: int | None
    certified: bool | None
    message: str


def _combinations(method: str, solvers: Sequence[str], formulations: Sequence[str] | None) -> list[dict[str, Any]]:
    from milp_opacity.solvers.registry import method_options

    legal = method_options(method)
    combos: list[dict[str, Any]] = [{}]
    if "solver" in legal:
        combos = [{"solver": s} for s in solvers]
    if "formulation" in legal and formulations:
        combos = [dict(c, formulation=f) for c in combos for f in formulations]
    return combos


def run_one(instance: Instance, file: str, method: str, options: dict[str, Any]) -> CompareRow:
    """Solve once; an error the package raises on purpose becomes an ``error`` row, not a crash."""
    from milp_opacity.solvers.registry import method_options, solve

    legal = method_options(method)
    opts = {k: v for k, v in options.items() if k in legal and v is not None}
    base = dict(file=file, instance=instance.name, states=instance.num_states, edges=instance.num_edges,
                method=method, solver=str(opts.get("solver", "")), formulation=str(opts.get("formulation", "")))
    try:
        r = solve(instance, method, price_of_opacity=False, **opts)
    except OpacityError as exc:
        return CompareRow(**base, status="error", termination="error", objective=None, period=None, prefix_cost=None,
                          bound=None, gap=None, bounds="", wall_time=0.0, milp_time=0.0,
                          binary_vars=None, integer_vars=None, continuous_vars=None, constraints=None,
                          certified=None, message=" ".join(str(exc).split()))
    model = r.stats.get("model") or {}
    plan = r.plan
    return CompareRow(
        **dict(base, solver=base["solver"] or (r.solver or "")), status=r.status.value,
        termination=r.termination.value, objective=r.objective, period=None if plan is None else plan.period,
        prefix_cost=None if plan is None else plan.prefix_cost, bound=r.bound, gap=r.gap,
        bounds=",".join(f"{k}={v}" for k, v in r.bounds.items()), wall_time=round(r.wall_time, 6),
        milp_time=round(r.solve_time, 6), **{k: model.get(k) for k in MODEL_KEYS},
        certified=None if r.certificate is None else bool(r.certificate.ok), message=r.message[:200])


def failed(row: CompareRow) -> bool:
    """A run that failed: status or termination ``error`` (a backend failure is never a fast ``optimal``)."""
    return row.status == "error" or row.termination == "error"


def compare(instances: Sequence[tuple[str, Instance]], *, methods: Sequence[str] = ("milp",),
            solvers: Sequence[str] = ("highs",), formulations: Sequence[str] | None = None,
            time_limit: float | None = None, threads: int | None = None, on_run: Any = None) -> list[CompareRow]:
    """Every (file, instance) × method × solver × formulation; ``on_run(text)`` before each run."""
    rows = []
    for file, inst in instances:
        for method in methods:
            for combo in _combinations(method, solvers, formulations):
                if on_run is not None:
                    on_run(f"{inst.name}: {method}" + "".join(f" {v}" for v in combo.values()))
                rows.append(run_one(inst, file, method, dict(combo, time_limit=time_limit, threads=threads)))
    return rows


def disagreements(rows: Sequence[CompareRow]) -> list[str]:
    """Proven optima of the same file and bounds that differ in ``J`` or ``P``, or (same method and formulation,
    another backend) in the prefix cost: each line says which numbers differ and where."""
    out = []
    by_key: dict[tuple[str, str, bool], list[CompareRow]] = {}
    for r in rows:  # the unconstrained planner solves another problem (no opacity): compared among its own rows
        if r.status.startswith("optimal") and r.objective is not None and not failed(r):  # and optimal_within_bounds
            by_key.setdefault((r.file, r.bounds, r.method == "unconstrained"), []).append(r)
    for (file, bounds, _), rs in sorted(by_key.items()):
        where = f" (within {bounds})" if bounds else ""
        if len({r.objective for r in rs}) > 1:
            out.append(f"{file}: proven optima differ in J{where}: "
                       + ", ".join(f"{_label(r)} J={_fmt(r.objective)}" for r in rs))
        elif len({r.period for r in rs}) > 1:
            out.append(f"{file}: proven optima differ in the period P at J={_fmt(rs[0].objective)}{where}: "
                       + ", ".join(f"{_label(r)} P={_fmt(r.period)}" for r in rs))
        else:
            for (method, form), grp in sorted(_groups(rs).items()):
                if len({r.prefix_cost for r in grp}) > 1:
                    out.append(f"{file}: backends of {method}" + (f"/{form}" if form else "") + " return different "
                               f"prefix costs at equal J={_fmt(grp[0].objective)}, P={grp[0].period}{where}: "
                               + ", ".join(f"{r.solver} prefix={_fmt(r.prefix_cost)}" for r in grp))
    return out


def _groups(rows: Sequence[CompareRow]) -> dict[tuple[str, str], list[CompareRow]]:
    out: dict[tuple[str, str], list[CompareRow]] = {}
    for r in rows:
        out.setdefault((r.method, r.formulation), []).append(r)
    return out


def _label(r: CompareRow) -> str:
    return "/".join(x for x in (r.method, r.solver, r.formulation) if x)


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None or x == "":
        return "–"
    if isinstance(x, float):
        if math.isinf(x):
            return "∞"
        return str(int(x)) if x == int(x) else f"{x:.{digits}g}"
    return str(x)


def table(rows: Sequence[CompareRow]) -> str:
    """A fixed-width table, one row per run."""
    head = ["instance", "method", "solver", "formulation", "status", "termination", "J", "P", "prefix", "bound", "gap",
            "time [s]", "milp [s]", "bin", "int", "cont", "cons"]
    body = [[r.instance, r.method, r.solver or "–", r.formulation or "–", r.status + (f" ({r.bounds})" if r.bounds else ""),
             r.termination, _fmt(r.objective), _fmt(r.period), _fmt(r.prefix_cost), _fmt(r.bound), _fmt(r.gap),
             f"{r.wall_time:.2f}", f"{r.milp_time:.2f}", *[_fmt(getattr(r, k)) for k in MODEL_KEYS]] for r in rows]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(line, widths)).rstrip() for line in [head, *body]]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths)] + lines[1:]) + "\n"


def to_csv(rows: Sequence[CompareRow]) -> str:
    buf = io.StringIO()
    names = [f.name for f in fields(CompareRow)]
    w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
    w.writeheader()
    for r in rows:
        d = asdict(r)
        w.writerow({k: "" if d[k] is None else ("inf" if isinstance(d[k], float) and math.isinf(d[k]) else d[k])
                    for k in names})
    return buf.getvalue()
