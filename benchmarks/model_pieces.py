"""Single-model timings behind two MILP design choices (docs/formulation.md).

* ``multiplicity``: rho's master (rho block alone) solved with the multiplicity
  one-hot versus once per fixed multiplicity ``m``;
* ``connectivity``: the relaxed decoy model (E fixed, a period range, ``m = 1``)
  with the loop-connectivity flow versus without it (lazy cuts).

Each row is one HiGHS solve of one model, so a table compares formulations of the
same model, not whole solves.  Timings are noisy: compare rows of one run only.

    python -m benchmarks.model_pieces                      # both experiments, table on stdout
    python -m benchmarks.model_pieces --csv out.csv        # also write the rows
"""

from __future__ import annotations

import argparse
import csv
import time
from typing import Any

import pyomo.environ as pyo

from milp_opacity.engines.lazy.oracle import fixed_decoy_model
from milp_opacity.formulation.lifted import lifted_loop_graph, plain_loop_graph
from milp_opacity.formulation.milp_model import ModelBounds, build_model
from milp_opacity.product.product import build_product
from milp_opacity.solvers.backends import make_solver, run_solver
from milp_opacity.ts.families import family


def _solve(model: pyo.ConcreteModel, time_limit: float) -> tuple[str, float]:
    opt = make_solver("highs", time_limit=time_limit, mip_gap=0.0, threads=1, verbose=False)
    t0 = time.perf_counter()
    out = run_solver(opt, "highs", model, verbose=False, time_limit=time_limit)
    return out.status, time.perf_counter() - t0


def _fix_multiplicity(block: Any, k: int) -> None:
    for j in block.multiplicity:
        block.multiplicity[j].fix(1 if j == k else 0)


def multiplicity_rows(time_limit: float) -> list[dict[str, Any]]:
    """road n=16 s0, rho alone, J <= 36, P <= 72: one-hot vs m fixed to 1..|B|."""
    inst = family("road", 16, 0)
    prod = build_product(inst, inst.mission)
    nb = prod.automaton.num_states
    rows = []
    for variant in ["one-hot"] + [f"m = {k}" for k in range(1, nb + 1)]:
        bounds = ModelBounds(max_period=72, max_gap=36, max_multiplicity=nb, connectivity="flow")
        model, _ = build_model(inst, prod, {"rho": lifted_loop_graph(prod, 36)}, bounds)
        if variant != "one-hot":
            _fix_multiplicity(model.rho, int(variant.split()[-1]))
        status, secs = _solve(model, time_limit)
        rows.append({"experiment": "multiplicity", "instance": "road n=16 s0", "model": "rho master J<=36 P<=72",
                     "variant": variant, "status": status, "seconds": round(secs, 2)})
    return rows


def connectivity_rows(time_limit: float) -> list[dict[str, Any]]:
    """grid n=6 s0, relaxed decoy, E = {gather, upload}, 12 <= P <= 24, m = 1: loop flow vs none."""
    inst = family("grid", 6, 0)
    prod = build_product(inst, inst.mission)
    base = dict(max_multiplicity=prod.automaton.num_states)
    rows = []
    for mode in ("flow", "cuts"):
        model, _ = fixed_decoy_model(inst, prod, {"xi": plain_loop_graph(prod)}, dict(base, connectivity=mode),
                                      frozenset({"gather", "upload"}), 12, upto=24)
        _fix_multiplicity(model.xi, 1)
        status, secs = _solve(model, time_limit)
        rows.append({"experiment": "connectivity", "instance": "grid n=6 s0",
                     "model": "relaxed decoy E={gather,upload} 12<=P<=24 m=1",
                     "variant": "loop flow" if mode == "flow" else "no loop flow (lazy cuts)",
                     "status": status, "seconds": round(secs, 2)})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.model_pieces", description=__doc__.split("\n")[0])
    ap.add_argument("--time-limit", type=float, default=30.0, help="per solve, seconds (default 30)")
    ap.add_argument("--only", choices=("multiplicity", "connectivity"), default=None)
    ap.add_argument("--csv", default=None, help="also write the rows to this CSV file")
    args = ap.parse_args(argv)
    rows: list[dict[str, Any]] = []
    if args.only in (None, "multiplicity"):
        rows += multiplicity_rows(args.time_limit)
    if args.only in (None, "connectivity"):
        rows += connectivity_rows(args.time_limit)
    print("| experiment | instance | model | variant | status | seconds |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['experiment']} | {r['instance']} | {r['model']} | {r['variant']} | {r['status']} | {r['seconds']} |")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
