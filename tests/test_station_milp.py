"""The station MILP (the prefix tie-break of the default engine): one budget per level, completeness over every
call of the level, a note that says exactly what was proven, and the same plan from every backend."""

from __future__ import annotations

import glob
import shutil
import time
from typing import Any

import pytest

import milp_opacity as mo
from milp_opacity.engines.stations import milp as station_milp
from milp_opacity.solvers import backends
from milp_opacity.ts.families import family

GRID = "models/grid_n5_s0.yaml"  # two station-MILP calls at its level, prefix cost 8 > 0


def _key(r: mo.Result) -> tuple[Any, ...]:
    p = r.plan
    return (r.status, p.J_rho, p.period, p.prefix_cost, str(p.rho), str(p.xi), p.gamma)


def test_complete_only_when_every_call_of_the_level_finished(monkeypatch: pytest.MonkeyPatch) -> None:
    """A forced time-out of the level's first model: the second call's optimum does not make the level complete,
    and the note says the MILP did not finish (it used to say "cheapest among all loops", from the last call)."""
    inst = mo.load_instance(GRID)
    base = mo.solve(inst, price_of_opacity=False)
    assert base.stats["milp"]["solves"] >= 2 and base.stats["milp"]["complete"]
    assert "proved" in base.stats["tie_breaks"]["prefix_cost"] or base.stats["tie_breaks"]["prefix_proven"]
    real, calls = backends.run_solver, []

    def second_times_out(*args: Any, **kw: Any) -> backends.SolveOutcome:
        calls.append(kw.get("time_limit"))
        if len(calls) == 1:  # the first call: the old flag, overwritten by the last call, claimed it finished
            return backends.SolveOutcome("time_limit", None, None, None, "forced time-out")
        return real(*args, **kw)

    monkeypatch.setattr(backends, "run_solver", second_times_out)
    r = mo.solve(inst, price_of_opacity=False)
    assert len(calls) >= 2
    assert (r.objective, r.plan.period) == (base.objective, base.plan.period)
    assert not r.stats["milp"]["complete"]
    tie = r.stats["tie_breaks"]["prefix_cost"]
    if not r.stats["tie_breaks"]["prefix_proven"]:  # (the prefix bound may prove it without the MILP's entry)
        assert tie.startswith("not proven minimal") and "did not finish" in tie and "proved" not in tie
    assert any(not lv["complete"] and lv["unfinished"] >= 1 for lv in r.stats["milp"]["levels"])


def test_one_budget_per_level(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every call at a level shares MILP_BUDGET: a first solve that takes most of it leaves the next one the rest
    (it used to get a fresh 4 s per call)."""
    monkeypatch.setattr(station_milp, "MILP_BUDGET", 0.6)
    real, limits_seen = backends.run_solver, []

    def slow(*args: Any, **kw: Any) -> backends.SolveOutcome:
        limits_seen.append(kw["time_limit"])
        if len(limits_seen) == 1:
            time.sleep(0.4)
        return real(*args, **kw)

    monkeypatch.setattr(backends, "run_solver", slow)
    r = mo.solve(mo.load_instance(GRID), price_of_opacity=False)
    assert limits_seen[0] <= 0.6
    assert len(limits_seen) == 1 or limits_seen[1] <= 0.2  # what is left of the level's budget
    assert r.stats["milp"]["solve_time"] > 0.4 and r.solve_time >= r.stats["milp"]["solve_time"]


def test_solve_time_is_time_in_milp_backends() -> None:
    r = mo.solve(mo.load_instance(GRID), price_of_opacity=False)
    assert r.stats["milp"]["solves"] >= 1 and r.solve_time > 0
    assert r.solve_time == pytest.approx(r.stats["milp"]["solve_time"] + r.stats["exact_decoy_model"].get(
        "solve_time", 0.0))
    assert r.solve_time < r.wall_time


def _instances() -> list[tuple[str, mo.Instance]]:
    out = [(p, mo.load_instance(p)) for p in sorted(glob.glob("models/*.yaml"))]
    out = [(p, i) for p, i in out if i.observation == "set"]
    return out + [(f"{n} {k}", family(n, k, 0)) for n, k in (("gridmap_far", 30), ("gridmap_spur", 30),
                                                               ("grid", 8), ("road", 20))]


@pytest.mark.solvers
@pytest.mark.slow
@pytest.mark.parametrize("name, inst", _instances(), ids=lambda x: x if isinstance(x, str) else "")
def test_backends_return_the_same_plan(name: str, inst: mo.Instance) -> None:
    """HiGHS, CBC, GLPK (and SCIP when installed) give identical (J, P, prefix cost, plan): the station MILP's tie-break is decoded
    canonically from its proven entry cost, not from the backend's own optimal point (8 of 17 instances
    differed, gridmap_far 30: prefix cost 28 / 2 / 27)."""
    if not (shutil.which("cbc") and shutil.which("glpsol")):
        pytest.skip("cbc and glpsol are installed by .ci/run (Debian coinor-cbc, glpk-utils)")
    solvers = ["highs", "cbc", "glpk"] + (["scip"] if backends.backend_available("scip") else [])
    rs = {s: mo.solve(inst, solver=s, price_of_opacity=False) for s in solvers}
    assert rs["highs"].stats["milp"]["complete"]
    # a backend stopped by the level's 4-s budget (CBC, on a loaded machine) proved less: compared only when not
    rs = {s: r for s, r in rs.items() if r.stats["milp"]["complete"]}
    keys = {s: _key(r) for s, r in rs.items()}
    assert len(set(keys.values())) == 1, keys
    ties = {r.stats["tie_breaks"]["prefix_cost"] for r in rs.values()}
    assert len(ties) == 1, ties


@pytest.mark.parametrize("path", ["models/grid_n5_s0.yaml", "models/road_n12_s0.yaml", "models/gridmap_far_n10_s0.yaml"])
def test_written_model_header_maps_its_optimum_to_the_answer(path: str, tmp_path: Any) -> None:
    """The exported model solved by highspy: floor(obj / K) is J_rho and obj mod K the entry cost the result
    reports (the header used to call it the plan's prefix cost, off by the steps the loop absorbs)."""
    import re

    import highspy

    out = tmp_path / "m.lp"
    r = mo.solve(mo.load_instance(path), write_model=str(out), price_of_opacity=False)
    head = " ".join(line.lstrip("\\ ") for line in out.read_text().splitlines()[:8])
    k = int(re.search(r"objective = (\d+)\*J", head).group(1))
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.readModel(str(out))
    h.run()
    j, entry = divmod(round(h.getInfo().objective_function_value), k)
    assert j == r.objective and entry == r.stats["milp"]["entry_cost"] == r.stats["milp"]["exported_entry_cost"]
    assert "entry cost" in head and "shortest prefix" in head
    assert r.plan.prefix_cost <= entry  # the plan's shortest prefix: never dearer than the entry it proves


@pytest.mark.parametrize("formulation", ["stations", "lazy", "decomposed", "monolithic", "sequence"])
def test_solve_time_is_positive_whenever_a_backend_ran(formulation: str) -> None:
    """Top-level solve_time was 0.0 for every default-engine result (and for sequence answers from the set
    relaxation) while a backend had run: it is the time spent in MILP backends, for every formulation."""
    inst = mo.load_instance("models/case_study.yaml")
    if formulation == "sequence":
        r = mo.solve(inst.with_options(observation="sequence"), price_of_opacity=False)
    else:
        r = mo.solve(inst, formulation=formulation, price_of_opacity=False)
    assert r.status == mo.Status.OPTIMAL
    assert 0 < r.solve_time <= r.wall_time
