"""Every reader refuses what it cannot represent exactly: files that gave a wrong answer with exit 0.

Each case is built inside the test, then read through the API (``load_instance`` /
``Instance.from_networkx``: the package's own error, naming what is wrong) and through the CLI
(``solve FILE``: exit 2 and one line ``milp-opacity: error: ...``).  Where a file *can* be read
exactly (equal parallel edges, an alternating automaton Spot makes existential, a lying HOA header
once its claims are dropped), the answer must be the true one.  HOA, names, weights, the API and
the YAML loader are in ``tests/test_hostile_readers_more.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import networkx as nx
import pytest
import yaml

import milp_opacity as mo
from milp_opacity.cli import main
from tests.conftest import MODELS

MISSION = {"initial": "q0", "formula": "true", "optimize": "u", "observable": []}


def cli_refuses(path: Path, capsys: pytest.CaptureFixture[str], *words: str) -> str:
    """``solve FILE`` exits 2 with one error line that contains ``words``; returns the line."""
    rc = main(["solve", str(path), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("milp-opacity: error: "), err
    for w in words:
        assert w in err, err
    return err


def node_link(tmp_path: Path, nodes: list[Any], edges: list[tuple[Any, Any, Any]], *, directed: Any = True,
              multigraph: Any = True, name: str = "g.json") -> Path:
    """A node-link JSON file as networkx writes it (``node_link_data``), built by hand so it can lie."""
    data = {"directed": directed, "multigraph": multigraph, "graph": dict(MISSION),
            "nodes": [{"id": n, "aps": aps} for n, aps in nodes],
            "edges": [{"source": s, "target": t, "weight": w} for s, t, w in edges]}
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


NODES = [("q0", ["u"]), ("q1", ["d"])]


def graphml(tmp_path: Path, graph: nx.Graph, name: str = "g.graphml") -> Path:
    graph.graph.update({k: v for k, v in MISSION.items() if k != "observable"})
    graph.graph["observable"] = ""
    path = tmp_path / name
    nx.write_graphml(graph, path)
    return path


# ---- parallel edges --------------------------------------------------------------------------------------


def test_parallel_edges_in_node_link_are_refused_naming_the_edge(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Before: q0 -> q1 with weights 2 and 5 solved to J = 7 (the last edge won); the true optimum is J = 4."""
    path = node_link(tmp_path, NODES, [("q0", "q1", 2), ("q0", "q1", 5), ("q1", "q0", 2)])
    with pytest.raises(mo.InstanceError, match=r"parallel edges q0 -> q1 with weights 2 and 5"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "parallel edges q0 -> q1")


def test_equal_parallel_edges_are_one_edge_with_the_true_optimum(tmp_path: Path) -> None:
    path = node_link(tmp_path, NODES, [("q0", "q1", 2), ("q0", "q1", 2), ("q1", "q0", 2)])
    inst = mo.load_instance(path)
    assert inst.edges == {("q0", "q1"): 2, ("q1", "q0"): 2}
    assert mo.solve(inst).objective == 4


def test_undirected_edges_both_ways_with_different_weights_are_refused(tmp_path: Path) -> None:
    """networkx.Graph keeps one of {a, b} and {b, a}; they are parallel edges of an undirected graph."""
    path = node_link(tmp_path, NODES, [("q0", "q1", 2), ("q1", "q0", 5)], directed=False, multigraph=False)
    with pytest.raises(mo.InstanceError, match=r"parallel edges q1 -> q0 with weights 2 and 5 \(an undirected edge goes both ways\)"):
        mo.load_instance(path)


def test_parallel_edges_in_graphml_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g = nx.MultiDiGraph()
    g.add_node("q0", aps="u")
    g.add_node("q1", aps="d")
    g.add_edge("q0", "q1", weight=2)
    g.add_edge("q0", "q1", weight=5)
    g.add_edge("q1", "q0", weight=2)
    path = graphml(tmp_path, g)
    with pytest.raises(mo.InstanceError, match=r"parallel edges q0 -> q1 with weights 2 and 5"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "parallel edges q0 -> q1")


@pytest.mark.parametrize("kind", [nx.MultiDiGraph, nx.MultiGraph])
def test_from_networkx_refuses_a_multigraph_naming_its_parallel_edge(kind: type) -> None:
    g = kind()
    g.add_node("q0", aps=["u"])
    g.add_node("q1", aps=["d"])
    g.add_edge("q0", "q1", weight=2)
    g.add_edge("q0", "q1", weight=5)
    with pytest.raises(mo.InstanceError, match=r"multigraph: it has parallel edges 'q0' -> 'q1'"):
        mo.Instance.from_networkx(g, **MISSION)


# ---- node ids --------------------------------------------------------------------------------------------


