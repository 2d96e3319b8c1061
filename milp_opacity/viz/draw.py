"""Pictures of transition systems and plans with networkx + matplotlib only.

Graphviz is optional in this project (see :mod:`milp_opacity.viz.dot`), so every
picture a user needs to *understand* a plan is drawn without it: here the TS
with labels and weights, a plan overlaid on it (``ρ`` and ``ξ`` in two
styles, prefix dashed, loop solid, the loop's visit order written on its
edges) and grid worlds as maps; in :mod:`milp_opacity.viz.automata` a layered
drawing of the Büchi automaton, the product and the bipartite synthesizer.
"""

from __future__ import annotations

import math
import textwrap
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import networkx as nx
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyBboxPatch, Patch, Rectangle

from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers.result import Plan
from milp_opacity.ts.instance import Instance
from milp_opacity.viz.geometry import (
    BASE_EDGE,
    arrow_patch,
    away_from_centre,
    curve_point,
    outward,
    self_loop_points,
)
from milp_opacity.viz.layout import Pos, ts_layout

# Colours chosen to stay readable in greyscale print: ρ dark blue, ξ orange.
RUN_STYLES: dict[str, dict[str, Any]] = {
    "rho": {"color": "#1f4e9c", "name": "ρ (plan)"},
    "xi": {"color": "#e07b00", "name": "ξ (decoy)"},
}
NODE_COLORS = {
    "pi": "#ffd54f",  # the optimized proposition π
    "decoy": "#ce93d8",  # a decoy candidate γ
    "observable": "#90caf9",  # other observable propositions
    "hidden": "#e0e0e0",  # other unobservable propositions
    "none": "#ffffff",
}


# ---------------------------------------------------------------- the TS
class _TSGeometry:
    """Everything the TS drawing and the plan overlays share: positions, node patches, edge curvature."""

    def __init__(self, inst: Instance, pos: Pos, is_map: bool, pair_rad: float = 0.18) -> None:
        self.inst, self.pos, self.is_map, self.pair_rad = inst, pos, is_map, pair_rad
        pts = list(pos.values())
        dmin = min((math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1:]), default=1.0) or 1.0
        if is_map:
            self.r = 0.24 * dmin
        else:
            span = max(max(p[0] for p in pts) - min(p[0] for p in pts),
                       max(p[1] for p in pts) - min(p[1] for p in pts)) or 1.0
            self.r = min(0.3 * dmin, 0.11 * span)
        self.centre = (sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts))
        self.edges: dict[tuple[str, str], int] = dict(inst.edges)  # type: ignore[arg-type]
        self.patches: dict[str, Any] = {}

    def symmetric(self, s: str, t: str) -> bool:
        """Both directions present with the same weight: a map draws one undirected road."""
        return (t, s) in self.edges and self.edges[(t, s)] == self.edges[(s, t)]

    def rad(self, s: str, t: str) -> float:
        """Curvature of the base edge: straight unless the reverse edge exists (then both bend apart)."""
        if self.is_map and self.symmetric(s, t):
            return 0.0
        return self.pair_rad if (t, s) in self.edges else 0.0

    def make_patch(self, q: str, color: str) -> Any:
        x, y = self.pos[q]
        if self.is_map:
            p = FancyBboxPatch((x - self.r, y - self.r), 2 * self.r, 2 * self.r,
                               boxstyle=f"round,pad=0,rounding_size={0.25 * self.r}", fc=color, ec="#424242",
                               lw=1.0, zorder=3)
        else:
            p = Circle((x, y), self.r, fc=color, ec="#424242", lw=1.2, zorder=3)
        self.patches[q] = p
        return p

    def loop_dir(self, q: str) -> tuple[float, float]:
        return (0.0, 1.0) if self.is_map else away_from_centre(self.pos[q], self.centre)


def node_kind(inst: Instance, q: str) -> str:
    aps = inst.label(q)
    if inst.optimize in aps:
        return "pi"
    if aps & set(inst.decoys):  # type: ignore[arg-type]
        return "decoy"
    if aps & inst.observable:  # type: ignore[operator]
        return "observable"
    return "hidden" if aps else "none"


