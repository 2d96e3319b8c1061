"""Benchmark families: deterministic given the seed, valid, the promised sizes, the closed-form optima."""

from __future__ import annotations

import random
import re
from pathlib import Path

import networkx as nx
import pytest
import yaml

import milp_opacity as mo
from milp_opacity.ts.families import (
    FAMILY_NAMES,
    STORY_SLOTS,
    case_chain,
    case_copies,
    family,
    grid_world,
    known_optimum,
    road_network,
    story_mission,
)
from milp_opacity.ts.generators import MISSION_TEMPLATES
from milp_opacity.ts.map_families import GRID_PLACEMENTS, ROAD_PLACEMENTS, STATION_SETS

MODELS = Path(__file__).resolve().parent.parent / "models"
SMALL = {"grid": 4, "road": 9, "case_chain": 2, "case_copies": 3, "random": 6, "gridmap": 6, "roadmap": 20}
SMALL |= {f"{f}_seq": SMALL[f] for f in ("grid", "road", "case_chain", "case_copies")}
SMALL |= {f: 6 if f.startswith("grid") else 20 for f in FAMILY_NAMES if f.startswith(("gridmap", "roadmap"))}


@pytest.mark.parametrize("name", FAMILY_NAMES)
def test_deterministic_and_valid(name: str) -> None:
    size = SMALL[name]
    a, b = family(name, size, 3), family(name, size, 3)
    assert a.to_dict() == b.to_dict()
    inst = a
    assert isinstance(inst, mo.Instance) and inst.observation == ("sequence" if name.endswith("_seq") else "set")
    assert nx.is_strongly_connected(inst.graph())
    assert any(inst.optimize in inst.label(q) for q in inst.states)
    assert inst.decoys and all(any(d in inst.label(q) for q in inst.states) for d in inst.decoys)
    assert all(w >= 1 and isinstance(w, int) for w in inst.edges.values())
    assert mo.Instance(**{k: v for k, v in inst.to_dict().items()}).to_dict() == inst.to_dict()


def test_seed_changes_the_random_families_and_spares_global_state() -> None:
    random.seed(5)
    before = random.random()
    for name in ("grid", "road", "random", "gridmap_far", "gridmap_spur", "gridmap_random", "roadmap_far"):
        dicts = {str(family(name, SMALL[name], s).to_dict()) for s in range(6)}
        assert len(dicts) == 6, name
    random.seed(5)
    assert random.random() == before


@pytest.mark.parametrize("n", [3, 5, 8, 12])
def test_grid_world_sizes(n: int) -> None:
    inst = grid_world(n, 0)
    assert inst.initial == "r0c0" and inst.label("r0c0") == frozenset()
    assert int(0.85 * n * n) - 1 <= len(inst.states) <= n * n
    g = inst.graph()
    assert all(g.has_edge(t, s) and g[t][s]["weight"] == g[s][t]["weight"] for s, t in g.edges)  # two-way roads
    assert all(len(inst.label(q)) <= 1 for q in inst.states)  # one station per cell
    assert inst.formula == "GF gather & GF upload" and inst.optimize == "upload"
    assert inst.decoys == ("recharge",) and "recharge" not in inst.observable


@pytest.mark.parametrize("n", [5, 10, 30, 60])
def test_road_network_sizes(n: int) -> None:
    inst = road_network(n, 1)
    assert len(inst.states) == n
    assert nx.is_strongly_connected(inst.graph())
    assert n - 1 <= len(inst.edges) // 2 + 1  # at least a spanning tree, both ways except one-way roads
    unlabelled = sum(not inst.label(q) for q in inst.states)
    assert n < 20 or unlabelled >= 0.7 * n  # road networks are mostly plain junctions


