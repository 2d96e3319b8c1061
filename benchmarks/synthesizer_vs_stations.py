"""``formulation="synthesizer"`` against the default station engine on a few map_families maps, one run each.

    python benchmarks/synthesizer_vs_stations.py [TIME_LIMIT]

Maps as the ``maps`` suite builds them (``family(name, size, seed)``, benchmarks/suites.py): 30x30 grids and
500-junction road networks, seed 0.  A small map is solved first by both (imports, Spot, HiGHS) so that no row
pays the start-up.  Prints one line per map: status, (J, P) and wall time of each, and the synthesizer's
MILP solves, MILP time, build time, its largest level model and its oracle fallbacks (docs/synthesizer_milp.md).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import milp_opacity as mo
from milp_opacity.ts.families import family

CASES = [(f, 30) for f in ("gridmap_far", "gridmap_spur", "gridmap6_random", "gridmap_close")] + \
        [(f, 500) for f in ("roadmap_far", "roadmap_random")]
SIZE_KEYS = ("binary_vars", "integer_vars", "continuous_vars", "constraints", "nonzeros")


def one(inst: mo.Instance, tl: float, opts: dict[str, Any]) -> list[str]:
    t = time.perf_counter()
    r = mo.solve(inst, method="milp", time_limit=tl, **opts)
    dt = time.perf_counter() - t
    row = [r.status.value, str(None if r.plan is None else (r.plan.J_rho, r.plan.period)), f"{dt:.1f}"]
    if opts:
        st = r.stats.get("synthesizer", {})
        sizes = [lv["size"] for lv in st.get("levels", []) if lv.get("size")]
        big = max(sizes, key=lambda s: s["nonzeros"]) if sizes else {}
        row += [str(st.get("solves")), f"{st.get('milp_time', 0):.2f}", f"{st.get('build_time', 0):.2f}",
                "/".join(str(big.get(k, "-")) for k in SIZE_KEYS), str(st.get("fallback", {}).get("candidates"))]
    return row


def main() -> None:
    tl = float(sys.argv[1]) if len(sys.argv) > 1 else 120.0
    warm = family("gridmap_far", 10, 0)
    for opts in ({}, {"formulation": "synthesizer"}):
        mo.solve(warm, method="milp", time_limit=tl, **opts)
    print("map | n | default status | (J, P) | s | synth status | (J, P) | s | solves | MILP s | build s | "
          "largest model bin/int/cont/rows/nnz | fallbacks")
    for fam, n in CASES:
        inst = family(fam, n, 0)
        row = [fam, str(n)] + one(inst, tl, {}) + one(inst, tl, {"formulation": "synthesizer"})
        print(" | ".join(row), flush=True)


if __name__ == "__main__":
    main()
