"""The sequence suite's target under one reading for every family: the reference given the least bounds that contain the optimum.

    python -m benchmarks.fitted_reference [--families grid_seq,road_seq,...] [--sizes 4,6,8]
                                          [--from benchmarks/results/sequence.csv] [--time-limit 60]
                                          [--out benchmarks/results/fitted_reference.csv]

At its default bounds (prefix ≤ 4, loop ≤ 8 states) the reference answers many members of the scaling families
"infeasible within bounds" in seconds because the optimum does not fit (docs/benchmarks.md, "What finishes means
here"): an answer to a question the instance does not ask.  Here every instance the MILP answers with a global
optimum is re-solved by the reference with ``max_prefix_steps`` and ``max_loop_steps`` the longest prefix and loop of
that plan's two runs (rho and xi: the reference bounds both), so that the optimum is inside its search.  The
reference *finishes* an instance when it returns, within the time limit, an answer whose ``J_rho`` is the MILP's.
Instances without a global MILP answer have no known optimum and are listed, not fitted.

Prints one Markdown row per instance and a per-family summary (largest fitted-reference finish, largest MILP global
optimum, their ratio in TS states), and writes one CSV row per instance.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import milp_opacity as mo
from benchmarks.suites import SEQUENCE_SIZES
from milp_opacity.ts.families import family

COLUMNS = ("family", "size", "states", "milp_status", "J_rho", "period", "milp_s", "fit_prefix", "fit_loop",
           "reference_status", "reference_J", "reference_s", "finishes")
DEFAULT_FAMILIES = ("grid_seq", "road_seq", "case_copies_seq")


def fitted_row(name: str, size: int, time_limit: float) -> dict[str, object]:
    """The MILP's answer on one member and, where it is global, the reference's within the plan's bounds."""
    inst = family(name, size)
    t0 = time.perf_counter()
    got = mo.solve(inst, time_limit=time_limit, threads=1, price_of_opacity=False)
    row: dict[str, object] = {"family": name, "size": size, "states": inst.num_states, "milp_status": got.status.value,
                              "J_rho": got.objective, "milp_s": round(time.perf_counter() - t0, 2)}
    if got.status is not mo.Status.OPTIMAL or got.plan is None:
        return row
    plan = got.plan
    prefix = max(len(plan.rho.prefix), len(plan.xi.prefix))
    loop = max(len(plan.rho.loop), len(plan.xi.loop))
    t0 = time.perf_counter()
    ref = mo.solve(inst, method="reference", max_prefix_steps=prefix, max_loop_steps=loop, time_limit=time_limit,
                   price_of_opacity=False)
    secs = time.perf_counter() - t0
    if ref.objective is not None and ref.objective < got.objective:  # a certified plan below a global optimum
        raise AssertionError(f"{inst.name}: the reference's J = {ref.objective} beats the MILP's global {got.objective}")
    return row | {"period": plan.period, "fit_prefix": prefix, "fit_loop": loop, "reference_status": ref.status.value,
                  "reference_J": ref.objective, "reference_s": round(secs, 2),
                  "finishes": ref.objective == got.objective and secs <= time_limit}


def summary(rows: list[dict[str, object]]) -> list[str]:
    """Per family: the largest instance the fitted reference finishes, the largest global MILP optimum, the ratio."""
    out = ["| family | largest fitted-reference finish (states) | largest MILP global optimum (states) | ratio |",
           "|---|---|---|---|"]
    for name in dict.fromkeys(str(r["family"]) for r in rows):
        mine = [r for r in rows if r["family"] == name]
        ref = max((int(r["states"]) for r in mine if r.get("finishes")), default=None)  # type: ignore[call-overload]
        milp = max((int(r["states"]) for r in mine if r["milp_status"] in ("optimal", "optimal_jp")),  # type: ignore[call-overload]
                   default=None)
        ratio = f"{milp / ref:.1f}×" if ref and milp else "–"
        out.append(f"| `{name}` | {ref if ref is not None else 'none'} | {milp if milp is not None else 'none'} "
                   f"| {ratio} |")
    return out


def _global_sizes(path: Path) -> dict[str, set[int]]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    found: dict[str, set[int]] = {}
    for r in rows:
        if r["method"] == "milp" and r["status"] in ("optimal", "optimal_jp"):
            found.setdefault(r["family"], set()).add(int(r["size"]))
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", default=",".join(DEFAULT_FAMILIES),
                    help=f"comma-separated families (default {','.join(DEFAULT_FAMILIES)})")
    ap.add_argument("--sizes", default="", help="comma-separated sizes (default: the sequence suite's)")
    ap.add_argument("--from", dest="source", type=Path, default=None,
                    help="a sequence-suite CSV: only the sizes its MILP rows answer with a global optimum")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/fitted_reference.csv"))
    args = ap.parse_args(argv)
    names = [f for f in args.families.split(",") if f]
    unknown = [f for f in names if f not in SEQUENCE_SIZES]
    if unknown:
        ap.error(f"unknown families {unknown}; choose from {', '.join(SEQUENCE_SIZES)}")
    only = _global_sizes(args.source) if args.source else None
    rows: list[dict[str, object]] = []
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS), flush=True)
    for name in names:
        sizes = [int(s) for s in args.sizes.split(",") if s] or list(SEQUENCE_SIZES[name])
        for n in sizes:
            if only is not None and n not in only.get(name, set()):
                continue
            row = fitted_row(name, n, args.time_limit)
            rows.append(row)
            print("| " + " | ".join("" if row.get(c) is None else str(row[c]) for c in COLUMNS) + " |", flush=True)
    print("\n" + "\n".join(summary(rows)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(args.out)  # written whole or not at all
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
