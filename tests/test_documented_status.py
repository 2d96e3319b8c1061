"""models/README.md's "Today's answers" table is what ``solve`` returns: a wrong documented status fails here.

The table is parsed (not copied): a row's status, ``J_ρ``, ``P``, ``γ`` and ``k`` are compared with a default solve of
the file. The sequence grid (``grid_seq_n3_s0``) takes minutes with default options: its row runs as a slow test.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import pytest

import milp_opacity as mo
from tests.conftest import MODELS

README = MODELS / "README.md"


@dataclass(frozen=True)
class Row:
    file: str
    status: str  # a Status value
    scope_global: bool  # "global": no bounds on the claim
    J_rho: int
    period: int
    gamma: str
    k: int
    engine: str
    seconds: float  # the documented wall time


def documented_rows() -> list[Row]:
    """The rows of the "Today's answers" table (a malformed row fails loudly: the table is the contract)."""
    text = README.read_text()
    section = text.split("## Today's answers", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("| `"):
            continue
        assert len(cells) == 7, f"models/README.md: a row of 'Today's answers' has {len(cells)} cells: {line}"
        file = re.match(r"`([^`]+)`", cells[0])
        status = cells[1].split(",")
        gamma_k = [x.strip() for x in cells[4].split(",")]
        seconds = re.match(r"([\d.]+) s", cells[6])
        assert file and seconds and len(gamma_k) == 2, f"models/README.md: malformed row: {line}"
        rows.append(Row(file.group(1), status[0].strip(), "global" in cells[1], int(cells[2]), int(cells[3]),
                        gamma_k[0], int(gamma_k[1]), cells[5], float(seconds.group(1))))
    return rows


ROWS = documented_rows()
SLOW_SECONDS = 0.5  # a documented wall time above this runs as a slow test (grid_seq: minutes)


def test_the_table_lists_every_model_once() -> None:
    files = [r.file for r in ROWS]
    assert sorted(files) == sorted(p.name for p in MODELS.glob("*.yaml"))
    assert all(r.status in {s.value for s in mo.Status} for r in ROWS), [r.status for r in ROWS]


@pytest.mark.parametrize("row", [pytest.param(r, id=r.file.removesuffix(".yaml"),
                                              marks=[pytest.mark.slow] if r.seconds > SLOW_SECONDS else [])
                                 for r in ROWS])
def test_solve_returns_the_documented_answer(row: Row) -> None:
    inst = mo.load_instance(MODELS / row.file)
    r = mo.solve(inst)
    got = (r.status.value, r.bounds == {}, r.plan and (r.plan.J_rho, r.plan.period, r.plan.gamma, r.plan.k))
    want = (row.status, row.scope_global, (row.J_rho, row.period, row.gamma, row.k))
    assert got == want, f"models/README.md says {want} for {row.file}; solve returns {got} ({r.message})"
    assert r.certificate is not None and r.certificate.ok
    if row.engine == "stations":
        assert r.stats.get("formulation") == "stations", r.stats.get("formulation")
