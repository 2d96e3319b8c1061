"""The report's data and tables: CSV rows as :class:`Run`, what counts as solved, and the numbers its tables show.

Shared by :mod:`benchmarks.report` and :mod:`benchmarks.compare` (so neither imports the other for them).
"""

from __future__ import annotations

import csv
import math
import statistics
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.suites import run_id_options, series_label

PROVEN = ("optimal", "optimal_jp", "optimal_within_bounds", "infeasible", "infeasible_within_bounds")
FAILED = ("timeout", "crashed", "error")


@dataclass(frozen=True)
class Run:
    """One CSV row, typed for what the report needs.

    ``refuted``: an ``infeasible`` answer while another run found a certified plan for the same instance.
    """

    raw: dict[str, str]
    refuted: bool = False

    def __getitem__(self, key: str) -> str:
        return self.raw.get(key, "")

    def num(self, key: str) -> float | None:
        v = self.raw.get(key, "")
        if v in ("", None):
            return None
        if v == "inf":
            return math.inf
        try:
            return float(v)
        except ValueError:
            return None

    @property
    def series(self) -> str:
        """What a line in a plot stands for: the method, the backend for the MILP, and options that set it apart."""
        return series_label(self["method"], self["solver"], run_id_options(self["run_id"]))

    @property
    def size(self) -> int:
        return int(self["size"])

    @property
    def instance_key(self) -> tuple[str, int, int]:
        return (self["family"], self.size, int(self["seed"]))

    @property
    def solved(self) -> bool:
        """A completed proof within the limit (a partial claim made when the clock ran out does not count)."""
        wall, limit = self.num("wall_time"), self.num("time_limit")
        return (self["status"] in PROVEN and not self.refuted and self["termination"] in ("completed", "")
                and wall is not None and (limit is None or wall <= limit))

    @property
    def global_claim(self) -> bool:
        return self.solved and self["method"] == "milp" and not self["bounds"]


def load(paths: Iterable[str | Path]) -> list[Run]:
    """Rows of the CSVs (a later file wins for a repeated run id), with refuted infeasibility claims marked."""
    rows: dict[str, dict[str, str]] = {}
    for p in paths:
        with Path(p).open(newline="") as fh:
            for r in csv.DictReader(fh):
                if r.get("run_id"):
                    rows[r["run_id"]] = r
    with_plan = {(r["family"], r["size"], r["seed"]) for r in rows.values()
                 if r["status"] in ("optimal", "optimal_jp", "optimal_within_bounds", "feasible") and r.get("objective") not in ("", None)}

    def refuted(r: dict[str, str]) -> bool:
        # A MILP claim bounded by max_period is not refuted by a plan whose period the CSV does not record.
        bounded = r["method"] == "milp" and "max_period" in (r.get("bounds") or "")
        return r["status"] in ("infeasible", "infeasible_within_bounds") and not bounded and (r["family"], r["size"], r["seed"]) in with_plan

    return [Run(r, refuted=refuted(r)) for r in rows.values()]


def fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "–"
    if math.isinf(x):
        return "∞"
    if x == int(x) and abs(x) < 1e6:
        return str(int(x))
    return f"{x:.{digits}g}"


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def geomean(xs: list[float]) -> float | None:
    xs = [x for x in xs if x > 0]
    return math.exp(sum(math.log(x) for x in xs) / len(xs)) if xs else None


def _ts_states(runs: list[Run]) -> dict[tuple[str, int, int], int]:
    out: dict[tuple[str, int, int], int] = {}
    for r in runs:
        v = r.num("ts_states")
        if v is not None:
            out[r.instance_key] = int(v)
    return out


