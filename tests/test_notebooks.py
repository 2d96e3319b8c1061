"""Every notebook runs top to bottom in a fresh kernel, within its time budget, and its asserts hold.

The notebooks assert their own key results (e.g. the case study's J_rho = 4,
P = 8), so executing them is a test of the library, not only of the notebooks.
Together they take well over 20 s, hence ``slow``; run them with
``pytest -m slow tests/test_notebooks.py`` (or ``pytest --nbmake notebooks/``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))
# each notebook must finish within a minute; slow shared machines may raise it
BUDGET = float(os.environ.get("MILP_OPACITY_NOTEBOOK_BUDGET", "60"))

pytestmark = pytest.mark.slow


def test_notebooks_exist() -> None:
    names = {p.name for p in PATHS}
    assert {"01_case_study.ipynb", "02_planning_backend.ipynb", "03_scaling.ipynb"} <= names


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_runs(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        f"{path.name} is stored with outputs; clear them before committing"
    client = nbclient.NotebookClient(nb, timeout=int(BUDGET), kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    t0 = time.perf_counter()
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:  # show the failing cell's error, not a kernel dump
        pytest.fail(f"{path.name} failed:\n{str(exc)[-3000:]}")
    elapsed = time.perf_counter() - t0
    assert elapsed < BUDGET, f"{path.name} took {elapsed:.1f} s (budget {BUDGET:.0f} s)"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