def _label_text(inst: Instance, q: str, short: bool) -> tuple[str, bool]:
    """The AP text under a node and whether it is entirely hidden from the intruder (drawn in italics)."""
    aps = sorted(inst.label(q))
    if not aps:
        return "", False
    hidden = [a for a in aps if a not in inst.observable]  # type: ignore[operator]
    if short:
        return ",".join(aps), len(hidden) == len(aps)
    parts = [a + (" (hidden)" if a in hidden else "") for a in aps]
    return ", ".join(parts), len(hidden) == len(aps)


def _fontsize(geom: _TSGeometry, base: float) -> float:
    if not geom.is_map:
        return base
    n = max(abs(p[0]) for p in geom.pos.values()) + 1
    return max(5.0, base - 0.25 * max(0.0, n - 6))


def _draw_base(ax: Axes, geom: _TSGeometry, *, show_weights: bool, show_names: bool, faded: bool,
               skip_lines: Iterable[tuple[str, str]] = ()) -> None:
    inst = geom.inst
    fs = _fontsize(geom, 10)
    for q in inst.states:
        ax.add_patch(geom.make_patch(q, NODE_COLORS[node_kind(inst, q)]))
        x, y = geom.pos[q]
        text, hidden = _label_text(inst, q, short=geom.is_map or len(inst.states) > 10)
        if show_names:
            ny = y + (0.3 * geom.r if geom.is_map and text else 0.0)  # on a map the label shares the cell
            ax.text(x, ny, q, ha="center", va="center", fontsize=fs if not geom.is_map else fs * 0.8,
                    fontweight="bold", zorder=6)
        if text:
            if geom.is_map:
                tx, ty, ha, va = x, y - (0.4 * geom.r if show_names else 0.0), "center", "center"
            else:
                d = away_from_centre((x, y), geom.centre)
                tx, ty = x + d[0] * geom.r * 1.25, y + d[1] * geom.r * 1.25
                ha = "left" if d[0] > 0.35 else "right" if d[0] < -0.35 else "center"
                va = "bottom" if d[1] > 0.35 else "top" if d[1] < -0.35 else "center"
            ax.text(tx, ty, text, ha=ha, va=va, fontsize=fs * 0.85, style="italic" if hidden else "normal",
                    color="#616161" if hidden else "#212121", zorder=6)
    # initial state: a short arrow from nowhere
    x0, y0 = geom.pos[inst.initial]
    d = (-1.0, 0.0) if geom.is_map else away_from_centre((x0, y0), geom.centre)
    if not geom.is_map:  # beside the label, which sits straight outwards
        a = math.radians(-55)
        d = (d[0] * math.cos(a) - d[1] * math.sin(a), d[0] * math.sin(a) + d[1] * math.cos(a))
    start = (x0 + d[0] * geom.r * 2.6, y0 + d[1] * geom.r * 2.6)
    arrow_patch(ax, start, (x0, y0), patch_b=geom.patches[inst.initial], color="#212121", lw=1.4, zorder=2)
    ax.text(start[0], start[1], "start", ha="center", va="bottom" if d[1] >= 0 else "top", fontsize=fs * 0.75,
            color="#212121", zorder=6)
    color = "#d6d6d6" if faded else BASE_EDGE
    skip = set(skip_lines)  # edges an overlay redraws anyway: only their weight is drawn
    done: set[tuple[str, str]] = set()
    for (s, t), w in geom.edges.items():
        if (s, t) in done:
            continue
        if s == t:
            pa, pb, rad, lab = self_loop_points(geom.pos[s], geom.r, geom.loop_dir(s))
            arrow_patch(ax, pa, pb, rad=rad, color=color, lw=1.1, zorder=1)
            if show_weights:
                _weight_label(ax, lab, w, fs)
            continue
        rad = geom.rad(s, t)
        undirected = geom.is_map and geom.symmetric(s, t)
        if undirected:
            done.add((t, s))
        if (s, t) not in skip:
            arrow_patch(ax, geom.pos[s], geom.pos[t], patch_a=geom.patches[s], patch_b=geom.patches[t], rad=rad,
                   color=color, lw=1.1 if not geom.is_map else 1.6, zorder=1, arrow=not undirected)
        if show_weights:
            _weight_label(ax, curve_point(geom.pos[s], geom.pos[t], rad), w, fs)


