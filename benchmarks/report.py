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
import statistics
import sys
from pathlib import Path

from benchmarks.compare import comparison_sections
from benchmarks.report_plots import (
    FAMILY_ORDER,
    family_style,
    plot_fraction_solved,
    plot_price_of_opacity,
    plot_time_vs_size,
)
from benchmarks.report_tables import (
    FAILED,
    PROVEN,
    Run,
    disagreements,
    fmt,
    geomean,
    largest_solved,
    load,
    overshoot,
    solver_table,
    status_counts,
    table,
    target_table,
    time_ratios,
)
from benchmarks.suites import CURRENT_SERIES, NEW_DEFAULT_SERIES

__all__ = ["FAILED", "FAMILY_ORDER", "PROVEN", "Run", "family_style", "load", "main", "render", "time_ratios"]


def _solved_sections(rs: list[Run]) -> list[str]:
    """Status counts and the largest instance each series solves."""
    parts: list[str] = []
    counts = status_counts(rs)
    all_status = sorted({k for v in counts.values() for k in v}, key=lambda k: (k.startswith("("), k))
    parts.append("### Status counts\n")
    parts.append(table(["series"] + all_status, [[s] + [str(counts[s].get(k, 0)) for k in all_status]
                                                   for s in sorted(counts)]) + "\n")
    largest = largest_solved(rs)
    parts.append("### Largest instance solved within the limit\n")
    parts.append("*largest*: largest size with every seed solved; *up to*: every size up to it solved; "
                 "*global*: MILP proofs with no `max_period` bound.\n")
    parts.append(table(
        ["family", "series", "largest size", "TS states", "up to", "first unsolved", "solved", "global",
         "slowest solved [s]"],
        [[d["family"], d["series"], fmt(d["largest"]), fmt(d["ts_states"]), fmt(d["prefix"]),
          f"{d['first_fail'][0]} ({d['first_fail'][1]})" if d["first_fail"] else "none",
          f"{d['solved']}/{d['attempted']}", str(d["global"]) if d["series"].startswith("milp") else "–",
          fmt(d["max_solved_time"])] for d in largest]) + "\n")
    return parts


def _ratio_sections(rs: list[Run]) -> list[str]:
    """MILP vs enumeration: size reach and wall-time ratios."""
    parts: list[str] = []
    tgt = target_table(rs)
    if tgt:
        parts.append("### MILP vs enumeration: size reach (the target is a ratio ≥ 10)\n")
        parts.append("TS states of the largest instance each method solves within the limit, per family and "
                     "seed. A `+` marks a method that solved every size tried (its reach is a lower bound).\n")
        parts.append(table(
            ["family", "seed", "enumeration: TS states", "milp: TS states", "ratio", "≥ 10×?"],
            [[t["family"], str(t["seed"]), fmt(t["enum_states"]) + ("+" if t["enum_censored"] else ""),
              fmt(t["milp_states"]) + ("+" if t["milp_censored"] else ""), fmt(t["ratio"]),
              ("yes" if t["ratio"] >= 10 else "no") if t["ratio"] is not None else "–"] for t in tgt]) + "\n")
    ratios = time_ratios(rs)
    if ratios:
        parts.append("### Enumeration / MILP wall-time ratio where both solve\n")
        parts.append("Above 1: the MILP is faster.\n")
        rows = []
        for fam, lst in sorted(ratios.items()):
            rr = [x[5] for x in lst]
            rows.append([fam, str(len(rr)), fmt(statistics.median(rr)), fmt(min(rr)), fmt(max(rr)),
                         fmt(geomean(rr))])
        parts.append(table(["family", "instances", "median", "min", "max", "geo-mean"], rows) + "\n")
        detail = [[fam, str(x[0]), str(x[1]), fmt(x[2]), fmt(x[3]), fmt(x[4]), fmt(x[5])]
                  for fam, lst in sorted(ratios.items()) for x in lst]
        parts.append("<details><summary>per instance</summary>\n\n" + table(
            ["family", "size", "seed", "TS states", "enumeration [s]", "milp [s]", "ratio"], detail)
            + "\n\n</details>\n")
    return parts


def _check_sections(rs: list[Run]) -> list[str]:
    """The backends table and the checks (contradictions, overshoots, failures)."""
    parts: list[str] = []
    if len({r["solver"] for r in rs if r["method"] == "milp"}) > 1:
        rows, common = solver_table(rs)
        parts.append("### MILP backends\n")
        parts.append(f"Times are medians over the {len(common)} instances every backend solved"
                     + (f" ({'; '.join(common)})" if common else "") + "; the ratio is the geometric mean of "
                     "time / HiGHS time on those.\n")
        parts.append(table(["backend", "solved", "timeouts", "stopped (no proof)", "errors/crashes",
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
    return parts


def _plot_sections(rs: list[Run], suite: str, out_dir: Path) -> list[str]:
    """Draw the suite's plots and link them."""
    parts: list[str] = []
    pic = f"{suite}_time_vs_size.png"
    plot_time_vs_size(rs, out_dir / pic, f"suite {suite}: wall time vs TS states")
    frac = f"{suite}_fraction_solved.png"
    plot_fraction_solved(rs, out_dir / frac, f"suite {suite}: fraction of runs solved within t")
    parts.append(f"![time vs size]({pic})\n\n![fraction solved]({frac})\n")
    if any(r["method"] == "milp" and r.solved and r.num("price_of_opacity") for r in rs):
        poa = f"{suite}_price_of_opacity.png"
        plot_price_of_opacity(rs, out_dir / poa)
        parts.append(f"![price of opacity]({poa})\n")
    return parts


def render(runs: list[Run], out_dir: Path, plots: bool = True, new: str = NEW_DEFAULT_SERIES,
           current: str = CURRENT_SERIES) -> str:
    """The whole report as Markdown (also written to ``out_dir/report.md``), plots next to it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parts: list[str] = []
    for suite in sorted({r["suite"] for r in runs}):
        rs = [r for r in runs if r["suite"] == suite]
        limits = sorted({r["time_limit"] for r in rs})
        parts.append(f"## Suite `{suite}` ({len(rs)} runs, time limit {', '.join(limits)} s)\n")
        parts += _solved_sections(rs)
        parts += _ratio_sections(rs)
        parts += comparison_sections(rs, new, current)
        parts += _check_sections(rs)
        if plots:
            parts += _plot_sections(rs, suite, out_dir)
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