def test_node_ids_that_collide_after_str_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Before: ``1`` and ``"1"`` became one state "1" (with the labels and edges of both)."""
    path = node_link(tmp_path, [("q0", ["u"]), (1, ["d"]), ("1", [])], [("q0", 1, 1), (1, "q0", 1), ("1", "q0", 9)])
    with pytest.raises(mo.InstanceError, match=r"nodes 1 and '1' would both be named state '1'"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "would both be named state '1'")


@pytest.mark.parametrize("bad", [True, None, 1.5, {"a": 1}, [1, None]])
def test_node_ids_that_cannot_round_trip_are_refused(tmp_path: Path, bad: Any) -> None:
    path = node_link(tmp_path, [("q0", ["u"]), (bad, ["d"])], [("q0", bad, 1), (bad, "q0", 1)])
    with pytest.raises(mo.InstanceFileError, match=r"node ids are strings, integers, or lists of them"):
        mo.load_instance(path)


def test_integer_and_list_node_ids_are_kept_exactly(tmp_path: Path) -> None:
    path = node_link(tmp_path, [(0, ["u"]), ([0, 1], ["d"])], [(0, [0, 1], 1), ([0, 1], 0, 1)])
    inst = mo.load_instance(path, initial="0")
    assert inst.node("0") == 0 and inst.node("(0, 1)") == (0, 1)
    back = tmp_path / "back.yaml"
    mo.save_instance(inst, back)
    again = mo.load_instance(back)
    assert again.node("(0, 1)") == (0, 1) and again.content_hash() == inst.content_hash()


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".graphml"])
def test_node_ids_from_networkx_that_cannot_round_trip_are_refused_on_save(tmp_path: Path, suffix: str) -> None:
    """Kept in memory (``instance.node``), but a file could not give them back: refused, not a raw TypeError."""
    g = nx.DiGraph()
    g.add_node(frozenset({1}), aps=["u"])
    g.add_node(2.5, aps=["d"])
    g.add_edge(frozenset({1}), 2.5, weight=1)
    g.add_edge(2.5, frozenset({1}), weight=1)
    inst = mo.Instance.from_networkx(g, initial=2.5, formula="true", optimize="u", observable=[])
    assert inst.node("frozenset({1})") == frozenset({1})
    with pytest.raises(mo.InstanceFileError, match=r"node id frozenset\(\{1\}\) .* cannot be written"):
        mo.save_instance(inst, tmp_path / f"x{suffix}")
    g = nx.relabel_nodes(g, {frozenset({1}): (1, "a")})
    inst = mo.Instance.from_networkx(g, initial=2.5, formula="true", optimize="u", observable=[])
    mo.save_instance(inst, tmp_path / f"x{suffix}")
    assert mo.load_instance(tmp_path / f"x{suffix}").node_ids == {"(1, 'a')": (1, "a"), "2.5": 2.5}


def test_a_node_declared_twice_is_refused(tmp_path: Path) -> None:
    path = node_link(tmp_path, [("q0", ["u"]), ("q1", ["d"]), ("q1", [])], [("q0", "q1", 1), ("q1", "q0", 1)])
    with pytest.raises(mo.InstanceFileError, match=r"node 'q1' is declared twice"):
        mo.load_instance(path)
    text = graphml(tmp_path, _two_state_digraph()).read_text()
    dup = text.replace('<node id="q1">', '<node id="q1" /><node id="q1">', 1)
    (tmp_path / "dup.graphml").write_text(dup)
    with pytest.raises(mo.InstanceFileError, match=r"node 'q1' is declared twice"):
        mo.load_instance(tmp_path / "dup.graphml")


def _two_state_digraph() -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_node("q0", aps="u")
    g.add_node("q1", aps="d")
    g.add_edge("q0", "q1", weight=2)
    g.add_edge("q1", "q0", weight=2)
    return g


# ---- undeclared edge ends ----------------------------------------------------------------------------------


def test_an_edge_to_an_undeclared_node_is_refused_in_node_link(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Before: the typo "q1 " silently became a third state without labels."""
    path = node_link(tmp_path, NODES, [("q0", "q1 ", 2), ("q1", "q0", 2)])
    with pytest.raises(mo.InstanceFileError, match=r"'q1 ' is not a declared node \(did you mean 'q1'\?\)"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "'q1 ' is not a declared node")


