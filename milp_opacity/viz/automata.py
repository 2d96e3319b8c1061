"""Layered matplotlib drawings of the automata and graphs behind a plan: the Büchi automaton, the product, the
bipartite synthesizer and the sequence model's word products (:func:`draw_digraph` draws any of them)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import networkx as nx
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Ellipse, FancyBboxPatch

from milp_opacity.viz.draw import NODE_COLORS, node_kind
from milp_opacity.viz.geometry import arrow_patch, away_from_centre, curve_point, self_loop_points, stress_layout


def _node_sizes(g: nx.DiGraph, node_text: Mapping[Any, str], shape: Mapping[Any, str],
                max_lines: int) -> tuple[dict[Any, str], dict[Any, tuple[float, float]]]:
    """Text (cut at ``max_lines``) and width/height in inches of each node at 8 pt."""
    texts: dict[Any, str] = {}
    size: dict[Any, tuple[float, float]] = {}
    for v in g.nodes:
        lines = str(node_text.get(v, v)).split("\n")
        if len(lines) > max_lines:
            lines = lines[: max_lines - 1] + [f"… +{len(lines) - max_lines + 1} more"]
        texts[v] = "\n".join(lines)
        wchars = max(len(t) for t in lines)
        w, h = 0.075 * wchars + 0.25, 0.15 * len(lines) + 0.2
        if shape.get(v, "circle") == "circle":
            w = h = max(w, h, 0.45)
        elif shape.get(v) == "ellipse":
            w, h = w * 1.3, h * 1.3
        size[v] = (w, h)
    return texts, size


def _spread(pos: dict[Any, tuple[float, float]], size: Mapping[Any, tuple[float, float]],
            g: nx.DiGraph, edge_text: Mapping[tuple[Any, Any], str]) -> dict[Any, tuple[float, float]]:
    """Scale a unit-edge layout to inches so that no two nodes overlap and every edge has room for its label."""
    nodes = list(pos)
    label_w: dict[frozenset[Any], float] = defaultdict(float)
    for (u, v), t in edge_text.items():
        if u != v:
            label_w[frozenset((u, v))] = max(label_w[frozenset((u, v))], 0.065 * len(t) + 0.3)
    scale = 1.0
    for i, u in enumerate(nodes):
        for v in nodes[i + 1:]:
            dx, dy = pos[u][0] - pos[v][0], pos[u][1] - pos[v][1]
            dist = math.hypot(dx, dy) or 1e-6
            # the boxes' half-extents along the line joining the centres, plus a gap
            cu = abs(dx) / dist * size[u][0] / 2 + abs(dy) / dist * size[u][1] / 2
            cv = abs(dx) / dist * size[v][0] / 2 + abs(dy) / dist * size[v][1] / 2
            adjacent = g.has_edge(u, v) or g.has_edge(v, u)
            need = cu + cv + (max(0.75, label_w.get(frozenset((u, v)), 0.0)) if adjacent else 0.3)
            scale = max(scale, need / dist)
    return {v: (x * scale, y * scale) for v, (x, y) in pos.items()}


def draw_digraph(g: nx.DiGraph, *, node_text: Mapping[Any, str], edge_text: Mapping[tuple[Any, Any], str] | None = None,
                 roots: Sequence[Any] = (), shape: Mapping[Any, str] | None = None,
                 double: Iterable[Any] = (), fill: Mapping[Any, str] | None = None,
                 edge_style: Mapping[tuple[Any, Any], str] | None = None, title: str | None = None,
                 ax: Axes | None = None, max_lines: int = 7) -> Figure:
    """A small labelled digraph drawn with a stress layout (like Graphviz ``neato``), in inches at 8 pt.

    The fallback when Graphviz is absent; shapes are ``circle``, ``box`` or ``ellipse``,
    ``double`` nodes (accepting states) get a second outline, ``roots`` an entry arrow.
    Long node texts are cut at ``max_lines`` lines.
    """
    shape = shape or {}
    fill = fill or {}
    edge_text = edge_text or {}
    edge_style = edge_style or {}
    double = set(double)
    texts, size = _node_sizes(g, node_text, shape, max_lines)
    pos = _spread(stress_layout(g), size, g, edge_text)
    xs = [p[0] for p in pos.values()] or [0.0]
    ys = [p[1] for p in pos.values()] or [0.0]
    centre = (sum(xs) / len(xs), sum(ys) / len(ys))
    mx = max((sz[0] for sz in size.values()), default=1.0)
    my = max((sz[1] for sz in size.values()), default=1.0)
    x0, x1 = min(xs) - mx / 2 - 0.7, max(xs) + mx / 2 + 0.7
    y0, y1 = min(ys) - my / 2 - 0.6, max(ys) + my / 2 + 0.6
    if ax is None:
        k = min(1.0, 15.0 / (x1 - x0), 13.0 / (y1 - y0))  # shrink huge graphs to a sane figure
        fig, ax = plt.subplots(figsize=((x1 - x0) * k, (y1 - y0) * k + 0.4))
    else:
        fig = ax.figure  # type: ignore[assignment]
    patches = _draw_nodes(ax, g, pos, size, texts, shape, fill, double)
    _draw_roots(ax, g, pos, size, patches, roots, centre)
    _draw_edges(ax, g, pos, size, patches, shape, edge_text, edge_style, centre)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def _draw_nodes(ax: Axes, g: nx.DiGraph, pos: dict[Any, Any], size: dict[Any, Any], texts: dict[Any, str],
                shape: Mapping[Any, str], fill: Mapping[Any, str], double: set[Any]) -> dict[Any, Any]:
    """Each node's outline (a second one for ``double`` nodes) and text; the patches, for arrows to end at."""
    patches: dict[Any, Any] = {}
    for v in g.nodes:
        (x, y), (w, h) = pos[v], size[v]
        sh = shape.get(v, "circle")
        fc = fill.get(v, "white")
        if sh == "box":
            p = FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0,rounding_size=0.06", fc=fc,
                               ec="#424242", lw=1.2, zorder=3)
        elif sh == "ellipse":
            p = Ellipse((x, y), w, h, fc=fc, ec="#424242", lw=1.2, zorder=3)
        else:
            p = Circle((x, y), w / 2, fc=fc, ec="#424242", lw=1.2, zorder=3)
        ax.add_patch(p)
        patches[v] = p
        if v in double:
            inner = (Circle((x, y), w / 2 - 0.05, fill=False, ec="#424242", lw=1.0, zorder=4) if sh == "circle"
                     else Ellipse((x, y), w - 0.1, h - 0.1, fill=False, ec="#424242", lw=1.0, zorder=4))
            ax.add_patch(inner)
        ax.text(x, y, texts[v], ha="center", va="center", fontsize=8, zorder=5, linespacing=1.1)
    return patches


