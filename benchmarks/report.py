"""Turn benchmark CSVs into Markdown tables and PNG plots.

    python -m benchmarks.report results.csv [more.csv ...] --out-dir docs/benchmarks/

"Solved" means a completed proof (status ``optimal`` or ``infeasible``,
termination ``completed``) within the run's time limit by the run's own wall
clock; a run that finishes after its limit, makes a partial claim when its
clock runs out, times out, crashes or is skipped is not solved, and neither is
an ``infeasible`` answer refuted by a certified plan from another run on the
same instance (enumeration is incomplete and can miss plans).  Enumeration's
``optimal`` is "best among what Algorithm 1 explores" and the MILP's may hold
within ``max_period`` (the ``bounds`` column): the tables count both as
finished, and say how many MILP claims were global.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.suites import CURRENT_SERIES, NEW_DEFAULT_SERIES, run_id_options, series_label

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


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "–"
    if math.isinf(x):
        return "∞"
    if x == int(x) and abs(x) < 1e6:
        return str(int(x))
    return f"{x:.{digits}g}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _geomean(xs: list[float]) -> float | None:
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
                    why += f" after {_fmt(bad.num('wall_time'))} s"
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


def _answer(status: str) -> str:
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
        if same_answer and (_answer(d["status"]), d.num("objective")) != (_answer(r["status"]), r.num("objective")):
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
            _fmt(statistics.median(times)) if times else "–",
            _fmt(_geomean(ratios)) if ratios and b != "highs" else ("1" if b == "highs" and ratios else "–"),
        ])
    return rows, [f"{k[0]} n={k[1]} s={k[2]}" for k in sorted(common)]


# ---------------------------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------------------------
def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _log_x(ax: Any) -> None:
    """Log x axis with plain numbers (TS states), no 3×10¹ minor labels."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _null_formatter() -> Any:
    from matplotlib.ticker import NullFormatter

    return NullFormatter()


# Every family keeps one colour and one marker in every plot and suite (a family's points are recognisable across
# figures, and no two families share a pair): family i of this list gets colour C(i mod 10) and marker i mod 11
# (10 and 11 are coprime, so the first 110 pairs differ). Families not listed follow, in name order.
FAMILY_ORDER = ("case_chain", "case_copies", "grid", "road", "random",
                "case_chain_seq", "case_copies_seq", "grid_seq", "road_seq",
                "gridmap_close", "gridmap_far", "gridmap_random", "gridmap_spur",
                "gridmap6_close", "gridmap6_far", "gridmap6_random", "gridmap6_spur",
                "roadmap_far", "roadmap_random", "gridmap", "roadmap", "roadmap6_far", "roadmap6_random")
_MARKERS = "osD^vP*XpH<"
_COLOURS = tuple(f"C{i}" for i in range(10))


def family_style(families: Iterable[str]) -> dict[str, dict[str, str]]:
    """The fixed colour and marker of each family (see ``FAMILY_ORDER``)."""
    extra = sorted(set(families) - set(FAMILY_ORDER))
    index = {f: i for i, f in enumerate(FAMILY_ORDER + tuple(extra))}
    return {f: {"color": _COLOURS[index[f] % len(_COLOURS)], "marker": _MARKERS[index[f] % len(_MARKERS)]}
            for f in families}


def _series_style(series: list[str]) -> dict[str, dict[str, Any]]:
    markers = "osD^vP*X"
    return {s: {"marker": markers[i % len(markers)], "color": f"C{i}"} for i, s in enumerate(sorted(series))}


