"""The maps suite's comparison tables for the report: a new default vs the current formulation, vs ``unconstrained``.

Series are labels (:func:`benchmarks.suites.series_label`), so the tables
follow whatever option tuple the suite gives each formulation
(:data:`benchmarks.suites.CURRENT_FORMULATION`); ``python -m benchmarks.report
--new LABEL --current LABEL`` compares any two series.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from typing import Any

from benchmarks.report_tables import Run, fmt, geomean, table, time_ratios
from benchmarks.suites import CURRENT_SERIES, NEW_DEFAULT_SERIES, UNCONSTRAINED_SERIES


def ratio_rows(ratios: dict[str, list[tuple[Any, ...]]], extra: bool = False) -> list[list[str]]:
    """Per family and over all: instances, median, worst (largest) and best ratio, geo-mean [, extra seconds]."""
    rows = []
    groups = sorted(ratios.items()) + ([("all", [x for lst in ratios.values() for x in lst])] if len(ratios) > 1 else [])
    for fam, lst in groups:
        rr = [x[5] for x in lst]
        row = [fam, str(len(rr)), fmt(statistics.median(rr)), fmt(max(rr)), fmt(min(rr)), fmt(geomean(rr))]
        if extra:
            diff = [x[3] - x[4] for x in lst]
            row += [fmt(statistics.median(diff)), fmt(max(diff))]
        rows.append(row)
    return rows


def solved_counts(runs: list[Run], series: str) -> dict[str, str]:
    """Per family: ``solved/attempted`` of one series (skipped rows count as attempted and unsolved)."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in runs:
        if r.series == series:
            out[r["family"]][0] += r.solved
            out[r["family"]][1] += 1
    return {f: f"{a}/{b}" for f, (a, b) in out.items()}


def peak_memory(runs: list[Run]) -> dict[tuple[str, int], dict[str, float]]:
    """Per (family, size): the largest ``peak_memory_mb`` of each series over seeds (any status)."""
    out: dict[tuple[str, int], dict[str, float]] = defaultdict(dict)
    for r in runs:
        mb = r.num("peak_memory_mb")
        if mb is not None:
            d = out[(r["family"], r.size)]
            d[r.series] = max(mb, d.get(r.series, 0.0))
    return dict(out)


def comparison_sections(runs: list[Run], new: str = NEW_DEFAULT_SERIES, current: str = CURRENT_SERIES,
                        floor: str = UNCONSTRAINED_SERIES) -> list[str]:
    """The maps suite's tables: ``new`` vs ``current`` formulation and vs ``floor`` (opacity's extra time), peak memory.

    Series are labels (:func:`benchmarks.suites.series_label`), so the tables
    follow whatever option tuple the suite gives each formulation.
    """
    present = {r.series for r in runs}
    parts: list[str] = []
    if new in present and current in present:
        ratios = time_ratios(runs, new, current)
        n_new, n_cur = solved_counts(runs, new), solved_counts(runs, current)
        parts.append(f"### New default vs current formulation: `{new}` / `{current}` wall time\n")
        parts.append("On every instance both solve with the same answer (a different answer is listed under "
                     "Checks). Below 1: the new default is faster; *worst* is its largest ratio.\n")
        parts.append(table(["family", "new solved", "current solved"],
                            [[f, n_new.get(f, "0/0"), n_cur.get(f, "0/0")] for f in sorted(set(n_new) | set(n_cur))])
                     + "\n")
        if ratios:
            parts.append(table(["family", "instances", "median", "worst", "best", "geo-mean"], ratio_rows(ratios))
                         + "\n")
    if new in present and floor in present:
        ratios = time_ratios(runs, new, floor, same_answer=False)
        if ratios:
            parts.append(f"### New default vs unconstrained: `{new}` / `{floor}` wall time (opacity's extra time)\n")
            parts.append("On every instance both solve; *extra* is the difference in seconds.\n")
            parts.append(table(["family", "instances", "median", "worst", "best", "geo-mean", "median extra [s]",
                                 "worst extra [s]"], ratio_rows(ratios, extra=True)) + "\n")
    mem = peak_memory(runs)
    milp_series = sorted(s for s in present if s.startswith("milp"))
    if mem and milp_series and (new in present or current in present):
        largest = {f: max(n for g, n in mem if g == f) for f, _ in mem}
        header = ["family", "size"] + [f"{s} [MB]" for s in milp_series]

        def row(k: tuple[str, int]) -> list[str]:
            return [k[0], str(k[1])] + [fmt(mem[k].get(s), 4) for s in milp_series]

        parts.append("### Peak memory (resident set, MB, largest over seeds, any status)\n")
        parts.append(table(header, [row(k) for k in sorted(mem) if k[1] == largest[k[0]]]) + "\n")
        parts.append("<details><summary>every size</summary>\n\n" + table(header, [row(k) for k in sorted(mem)])
                     + "\n\n</details>\n")
    return parts