@pytest.mark.parametrize("k", [0, 1, 3])
def test_case_chain_shape_and_known_optimum(k: int) -> None:
    inst = case_chain(k)
    assert (len(inst.states), len(inst.edges)) == (4 + 6 * k, 6 * (k + 1))
    base = mo.solve(inst, method="unconstrained")
    opt = known_optimum("case_chain", k)
    assert opt is not None and base.objective == opt["J_star"]
    if k <= 1:
        r = mo.solve(inst, method="reference", max_loop_steps=7 * (k + 1))
        assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and r.objective == opt["J_rho"] and r.plan.period == opt["period"]


@pytest.mark.parametrize("k", [1, 2, 5])
def test_case_copies_shape_and_known_optimum(k: int) -> None:
    inst = case_copies(k)
    ring = 0 if k == 1 else 2 if k == 2 else 2 * k
    assert (len(inst.states), len(inst.edges)) == (4 * k, 6 * k + ring)
    opt = known_optimum("case_copies", k)
    assert opt is not None and mo.solve(inst, method="unconstrained").objective == opt["J_star"]
    if k <= 2:
        r = mo.solve(inst, method="reference")
        assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and r.objective == opt["J_rho"] and r.plan.period == opt["period"]


def test_case_chain_zero_is_the_case_study(case_study: mo.Instance) -> None:
    a, b = case_chain(0).to_dict(), case_study.to_dict()
    a.pop("name"), b.pop("name")
    assert a == b


def test_story_missions_come_from_the_templates() -> None:
    rng = random.Random(0)
    texts = {t.format(**STORY_SLOTS) for t in MISSION_TEMPLATES}
    assert {story_mission(i) for i in range(len(MISSION_TEMPLATES))} == texts
    assert story_mission("random", rng) in texts
    inst = grid_world(4, 0, template="GF {a} & G({b} -> F {c})")
    assert inst.formula == "GF gather & G(upload -> F surveil)"
    with pytest.raises(ValueError):
        story_mission(99)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown family"):
        family("nope", 3)
    with pytest.raises(ValueError):
        grid_world(2, 0)
    with pytest.raises(ValueError):
        road_network(3, 0)
    with pytest.raises(ValueError):
        case_copies(0)


def test_saved_members_match_their_generator_call() -> None:
    """Every saved family member is exactly what FAMILIES.md says generated it."""
    listing = (MODELS / "FAMILIES.md").read_text()
    saved = sorted(p for pat in ("grid_*.yaml", "road_*.yaml", "case_study_x*.yaml", "gridmap*.yaml", "roadmap*.yaml")
                   for p in MODELS.glob(pat))
    assert saved, "no saved family members"
    for path in saved:
        assert path.name in listing, f"models/{path.name} is not documented in models/FAMILIES.md"
        data = yaml.safe_load(path.read_text())
        call = re.search(r'family\("(\w+)", (\d+), (\d+)\)', data["description"])
        assert call, f"{path.name}: its description does not name its generator call"
        name, size, seed = call.group(1), int(call.group(2)), int(call.group(3))
        loaded = mo.load_instance(path)
        fresh = family(name, size, seed)
        d1, d2 = loaded.to_dict(), fresh.to_dict()
        d1.pop("name"), d2.pop("name")
        assert d1 == d2, path.name
        known = known_optimum(name, size)
        if known is not None:
            assert {k: data["expected"][k] for k in known} == known, path.name
        j_star = re.search(r"J\* = (\d+)", data["description"])
        if name.startswith(("gridmap", "roadmap")):  # a map's description states its unconstrained optimum
            assert j_star and mo.solve(loaded, method="unconstrained").objective == int(j_star.group(1)), path.name


@pytest.mark.parametrize("name", ["grid", "road", "case_chain", "case_copies", "random"])
def test_sequence_versions_are_the_same_members(name: str) -> None:
    """``observation="sequence"`` (and the ``*_seq`` names) change the intruder and nothing else."""
    size = SMALL[name]
    a, b = family(name, size, 1), family(name, size, 1, observation="sequence")
    assert (a.observation, b.observation) == ("set", "sequence")
    da, db = a.to_dict(), b.to_dict()
    da.pop("observation"), db.pop("observation")
    assert da == db
    if name != "random":
        assert family(f"{name}_seq", size, 1).to_dict() == b.to_dict()
        if name == "case_chain":  # the case study's sequence answer, stretched (docs/formulation.md step 0 (g))
            assert known_optimum("case_chain_seq", size) == {"J_star": 4 * (size + 1), "J_rho": 8 * (size + 1),
                                                             "period": 8 * (size + 1), "loop_states": 5 * (size + 1)}
        else:
            assert known_optimum(f"{name}_seq", size) is None  # the set-model closed forms do not carry over