def _weight_label(ax: Axes, p: tuple[float, float], w: int, fs: float) -> None:
    ax.text(p[0], p[1], str(w), ha="center", va="center", fontsize=fs * 0.8, color="#424242", zorder=5,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.9})


def _finish(ax: Axes, geom: _TSGeometry, title: str | None) -> None:
    xs = [p[0] for p in geom.pos.values()]
    ys = [p[1] for p in geom.pos.values()]
    mx = geom.r * (3.4 if not geom.is_map else 1.6)  # side room for labels and the start arrow
    my = geom.r * (2.5 if not geom.is_map else 1.9)
    ax.set_xlim(min(xs) - mx, max(xs) + mx)
    ax.set_ylim(min(ys) - my, max(ys) + my)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=10)


def _node_legend(inst: Instance) -> list[Any]:
    kinds = {node_kind(inst, q) for q in inst.states}
    names = {
        "pi": f"π = {inst.optimize}",
        "decoy": "decoy candidate γ ∈ {" + ", ".join(inst.decoys) + "}",  # type: ignore[arg-type]
        "observable": "other observable label",
        "hidden": "other hidden label",
        "none": "no label",
    }
    out: list[Any] = [Patch(fc=NODE_COLORS[k], ec="#424242", label=names[k]) for k in NODE_COLORS if k in kinds]
    if any(inst.label(q) - inst.observable for q in inst.states):  # type: ignore[operator]
        out.append(Patch(fc="none", ec="none", label="italic label: hidden from the intruder"))
    return out


def _new_axes(ax: Axes | None, geom: _TSGeometry, panels: int = 1) -> tuple[Figure, list[Axes]]:
    if ax is not None:
        return ax.figure, [ax]  # type: ignore[return-value]
    xs = [p[0] for p in geom.pos.values()]
    ys = [p[1] for p in geom.pos.values()]
    w = max(xs) - min(xs) + 2 * geom.r * 3.4
    h = max(ys) - min(ys) + 2 * geom.r * 2.5
    if geom.is_map:
        unit = min(1.5, 12.0 / (panels * max(w, 1.0)))
    else:  # big enough that a state name fits in its circle (radius ≥ 0.25 in), within 14 in per panel
        unit = min(max(5.2 / max(w, h), 0.25 / geom.r), 14.0 / max(w, h))
    fw, fh = max(3.5, w * unit), max(3.0, h * unit) + 0.9
    fig, axes = plt.subplots(1, panels, figsize=(fw * panels, fh), squeeze=False)
    return fig, list(axes[0])


def draw_ts(inst: Instance, *, ax: Axes | None = None, pos: Mapping[Any, Any] | nx.Graph | None = None,
            title: str | None = None, show_weights: bool = True, show_names: bool = True,
            legend: bool = True) -> Figure:
    """The transition system: states (coloured by what they carry), labels, weights, the initial state.

    ``pos`` (a mapping or a graph with a ``pos`` node attribute) or ``r{row}c{col}`` state names
    draw the TS as a map; labels hidden from the intruder are in grey italics.
    """
    positions, is_map = ts_layout(inst, pos)
    geom = _TSGeometry(inst, positions, is_map)
    fig, (a,) = _new_axes(ax, geom)
    _draw_base(a, geom, show_weights=show_weights, show_names=show_names, faded=False)
    _finish(a, geom, title if title is not None else f"{inst.name}: φ = {inst.formula},  π = {inst.optimize}")
    if legend:
        a.legend(handles=_node_legend(inst), loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=8,
                 frameon=False)
    return fig


def _edge_steps(lasso: Lasso) -> tuple[dict[tuple[str, str], list[int]], dict[tuple[str, str], list[int]]]:
    """Prefix edges and loop edges with the step numbers at which they are taken (loop steps from 1)."""
    pre: dict[tuple[str, str], list[int]] = defaultdict(list)
    path = list(lasso.prefix) + [lasso.loop[0]]
    for i in range(len(path) - 1):
        pre[(path[i], path[i + 1])].append(i + 1)
    loop: dict[tuple[str, str], list[int]] = defaultdict(list)
    n = len(lasso.loop)
    for i in range(n):
        loop[(lasso.loop[i], lasso.loop[(i + 1) % n])].append(i + 1)
    return dict(pre), dict(loop)


