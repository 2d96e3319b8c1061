"""DOT export of the TS, the Büchi automaton, the product and the synthesizer; SVG/PNG where Graphviz exists.

DOT *text* is always available (it needs nothing but this package); rendering
needs the Graphviz ``dot`` program, which is looked up on ``PATH`` at call
time, never at import time, and whose absence is a clear
:class:`GraphvizNotFoundError` rather than a crash.  Without Graphviz use the
matplotlib drawings of :mod:`milp_opacity.viz.draw` instead.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from milp_opacity.solvers.result import Plan
from milp_opacity.ts.instance import Instance
from milp_opacity.viz.draw import NODE_COLORS, RUN_STYLES, node_kind

TEXT_SUFFIXES = (".dot", ".gv")
RENDER_FORMATS = ("svg", "png", "pdf")


class GraphvizNotFoundError(RuntimeError):
    """Rendering was asked for but the Graphviz ``dot`` program is not installed."""


def dot_program() -> str | None:
    """Path of Graphviz ``dot`` (``$GRAPHVIZ_DOT`` wins over ``PATH``), or ``None``."""
    env = os.environ.get("GRAPHVIZ_DOT")
    if env and Path(env).is_file() and os.access(env, os.X_OK):
        return env
    return shutil.which("dot")


def has_graphviz() -> bool:
    """Is rendering DOT to SVG/PNG possible here?"""
    return dot_program() is not None


def _q(text: Any) -> str:
    """A DOT double-quoted string (quotes and backslashes escaped, newlines as ``\\n``)."""
    s = str(text).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{s}"'


def ts_to_dot(inst: Instance, plan: Plan | None = None) -> str:
    """The TS as DOT: labels under names, hidden labels in italics-like brackets, weights on edges.

    With a ``plan`` the edges of ``ρ`` (and ``ξ``) are coloured, loops solid and prefixes dashed.
    """
    use: dict[tuple[str, str], list[tuple[str, str]]] = {}
    if plan is not None:
        for run, lasso in (("rho", plan.rho), ("xi", plan.xi)):
            if lasso is None:
                continue
            path = list(lasso.prefix) + [lasso.loop[0]]
            for a, b in zip(path, path[1:]):
                use.setdefault((a, b), []).append((run, "dashed"))
            n = len(lasso.loop)
            for i in range(n):
                use.setdefault((lasso.loop[i], lasso.loop[(i + 1) % n]), []).append((run, "solid"))
    lines = [f"digraph {_q(inst.name)} {{", "  rankdir=LR;", '  node [shape=circle, style=filled, fontname="Helvetica"];',
             '  edge [fontname="Helvetica"];']
    lines.append('  __start [shape=point, label=""];')
    for q, aps in inst.states.items():
        shown = [a if a in inst.observable else f"({a})" for a in sorted(aps)]  # type: ignore[operator]
        label = q + ("\n" + ",".join(shown) if shown else "")
        lines.append(f"  {_q(q)} [label={_q(label)}, fillcolor={_q(NODE_COLORS[node_kind(inst, q)])}];")
    lines.append(f"  __start -> {_q(inst.initial)};")
    for (s, t), w in inst.edges.items():  # type: ignore[union-attr]
        runs = use.get((s, t))
        if not runs:
            lines.append(f"  {_q(s)} -> {_q(t)} [label={_q(w)}, color=\"#9e9e9e\"];")
            continue
        seen = []
        for run, style in runs:  # one parallel edge per run using it (prefix and loop merged into the loop style)
            if any(r == run for r, _ in seen):
                continue
            st = "solid" if any(r == run and s2 == "solid" for r, s2 in runs) else style
            seen.append((run, st))
            lines.append(f"  {_q(s)} -> {_q(t)} [label={_q(w)}, color={_q(RUN_STYLES[run]['color'])}, "
                         f"penwidth=2, style={st}];")
    lines.append("}")
    return "\n".join(lines)


def to_dot(obj: Any, plan: Plan | None = None) -> str:
    """DOT text of an :class:`Instance` (optionally with a plan), a Büchi automaton, a product or a synthesizer.

    Anything with a ``to_dot()`` method works (Büchi's is Spot's own renderer).
    """
    if isinstance(obj, Instance):
        return ts_to_dot(obj, plan)
    if plan is not None:
        raise TypeError("a plan can only be overlaid on an Instance (the transition system)")
    fn = getattr(obj, "to_dot", None)
    if fn is None:
        raise TypeError(f"cannot export {type(obj).__name__} to DOT: give an Instance, Buchi, Product or Synthesizer")
    return str(fn())


_HEAD = re.compile(r'^\s*(strict\s+)?(di)?graph\s*("([^"\\]|\\.)*"|[A-Za-z_0-9.]+)?\s*\{', re.S)


def check_dot(text: str) -> None:
    """Cheap syntax sanity check (header, balanced braces and brackets outside strings); ``ValueError`` if not DOT.

    Not a parser: it catches the mistakes a generator makes (unterminated
    strings, unbalanced braces) when there is no Graphviz to complain.
    """
    if not _HEAD.match(text):
        raise ValueError("not DOT: the text must start with 'digraph NAME {' or 'graph NAME {'")
    depth = {"{": 0, "[": 0, "<": 0}
    close = {"}": "{", "]": "[", ">": "<"}
    in_str = False
    i = 0
    while i < len(text):
        c = text[i]
        if in_str:
            if c == "\\":
                i += 2
                continue
            if c == '"':
                in_str = False
        elif c == '"':
            in_str = True
        elif c in depth:
            depth[c] += 1
        elif c in close:
            if c == ">" and depth["<"] == 0:  # '->' edge operator
                i += 1
                continue
            depth[close[c]] -= 1
            if depth[close[c]] < 0:
                raise ValueError(f"not DOT: unbalanced {c!r} at offset {i}")
        i += 1
    if in_str:
        raise ValueError("not DOT: unterminated string")
    bad = [k for k, v in depth.items() if v]
    if bad:
        raise ValueError(f"not DOT: unbalanced {bad[0]!r}")
    if not text.rstrip().endswith("}"):
        raise ValueError("not DOT: the graph body must end with '}'")


def render(dot_text: str, fmt: str = "svg", *, timeout: float = 60.0) -> bytes:
    """Run Graphviz ``dot -T{fmt}`` on the text; :class:`GraphvizNotFoundError` if it is not installed."""
    if fmt not in RENDER_FORMATS:
        raise ValueError(f"format {fmt!r} is not supported; choose one of {', '.join(RENDER_FORMATS)}")
    prog = dot_program()
    if prog is None:
        raise GraphvizNotFoundError(
            f"rendering DOT to {fmt.upper()} needs the Graphviz 'dot' program, which is not on PATH "
            "(install it: apt install graphviz / brew install graphviz / conda install graphviz, or set "
            "GRAPHVIZ_DOT). The DOT text itself is always available (to_dot / export to .dot), and "
            "milp_opacity.viz.draw_* draw the same graphs with matplotlib alone."
        )
    proc = subprocess.run([prog, f"-T{fmt}"], input=dot_text.encode(), capture_output=True, timeout=timeout,
                          check=False)
    if proc.returncode != 0:
        raise ValueError(f"Graphviz could not render the DOT text: {proc.stderr.decode(errors='replace').strip()}")
    return proc.stdout


def svg(obj: Any, plan: Plan | None = None) -> str | None:
    """SVG text of ``obj`` where Graphviz exists, else ``None`` (for notebooks: fall back to matplotlib)."""
    if not has_graphviz():
        return None
    return render(to_dot(obj, plan), "svg").decode()


def export(obj: Any, path: str | Path, *, plan: Plan | None = None) -> Path:
    """Write ``obj`` to ``path``: ``.dot``/``.gv`` as text (always), ``.svg``/``.png``/``.pdf`` via Graphviz.

    ``obj`` is anything :func:`to_dot` takes, or DOT text.  Nothing is written if
    rendering fails (a clear error instead).
    """
    p = Path(path)
    text = obj if isinstance(obj, str) else to_dot(obj, plan)
    check_dot(text)
    suffix = p.suffix.lower()
    if suffix in TEXT_SUFFIXES:
        data = (text if text.endswith("\n") else text + "\n").encode()
    elif suffix.lstrip(".") in RENDER_FORMATS:
        data = render(text, suffix.lstrip("."))
    else:
        raise ValueError(f"unknown file type {p.suffix!r}: use .dot/.gv (text) or .svg/.png/.pdf (Graphviz)")
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(p)
    return p
