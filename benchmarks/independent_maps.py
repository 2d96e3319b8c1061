"""Maps built here, not by ``milp_opacity.ts``'s generators, solved in both observation models.

    python -m benchmarks.independent_maps [--time-limit 60] [--out benchmarks/results/independent_maps.csv]
                                          [--only road3000s0,...] [--observation set|sequence|both]

Our map families are what the engine was tuned on; these are not.  Two kinds, seeded:

* ``grid8``: an ``n × n`` grid with 8-neighbour moves (2 straight, 3 diagonal), 20 % of the cells
  blocked at random, the largest connected piece kept;
* ``road``: a random geometric graph (networkx) of ``n`` junctions, weights from the street lengths
  (``round(20·√n·length)``, at least 1), 10 % of the streets one-way each way, its largest strongly
  connected piece kept.

Six stations at random cells: ``base`` (the start), ``pick``, two ``drop`` (π), ``charge`` and
``scan`` (the decoy candidates); the intruder sees ``pick`` and ``base``; mission
``GF pick & GF drop & G(pick -> (!base U drop))``.  One solve per (map, model) under the time limit;
prints a Markdown table and writes one CSV row per solve.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import random
import time
from pathlib import Path

import networkx as nx

import milp_opacity as mo

MAPS: tuple[tuple[str, int, int], ...] = (("grid8", 60, 0), ("grid8", 100, 1), ("road", 2000, 1), ("road", 3000, 0))
COLUMNS = ("map", "observation", "states", "time_limit", "status", "J_rho", "period", "global_lower_bound", "bounds",
           "certified", "wall_time_s", "stopped_in")


def _grid8(size: int, rng: random.Random) -> dict[tuple[object, object], int]:
    g = nx.grid_2d_graph(size, size)
    for x, y in list(g.nodes):
        for dx, dy in ((1, 1), (1, -1)):
            if (x + dx, y + dy) in g:
                g.add_edge((x, y), (x + dx, y + dy))
    g.remove_nodes_from(rng.sample(sorted(g.nodes), int(0.2 * size * size)))
    g = g.subgraph(max(nx.connected_components(g), key=len))
    arcs: dict[tuple[object, object], int] = {}
    for u, v in g.edges:
        w = 3 if u[0] != v[0] and u[1] != v[1] else 2
        arcs[(u, v)] = arcs[(v, u)] = w
    return arcs


def _road(size: int, seed: int, rng: random.Random) -> dict[tuple[object, object], int]:
    pos = {i: (rng.random(), rng.random()) for i in range(size)}
    g = nx.random_geometric_graph(size, math.sqrt(2.2 / size), pos=pos, seed=seed)
    g = g.subgraph(max(nx.connected_components(g), key=len))
    arcs: dict[tuple[object, object], int] = {}
    for u, v in g.edges:
        w = max(1, round(math.dist(pos[u], pos[v]) * 20 * math.sqrt(size)))
        r = rng.random()
        if r < 0.1:
            arcs[(u, v)] = w
        elif r < 0.2:
            arcs[(v, u)] = w
        else:
            arcs[(u, v)] = arcs[(v, u)] = w
    keep = max(nx.strongly_connected_components(nx.DiGraph(list(arcs))), key=len)
    return {a: w for a, w in arcs.items() if a[0] in keep and a[1] in keep}


def build(kind: str, size: int, seed: int, observation: str = "set") -> mo.Instance:
    """One map (module docstring) as an instance."""
    rng = random.Random(f"om-{kind}-{size}-{seed}")
    if kind == "grid8":
        arcs = _grid8(size, rng)
    elif kind == "road":
        arcs = _road(size, seed, rng)
    else:
        raise ValueError(f"kind must be 'grid8' or 'road', got {kind!r}")
    nodes = sorted({u for u, _ in arcs} | {v for _, v in arcs}, key=str)
    name = {n: f"c{i}" for i, n in enumerate(nodes)}
    stations = rng.sample(nodes, 6)
    labels: dict[str, list[str]] = {name[n]: [] for n in nodes}
    for n, ap in zip(stations, ("base", "pick", "drop", "drop", "charge", "scan"), strict=True):
        labels[name[n]] = [ap]
    return mo.Instance(states=labels, initial=name[stations[0]],
                       edges=[(name[u], name[v], w) for (u, v), w in sorted(arcs.items(), key=str)],
                       formula="GF pick & GF drop & G(pick -> (!base U drop))", optimize="drop",
                       observable=["pick", "base"], decoys=["charge", "scan"], observation=observation,
                       name=f"{kind}{size}s{seed}", propositions=["base", "pick", "drop", "charge", "scan"])


def run(kind: str, size: int, seed: int, observation: str, time_limit: float) -> dict[str, object]:
    inst = build(kind, size, seed, observation)
    t0 = time.perf_counter()
    r = mo.solve(inst, method="milp", time_limit=time_limit)
    wall = time.perf_counter() - t0
    return {"map": inst.name, "observation": observation, "states": inst.num_states, "time_limit": time_limit,
            "status": r.status.value, "J_rho": r.objective, "period": r.plan.period if r.plan else None,
            "global_lower_bound": r.bound, "bounds": json.dumps(r.bounds),
            "certified": bool(r.plan and mo.certify(inst, r.plan).ok), "wall_time_s": round(wall, 1),
            "stopped_in": str(r.stats.get("stopped_in") or "")[:120]}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--out", default="benchmarks/results/independent_maps.csv")
    ap.add_argument("--only", default="", help="comma-separated map names (e.g. road3000s0); default: all")
    ap.add_argument("--observation", choices=("set", "sequence", "both"), default="both")
    args = ap.parse_args(argv)
    only = {s for s in args.only.split(",") if s}
    models = ("set", "sequence") if args.observation == "both" else (args.observation,)
    rows = []
    print("| " + " | ".join(COLUMNS[:-1]) + " |")
    print("|" + "---|" * (len(COLUMNS) - 1))
    for kind, size, seed in MAPS:
        if only and f"{kind}{size}s{seed}" not in only:
            continue
        for obs in models:
            row = run(kind, size, seed, obs, args.time_limit)
            rows.append(row)
            print("| " + " | ".join(str(row[c]) for c in COLUMNS[:-1]) + " |", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {out}")


if __name__ == "__main__":
    main()