def _draw_roots(ax: Axes, g: nx.DiGraph, pos: dict[Any, Any], size: dict[Any, Any], patches: dict[Any, Any],
                roots: Sequence[Any], centre: tuple[float, float]) -> None:
    """An entry arrow into each root, from outside the drawing (from the side if it has a self-loop)."""
    for r in roots:
        if r in pos:
            (x, y), (w, h) = pos[r], size[r]
            d = away_from_centre((x, y), centre) if len(pos) > 1 else (-1.0, 0.0)
            if g.has_edge(r, r):  # the self-loop takes the outward direction: come in from the side
                d = (d[0] * math.cos(1.3) - d[1] * math.sin(1.3), d[0] * math.sin(1.3) + d[1] * math.cos(1.3))
            reach = max(w, h) / 2 + 0.45
            arrow_patch(ax, (x + d[0] * reach, y + d[1] * reach), (x, y), patch_b=patches[r], color="#212121", lw=1.3,
                   zorder=2)


def _draw_edges(ax: Axes, g: nx.DiGraph, pos: dict[Any, Any], size: dict[Any, Any], patches: dict[Any, Any],
                shape: Mapping[Any, str], edge_text: Mapping[tuple[Any, Any], str],
                edge_style: Mapping[tuple[Any, Any], str], centre: tuple[float, float]) -> None:
    """Edges as arrows (curved where both directions exist, loops pointing outwards), with their texts."""
    for u, v in g.edges:
        style = edge_style.get((u, v), "-")
        text = edge_text.get((u, v), "")
        if u == v:
            (x, y), (w, h) = pos[u], size[u]
            r = w / 2 if shape.get(u, "circle") == "circle" else min(w, h) / 2
            d = away_from_centre((x, y), centre)
            pa, pb, rad, at = self_loop_points((x, y), r, d)
            arrow_patch(ax, pa, pb, rad=rad, color="#616161", lw=1.0, ls=style, zorder=1)
            at = (at[0] + 0.12 * d[0], at[1] + 0.12 * d[1])
        else:
            rad = 0.28 if g.has_edge(v, u) else 0.0
            arrow_patch(ax, pos[u], pos[v], patch_a=patches[u], patch_b=patches[v], rad=rad, color="#616161", lw=1.0,
                   ls=style, zorder=1)
            at = curve_point(pos[u], pos[v], rad)
        if text:
            ax.text(at[0], at[1], text, ha="center", va="center", fontsize=7, zorder=6, color="#212121",
                    bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.9})