# ---------------------------------------------------------------------------------------------
# tables
# ---------------------------------------------------------------------------------------------
def largest_solved(runs: list[Run]) -> list[dict[str, Any]]:
    """Per family and series: the largest size solved, the sizes solved without a gap, the first failure."""
    states = _ts_states(runs)
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in runs:
        groups[(r["family"], r.series)].append(r)
    out = []
    for (fam, series), rs in sorted(groups.items()):
        by_size: dict[int, list[Run]] = defaultdict(list)
        for r in rs:
            by_size[r.size].append(r)
        solved_sizes = [n for n, g in by_size.items() if all(r.solved for r in g)]
        largest = max(solved_sizes, default=None)
        prefix = None
        first_fail: tuple[int, str] | None = None
        for n in sorted(by_size):
            if all(r.solved for r in by_size[n]):
                prefix = n if first_fail is None else prefix
            elif first_fail is None:
                bad = next(r for r in by_size[n] if not r.solved)
                why = bad["status"]
                if bad.refuted:
                    why += ", refuted"
                elif bad["status"] in PROVEN and bad["termination"] not in ("completed", ""):
                    why += f", {bad['termination']}"
                elif bad["status"] in PROVEN:
                    why += f" after {fmt(bad.num('wall_time'))} s"
                first_fail = (n, why)
        seeds = {int(r["seed"]) for r in rs}
        ts_at = max((states[(fam, largest, s)] for s in seeds if (fam, largest, s) in states), default=None)
        out.append({
            "family": fam, "series": series, "largest": largest, "ts_states": ts_at, "prefix": prefix,
            "first_fail": first_fail, "solved": sum(r.solved for r in rs), "attempted": len(rs),
            "global": sum(r.global_claim for r in rs),
            "max_solved_time": max((r.num("wall_time") or 0.0 for r in rs if r.solved), default=None),
        })
    return out


def target_table(runs: list[Run], milp: str = "milp (highs)") -> list[dict[str, Any]]:
    """The scaling suite's measure, per family and seed: TS states of the largest instance each side solves, and their ratio.

    ``*_censored`` marks a side that solved every size it tried (its reach is a lower bound).
    """
    cells: dict[tuple[str, int, str], list[Run]] = defaultdict(list)
    for r in runs:
        if r.series in ("enumeration", milp):
            cells[(r["family"], int(r["seed"]), r.series)].append(r)
    out = []
    for fam, seed in sorted({(f, s) for f, s, _ in cells}):
        e, m = cells.get((fam, seed, "enumeration")), cells.get((fam, seed, milp))
        if not e or not m:
            continue

        def reach(rs: list[Run]) -> tuple[int | None, bool]:
            sizes = [int(r.num("ts_states") or 0) for r in rs if r.solved]
            return (max(sizes) if sizes else None), all(r.solved for r in rs)

        (es, ec), (ms, mc) = reach(e), reach(m)
        out.append({"family": fam, "seed": seed, "enum_states": es, "milp_states": ms,
                    "ratio": (ms / es) if es and ms else None, "enum_censored": ec, "milp_censored": mc})
    return out


def answer(status: str) -> str:
    """``optimal`` / ``infeasible`` without the proof's scope: a bounded and a global proof can agree."""
    return status.removesuffix("_within_bounds")


def time_ratios(runs: list[Run], num: str = "enumeration", den: str = "milp (highs)",
                same_answer: bool = True) -> dict[str, list[tuple[Any, ...]]]:
    """Per family: (size, seed, ts_states, t_num, t_den, ratio) on instances both series solve.

    With ``same_answer`` only where both give the same status and objective
    (a disagreement is a bug, listed under Checks, not a speed); without it for
    a series that answers another question (``unconstrained``: ``J*``).
    """
    idx: dict[tuple[str, tuple[str, int, int]], Run] = {(r.series, r.instance_key): r for r in runs}
    out: dict[str, list[tuple[Any, ...]]] = defaultdict(list)
    for (series, key), r in sorted(idx.items()):
        if series != num or not r.solved:
            continue
        d = idx.get((den, key))
        if d is None or not d.solved:
            continue
        if same_answer and (answer(d["status"]), d.num("objective")) != (answer(r["status"]), r.num("objective")):
            continue
        tn, td = r.num("wall_time"), d.num("wall_time")
        if tn is None or td is None or td <= 0:
            continue
        out[key[0]].append((key[1], key[2], r.num("ts_states"), tn, td, tn / td))
    return dict(out)


