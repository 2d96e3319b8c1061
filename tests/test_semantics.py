"""Run semantics (docs/semantics.md: runs, observations), the product, and the certificate checker (opacity, the certificate checker) on hand-computed cases.

Case study weights (docs/semantics.md): q0→q1 1, q1→q0 1, q0→q2 2, q2→q1 1, q2→q3 2,
q3→q0 2; labels q1 upload, q2 gather, q3 recharge.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import spot

import milp_opacity as mo
from milp_opacity.buchi.translate import buchi
from milp_opacity.certify.checker import CONDITIONS, certify
from milp_opacity.product.product import build_product
from milp_opacity.runs.lasso import Lasso, canonical, primitive_root_length
from milp_opacity.runs.semantics import (
    ObsWord,
    gaps,
    loop_weight,
    observed_set,
    observed_word,
    period,
    prefix_cost,
    run_prefix_cost,
    satisfies,
    surveillance_cost,
)
from milp_opacity.solvers.plan_builder import build_plan

G, U, R = frozenset({"gather"}), frozenset({"upload"}), frozenset({"recharge"})
RHO = Lasso([], ["q0", "q2", "q1", "q0", "q1", "q0", "q1"])  # the paper's answer (docs/semantics.md)
XI = Lasso([], ["q0", "q2", "q3", "q0", "q1"])
SHORT = Lasso([], ["q0", "q2", "q1"])  # the unconstrained optimum, period 4
DOUBLE = Lasso([], ["q0", "q2", "q1", "q0", "q2", "q1"])  # SHORT written twice: still period 4


# ---------------------------------------------------------------------------
# costs, periods, observations


def test_loop_weights_and_periods(case_study: mo.Instance) -> None:
    assert loop_weight(case_study, SHORT.loop) == 4
    assert loop_weight(case_study, DOUBLE.loop) == 8
    assert period(case_study, SHORT) == 4
    assert period(case_study, DOUBLE) == 4  # primitive root (q0 q2 q1), not the written loop
    assert period(case_study, RHO) == 8
    assert period(case_study, XI) == 8
    assert period(case_study, Lasso([], ["q0", "q1"] * 3)) == 2


def test_surveillance_cost_by_hand(case_study: mo.Instance) -> None:
    # RHO: times q0 0, q2 2, q1 3, q0 4, q1 5, q0 6, q1 7, wrap at 8: upload gaps 2, 2, 4
    assert gaps(case_study, RHO.loop, "upload") == [2, 2, 4]
    assert surveillance_cost(case_study, RHO, "upload") == 4
    assert surveillance_cost(case_study, RHO, "gather") == 8  # one visit per loop: J = loop weight
    assert surveillance_cost(case_study, RHO, "recharge") == math.inf
    # XI: q0 0, q2 2, q3 4, q0 6, q1 7, wrap at 8
    assert surveillance_cost(case_study, XI, "upload") == 8
    assert surveillance_cost(case_study, XI, "recharge") == 8
    assert surveillance_cost(case_study, DOUBLE, "upload") == 4  # gaps 4, 4
    assert surveillance_cost(case_study, SHORT, "upload") == 4
    # the prefix does not count for J
    assert surveillance_cost(case_study, Lasso(["q0", "q2"], ["q1", "q0"]), "gather") == math.inf


def test_prefix_costs(case_study: mo.Instance) -> None:
    lasso = Lasso(["q0", "q2"], ["q1", "q0"])
    assert prefix_cost(case_study, lasso) == 3  # q0 -2-> q2 -1-> q1
    assert prefix_cost(case_study, SHORT) == 0
    # the same run written with a longer prefix has the same run prefix cost
    assert run_prefix_cost(case_study, Lasso(["q0"], ["q2", "q1", "q0"])) == 0
    assert prefix_cost(case_study, Lasso(["q0"], ["q2", "q1", "q0"])) == 2


def test_observed_set_includes_prefix(case_study: mo.Instance) -> None:
    assert observed_set(case_study, RHO) == {"gather", "upload"}
    assert observed_set(case_study, XI) == {"gather", "upload"}  # recharge is unobservable
    assert observed_set(case_study, Lasso([], ["q0", "q1"])) == {"upload"}
    assert observed_set(case_study, Lasso(["q0", "q2"], ["q1", "q0"])) == {"gather", "upload"}


def test_observed_word(case_study: mo.Instance) -> None:
    seq = case_study.with_options(observation="sequence")
    # RHO letters: ∅ g u ∅ u ∅ u -> (g u u u)^ω ; XI: ∅ g ∅ ∅ u -> (g u)^ω
    assert observed_word(seq, RHO) == ObsWord((), (G, U, U, U))
    assert observed_word(seq, XI) == ObsWord((), (G, U))
    assert observed_word(seq, DOUBLE) == ObsWord((), (G, U))  # canonical: primitive loop
    # prefix g, then u forever: the prefix's last letter is absorbed into the loop
    assert observed_word(seq, Lasso(["q0", "q2"], ["q1", "q0"])) == ObsWord((G,), (U,))
    assert observed_word(seq, Lasso(["q0", "q1", "q0", "q2"], ["q1", "q0"])) == ObsWord((U, G), (U,))
    # a loop with no observable state: a finite word
    inst = case_study.with_options(observable=["gather"], observation="sequence", decoys=["recharge"])
    word = observed_word(inst, Lasso(["q0", "q2", "q1"], ["q0", "q1"]))
    assert word.finite and word == ObsWord((G,), ())
    assert str(word) == "{gather}"


def test_satisfaction_by_spot(case_study: mo.Instance) -> None:
    assert satisfies(case_study, case_study.mission, RHO)
    assert satisfies(case_study, case_study.decoy_mission("recharge"), XI)
    assert not satisfies(case_study, case_study.decoy_mission("recharge"), RHO)
    assert not satisfies(case_study, case_study.mission, Lasso([], ["q0", "q1"]))
    assert not satisfies(case_study, case_study.mission, Lasso(["q0", "q2"], ["q1", "q0"]))  # gather only once


# ---------------------------------------------------------------------------
# lassos


def test_primitive_root_length() -> None:
    assert primitive_root_length(["a", "b", "a", "b"]) == 2
    assert primitive_root_length(["a", "b", "a"]) == 3
    assert primitive_root_length(["a"] * 5) == 1
    assert primitive_root_length(list(DOUBLE.loop)) == 3


@pytest.mark.parametrize(
    ("lasso", "expected"),
    [
        (DOUBLE, Lasso([], ["q0", "q2", "q1"])),
        (Lasso(["q0"], ["q2", "q1", "q0"]), Lasso([], ["q0", "q2", "q1"])),  # a rotated loop, prefix absorbed
        (Lasso(["q0", "q1"], ["q0", "q1"]), Lasso([], ["q0", "q1"])),
        (Lasso(["q0", "q2", "q1"], ["q0", "q1"]), Lasso(["q0", "q2"], ["q1", "q0"])),
        (Lasso(["q0", "q2", "q1"], ["q0", "q1", "q0", "q1"]), Lasso(["q0", "q2"], ["q1", "q0"])),
        (RHO, RHO),
    ],
)
def test_canonical_form(lasso: Lasso, expected: Lasso) -> None:
    assert canonical(lasso) == expected
    assert canonical(canonical(lasso)) == expected
    # the same infinite run
    assert lasso.unroll(40) == expected.unroll(40)


def test_lasso_dict_round_trip() -> None:
    lasso = Lasso(["q0", "q2"], ["q1", "q0"])
    assert Lasso.from_dict(lasso.to_dict()) == lasso
    assert str(lasso) == "q0 q2 (q1 q0)^ω"
    with pytest.raises(mo.PlanError):
        Lasso.from_dict({"prefix": []})


# ---------------------------------------------------------------------------
# the product against Spot


def _spot_sizes(formula: str) -> tuple[int, int, int]:
    aut = spot.translate(spot.formula(formula), "Buchi", "state-based", "small", "high")
    acc = sum(1 for s in range(aut.num_states()) if aut.state_is_accepting(s))
    return aut.num_states(), aut.num_edges(), acc


@pytest.mark.parametrize("which", ["mission", "decoy"])
def test_product_sizes_against_spot(case_study: mo.Instance, which: str) -> None:
    formula = case_study.mission if which == "mission" else case_study.decoy_mission("recharge")
    b_states, b_edges, b_acc = _spot_sizes(formula)
    aut = buchi(formula)
    assert (aut.num_states, aut.num_edges, len(aut.accepting)) == (b_states, b_edges, b_acc)
    prod = build_product(case_study, formula)
    q, d = case_study.num_states, case_study.num_edges
    assert 0 < prod.num_states <= q * b_states
    assert prod.num_edges <= d * b_edges
    assert len(prod.accepting) <= q * b_acc
    assert all(s in case_study.states and 0 <= b < b_states for s, b in prod.nodes)
    # recompute the reachable product independently: same node set, same edge set
    start = {(case_study.initial, b) for b in aut.successors(aut.initial, case_study.label(case_study.initial))}
    seen, todo, edges = set(start), list(start), set()
    while todo:
        s, b = todo.pop()
        for t in case_study.successors[s]:
            for b2 in aut.successors(b, case_study.label(t)):
                edges.add(((s, b), (t, b2)))
                if (t, b2) not in seen:
                    seen.add((t, b2))
                    todo.append((t, b2))
    assert set(prod.nodes) == seen
    assert {(prod.nodes[u], prod.nodes[v]) for u, v in prod.edges()} == edges
    assert {prod.nodes[v] for v in prod.initial} == start
    assert {prod.nodes[v] for v in prod.accepting} == {(s, b) for s, b in seen if b in aut.accepting}
    # product edges carry the TS weights
    for u, v in prod.edges():
        assert prod.weight(u, v) == case_study.weight(prod.ts_state(u), prod.ts_state(v))


# ---------------------------------------------------------------------------
# the certificate checker


def test_paper_answer_certifies(case_study: mo.Instance) -> None:
    plan = build_plan(case_study, RHO, XI, "recharge")
    assert (plan.J_rho, plan.period, plan.k, plan.J_xi_pi, plan.J_xi_gamma) == (4, 8, 1, 8, 8)
    assert plan.observation == {"gather", "upload"}
    cert = certify(case_study, plan)
    assert cert.ok, str(cert)
    assert cert.failures == []
    assert cert.computed["period"] == cert.computed["xi_period"] == 8
    assert "OK" in str(cert)


def test_paper_answer_any_rotation_certifies(case_study: mo.Instance) -> None:
    rot = Lasso(["q0", "q2"], ["q1", "q0", "q1", "q0", "q1", "q0", "q2"])
    assert certify(case_study, build_plan(case_study, rot, XI, "recharge")).ok


def failed(inst: mo.Instance, plan: mo.Plan) -> set[str]:
    cert = certify(inst, plan)
    assert not cert.ok
    assert all(f.condition in CONDITIONS and f.message for f in cert.failures)
    return set(cert.failed_conditions)


def test_wrong_observation_sequence_model(case_study: mo.Instance) -> None:
    seq = case_study.with_options(observation="sequence")
    # same set E, but the words differ: (g u u u)^ω versus (g u)^ω
    assert failed(seq, build_plan(seq, RHO, XI, "recharge")) == {"same_observation"}


def test_wrong_observation_set_model(case_study: mo.Instance) -> None:
    # make recharge's state also show an observable 'camera': then E(xi) has it and E(rho) does not
    d = case_study.to_dict()
    d["states"]["q3"] = ["recharge", "camera"]
    inst = mo.Instance(**{**d, "observable": ["gather", "upload", "camera"]})
    assert failed(inst, build_plan(inst, RHO, XI, "recharge")) == {"same_observation"}


def test_unequal_period(case_study: mo.Instance) -> None:
    assert failed(case_study, build_plan(case_study, SHORT, XI, "recharge")) == {"equal_period"}


def test_ratio_not_integral(case_study: mo.Instance) -> None:
    # xi: q0 0, q2 2, q3 4, q0 6, q1 7, q0 8, q1 9, wrap 10: J_xi(pi) = 8, J_xi(gamma) = 10
    xi = Lasso([], ["q0", "q2", "q3", "q0", "q1", "q0", "q1"])
    rho = Lasso([], ["q0", "q2", "q1"] + ["q0", "q1"] * 3)  # period 10, primitive
    plan = build_plan(case_study, rho, xi, "recharge")
    assert (plan.J_xi_pi, plan.J_xi_gamma, plan.k, plan.period) == (8, 10, None, 10)
    assert failed(case_study, plan) == {"harmonic_decoy"}


def test_xi_never_visits_gamma(case_study: mo.Instance) -> None:
    cert = certify(case_study, build_plan(case_study, RHO, RHO, "recharge"))
    assert set(cert.failed_conditions) == {"xi_satisfies_decoy_mission", "harmonic_decoy"}
    msg = next(f.message for f in cert.failures if f.condition == "xi_satisfies_decoy_mission")
    assert "never visits 'recharge'" in msg


def test_rho_not_satisfying_phi(case_study: mo.Instance) -> None:
    # phi' = phi & F recharge: the paper's rho never recharges, its decoy does
    inst = case_study.with_options(formula="GF gather & GF upload & F recharge")
    assert failed(inst, build_plan(inst, RHO, XI, "recharge")) == {"rho_satisfies_mission"}
    # in the case study itself a rho that never gathers also has the wrong period
    bad = build_plan(case_study, Lasso(["q0", "q2", "q1"], ["q0", "q1"]), XI, "recharge")
    assert {"rho_satisfies_mission", "equal_period"} == failed(case_study, bad)


def test_non_primitive_loop_true_period_differs(case_study: mo.Instance) -> None:
    # (q0 q2 q1 q0 q2 q1) weighs 8 as written, but its period is 4: not a solution (docs/semantics.md)
    plan = build_plan(case_study, DOUBLE, XI, "recharge")
    assert plan.period == 4
    assert failed(case_study, plan) == {"equal_period"}
    # the same plan with the loop kept as written and the naive period claimed
    claimed = dataclasses.replace(plan, rho=DOUBLE, period=8)
    cert = certify(case_study, claimed)
    assert set(cert.failed_conditions) == {"equal_period", "claimed_values"}
    assert any("period = 8" in f.message and "4" in f.message for f in cert.failures)


@pytest.mark.parametrize(
    ("field", "value"),
    [("J_rho", 3), ("period", 7), ("k", 2), ("J_xi_pi", 16), ("J_xi_gamma", 4), ("prefix_cost", 5),
     ("observation", frozenset({"upload"}))],
)
def test_wrong_claimed_numbers(case_study: mo.Instance, field: str, value: object) -> None:
    plan = dataclasses.replace(build_plan(case_study, RHO, XI, "recharge"), **{field: value})
    cert = certify(case_study, plan)
    assert cert.failed_conditions == ["claimed_values"]
    assert field in cert.failures[0].message


def test_structural_failures(case_study: mo.Instance) -> None:
    good = build_plan(case_study, RHO, XI, "recharge")
    not_an_edge = dataclasses.replace(good, rho=Lasso([], ["q0", "q3"]))
    assert failed(case_study, not_an_edge) == {"rho_is_run"}
    wrong_start = dataclasses.replace(good, xi=Lasso([], ["q1", "q0"]))
    assert failed(case_study, wrong_start) == {"xi_is_run"}
    unknown_state = dataclasses.replace(good, xi=Lasso([], ["q0", "q7"]))
    assert failed(case_study, unknown_state) == {"xi_is_run"}
    assert failed(case_study, dataclasses.replace(good, gamma="gather")) == {"gamma_is_decoy"}
    assert failed(case_study, dataclasses.replace(good, xi=None)) == {"xi_is_run"}


def test_run_only_certificate(case_study: mo.Instance) -> None:
    plan = build_plan(case_study, SHORT)
    assert not plan.opaque
    assert certify(case_study, plan, opacity=False).ok
    assert certify(case_study, plan).failed_conditions == ["xi_is_run"]


def test_certificate_serializes(case_study: mo.Instance) -> None:
    import json

    cert = certify(case_study, build_plan(case_study, RHO, RHO, "recharge"))
    text = json.dumps(cert.to_dict())
    assert '"inf"' in text and '"harmonic_decoy"' in text
    plan = build_plan(case_study, RHO, XI, "recharge")
    assert mo.Plan.from_dict(json.loads(json.dumps(plan.to_dict()))).to_dict() == plan.to_dict()


def test_a_run_that_is_its_own_decoy_is_measured_once_with_the_same_numbers(case_study: mo.Instance) -> None:
    """rho = xi (the sequence answer of docs/semantics.md): the builder and the checker measure the lasso once;
    the numbers are those of the same run written as another lasso (measured separately), claims still checked."""
    seq = case_study.with_options(observation="sequence")
    same = build_plan(seq, XI, XI, "recharge")
    assert (same.J_rho, same.period, same.k, same.J_xi_pi, same.J_xi_gamma, same.xi_period) == (8, 8, 1, 8, 8, 8)
    rotated = Lasso(["q0", "q2"], ["q3", "q0", "q1", "q0", "q2"])  # the same run, not the same lasso
    other = build_plan(seq, XI, rotated, "recharge")
    assert dataclasses.asdict(other) == dataclasses.asdict(same)
    cert, ref = certify(seq, same), certify(seq, dataclasses.replace(same, xi=rotated))
    assert cert.ok and ref.ok and cert.computed == ref.computed
    for field, value in (("J_xi_pi", 4), ("xi_period", 4), ("J_xi_gamma", 16)):
        assert failed(seq, dataclasses.replace(same, **{field: value})) == {"claimed_values"}
