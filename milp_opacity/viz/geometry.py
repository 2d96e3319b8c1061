"""Plane geometry shared by the drawings: curved arrows, self-loops, and a stress layout for small graphs.

Everything is in data coordinates with an equal aspect ratio, so curved edges (``arc3``) and their label
positions agree whatever the figure size.
"""

from __future__ import annotations

import math
from typing import Any

import networkx as nx
from matplotlib.axes import Axes
from matplotlib.patches import FancyArrowPatch

BASE_EDGE = "#9e9e9e"  # the colour of an edge no run uses

def curve_point(pa: tuple[float, float], pb: tuple[float, float], rad: float, t: float = 0.5) -> tuple[float, float]:
    """Point at parameter ``t`` of matplotlib's ``arc3,rad=rad`` quadratic curve from ``pa`` to ``pb``."""
    (x1, y1), (x2, y2) = pa, pb
    dx, dy = x2 - x1, y2 - y1
    cx, cy = (x1 + x2) / 2 + rad * dy, (y1 + y2) / 2 - rad * dx
    s = 1 - t
    return (s * s * x1 + 2 * s * t * cx + t * t * x2, s * s * y1 + 2 * s * t * cy + t * t * y2)


def outward(pa: tuple[float, float], pb: tuple[float, float], rad: float) -> tuple[float, float]:
    """Unit normal on the bulging side of an ``arc3`` curve (the right-hand side for ``rad = 0``)."""
    dx, dy = pb[0] - pa[0], pb[1] - pa[1]
    n = math.hypot(dx, dy) or 1.0
    sgn = 1.0 if rad >= 0 else -1.0
    return (sgn * dy / n, -sgn * dx / n)


def arrow_patch(ax: Axes, pa: tuple[float, float], pb: tuple[float, float], *, patch_a: Any = None,
           patch_b: Any = None, rad: float = 0.0, color: str = BASE_EDGE, lw: float = 1.2, ls: str = "-",
           zorder: float = 1, arrow: bool = True, alpha: float = 1.0) -> FancyArrowPatch:
    a = FancyArrowPatch(pa, pb, patchA=patch_a, patchB=patch_b, connectionstyle=f"arc3,rad={rad}",
                        arrowstyle="-|>" if arrow else "-", mutation_scale=12 + 2 * lw, color=color, lw=lw,
                        linestyle=ls, zorder=zorder, alpha=alpha, shrinkA=1, shrinkB=1)
    ax.add_patch(a)
    return a


def self_loop_points(c: tuple[float, float], r: float, d: tuple[float, float]) -> tuple[
        tuple[float, float], tuple[float, float], float, tuple[float, float]]:
    """Endpoints, ``rad`` and label point of a self-loop on a node of radius ``r`` bulging towards ``d``."""
    ang = math.atan2(d[1], d[0])
    spread = math.radians(28)
    pa = (c[0] + r * math.cos(ang + spread), c[1] + r * math.sin(ang + spread))
    pb = (c[0] + r * math.cos(ang - spread), c[1] + r * math.sin(ang - spread))
    k = 3.0  # the curve's midpoint lies r·(cos(spread) + k·sin(spread)) from the centre
    reach = r * (math.cos(spread) + k * math.sin(spread) + 0.35)
    return pa, pb, -k, (c[0] + reach * d[0], c[1] + reach * d[1])


def away_from_centre(p: tuple[float, float], centre: tuple[float, float]) -> tuple[float, float]:
    dx, dy = p[0] - centre[0], p[1] - centre[1]
    n = math.hypot(dx, dy)
    return (0.0, 1.0) if n < 1e-9 else (dx / n, dy / n)


def stress_layout(g: nx.Graph, *, iterations: int = 300, seed: int = 0) -> dict[Any, tuple[float, float]]:
    """Stress majorization (SMACOF, weights ``d⁻²``) on shortest-path distances: Graphviz ``neato`` in numpy.

    Deterministic and scipy-free; good for the small automata and products a
    reader can look at.  Unit edge length; unconnected pairs are kept apart.
    """
    import numpy as np

    nodes = list(g.nodes)
    n = len(nodes)
    if n == 0:
        return {}
    if n == 1:
        return {nodes[0]: (0.0, 0.0)}
    und = nx.Graph(g.to_undirected()) if g.is_directed() else nx.Graph(g)
    und.remove_edges_from(nx.selfloop_edges(und))
    idx = {v: i for i, v in enumerate(nodes)}
    d = np.full((n, n), np.inf)
    for src, dist in nx.all_pairs_shortest_path_length(und):
        for dst, k in dist.items():
            d[idx[src], idx[dst]] = k
    finite = d[np.isfinite(d)]
    far = (finite.max() if finite.size else 1.0) + 1.0
    d[~np.isfinite(d)] = far
    np.fill_diagonal(d, 0.0)
    w = np.zeros_like(d)
    off = ~np.eye(n, dtype=bool)
    w[off] = d[off] ** -2.0
    v_mat = -w.copy()
    np.fill_diagonal(v_mat, w.sum(axis=1))
    v_pinv = np.linalg.pinv(v_mat)
    ang = 2 * np.pi * np.arange(n) / n  # start on a circle in node order: deterministic
    rng = np.random.default_rng(seed)
    x = np.c_[np.cos(ang), np.sin(ang)] * (n / (2 * np.pi)) + rng.normal(0, 1e-3, (n, 2))
    for _ in range(iterations):
        diff = x[:, None, :] - x[None, :, :]
        dist = np.sqrt((diff ** 2).sum(-1))
        np.fill_diagonal(dist, 1.0)
        dist = np.maximum(dist, 1e-9)
        b_mat = -w * d / dist
        np.fill_diagonal(b_mat, 0.0)
        np.fill_diagonal(b_mat, -b_mat.sum(axis=1))
        x_new = v_pinv @ (b_mat @ x)
        if np.abs(x_new - x).max() < 1e-6:
            x = x_new
            break
        x = x_new
    # make the first principal axis horizontal (wide figures read better)
    x = x - x.mean(axis=0)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    x = x @ vt.T
    return {v: (float(x[i, 0]), float(x[i, 1])) for v, i in idx.items()}
