"""Regenerate the README pictures of the case study: ``python docs/images/make_images.py``.

The plan is solved here with the default MILP engine and certified, so a picture
can never show a plan the checker rejects.  Needs matplotlib only (no Graphviz).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import milp_opacity as mo  # noqa: E402
from milp_opacity import viz  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent


def main(out: Path = HERE) -> list[Path]:
    inst = mo.load_instance(ROOT / "models" / "case_study.yaml")
    res = mo.solve(inst, method="milp")
    if res.plan is None or not mo.certify(inst, res.plan).ok:
        raise SystemExit(f"the case study did not solve to a certified plan:\n{res.summary()}")
    written = [
        viz.save_figure(viz.draw_ts(inst), out / "case_study_ts.png"),
        viz.save_figure(viz.draw_plan(inst, res.plan), out / "case_study_plan.png"),
        viz.save_figure(viz.plot_timeline(inst, res.plan, periods=2), out / "case_study_timeline.png"),
    ]
    return written


if __name__ == "__main__":
    for p in main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(p)