def test_an_edge_to_an_undeclared_node_is_refused_in_graphml(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    text = graphml(tmp_path, _two_state_digraph()).read_text()
    typo = text.replace('target="q1"', 'target="q1 "', 1)
    assert typo != text
    path = tmp_path / "typo.graphml"
    path.write_text(typo)
    with pytest.raises(mo.InstanceFileError, match=r"'q1 ' is not a declared node"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "'q1 ' is not a declared node")


# ---- booleans given as strings -------------------------------------------------------------------------------

LOMAP = """!Ts
name: robot
multi: {multi}
directed: {directed}
init: [a]
graph:
  nodes:
    a: {{prop: !!set {{u: null}}}}
    b: {{prop: !!set {{d: null}}}}
  edges:
  - [a, b, {{weight: 2}}]
"""


@pytest.mark.parametrize(("key", "directed", "multi"), [("directed", '"false"', "false"), ("directed", "'no'", "false"),
                                                        ("directed", "0", "false"), ("multi", "true", '"true"')])
def test_lomap_booleans_given_as_strings_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str,
                                                     directed: str, multi: str) -> None:
    """Before: ``directed: "false"`` was read as directed (``bool("false")`` is True)."""
    path = tmp_path / "robot.yaml"
    path.write_text(LOMAP.format(directed=directed, multi=multi))
    with pytest.raises(mo.InstanceFileError, match=rf"'{key}' is .*; it must be true or false"):
        mo.load_instance(path, formula="true", optimize="u", observable=[])
    rc = main(["solve", str(path), "--optimize", "u", "--observable", "", "--formula", "true", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "must be true or false" in err


def test_lomap_undirected_gives_both_directions(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(LOMAP.format(directed="false", multi="false"))
    inst = mo.load_instance(path, formula="true", optimize="u", observable=[])
    assert inst.edges == {("a", "b"): 2, ("b", "a"): 2}
    assert mo.solve(inst).objective == 4


@pytest.mark.parametrize("key", ["directed", "multigraph"])
def test_node_link_booleans_given_as_strings_are_refused(tmp_path: Path, key: str) -> None:
    flags = {"directed": True, "multigraph": False, key: "false"}
    path = node_link(tmp_path, NODES, [("q0", "q1", 2), ("q1", "q0", 2)], **flags)
    with pytest.raises(mo.InstanceFileError, match=rf"'{key}' is 'false'; it must be true or false"):
        mo.load_instance(path)


# ---- GraphML and node-link round trips through networkx ------------------------------------------------------


@pytest.mark.parametrize("fmt", ["graphml", "node-link"])
def test_export_then_networkx_then_from_networkx_gives_the_original_answer(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case_study: mo.Instance, fmt: str) -> None:
    """Before: GraphML's ``aps="gather,upload"`` was refused by ``from_networkx``."""
    assert main(["export", str(MODELS / "case_study.yaml"), "--format", fmt]) == 0
    path = tmp_path / ("cs.graphml" if fmt == "graphml" else "cs.json")
    path.write_text(capsys.readouterr().out)
    g = nx.read_graphml(path) if fmt == "graphml" else nx.node_link_graph(json.loads(path.read_text()), edges="edges")
    inst = mo.Instance.from_networkx(g, initial=g.graph["initial"], formula=g.graph["formula"],
                                     optimize=g.graph["optimize"], observable=g.graph["observable"],
                                     decoys=g.graph["decoys"])
    assert inst.content_hash() == case_study.content_hash()
    assert mo.solve(inst).objective == case_study._cache["expected"]["J_rho"] == 4
    assert mo.load_instance(path).content_hash() == case_study.content_hash()


def test_graphml_positions_and_grid_ids_survive_networkx(tmp_path: Path) -> None:
    g = nx.grid_2d_graph(2, 2)
    g.nodes[(0, 0)]["aps"] = ["u"]
    g.nodes[(1, 1)]["aps"] = ["d"]
    inst = mo.Instance.from_networkx(g, initial=(0, 0), formula="true", optimize="u", observable=[],
                                     default_weight=1, pos={n: n for n in g})
    path = tmp_path / "grid.graphml"
    mo.save_instance(inst, path)
    back = mo.Instance.from_networkx(nx.read_graphml(path), initial="(0, 0)", formula="true", optimize="u",
                                     observable=[])
    assert back.content_hash() == inst.content_hash() and back.pos == inst.pos
    assert mo.load_instance(path).node("(1, 1)") == (1, 1)


def test_a_yaml_instance_still_refuses_parallel_edges(tmp_path: Path) -> None:
    d = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    d["edges"].append(list(d["edges"][0][:2]) + [9])
    path = tmp_path / "twice.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(mo.InstanceError, match=r"edge q0 -> q1 is declared twice"):
        mo.load_instance(path)


@pytest.mark.slow
def test_the_command_line_prints_one_error_line_and_exits_2(tmp_path: Path) -> None:
    """``python -m milp_opacity.cli solve FILE`` on three of the files above, in a real process."""
    files = [node_link(tmp_path, NODES, [("q0", "q1", 2), ("q0", "q1", 5), ("q1", "q0", 2)], name="par.json"),
             node_link(tmp_path, NODES, [("q0", "q1 ", 2), ("q1", "q0", 2)], name="typo.json"),
             node_link(tmp_path, [("q0", ["u"]), (1, ["d"]), ("1", [])], [("q0", 1, 1), (1, "q0", 1)], name="ids.json")]
    for path in files:
        proc = subprocess.run([sys.executable, "-m", "milp_opacity.cli", "solve", str(path)], capture_output=True,
                              text=True, timeout=120, cwd=Path(__file__).resolve().parent.parent)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("milp-opacity: error: "), proc.stderr
