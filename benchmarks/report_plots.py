"""The report's plots (matplotlib, imported only when a plot is drawn) and each family's fixed colour and marker."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from benchmarks.report_tables import Run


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
