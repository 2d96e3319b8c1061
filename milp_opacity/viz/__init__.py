"""Pictures of instances, plans and automata (needs matplotlib: ``pip install milp_opacity[viz]``).

* :mod:`~milp_opacity.viz.draw`: the TS (as a map for grid worlds) and a plan
  overlaid on it;
* :mod:`~milp_opacity.viz.automata`: matplotlib drawings of the Büchi automaton,
  the product, the synthesizer and the sequence model's word products
  (:mod:`~milp_opacity.viz.geometry` holds the arrows and layout they share);
* :mod:`~milp_opacity.viz.timeline`: when each proposition is visited, the gaps
  behind ``J`` and the period, for ``ρ`` and ``ξ`` side by side;
* :mod:`~milp_opacity.viz.dot`: DOT text of all of them, SVG/PNG where Graphviz exists.
"""

try:
    import matplotlib  # noqa: F401  (the drawings need it; a missing one must say which extra brings it)
except ImportError as exc:
    raise ImportError(
        "milp_opacity.viz needs matplotlib, an optional dependency: install it with "
        "pip install 'milp_opacity[viz]' (or pip install matplotlib)", name="matplotlib") from exc

from milp_opacity.viz.automata import draw_buchi, draw_digraph, draw_product, draw_synthesizer, draw_word_product
from milp_opacity.viz.dot import (
    GraphvizNotFoundError,
    check_dot,
    export,
    has_graphviz,
    render,
    svg,
    to_dot,
    ts_to_dot,
)
from milp_opacity.viz.draw import draw_plan, draw_ts, save_figure
from milp_opacity.viz.layout import grid_positions, ts_layout
from milp_opacity.viz.timeline import RunTimeline, plot_timeline, run_timeline

__all__ = [
    "GraphvizNotFoundError", "check_dot", "export", "has_graphviz", "render", "svg", "to_dot", "ts_to_dot",
    "draw_buchi", "draw_digraph", "draw_plan", "draw_product", "draw_synthesizer", "draw_ts", "draw_word_product", "grid_positions",
    "save_figure", "ts_layout", "RunTimeline", "plot_timeline", "run_timeline",
]
