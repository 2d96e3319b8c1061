"""The planner in worker pools and services: pickling, threads, no fork, caches a service can clear."""

from __future__ import annotations

import copy
import multiprocessing
import pickle
import re
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import spot

import milp_opacity as mo
from milp_opacity import limits
from milp_opacity.buchi import translate
from milp_opacity.product.product import build_product
from milp_opacity.ts.families import family

ROOT = Path(__file__).resolve().parents[1]
MODELS = ["case_study_x3_chain", "grid_n5_s0", "gridmap6_random_n10_s0", "gridmap_far_n10_s0",
          "gridmap_spur_n10_s0", "road_n12_s0"]
FAMILIES = [("gridmap_far", 4, 1), ("roadmap_random", 12, 2)]


def _instances() -> list[mo.Instance]:
    return [mo.load_instance(ROOT / "models" / f"{m}.yaml") for m in MODELS] + [family(*f) for f in FAMILIES]


def _answer(r: mo.Result) -> tuple[Any, ...]:
    """What must not depend on where the solve ran: status, J, price of opacity, prefix cost, the plan itself."""
    plan = r.plan
    return (r.status, r.objective, r.price_of_opacity, plan.prefix_cost if plan else None,
            plan.to_dict() if plan else None)


def solve_answer(inst: mo.Instance) -> tuple[Any, ...]:
    """Module level: a spawned worker imports it."""
    return _answer(mo.solve(inst))


def _round_trips(obj: Any) -> list[Any]:
    return [pickle.loads(pickle.dumps(obj)), copy.deepcopy(obj), copy.copy(obj)]


def test_instance_result_and_plan_pickle_and_copy_before_and_after_a_solve() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n5_s0.yaml")
    for other in _round_trips(inst):
        assert other.to_dict() == inst.to_dict() and other.content_hash() == inst.content_hash()
    r = mo.solve(inst)
    assert any(k.startswith("product:") for k in inst._cache)  # the solve left Spot objects on the instance
    for other in _round_trips(inst):
        assert other.to_dict() == inst.to_dict()
        assert other._cache.get("expected") == inst._cache.get("expected")  # the file's metadata travels
        assert not any(k.startswith("product:") for k in other._cache)
        assert _answer(mo.solve(other)) == _answer(r)  # built again on first use
    for other in _round_trips(r):
        assert _answer(other) == _answer(r)
    for plan in _round_trips(r.plan):
        assert plan == r.plan and mo.certify(inst, plan).ok


def test_one_instance_solved_from_four_threads() -> None:
    """Before: a Pyomo TeeStream exception killed the process, or its reader threads hung."""
    inst = mo.load_instance(ROOT / "models" / "road_n12_s0.yaml")
    with ThreadPoolExecutor(4) as pool:
        answers = [f.result(timeout=120) for f in [pool.submit(solve_answer, inst) for _ in range(4)]]
    assert answers[0][0] == mo.Status.OPTIMAL and all(a == answers[0] for a in answers)
    assert answers[0] == solve_answer(copy.deepcopy(inst))


def test_lazy_caches_are_built_once_under_threads() -> None:
    inst = mo.load_instance(ROOT / "models" / "grid_n5_s0.yaml")
    with ThreadPoolExecutor(4) as pool:
        products = list(pool.map(lambda _: build_product(inst, inst.mission), range(8)))
    assert all(p is products[0] for p in products)


@pytest.mark.slow
def test_pools_give_the_serial_answers() -> None:
    """Eight instances, each solved serially first: the solved instances then go to spawned processes and threads."""
    insts = _instances()
    serial = [solve_answer(i) for i in insts]
    assert all(a[0].is_global for a in serial)  # optimal, optimal_jp or infeasible
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert list(pool.map(solve_answer, insts, timeout=300)) == serial
    with ThreadPoolExecutor(4) as pool:
        assert list(pool.map(solve_answer, insts, timeout=300)) == serial


def test_clear_caches_frees_memos_and_keeps_answers() -> None:
    inst = mo.load_instance(ROOT / "models" / "road_n5_s0.yaml")
    before = solve_answer(inst)
    assert translate.buchi.cache_info().currsize > 0
    mo.clear_caches(inst)
    assert translate.buchi.cache_info().currsize == 0 and translate.parse_formula.cache_info().currsize == 0
    assert not any(k.startswith(("product:", "synthesizer:")) for k in inst._cache)
    assert inst._cache.get("expected") is not None  # metadata is not a cache
    assert solve_answer(inst) == before


def test_hoa_registry_is_bounded_and_an_instance_in_use_re_registers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(translate, "HOA_KEEP", 3)
    texts = [spot.translate(f"GF p{i}").to_str("hoa") + "\n" for i in range(5)]
    tokens = [translate.hoa_token(t) for t in texts]
    assert len(translate._HOA) == 3
    with pytest.raises(mo.FormulaError, match="has not loaded"):
        translate.buchi(f"{tokens[0]} & GF p0")
    translate.hoa_token(texts[0])
    assert translate.buchi(f"{tokens[0]} & GF p0").num_states >= 1


def test_no_fork_in_the_library() -> None:
    """Forking a threaded process is unsafe, and not the default on Windows or macOS."""
    hits = [f"{p.relative_to(ROOT)}:{n}" for p in (ROOT / "milp_opacity").rglob("*.py")
            for n, line in enumerate(p.read_text().splitlines(), 1) if re.search(r"\bfork\b|os\.fork\(", line)]
    assert hits == []


def test_translation_in_a_subprocess_under_a_deadline() -> None:
    text = "X" * 50 + ' "zoné" & GF b'  # a proposition name outside ASCII crosses the pipe too
    f = translate.parse_formula(text)
    assert spot.length(f) > translate.SMALL_FORMULA  # takes the subprocess path
    with limits.active(limits.Deadline.after(60)):
        aut = translate._translate(f, text)
    assert spot.are_equivalent(aut, spot.translate(f, *translate.TRANSLATION))
    slow = "X" * 3000 + " a"
    t0 = time.monotonic()
    with limits.active(limits.Deadline.after(0.5)), pytest.raises(limits.TimeLimitReached):
        translate._translate(translate.parse_formula(slow), slow)
    assert time.monotonic() - t0 < 5


def test_the_main_threads_watchdog_does_not_stop_other_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    fired = limits._WATCHDOG_FIRED
    monkeypatch.setattr(limits, "_WATCHDOG_FIRED", type(fired)())
    limits._WATCHDOG_FIRED.set()
    with pytest.raises(limits.TimeLimitReached):
        limits.stop_if_interrupted()
    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(limits.stop_if_interrupted).result() is None