def draw_buchi(aut: Any, *, title: str | None = None, ax: Axes | None = None) -> Figure:
    """The state-based Büchi automaton (a :class:`~milp_opacity.buchi.translate.Buchi`), edge guards from Spot."""
    import spot

    g = nx.DiGraph()
    text: dict[tuple[int, int], list[str]] = defaultdict(list)
    bdict = aut.aut.get_dict()
    for s in range(aut.num_states):
        g.add_node(s)
    for s in range(aut.num_states):
        for d, cond in aut.edges[s]:
            g.add_edge(s, d)
            text[(s, d)].append(str(spot.bdd_format_formula(bdict, cond)))
    return draw_digraph(g, node_text={s: str(s) for s in g.nodes},
                        edge_text={e: " | ".join(v) for e, v in text.items()}, roots=[aut.initial],
                        double=aut.accepting, title=title if title is not None else f"Büchi automaton of {aut.formula}",
                        ax=ax)


def draw_product(prod: Any, *, title: str | None = None, ax: Axes | None = None) -> Figure:
    """The product ``T × B``: nodes ``(q, b)`` with their labels, accepting ones double, weights on edges."""
    g = nx.DiGraph()
    g.add_nodes_from(range(prod.num_states))
    g.add_edges_from(prod.edges())
    inst = prod.instance
    node_text = {}
    fill = {}
    for v, (q, b) in enumerate(prod.nodes):
        lab = ",".join(sorted(prod.label(v)))
        node_text[v] = f"({q},{b})" + (f"\n{lab}" if lab else "")
        fill[v] = NODE_COLORS[node_kind(inst, q)]
    return draw_digraph(g, node_text=node_text, edge_text={(u, v): str(prod.weight(u, v)) for u, v in g.edges},
                        roots=list(prod.initial), double=prod.accepting, fill=fill,
                        title=title if title is not None else f"product T × B({prod.automaton.formula})", ax=ax)


def draw_word_product(wp: Any, *, title: str | None = None, ax: Axes | None = None) -> Figure:
    """A word product ``(T × B) × tracker`` (``synthesizer/word.py``, what the sequence MILP's decoy oracle
    searches): nodes ``(q, b | tracker state)``, the periodic part (where a decoy's loop lives) shaded."""
    g = nx.DiGraph()
    g.add_nodes_from(range(wp.num_states))
    g.add_edges_from(wp.edges())
    node_text, fill = {}, {}
    for v in range(wp.num_states):
        node_text[v] = wp.dot_node(v)[0].replace("\\n", "\n").rstrip()
        fill[v] = "#e8f5e9" if wp.tracker.periodic(wp.pairs[v][1]) else "#ffffff"
    return draw_digraph(g, node_text=node_text, edge_text={(u, v): str(wp.weight(u, v)) for u, v in g.edges},
                        roots=list(wp.initial), double=wp.accepting, fill=fill,
                        title=title if title is not None else "word product (decoy × word tracker)", ax=ax)


def draw_synthesizer(syn: Any, *, title: str | None = None, ax: Axes | None = None) -> Figure:
    """The bipartite synthesizer: Y-states (boxes, with their letter) and Z-states (ellipses), members ``(q,b)``."""
    g = nx.DiGraph()
    node_text: dict[Any, str] = {}
    shape: dict[Any, str] = {}
    fill: dict[Any, str] = {}
    for i, ys in enumerate(syn.y_states):
        n = ("Y", i)
        g.add_node(n)
        node_text[n] = f"Y{i} {{{','.join(sorted(syn.y_letters[i]))}}}\n" + "\n".join(
            syn.state_name(v) for v in sorted(ys))
        shape[n], fill[n] = "box", "#e3f2fd"
    for j, zs in enumerate(syn.z_states):
        n = ("Z", j)
        g.add_node(n)
        node_text[n] = f"Z{j}\n" + "\n".join(syn.state_name(v) for v in sorted(zs))
        shape[n], fill[n] = "ellipse", "#f3e5f5"
    edge_text: dict[tuple[Any, Any], str] = {}
    edge_style: dict[tuple[Any, Any], str] = {}
    for i, j in enumerate(syn.yz):
        g.add_edge(("Y", i), ("Z", j))
        edge_text[(("Y", i), ("Z", j))] = "UR"
        edge_style[(("Y", i), ("Z", j))] = "--"
    for j, d in enumerate(syn.zy):
        for o, i in d.items():
            g.add_edge(("Z", j), ("Y", i))
            edge_text[(("Z", j), ("Y", i))] = ",".join(sorted(o))
    return draw_digraph(g, node_text=node_text, edge_text=edge_text, roots=[("Y", i) for i in syn.initial],
                        shape=shape, fill=fill, edge_style=edge_style,
                        title=title if title is not None else f"bipartite synthesizer, γ = {syn.gamma}", ax=ax)