# ---------------------------------------------------------------------------------------------
# map families
# ---------------------------------------------------------------------------------------------
def _stations(inst: mo.Instance) -> dict[str, list[str]]:
    """kind -> station states."""
    out: dict[str, list[str]] = {}
    for q in inst.states:
        for ap in inst.label(q):
            out.setdefault(ap, []).append(q)
    return out


def _hops(inst: mo.Instance) -> dict[str, dict[str, int]]:
    g = inst.graph().to_undirected()
    cells = [q for q in inst.states if inst.label(q)]
    return {q: nx.single_source_shortest_path_length(g, q) for q in cells}


def _pairwise(inst: mo.Instance) -> list[int]:
    d = _hops(inst)
    cells = sorted(d)
    return [d[a][b] for i, a in enumerate(cells) for b in cells[i + 1:]]


@pytest.mark.parametrize("placement", GRID_PLACEMENTS)
@pytest.mark.parametrize("stations", [4, 6])
@pytest.mark.parametrize("n", [4, 10, 25])
def test_grid_map_shape(placement: str, stations: int, n: int) -> None:
    name = f"gridmap{'' if stations == 4 else stations}_{placement}"
    inst = family(name, n, 1)
    assert inst.name == f"{name}_n{n}_s1" and inst.initial == "r0c0" and not inst.label("r0c0")
    assert (len(inst.states) == n * n) == (placement != "spur")  # a spur's walls are removed cells
    assert len(inst.states) >= n * n - 3 * max(2, n // 4) - 3
    g = inst.graph()
    assert nx.is_strongly_connected(g)  # every station reachable from the start, and back
    assert all(g.has_edge(t, s) and w == 1 for (s, t), w in inst.edges.items())  # unit, two-way
    kinds = _stations(inst)
    assert sorted(ap for q in inst.states for ap in inst.label(q)) == sorted(STATION_SETS[stations])
    assert all(len(inst.label(q)) <= 1 for q in inst.states) and len(kinds["gather"]) == (1 if stations == 4 else 2)
    assert inst.decoys == (("recharge",) if stations == 4 else ("recharge", "dock"))
    assert inst.observable == frozenset({"gather", "upload", "surveil"}) and inst.optimize == "upload"
    assert inst.formula == "GF gather & GF upload"
    assert sum(not inst.label(q) for q in inst.states) == len(inst.states) - stations


def _corridor(inst: mo.Instance) -> list[str]:
    """From upload back along cells with exactly two neighbours: the dead end's corridor."""
    g = inst.graph().to_undirected()
    (end,) = _stations(inst)["upload"]
    path, prev, cur = [end], None, end
    while True:
        nxt = [v for v in g.adj[cur] if v != prev]
        if len(nxt) != 1 or (len(path) > 1 and g.degree(cur) != 2):
            return path
        prev, cur = cur, nxt[0]
        if g.degree(cur) != 2:
            return path
        path.append(cur)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n, obstacles", [(4, False), (10, False), (20, True), (50, False)])
def test_spur_puts_upload_at_the_end_of_a_dead_end_corridor(seed: int, n: int, obstacles: bool) -> None:
    inst = family("gridmap", n, seed, placement="spur", obstacles=obstacles)
    g = inst.graph().to_undirected()
    (up,) = _stations(inst)["upload"]
    assert g.degree(up) == 1
    corridor = _corridor(inst)  # the carved 2..max(2, n//4) cells, longer where the entrance has two neighbours
    assert len(corridor) >= 2 and not inst.label(corridor[1])


@pytest.mark.parametrize("n", [10, 20, 30])
def test_far_stations_are_far_apart_and_close_ones_close(n: int) -> None:
    for stations in (4, 6):
        for seed in range(3):
            suffix = "" if stations == 4 else "6"
            far = _pairwise(family(f"gridmap{suffix}_far", n, seed))
            close = _pairwise(family(f"gridmap{suffix}_close", n, seed))
            rnd = _pairwise(family(f"gridmap{suffix}_random", n, seed))
            assert min(far) >= (n - 1) * (0.8 if stations == 4 else 0.5), (n, seed, far)  # corners: n - 1
            assert max(close) <= (2 if stations == 4 else 4), (n, seed, close)
            assert min(far) > max(close) and min(far) >= min(rnd)


def test_grid_map_options() -> None:
    plain = family("gridmap", 20, 0)
    assert plain.to_dict()["states"] == family("gridmap_far", 20, 0).to_dict()["states"]
    obst = family("gridmap", 20, 0, obstacles=True, placement="random")
    assert 0.8 * 400 <= len(obst.states) < 400 and nx.is_strongly_connected(obst.graph())
    heavy = family("gridmap", 20, 0, weights="random", placement="close")
    ws = heavy.edges
    assert set(ws.values()) == {1, 2, 3} and all(ws[(t, s)] == w for (s, t), w in ws.items())
    seq = family("gridmap_spur", 10, 2, observation="sequence")
    assert seq.observation == "sequence"
    assert family("gridmap", 10, 0, formula="GF upload & G !surveil").formula == "GF upload & G !surveil"
    big = family("gridmap6_spur", 50, 0)  # the benchmark's largest map: 2,500 cells, built in well under a second
    assert len(big.states) > 2400 and len(big.edges) > 9500


@pytest.mark.parametrize("placement", ROAD_PLACEMENTS)
@pytest.mark.parametrize("n", [20, 100, 250])
def test_road_map_shape(placement: str, n: int) -> None:
    inst = family(f"roadmap_{placement}", n, 2)
    assert inst.name == f"roadmap_{placement}_n{n}_s2" and len(inst.states) == n and nx.is_strongly_connected(inst.graph())
    assert all(1 <= w <= 10 and inst.edges[(t, s)] == w for (s, t), w in inst.edges.items())
    assert len({w for w in inst.edges.values()}) >= (3 if n < 50 else 8)  # lengths spread over 1..10
    assert sorted(ap for q in inst.states for ap in inst.label(q)) == sorted(STATION_SETS[4])
    assert not inst.label(inst.initial)
    dist = nx.multi_source_dijkstra_path_length(inst.graph(), [q for q in inst.states if inst.label(q)])
    plain = [dist[q] for q in inst.states if not inst.label(q)]
    assert dist[inst.initial] == max(plain)  # the start is as far from the stations as a junction gets


def test_road_map_far_spreads_the_stations() -> None:
    for n in (100, 250):
        far = [min(_pairwise(family("roadmap_far", n, s))) for s in range(3)]
        rnd = [min(_pairwise(family("roadmap_random", n, s))) for s in range(3)]
        assert sum(far) > sum(rnd), (far, rnd)
    six = family("roadmap6_far", 60, 0)
    assert six.decoys == ("recharge", "dock") and len(_stations(six)["gather"]) == 2


def test_map_bad_arguments() -> None:
    with pytest.raises(ValueError, match="placement"):
        family("gridmap", 10, 0, placement="nowhere")
    with pytest.raises(ValueError, match="stations"):
        family("gridmap", 10, 0, stations=5)
    with pytest.raises(ValueError, match="weights"):
        family("gridmap", 10, 0, weights="heavy")
    with pytest.raises(ValueError, match="size"):
        family("gridmap_spur", 3, 0)
    with pytest.raises(ValueError, match="placement"):
        family("roadmap", 50, 0, placement="spur")
    with pytest.raises(ValueError, match="junctions"):
        family("roadmap_far", 4, 0)