def disagreements(runs: list[Run]) -> list[str]:
    """Answers that contradict each other or a known optimum: each one is a bug somewhere (or a stated bound)."""
    notes = []
    by_inst: dict[tuple[str, int, int], list[Run]] = defaultdict(list)
    for r in runs:
        by_inst[r.instance_key].append(r)
    for key, rs in sorted(by_inst.items()):
        plans = [r for r in rs if r["status"] in ("optimal", "optimal_jp", "optimal_within_bounds", "feasible") and r.num("objective") is not None]
        for r in plans:
            k = r.num("known_optimum")
            if r["status"] in ("optimal", "optimal_jp", "optimal_within_bounds") and k is not None and r.num("objective") != k:
                notes.append(f"`{r['run_id']}`: 'optimal' J={r['objective']} but the known optimum is {r['known_optimum']}")
        milp_opt = [r for r in rs if r["method"] == "milp" and r["status"] in ("optimal", "optimal_jp", "optimal_within_bounds")]
        for m in milp_opt:
            better = [p for p in plans if (p.num("objective") or 0) < (m.num("objective") or 0)]
            for p in better:
                notes.append(f"{key}: {p.series} certified J={p['objective']} below {m.series}'s 'optimal' "
                             f"J={m['objective']} (claimed within {m['bounds'] or 'no bounds'})")
        objs = {r.num("objective") for r in milp_opt}
        if len(objs) > 1:
            notes.append(f"{key}: MILP backends or formulations disagree on the optimum: "
                         + ", ".join(f"{r.series}={r['objective']}" + (f" (within {r['bounds']})" if r["bounds"] else "")
                                     for r in milp_opt))
        for i in (r for r in rs if r["status"] in ("infeasible", "infeasible_within_bounds")):
            if plans:
                p = min(plans, key=lambda r: r.num("objective") or 0)
                extra = (" (enumeration is incomplete: a missed solution, not a contradiction)"
                         if i["method"] == "enumeration" else
                         f" (the claim is bounded by {i['bounds']}: a contradiction only if that plan's period is "
                         "within the bound)" if i["bounds"] else " (a contradiction)")
                notes.append(f"{key}: {i.series} says infeasible but {p.series} found J={p['objective']}{extra}")
    return notes


def status_counts(runs: list[Run]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for r in runs:
        out[r.series][r["status"] or "?"] += 1
        if r["status"] in PROVEN and not r.solved:
            out[r.series]["(not counted as solved)"] += 1
    return {k: dict(v) for k, v in out.items()}


def overshoot(runs: list[Run]) -> list[str]:
    """Runs whose own wall clock exceeds their time limit by more than 10 % (the solver ignored its limit)."""
    notes = []
    for r in runs:
        wall, limit = r.num("wall_time"), r.num("time_limit")
        if wall is not None and limit and wall > 1.1 * limit and r["status"] not in ("timeout", "skipped"):
            notes.append(f"{r['run_id']}: {r['status']} after {wall:.1f} s (limit {limit:g} s)")
    return notes


def solver_table(runs: list[Run]) -> tuple[list[list[str]], list[str]]:
    """Per MILP backend: solved, failures, times on the instances every backend solved, ratio to HiGHS."""
    milp = [r for r in runs if r["method"] == "milp"]
    backends = sorted({r["solver"] for r in milp}, key=lambda s: (s != "highs", s))
    by_inst: dict[tuple[str, int, int], dict[str, Run]] = defaultdict(dict)
    for r in milp:
        by_inst[r.instance_key][r["solver"]] = r
    common = [k for k, d in by_inst.items() if all(b in d and d[b].solved for b in backends)]
    rows = []
    for b in backends:
        rs = [r for r in milp if r["solver"] == b]
        times = [by_inst[k][b].num("wall_time") or 0.0 for k in common]
        ratios = [(by_inst[k][b].num("wall_time") or 0.0) / max(1e-9, by_inst[k]["highs"].num("wall_time") or 0.0)
                  for k in common if "highs" in by_inst[k]]
        rows.append([
            b, f"{sum(r.solved for r in rs)}/{len(rs)}",
            str(sum(r["status"] == "timeout" for r in rs)),
            str(sum(r["status"] in ("unknown", "feasible") for r in rs)),
            str(sum(r["status"] in ("error", "crashed") for r in rs)),
            fmt(statistics.median(times)) if times else "–",
            fmt(geomean(ratios)) if ratios and b != "highs" else ("1" if b == "highs" and ratios else "–"),
        ])
    return rows, [f"{k[0]} n={k[1]} s={k[2]}" for k in sorted(common)]
