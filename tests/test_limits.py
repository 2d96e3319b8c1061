"""Time limits in every phase, budgets, weight scaling and bitset guards (resource cliffs)."""

from __future__ import annotations

import copy
import random
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

import milp_opacity as mo
from milp_opacity import limits
from milp_opacity.buchi.translate import buchi
from milp_opacity.engines import decoy_search
from milp_opacity.engines.decoy_search import BitsetTooLarge, inadmissible_intervals
from milp_opacity.product.product import build_product

ROOT = Path(__file__).resolve().parent.parent
CASE = yaml.safe_load((ROOT / "models" / "case_study.yaml").read_text())
CASE.pop("expected")


def case(**changes: Any) -> mo.Instance:
    d = copy.deepcopy(CASE)
    d.update(changes)
    return mo.Instance(**d)


# ---- the Deadline helper ------------------------------------------------------------------
def test_deadline_api() -> None:
    assert limits.Deadline.after(None).left() is None and not limits.NO_DEADLINE.expired()
    limits.NO_DEADLINE.check("anything")
    past = limits.Deadline.after(0)
    assert past.expired() and past.left() == 0
    with pytest.raises(limits.TimeLimitReached) as info:
        past.check("product construction")
    assert info.value.phase == "product construction"
    soon, later = limits.Deadline.after(1), limits.Deadline.after(100)
    with limits.active(later):
        with limits.active(soon) as inner:
            assert inner is soon and limits.current() is soon
        with limits.active(limits.NO_DEADLINE) as inner:
            assert inner is later  # a nested block never extends the deadline
    assert limits.current() is limits.NO_DEADLINE


def test_product_construction_stops_at_the_deadline() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n12_s0.yaml")
    buchi(inst.mission)  # translated before: the deadline then stops the product itself
    with limits.active(limits.Deadline.after(0)), pytest.raises(limits.TimeLimitReached) as info:
        build_product(inst, inst.mission)
    assert info.value.phase == "product construction"


@pytest.mark.parametrize("method", ["milp", "reference", "enumeration"])
def test_time_limit_covers_the_automaton_of_a_huge_formula(method: str) -> None:
    """``X``×3000 takes Spot ~10-30 s to translate; before, --time-limit 2 returned after 31.6 s."""
    inst = case(formula="X" * 3000 + " gather")
    t0 = time.perf_counter()
    res = mo.solve(inst, method, time_limit=1)
    elapsed = time.perf_counter() - t0
    assert res.status == mo.Status.UNKNOWN and res.termination == mo.Termination.TIME_LIMIT
    assert res.stats["stopped_in"] == "automaton translation"
    assert elapsed < 8, f"the limit is 1 s, the translation alone takes > 10 s; took {elapsed:.1f} s"


def test_search_phase_is_named() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n12_s0.yaml")
    res = mo.solve(inst, "reference", time_limit=0.05, max_loop_steps=12, max_prefix_steps=6)
    assert res.status == mo.Status.UNKNOWN and res.stats["stopped_in"] == "reference search"


def test_reference_run_budget_is_unknown_not_infeasible() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n12_s0.yaml")
    res = mo.solve(inst, "reference", max_runs=5000, max_loop_steps=12)
    assert res.status == mo.Status.UNKNOWN and res.termination == mo.Termination.BUDGET_LIMIT
    assert "max_runs=5000" in res.message and res.bounds == {}


# ---- weights divided by their gcd ------------------------------------------------------------
@pytest.mark.parametrize("method", ["milp", "reference", "enumeration", "unconstrained"])
def test_scaled_weights_give_the_scaled_answer(method: str) -> None:
    base = mo.solve(case(), method)
    big = case(edges=[[s, t, w * 1000] for s, t, w in CASE["edges"]])
    res = mo.solve(big, method)
    assert res.status == base.status and res.stats["weight_scale"] == 1000
    assert res.objective == 1000 * base.objective and res.J_star == 1000 * base.J_star
    assert res.plan is not None and res.plan.rho == base.plan.rho and res.plan.period == 1000 * base.plan.period
    assert res.certificate.ok and res.plan.prefix_cost == 1000 * base.plan.prefix_cost
    assert res.bound == 1000 * base.bound


def test_time_valued_options_and_bounds_are_scaled() -> None:
    big = case(edges=[[s, t, w * 1000] for s, t, w in CASE["edges"]])
    res = mo.solve(big, "milp", max_period=7999)  # the optimum has P = 8000
    assert res.status == mo.Status.INFEASIBLE_WITHIN_BOUNDS
    assert res.bounds == {"max_period": 7000}  # P ≤ 7999 ⇔ P ≤ 7000 here: every period is a multiple of 1000
    ok = mo.solve(big, "milp", max_period=8000)
    assert ok.status.is_optimal and ok.objective == 4000