def plot_time_vs_size(runs: list[Run], path: Path, title: str) -> None:
    """Wall time vs TS states, log-log, one panel per family; unsolved runs drawn hollow at their time."""
    plt = _plt()
    fams = sorted({r["family"] for r in runs})
    style = _series_style(list({r.series for r in runs}))
    ncol = min(2, len(fams))
    nrow = math.ceil(len(fams) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4 * nrow), squeeze=False, layout="constrained")
    for ax, fam in zip(axes.flat, fams):
        rs = [r for r in runs if r["family"] == fam and r["status"] != "skipped"]
        for s in sorted({r.series for r in rs}):
            st = style[s]
            for k, seed in enumerate(sorted({r["seed"] for r in rs if r.series == s})):  # one line per seed
                pts = sorted((r.num("ts_states") or 0, r.num("wall_time") or 0, r.solved) for r in rs
                             if r.series == s and r["seed"] == seed)
                ax.plot([p[0] for p in pts], [max(p[1], 1e-3) for p in pts], color=st["color"], alpha=0.5,
                        ls=("-", "--", ":", "-.")[k % 4])
                ok = [p for p in pts if p[2]]
                bad = [p for p in pts if not p[2]]
                ax.scatter([p[0] for p in ok], [max(p[1], 1e-3) for p in ok], label=s if k == 0 else None, **st)
                if bad:
                    ax.scatter([p[0] for p in bad], [max(p[1], 1e-3) for p in bad], facecolors="none",
                               edgecolors=st["color"], marker=st["marker"])
        limits = {r.num("time_limit") for r in rs if r.num("time_limit")}
        for lim in limits:
            ax.axhline(lim, color="grey", ls="-", lw=0.8)
        _log_x(ax)
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(_null_formatter())
        ax.set_title(fam)
        ax.set_xlabel("TS states")
        ax.set_ylabel("wall time [s]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(fams):]:
        ax.axis("off")
    fig.suptitle(title + "\nfilled: solved within the limit; hollow: not solved; one line per seed; grey: time limit",
                 fontsize=10)  # (constrained layout keeps the panels below it)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_price_of_opacity(runs: list[Run], path: Path) -> None:
    """Price of opacity J_ρ/J* of the MILP-proven optima vs TS states, per family."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    fams = sorted({r["family"] for r in runs})
    style = family_style(fams)
    best: dict[tuple[str, int, int], Run] = {}
    for r in runs:  # one point per instance, from a MILP proof (enumeration's "optimal" is not a proof)
        if r["method"] == "milp" and r.solved and r["status"] in ("optimal", "optimal_jp", "optimal_within_bounds") and r.num("price_of_opacity"):
            best.setdefault(r.instance_key, r)
    for fam in fams:
        pts = sorted((r.num("ts_states") or 0, r.num("price_of_opacity") or 0) for k, r in best.items() if k[0] == fam)
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=fam, ls="none", alpha=0.8,
                    **style[fam])  # one point per instance: a line would join seeds of one size into spikes
    _log_x(ax)
    ax.set_xlabel("TS states")
    ax.set_ylabel("price of opacity J_ρ / J*")
    ax.axhline(1, color="grey", lw=0.8, ls="--")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Price of opacity of the optima the MILP proved (global or within max_period)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fraction_solved(runs: list[Run], path: Path, title: str) -> None:
    """Fraction of a series' runs solved within t seconds, for t up to the limit (a cactus/performance profile)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    series = sorted({r.series for r in runs})
    style = _series_style(series)
    tmax = max((r.num("time_limit") or 0 for r in runs), default=60) or 60
    for s in series:
        rs = [r for r in runs if r.series == s]
        times = sorted(r.num("wall_time") or 0 for r in rs if r.solved)
        xs = [1e-2] + [max(t, 1e-2) for t in times] + [tmax]
        ys = [0.0] + [(i + 1) / len(rs) for i in range(len(times))] + [len(times) / len(rs)]
        ax.step(xs, ys, where="post", label=f"{s} ({len(times)}/{len(rs)})", color=style[s]["color"])
    ax.set_xscale("log")
    ax.set_xlim(1e-2, tmax * 1.05)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("fraction of runs solved within t")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
def render(runs: list[Run], out_dir: Path, plots: bool = True, new: str = NEW_DEFAULT_SERIES,
           current: str = CURRENT_SERIES) -> str:
    """The whole report as Markdown (also written to ``out_dir/report.md``), plots next to it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parts: list[str] = []
    for suite in sorted({r["suite"] for r in runs}):
        rs = [r for r in runs if r["suite"] == suite]
        limits = sorted({r["time_limit"] for r in rs})
        parts.append(f"## Suite `{suite}` ({len(rs)} runs, time limit {', '.join(limits)} s)\n")
        counts = status_counts(rs)
        all_status = sorted({k for v in counts.values() for k in v}, key=lambda k: (k.startswith("("), k))
        parts.append("### Status counts\n")
        parts.append(_table(["series"] + all_status, [[s] + [str(counts[s].get(k, 0)) for k in all_status]
                                                       for s in sorted(counts)]) + "\n")
        largest = largest_solved(rs)
        parts.append("### Largest instance solved within the limit\n")
        parts.append("*largest*: largest size with every seed solved; *up to*: every size up to it solved; "
                     "*global*: MILP proofs with no `max_period` bound.\n")
        parts.append(_table(
            ["family", "series", "largest size", "TS states", "up to", "first unsolved", "solved", "global",
             "slowest solved [s]"],
            [[d["family"], d["series"], _fmt(d["largest"]), _fmt(d["ts_states"]), _fmt(d["prefix"]),
              f"{d['first_fail'][0]} ({d['first_fail'][1]})" if d["first_fail"] else "none",
              f"{d['solved']}/{d['attempted']}", str(d["global"]) if d["series"].startswith("milp") else "–",
              _fmt(d["max_solved_time"])] for d in largest]) + "\n")
        tgt = target_table(rs)
        if tgt:
            parts.append("### MILP vs enumeration: size reach (the target is a ratio ≥ 10)\n")
            parts.append("TS states of the largest instance each method solves within the limit, per family and "
                         "seed. A `+` marks a method that solved every size tried (its reach is a lower bound).\n")
            parts.append(_table(
                ["family", "seed", "enumeration: TS states", "milp: TS states", "ratio", "≥ 10×?"],
                [[t["family"], str(t["seed"]), _fmt(t["enum_states"]) + ("+" if t["enum_censored"] else ""),
                  _fmt(t["milp_states"]) + ("+" if t["milp_censored"] else ""), _fmt(t["ratio"]),
                  ("yes" if t["ratio"] >= 10 else "no") if t["ratio"] is not None else "–"] for t in tgt]) + "\n")
        ratios = time_ratios(rs)
        if ratios:
            parts.append("### Enumeration / MILP wall-time ratio where both solve\n")
            parts.append("Above 1: the MILP is faster.\n")
            rows = []
            for fam, lst in sorted(ratios.items()):
                rr = [x[5] for x in lst]
                rows.append([fam, str(len(rr)), _fmt(statistics.median(rr)), _fmt(min(rr)), _fmt(max(rr)),
                             _fmt(_geomean(rr))])
            parts.append(_table(["family", "instances", "median", "min", "max", "geo-mean"], rows) + "\n")
            detail = [[fam, str(x[0]), str(x[1]), _fmt(x[2]), _fmt(x[3]), _fmt(x[4]), _fmt(x[5])]
                      for fam, lst in sorted(ratios.items()) for x in lst]
            parts.append("<details><summary>per instance</summary>\n\n" + _table(
                ["family", "size", "seed", "TS states", "enumeration [s]", "milp [s]", "ratio"], detail)
                + "\n\n</details>\n")
        from benchmarks.compare import comparison_sections  # its tables use this module's helpers

        parts += comparison_sections(rs, new, current)
        if len({r["solver"] for r in rs if r["method"] == "milp"}) > 1:
            rows, common = solver_table(rs)
            parts.append("### MILP backends\n")
            parts.append(f"Times are medians over the {len(common)} instances every backend solved"
                         + (f" ({'; '.join(common)})" if common else "") + "; the ratio is the geometric mean of "
                         "time / HiGHS time on those.\n")
            parts.append(_table(["backend", "solved", "timeouts", "stopped (no proof)", "errors/crashes",
                                 "median time [s]", "time / HiGHS"], rows) + "\n")
        notes = disagreements(rs)
        over = overshoot(rs)
        parts.append("### Checks\n")
        parts.append("Contradictions between answers or with a known optimum: "
                     + ("none." if not notes else "\n\n" + "\n".join(f"- {n}" for n in notes)) + "\n")
        parts.append("Runs that finished more than 10 % past their own time limit: "
                     + ("none." if not over else f"{len(over)}\n\n" + "\n".join(f"- {n}" for n in over)) + "\n")
        errs = [r for r in rs if r["status"] in FAILED]
        if errs:
            parts.append("Timeouts, crashes and errors:\n\n" + "\n".join(
                f"- `{r['run_id']}`: {r['status']}: {r['error'][:160]}" for r in errs) + "\n")
        if plots:
            pic = f"{suite}_time_vs_size.png"
            plot_time_vs_size(rs, out_dir / pic, f"suite {suite}: wall time vs TS states")
            frac = f"{suite}_fraction_solved.png"
            plot_fraction_solved(rs, out_dir / frac, f"suite {suite}: fraction of runs solved within t")
            parts.append(f"![time vs size]({pic})\n\n![fraction solved]({frac})\n")
            if any(r["method"] == "milp" and r.solved and r.num("price_of_opacity") for r in rs):
                poa = f"{suite}_price_of_opacity.png"
                plot_price_of_opacity(rs, out_dir / poa)
                parts.append(f"![price of opacity]({poa})\n")
    text = "# Benchmark report\n\n" + "\n".join(parts)
    (out_dir / "report.md").write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="+", help="results files from python -m benchmarks.run")
    ap.add_argument("--out-dir", default="docs/benchmarks", help="where report.md and the PNGs go")
    ap.add_argument("--no-plots", action="store_true", help="tables only (no matplotlib needed)")
    ap.add_argument("--new", default=NEW_DEFAULT_SERIES, help="series label of the new default "
                    f"(default {NEW_DEFAULT_SERIES!r})")
    ap.add_argument("--current", default=CURRENT_SERIES, help="series label of the formulation it is compared "
                    f"with (default {CURRENT_SERIES!r})")
    args = ap.parse_args(argv)
    runs = load(args.csv)
    if not runs:
        print("no runs in " + ", ".join(args.csv), file=sys.stderr)
        return 1
    render(runs, Path(args.out_dir), plots=not args.no_plots, new=args.new, current=args.current)
    print(f"wrote {Path(args.out_dir) / 'report.md'}" + ("" if args.no_plots else " and plots"), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