def overlay_run(ax: Axes, geom: _TSGeometry, lasso: Lasso, *, color: str, offset: float = 0.0,
                numbers: bool = True, label_prefix: str = "", shared: Iterable[tuple[str, str]] | None = None) -> None:
    """Draw one lasso over the TS: loop edges solid (width ∝ times used) with their step numbers, prefix dashed.

    ``offset`` bends this run's curves away from the base edge (to tell two runs apart);
    with ``shared`` only those edges (the ones another run also uses) are bent.
    """
    shared_set = None if shared is None else set(shared)
    base_offset = offset
    fs = _fontsize(geom, 10) * 0.78
    pre, loop = _edge_steps(lasso)
    for kind, steps_of in (("prefix", pre), ("loop", loop)):
        for (s, t), steps in steps_of.items():
            offset = base_offset if shared_set is None or (s, t) in shared_set else 0.0
            lw = 2.2 + min(2.4, 0.8 * (len(steps) - 1)) if kind == "loop" else 1.8
            ls = "-" if kind == "loop" else (0, (4, 2))
            if s == t:
                pa, pb, rad, lab = self_loop_points(geom.pos[s], geom.r * (1.0 + offset), geom.loop_dir(s))
                arrow_patch(ax, pa, pb, rad=rad, color=color, lw=lw, ls=ls, zorder=2)
                txt_at = (lab[0] + geom.loop_dir(s)[0] * geom.r * 0.5, lab[1] + geom.loop_dir(s)[1] * geom.r * 0.5)
            else:
                base = geom.rad(s, t)
                rad = base + offset if (geom.is_map or offset) else base
                if geom.is_map and geom.symmetric(s, t):
                    rad = 0.22 + offset  # the two directions of a road bend apart
                arrow_patch(ax, geom.pos[s], geom.pos[t], patch_a=geom.patches[s], patch_b=geom.patches[t], rad=rad,
                       color=color, lw=lw, ls=ls, zorder=2, alpha=0.9)
                mid = curve_point(geom.pos[s], geom.pos[t], rad)
                nrm = outward(geom.pos[s], geom.pos[t], rad if rad else 1.0)
                # alone on the TS the numbers sit beside the curve; with a second run they sit on it
                dist = 0.0 if offset else geom.r * (0.55 if geom.is_map else 0.75)
                txt_at = (mid[0] + nrm[0] * dist, mid[1] + nrm[1] * dist)
            if numbers:
                tag = label_prefix + ("p" if kind == "prefix" else "")
                shown = steps if len(steps) <= 4 else [steps[0], steps[1], "…", steps[-1]]
                txt = ",".join(f"{tag}{k}" if k != "…" else "…" for k in shown)
                if len(steps) > 4:
                    txt += f" (×{len(steps)})"
                ax.text(txt_at[0], txt_at[1], txt, ha="center", va="center", fontsize=fs, color="white",
                        fontweight="bold", zorder=7,
                        bbox={"boxstyle": "round,pad=0.2", "fc": color, "ec": "none", "alpha": 0.95})
    # the loop's first state, where step 1 starts
    x, y = geom.pos[lasso.loop[0]]
    ring = (Rectangle((x - geom.r * 1.18, y - geom.r * 1.18), 2.36 * geom.r, 2.36 * geom.r, fill=False, ec=color,
                      lw=1.6, ls=":", zorder=4) if geom.is_map else
            Circle((x, y), geom.r * 1.18, fill=False, ec=color, lw=1.6, ls=":", zorder=4))
    ax.add_patch(ring)


def _run_legend(runs: Sequence[str], has_prefix: Mapping[str, bool]) -> list[Any]:
    out: list[Any] = []
    for r in runs:
        st = RUN_STYLES[r]
        out.append(Line2D([], [], color=st["color"], lw=2.5, label=f"{st['name']} loop; numbers = step order"))
        if has_prefix.get(r):
            out.append(Line2D([], [], color=st["color"], lw=1.8, ls=(0, (4, 2)), label=f"{st['name']} prefix"))
        out.append(Line2D([], [], color=st["color"], lw=1.6, ls=":", marker="o", mfc="none", ms=9, linestyle="none",
                          label=f"{st['name']} loop start"))
    return out