def _in_3_gib(body: str) -> None:
    """Run ``body`` in a fresh Python with its address space capped at 3 GiB, the case study's dict as ``d``."""
    code = (
        "import random, resource, yaml, milp_opacity as mo\n"
        "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
        f"d = yaml.safe_load(open({str(ROOT / 'models' / 'case_study.yaml')!r})); d.pop('expected')\n" + body
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_one_huge_weight_stays_in_memory() -> None:
    """Before: one weight of 10^18 exhausted memory in the weight bitsets (decoy_search._reach)."""
    _in_3_gib(
        "d['edges'][4][2] = 10**18\n"
        "for f in ('stations', 'lazy'):\n"
        "    r = mo.solve(mo.Instance(**d), 'milp', time_limit=30, formulation=f)\n"
        "    assert not r.status.is_infeasible or r.bounds, r.status\n"
        "print(r.status.value)\n"
    )


def test_every_weight_near_a_trillion_stays_in_memory() -> None:
    """Before: weights of 10^12 with gcd 1 asked the decoy search for a 10^13-bit array (MemoryError, exit 3)."""
    _in_3_gib(
        "rng = random.Random(7)\n"
        "for e in d['edges']:\n"
        "    e[2] = rng.randrange(10**12, 2 * 10**12)\n"
        "r = mo.solve(mo.Instance(**d), 'milp', time_limit=30)\n"
        "assert not r.status.is_infeasible or r.bounds, r.status\n"
        "assert r.plan is None or mo.certify(mo.Instance(**d), r.plan).ok\n"
        "print(r.status.value)\n"
    )


def test_bitsets_beyond_the_budget_are_refused() -> None:
    inst = case()
    prod = build_product(inst, inst.mission)
    from milp_opacity.formulation.lifted import plain_loop_graph

    with pytest.raises(BitsetTooLarge):
        decoy_search.admissible_decoy_periods(prod, plain_loop_graph(prod), frozenset({"gather", "upload"}),
                                              decoy_search.MAX_BITSET_BITS, ["recharge"], 2)


def _naive_intervals(bits: int, hi: int) -> list[tuple[int, int]]:
    out, start = [], None
    for p in range(1, hi + 2):
        free = p <= hi and not (bits >> p) & 1
        if free and start is None:
            start = p
        elif not free and start is not None:
            out.append((start, p - 1))
            start = None
    return out


def test_inadmissible_intervals_match_the_definition() -> None:
    rng = random.Random(7)
    for _ in range(300):
        hi = rng.randint(0, 90)
        bits = rng.getrandbits(hi + 3) & rng.getrandbits(hi + 3)
        assert inadmissible_intervals(bits, hi) == _naive_intervals(bits, hi), (bin(bits), hi)


def _chain_hoa(n: int) -> str:
    """A Büchi automaton of ``n`` states over gather/upload whose product with GF pi & GF recharge Spot needs
    seconds to simplify (about 6 s at n = 1000): a mission that cannot be interrupted in-process."""
    lines = ["HOA: v1", f"States: {n}", "Start: 0", 'AP: 2 "gather" "upload"', "acc-name: Buchi",
             "Acceptance: 1 Inf(0)", "--BODY--"]
    for i in range(n):
        lines.append(f"State: {i}" + (" {0}" if i == n - 1 else ""))
        lines += ["[1] 0"] if i == n - 1 else [f"[t] {i + 1}", f"[0] {(i * 7 + 3) % n}"]
    return "\n".join(lines + ["--END--"]) + "\n"


def test_the_hoa_product_in_a_subprocess_is_the_same_automaton(monkeypatch: pytest.MonkeyPatch) -> None:
    """Under a deadline a large HOA mission's product is simplified in a killable subprocess: same answer."""
    from milp_opacity.buchi import translate

    inst = case(formula="true", mission_hoa=_chain_hoa(6))
    here = mo.solve(inst, time_limit=60)
    translate.clear_caches()
    monkeypatch.setattr(translate, "SMALL_PRODUCT", 0)
    there = mo.solve(inst, time_limit=60)
    assert here.status == there.status and here.objective == there.objective
    assert (here.plan is None) == (there.plan is None)
    if here.plan is not None:
        assert here.plan.period == there.plan.period and mo.certify(inst, there.plan).ok


@pytest.mark.slow
def test_a_large_hoa_mission_holds_the_time_limit(tmp_path: Path) -> None:
    """Before: a 1,000-state HOA mission ran 16.6 s under --time-limit 10 (Spot's simplification and J* after it
    were outside every clock); a 5,000-state one ran out of memory after minutes."""
    hoa = tmp_path / "m.hoa"
    hoa.write_text(_chain_hoa(1000))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "milp_opacity.cli", "solve", str(ROOT / "models" / "case_study.yaml"),
                           "--formula", "true", "--mission-hoa", str(hoa), "--time-limit", "6", "-q"],
                          capture_output=True, text=True, timeout=120)
    elapsed = time.perf_counter() - t0
    assert "Traceback" not in proc.stderr
    assert proc.returncode in (0, 1, 4, 5, 6), proc.stderr
    assert elapsed <= 6 * 1.1 + 2, f"--time-limit 6 held within 10 % + 2 s; took {elapsed:.1f} s"
