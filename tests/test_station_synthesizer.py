"""The station graph read as the ``set`` intruder's synthesizer (``milp_opacity.synthesizer.stations``).

Every fact is recomputed here from the TS alone: which states are stations and which of them the intruder sees
(Y) or not (Z); for every arc, the shortest trace-empty walk between its ends (networkx, over the non-station
states, with and without the arc's empty-word class) and every weight up to a bound (a brute-force DP over
exact weights); and the ``info`` section that reports it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

import milp_opacity as mo
from milp_opacity.buchi.translate import buchi
from milp_opacity.errors import OptionError, UnsupportedError
from milp_opacity.info import format_info, instance_info
from milp_opacity.reduce.relations import EmptyWordClasses
from milp_opacity.synthesizer import report
from milp_opacity.synthesizer.stations import StationSynthesizer, station_synthesizer
from milp_opacity.ts.families import family, random_ts
from milp_opacity.ts.generators import random_instance

ROOT = Path(__file__).resolve().parent.parent
MODELS = ["case_study", "case_study_x3_chain", "case_study_x4_copies", "grid_n5_s0", "grid_seq_n3_s0",
          "road_n5_s0", "road_n12_s0", "road_n64_s0", "gridmap_spur_n10_s0", "roadmap_far_n100_s0"]
MAX_BRUTE = 260  # weights compared exactly up to this bound (more where a set's periodic part needs it)


def _instances() -> list[tuple[str, mo.Instance]]:
    out = [(m, mo.load_instance(ROOT / "models" / f"{m}.yaml")) for m in MODELS]
    out += [(f"random_{n}_{s}", random_ts(n, s)) for n, s in [(8, 0), (12, 2), (20, 4), (25, 5), (30, 6)]]
    out += [(f"{f}_{n}", family(f, n, 1)) for f, n in [("case_chain", 3), ("grid", 6), ("road", 10)]]
    # a mission that counts steps: more than two empty-word classes, so the arcs' classes matter
    out += [(f"counting_{s}", random_instance(s, 12, p_unlabelled=0.6, extra_edges=8,
                                              formula="G(a -> X X X !a) & F b")) for s in (0, 2, 4)]
    return out


INSTANCES = _instances()


@pytest.fixture(scope="module", params=INSTANCES, ids=[name for name, _ in INSTANCES])
def built(request: pytest.FixtureRequest) -> tuple[mo.Instance, StationSynthesizer, EmptyWordClasses]:
    inst = request.param[1]
    assert all(w >= 1 for w in inst.edges.values())  # the DP below walks weights upwards
    return inst, station_synthesizer(inst), EmptyWordClasses.of(buchi(inst.mission))


def test_y_states_are_the_stations_the_intruder_sees(built: tuple) -> None:
    inst, syn, _ = built
    relevant = set(buchi(inst.mission).aps) | {inst.optimize} | set(inst.observable) | set(inst.decoys)
    stations = {q for q in inst.states if q == inst.initial or inst.label(q) & relevant}
    assert set(syn.y_states) | set(syn.z_states) == stations and not set(syn.y_states) & set(syn.z_states)
    assert all(inst.label(q) & set(inst.observable) for q in syn.y_states)
    assert not any(inst.label(q) & set(inst.observable) for q in syn.z_states)
    sizes = syn.sizes()
    assert (sizes["Y"], sizes["Z"], sizes["arcs"]) == (len(syn.y_states), len(syn.z_states), len(syn.arcs))
    assert sizes["unlabelled_states"] == inst.num_states - len(stations)


def _stretch_graph(inst: mo.Instance, stations: set[str], src: str, dst: str,
                   classes: EmptyWordClasses | None) -> nx.DiGraph:
    """Walks ``src → … → dst`` whose inner states are non-stations; with ``classes``, layered by the class of how
    many inner states were passed (target node ``("dst", c)``), else one target ``("dst", 0)``."""
    cls = (lambda c: c) if classes is None else classes.next
    first = 0 if classes is None else classes.of_length(1)
    layers = [0] if classes is None else list(range(len(classes)))
    g = nx.DiGraph()
    for (u, v), w in inst.edges.items():
        inner_u, inner_v = u not in stations, v not in stations
        if u == src and v == dst:
            g.add_edge("src", ("dst", 0), weight=w)
        if u == src and inner_v:
            g.add_edge("src", (v, first), weight=w)
        for c in layers if inner_u else []:
            if inner_v:
                g.add_edge((u, c), (v, cls(c)), weight=w)
            elif v == dst:
                g.add_edge((u, c), ("dst", c), weight=w)
    return g


def _shortest(g: nx.DiGraph) -> dict[int, int]:
    if "src" not in g:
        return {}
    dist = nx.single_source_dijkstra_path_length(g, "src")
    return {node[1]: d for node, d in dist.items() if isinstance(node, tuple) and node[0] == "dst"}


def test_the_cheapest_weight_of_an_arc_is_the_shortest_trace_empty_walk(built: tuple) -> None:
    inst, syn, classes = built
    stations = set(syn.stations)
    for s in syn.stations:
        for t in syn.stations:
            arcs = syn.arcs_between(s, t)
            plain = _shortest(_stretch_graph(inst, stations, s, t, None))
            assert bool(arcs) == bool(plain), (s, t)
            if arcs:
                assert min(a.cheapest for a in arcs) == plain[0], (s, t)
            by_class = _shortest(_stretch_graph(inst, stations, s, t, classes))
            assert {a.cls for a in arcs} == set(by_class), (s, t)
            for a in arcs:
                assert by_class[a.cls] in a.weights and a.cheapest == by_class[a.cls], (s, t, a.cls)


def test_an_arc_realises_its_cheapest_weight_as_a_ts_walk(built: tuple) -> None:
    inst, syn, classes = built
    assert syn.graph is not None
    for a in syn.arcs:
        walk = [a.src, *syn.graph.realize(a.index, a.cheapest)]
        assert walk[-1] == a.dst and all(syn.kind(q) == "" for q in walk[1:-1])
        assert sum(inst.weight(u, v) for u, v in zip(walk, walk[1:])) == a.cheapest
        assert classes.of_length(len(walk) - 2) == a.cls


def _brute_weights(inst: mo.Instance, stations: set[str], src: str, classes: EmptyWordClasses,
                   bound: int) -> dict[tuple[str, int], set[int]]:
    """Every weight ``≤ bound`` of a trace-empty walk from ``src``, by (end station, class), one weight at a time."""
    out: dict[tuple[str, int], set[int]] = {}
    reach: list[set[tuple[str, int]]] = [set() for _ in range(bound + 1)]
    for v in inst.successors[src]:
        w = inst.weight(src, v)
        if v in stations and w <= bound:
            out.setdefault((v, 0), set()).add(w)
        elif v not in stations and w <= bound:
            reach[w].add((v, classes.of_length(1)))
    for w in range(bound + 1):
        for u, c in reach[w]:
            for v in inst.successors[u]:
                w2 = w + inst.weight(u, v)
                if w2 > bound:
                    continue
                if v in stations:
                    out.setdefault((v, c), set()).add(w2)
                else:
                    reach[w2].add((v, classes.next(c)))
    return out


def test_every_weight_of_every_arc_up_to_a_bound(built: tuple) -> None:
    inst, syn, classes = built
    stations = set(syn.stations)
    bound = min(MAX_BRUTE, max(a.weights.threshold + 2 * a.weights.period for a in syn.arcs) + 5)
    for s in syn.stations:
        brute = _brute_weights(inst, stations, s, classes, bound)
        mine = {(a.dst, a.cls): a for a in syn.arcs if a.src == s}
        for key, a in mine.items():
            assert sorted(brute.get(key, ())) == a.weights.elements(0, bound), (s, key)
        assert set(brute) <= set(mine), (s, set(brute) - set(mine))


def test_gamma_marks_its_stations_on_the_same_graph(case_study: mo.Instance) -> None:
    plain = station_synthesizer(case_study)
    for g in case_study.decoys:
        syn = station_synthesizer(case_study, g, graph=plain.graph)
        assert syn.arcs == plain.arcs and syn.gamma_stations
        assert set(syn.gamma_stations) == {q for q in syn.stations if g in case_study.label(q)}
        assert syn.sizes()["gamma_stations"] == len(syn.gamma_stations)
    with pytest.raises(OptionError, match="not a decoy candidate"):
        station_synthesizer(case_study, "no_such_decoy")


def test_it_is_the_graph_the_default_engine_decides_on() -> None:
    for m in ("case_study", "road_n12_s0", "grid_n5_s0"):
        inst = mo.load_instance(ROOT / "models" / f"{m}.yaml")
        stats = mo.solve(inst, time_limit=60).stats["stations"]
        sizes = station_synthesizer(inst).sizes()
        assert (stats["stations"], stats["arcs"]) == (sizes["Y"] + sizes["Z"], sizes["arcs"]), m
        assert stats["unlabelled_states"] == sizes["unlabelled_states"], m


def test_info_reports_the_station_synthesizer(case_study: mo.Instance) -> None:
    info = instance_info(case_study)
    st = info["station_synthesizer"]
    syn = station_synthesizer(case_study)
    assert st["sizes"] == syn.sizes() and st["arcs_complete"] and len(st["arcs"]) == len(syn.arcs)
    assert st["decoys"] == {g: [q for q in syn.stations if g in case_study.label(q)] for g in case_study.decoys}
    lines = format_info(info)
    assert any(line.startswith("station synthesizer") for line in lines)
    assert report.ENGINE_LINE["set"] in lines and any(line.startswith("bipartite synthesizers") for line in lines)
    quiet = instance_info(case_study, synthesizer=False)
    assert "station_synthesizer" not in quiet
    assert not any(line.startswith("station synthesizer") for line in format_info(quiet))


def test_info_says_why_when_the_reduction_refuses(case_study: mo.Instance, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> StationSynthesizer:
        raise UnsupportedError("too many lengths")

    monkeypatch.setattr(report, "station_synthesizer", refuse)
    got = report.station_report(case_study)
    assert got == "not available: too many lengths"
    assert report.format_station_report(got)[1].strip() == got


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "milp_opacity.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)


def test_info_command_prints_the_section_and_no_synthesizer_omits_it() -> None:
    case = str(ROOT / "models" / "road_n12_s0.yaml")
    human = _cli("info", case)
    assert human.returncode == 0, human.stderr
    assert "bipartite synthesizers" in human.stdout and "station synthesizer" in human.stdout
    assert "decides on" in human.stdout and "Y-states" in human.stdout
    data = json.loads(_cli("info", case, "--json").stdout)["station_synthesizer"]
    sizes = station_synthesizer(mo.load_instance(case)).sizes()
    assert data["sizes"] == sizes and sizes["infinite_weight_sets"] > 0
    assert any("k ≥ 0" in a["weights"] or "n ≥" in a["weights"] for a in data["arcs"])
    quiet = _cli("info", case, "--no-synthesizer")
    assert quiet.returncode == 0, quiet.stderr
    assert "station synthesizer" not in quiet.stdout and "bipartite synthesizers" not in quiet.stdout
    assert "station_synthesizer" not in json.loads(_cli("info", case, "--no-synthesizer", "--json").stdout)