def _run_title(inst: Instance, plan: Plan, run: str, width: int = 52) -> str:
    """Run and costs for a panel title; long runs are wrapped so that two panels never overlap."""
    if run == "rho":
        head, costs = f"ρ = {plan.rho}", f"J_ρ({inst.optimize}) = {_fmt(plan.J_rho)},  P = {plan.period}"
    else:
        assert plan.xi is not None
        head = f"ξ = {plan.xi}"
        costs = (f"J_ξ({inst.optimize}) = {_fmt(plan.J_xi_pi)} = {plan.k} · J_ξ({plan.gamma}) = "
                 f"{_fmt(plan.J_xi_gamma)},  P = {plan.xi_period if plan.xi_period is not None else plan.period}")
    return "\n".join(textwrap.wrap(head, width, subsequent_indent="    ") + [costs])


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return "∞" if math.isinf(x) else (str(int(x)) if x.is_integer() else f"{x:g}")
    return str(x)


def draw_plan(inst: Instance, plan: Plan, *, pos: Mapping[Any, Any] | nx.Graph | None = None,
              separate: bool = True, numbers: bool = True, title: str | None = None,
              ax: Axes | None = None) -> Figure:
    """A plan over the TS: ``ρ`` and (if the plan has one) ``ξ``.

    ``separate=True`` gives one panel per run (clearest); ``separate=False`` draws
    both on one TS, ``ρ`` bending one way and ``ξ`` the other.
    """
    runs = ["rho"] + (["xi"] if plan.xi is not None else [])
    lassos = {"rho": plan.rho, "xi": plan.xi}
    positions, is_map = ts_layout(inst, pos)
    panels = len(runs) if separate and ax is None else 1
    geom0 = _TSGeometry(inst, positions, is_map)
    fig, axes = _new_axes(ax, geom0, panels)
    has_prefix = {r: bool(lassos[r].prefix) for r in runs}  # type: ignore[union-attr]
    if panels > 1:
        for a, r in zip(axes, runs):
            geom = _TSGeometry(inst, positions, is_map)
            _draw_base(a, geom, show_weights=True, show_names=True, faded=True)
            overlay_run(a, geom, lassos[r], color=RUN_STYLES[r]["color"], numbers=numbers)  # type: ignore[arg-type]
            _finish(a, geom, _run_title(inst, plan, r))
    else:
        a = axes[0]
        geom = _TSGeometry(inst, positions, is_map, pair_rad=0.3)
        used: dict[str, set[tuple[str, str]]] = {}
        for r in runs:
            pre, lp = _edge_steps(lassos[r])  # type: ignore[arg-type]
            used[r] = set(pre) | set(lp)
        both = used["rho"] & used["xi"] if len(runs) == 2 else set()
        _draw_base(a, geom, show_weights=True, show_names=True, faded=True, skip_lines=both)
        offsets = {"rho": 0.14, "xi": -0.14}
        for r in runs:
            overlay_run(a, geom, lassos[r], color=RUN_STYLES[r]["color"], offset=offsets[r],  # type: ignore[arg-type]
                        numbers=numbers, shared=both)
        _finish(a, geom, "\n".join(_run_title(inst, plan, r) for r in runs))
    handles = _node_legend(inst) + _run_legend(runs, has_prefix)
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    obs = plan.observation
    seen = "{" + ", ".join(sorted(obs)) + "}" if isinstance(obs, frozenset) else str(obs)
    head = title if title is not None else (
        f"{inst.name}: the intruder sees {seen} and period {plan.period} for both runs" if plan.xi is not None
        else f"{inst.name}: run without decoy")
    fig.suptitle(head, fontsize=11)
    rows = math.ceil(len(handles) / min(4, len(handles)))
    fig.tight_layout(rect=(0, 0.035 * rows + 0.02, 1, 0.95))
    return fig


# ---------------------------------------------------------------- saving
def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Save (creating the folder) and return the path; PNG/SVG/PDF by suffix."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi, bbox_inches="tight", facecolor="white")
    return p
