"""Letter-synchronised pairs (reduce/letter_sync.py): ``J_rho ≤ λ`` refuted for every period, checked.

A refutation is a global claim, so it is checked against the exhaustive reference: no refuted level may hold a
plan the reference finds.  Where rho's walks are not fixed by their words the argument does not hold, and the
instances below show that the check is needed: without it the refutation would be wrong there.
"""

from __future__ import annotations

import networkx as nx
import pytest

import milp_opacity as mo
from milp_opacity.reduce import letter_sync
from milp_opacity.reduce.letter_sync import refute_level
from milp_opacity.ts.families import case_study_instance, family
from milp_opacity.ts.generators import random_cycle_instance, random_instance

RICH = dict(n_aps=4, p_unlabelled=0.1, extra_edges=3)


def _reference(inst: mo.Instance, loops: int = 8) -> mo.Result:
    return mo.solve(inst, method="reference", max_prefix_steps=4, max_loop_steps=loops, price_of_opacity=False)


def test_case_study_levels_below_eight_are_refuted_and_eight_is_not() -> None:
    inst = case_study_instance(observation="sequence")
    for level in range(1, 8):
        got = refute_level(inst, level)
        assert got.applicable and got.refuted, (level, got.reason)
    at8 = refute_level(inst, 8)  # from gather, upload is 1 away directly and 5 through recharge: two walks
    assert not at8.refuted and not at8.applicable and "does not fix its walk" in at8.reason


@pytest.mark.parametrize("k", [1, 3, 40])
def test_case_chain_is_proven_for_every_period(k: int) -> None:
    """The case study with every edge stretched into k + 1 hops: J = P = 8(k + 1), global, certified."""
    inst = family("case_chain_seq", k)
    assert refute_level(inst, 8 * (k + 1) - 1).refuted
    r = mo.solve(inst, time_limit=60, price_of_opacity=False)
    assert r.status is mo.Status.OPTIMAL and r.bounds == {} and r.certificate is not None and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period) == (8 * (k + 1), 8 * (k + 1)) and r.bound == r.plan.J_rho
    if k == 1:  # the reference, with room for the plan's 10-state loop, finds the same key
        ref = _reference(inst, loops=10)
        assert ref.plan is not None and (ref.plan.J_rho, ref.plan.period) == (16, 16)


def test_it_declines_where_it_cannot_argue() -> None:
    case = case_study_instance(observation="sequence")
    assert not refute_level(case.with_options(observation="set"), 5).applicable
    hidden = case.with_options(observable=["gather"], decoys=["recharge"])
    got = refute_level(hidden, 5)
    assert not got.applicable and "unobservable" in got.reason
    two = family("case_copies_seq", 2)  # two upload stations: a loop may visit both and read its word twice
    got = refute_level(two, 7)
    assert not got.applicable and not got.refuted


def _unchecked(arcs, nodes, letter, is_pi):  # type: ignore[no-untyped-def]
    """rho's side without the word-fixes-the-walk check (to show that the check is needed)."""
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from((x, y) for x, y, _, _ in arcs)
    part = {x: i for i, comp in enumerate(nx.strongly_connected_components(g)) for x in comp}
    return [(x, y, w) for x, y, w, _ in arcs if part[x] == part[y]]


@pytest.mark.parametrize(("seed", "rich", "why"), [
    (174, True, "is shown by"),  # two states show the π letter: rho = q0 q4 q2 (q3 q4)^ω reads (d ·)^2 per loop
    (2358, True, "is shown by"),
    (1688, False, "does not fix its walk"),  # from q3, two walks show c next
])
def test_the_check_is_needed(monkeypatch: pytest.MonkeyPatch, seed: int, rich: bool, why: str) -> None:
    inst = (random_instance(seed + 5000, n_states=5, observation="sequence", **RICH) if rich
            else random_instance(seed, n_states=4 + seed % 3, observation="sequence"))
    ref = _reference(inst)
    assert ref.plan is not None
    level = int(ref.plan.J_rho)  # the reference's plan has J_rho = level: refuting it would be wrong
    got = refute_level(inst, level)
    assert not got.refuted and not got.applicable  # (by the early exit at a π state, or the full check)
    monkeypatch.setattr(letter_sync, "EARLY_EXIT", False)
    got = refute_level(inst, level)
    assert not got.refuted and not got.applicable and why in got.reason  # the full check
    monkeypatch.setattr(letter_sync, "_deterministic_parts", _unchecked)
    assert refute_level(inst, level).refuted  # the argument alone would claim it


def _draws(n: int) -> list[tuple[str, mo.Instance]]:
    out: list[tuple[str, mo.Instance]] = []
    for s in range(n):
        out.append((f"random {s}", random_instance(s, n_states=4 + s % 3, observation="sequence")))
        out.append((f"rich {s}", random_instance(s + 5000, n_states=5, observation="sequence", **RICH)))
        out.append((f"cycles {s}", random_cycle_instance(s).with_options(observation="sequence")))
    return out


@pytest.mark.slow
def test_refutations_never_meet_a_reference_plan() -> None:
    """360 draws (plain, rich-letter, long-period): every refuted level lies below the reference's J_rho.

    A scratch run of 1,600 draws (also the other generator's, π made observable) found no violation."""
    refuted_below = checked = 0
    for name, inst in _draws(120):
        ref = _reference(inst)
        if ref.plan is None:
            continue
        j = int(ref.plan.J_rho)
        for level in range(max(1, j - 4), j + 2):
            got = refute_level(inst, level)
            checked += 1
            assert not (got.refuted and level >= j), (name, level, j, got.reason)
            refuted_below += got.refuted
    assert checked >= 300 and refuted_below >= 50, (checked, refuted_below)


def test_a_lazy_plan_above_its_bound_is_settled_after_the_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the step before the search (switched off here), the lazy engine ends with J = 8 within a period
    bound; the same test after it makes that answer global (sequence_floor.letter_sync_after)."""
    from milp_opacity.engines.sequence import relaxation as sequence_floor

    monkeypatch.setattr(sequence_floor, "_letter_sync", lambda *a, **kw: False)
    inst = case_study_instance(observation="sequence")
    r = mo.solve(inst, method="milp", price_of_opacity=False)
    assert r.status is mo.Status.OPTIMAL and r.bounds == {} and r.bound == 8 and r.certificate.ok
    assert (r.plan.J_rho, r.plan.period) == (8, 8) and r.stats["letter_sync"]["refuted"]
    assert "for every period" in r.message
