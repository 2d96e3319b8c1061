"""House rules a newcomer can rely on, checked on the source with ``ast`` (no import of the package).

In ``milp_opacity/`` and ``benchmarks/``: no import circle (a strongly connected component of the module
import graph, counting ``from X import Y`` and ``import X`` at any level, function-local ones too), no
leading-underscore name imported from another module, no module over ``MAX_MODULE_LINES`` lines and no
function over ``MAX_FUNCTION_LINES`` lines.

The ``KNOWN_*`` allowlists are what remains in files other work was changing when these rules came in;
each entry names the exact circle, import, module or function.  A second test asserts that every entry
still exists, so the lists can only shrink: fixing one means deleting its entry here.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("milp_opacity", "benchmarks")
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80

# What is still allowed, each entry a debt to pay (the lists may only shrink).
KNOWN_CIRCLES: set[frozenset[str]] = set()
# (importing module, imported-from module, name)
KNOWN_PRIVATE_IMPORTS: set[tuple[str, str, str]] = set()
KNOWN_LONG_MODULES: set[str] = set()
# (module file, function name)
KNOWN_LONG_FUNCTIONS: set[tuple[str, str]] = set()


@cache
def _modules() -> dict[str, tuple[str, ast.Module, int]]:
    """module name -> (file relative to the root, its syntax tree, its number of lines)."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT)
            name = ".".join(rel.with_suffix("").parts).removesuffix(".__init__")
            text = path.read_text(encoding="utf-8")
            out[name] = (rel.as_posix(), ast.parse(text), len(text.splitlines()))
    return out


@cache
def _imports() -> tuple[nx.DiGraph, frozenset[tuple[str, str, str]]]:
    """The module import graph and the private names imported across modules."""
    mods = _modules()
    graph, private = nx.DiGraph(), set()
    for name, (_, tree, _) in mods.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module.split(".")[0] not in PACKAGES:
                    continue
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    target = sub if sub in mods else node.module
                    if target in mods and target != name:
                        graph.add_edge(name, target)
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        private.add((name, node.module, alias.name))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in mods and alias.name != name:
                        graph.add_edge(name, alias.name)
    return graph, frozenset(private)


def _circles() -> set[frozenset[str]]:
    return {frozenset(c) for c in nx.strongly_connected_components(_imports()[0]) if len(c) > 1}


def _long_modules() -> set[str]:
    return {rel for rel, _, lines in _modules().values() if lines > MAX_MODULE_LINES}


def _long_functions() -> set[tuple[str, str]]:
    return {(rel, node.name) for rel, tree, _ in _modules().values() for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno is not None and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES}


def test_the_walk_sees_the_packages() -> None:
    mods = _modules()
    assert {"milp_opacity", "milp_opacity.ts.instance", "benchmarks.report"} <= set(mods)
    assert ("milp_opacity", "milp_opacity.errors") in _imports()[0].edges


def test_no_import_circle() -> None:
    new = _circles() - KNOWN_CIRCLES
    assert not new, "import circles (import from a lower module instead): " + "; ".join(
        " <-> ".join(sorted(c)) for c in new)


def test_no_private_name_imported_across_modules() -> None:
    new = _imports()[1] - KNOWN_PRIVATE_IMPORTS
    assert not new, "private names imported from another module (give them a public name): " + "; ".join(
        f"{m} imports {n} from {t}" for m, t, n in sorted(new))


def test_no_module_over_the_size_limit() -> None:
    new = _long_modules() - KNOWN_LONG_MODULES
    assert not new, f"modules over {MAX_MODULE_LINES} lines (split them by concept): {sorted(new)}"


def test_no_function_over_the_size_limit() -> None:
    new = _long_functions() - KNOWN_LONG_FUNCTIONS
    assert not new, f"functions over {MAX_FUNCTION_LINES} lines: {sorted(new)}"


def test_every_allowlist_entry_still_exists() -> None:
    """The lists only shrink: an entry fixed (or changed) must be deleted (or updated) here."""
    gone = ([sorted(c) for c in KNOWN_CIRCLES - _circles()] + sorted(KNOWN_PRIVATE_IMPORTS - _imports()[1])
            + sorted(KNOWN_LONG_MODULES - _long_modules()) + sorted(KNOWN_LONG_FUNCTIONS - _long_functions()))
    assert not gone, f"allowlist entries that no longer exist (delete them from tests/test_house.py): {gone}"


def _engine_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 3 and parts[:2] == ["milp_opacity", "engines"] else None


def test_the_engines_are_layered() -> None:
    """Engine packages depend on each other in one direction only (every import counted, type hints and
    function-level ones too): the sequence engine composes the station and lazy engines, the station engine
    asks the lazy engine's exact decoy MILP, and the lazy and enumeration engines import no other engine."""
    graph = nx.DiGraph()
    for a, b in _imports()[0].edges:
        ea, eb = _engine_of(a), _engine_of(b)
        if ea and eb and ea != eb:
            graph.add_edge(ea, eb)
    assert {"lazy", "stations", "sequence"} <= set(graph), sorted(graph.edges)
    assert nx.is_directed_acyclic_graph(graph), sorted(graph.edges)
    assert not [e for e in graph.edges if e[0] in ("lazy", "enumeration")], sorted(graph.edges)
