"""The global-answers measure: how many answers hold for every period, before (lazy) and after (stations).

For seeded random instances (``random_instance``, 4–6 states, and ``random_cycle_instance``,
long optimal periods) it solves each with ``milp`` formulation ``lazy`` (its default period
bound) and with the default (``stations``), and counts the statuses: globally optimal,
optimal within a bound, infeasible (global), infeasible within a bound, feasible, unknown.
Where the default proves a global answer it also counts the lazy answers it contradicts
(a bounded optimum above the global one, a bounded "infeasible" where a plan exists).

    python -m benchmarks.scopes --n 200 --time-limit 10 --csv benchmarks/results/scopes.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import Counter
from typing import Any

import milp_opacity as mo
from milp_opacity.engines.milp import default_max_period
from milp_opacity.ts.generators import random_cycle_instance, random_instance

SERIES = (("lazy", {"formulation": "lazy"}), ("stations", {}))
"""Before: the lazy formulation with its fixed default period bound (as it was); after: the default."""


def instances(n: int) -> list[mo.Instance]:
    """Half plain random instances (4–6 states), half long-period ones."""
    out = [random_instance(7000 + s, n_states=4 + s % 3) for s in range(n - n // 2)]
    return out + [random_cycle_instance(7000 + s) for s in range(n // 2)]


def run(inst: mo.Instance, opts: dict[str, Any], time_limit: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    r = mo.solve(inst, method="milp", time_limit=time_limit, price_of_opacity=False, **opts)
    p = r.plan
    return {"status": r.status.value, "J": p.J_rho if p else None, "P": p.period if p else None,
            "bound": r.bound, "bounds": dict(r.bounds), "time": round(time.perf_counter() - t0, 3)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=200, help="number of instances (default 200)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per solve (default 10)")
    ap.add_argument("--csv", help="write one row per instance and series")
    a = ap.parse_args(argv)
    rows: list[dict[str, Any]] = []
    counts = {name: Counter() for name, _ in SERIES}
    contradicted = Counter()
    for i, inst in enumerate(instances(a.n)):
        fixed = {"max_period": default_max_period(inst)}  # the lazy formulation as it was: no raising
        got = {name: run(inst, dict(opts, **fixed) if name == "lazy" else opts, a.time_limit) for name, opts in SERIES}
        for name, g in got.items():
            counts[name][g["status"]] += 1
            rows.append({"instance": inst.name, "states": len(inst.states), "series": name, **g})
        lazy, new = got["lazy"], got["stations"]
        if new["status"] in ("optimal", "optimal_jp"):
            if lazy["status"] == "optimal_within_bounds" and (lazy["J"], lazy["P"]) != (new["J"], new["P"]):
                contradicted["bounded optimum not the global one"] += 1
            if lazy["status"] == "infeasible_within_bounds":
                contradicted["bounded infeasible, but a plan exists"] += 1
            if lazy["status"] in ("optimal", "optimal_jp") and (lazy["J"], lazy["P"]) != (new["J"], new["P"]):
                contradicted["DISAGREEMENT between global answers"] += 1
        print(f"\r{i + 1}/{a.n}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    statuses = ["optimal", "optimal_jp", "optimal_within_bounds", "infeasible", "infeasible_within_bounds", "feasible", "unknown",
                "error"]
    print("| status | " + " | ".join(name for name, _ in SERIES) + " |")
    print("|---|" + "---|" * len(SERIES))
    for s in statuses:
        print(f"| {s} | " + " | ".join(str(counts[name][s]) for name, _ in SERIES) + " |")
    glob = {name: counts[name]["optimal"] + counts[name]["optimal_jp"] + counts[name]["infeasible"] for name, _ in SERIES}
    print("| **global answers** | " + " | ".join(f"**{glob[name]}/{a.n}**" for name, _ in SERIES) + " |")
    for what, c in sorted(contradicted.items()):
        print(f"lazy answers the default's global proof contradicts: {what}: {c}")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 1 if contradicted["DISAGREEMENT between global answers"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
