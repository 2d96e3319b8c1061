"""The MILP under the ``sequence`` intruder: the golden answer, conjugate loop words, prefixes, safe cuts."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import milp_opacity as mo
from milp_opacity.buchi.translate import accepts_lasso
from milp_opacity.decode.prefix import cheapest_prefix_for_word
from milp_opacity.engines.decoy_search import single_visit_decoy
from milp_opacity.engines.reference import enumerate_runs
from milp_opacity.engines.sequence import oracle as milp_sequence
from milp_opacity.formulation.lifted import plain_loop_graph
from milp_opacity.product.product import build_product
from milp_opacity.runs.lasso import Lasso, canonical, rotations_equal
from milp_opacity.runs.semantics import ObsWord, observed_word, period, surveillance_cost
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.synthesizer.word import (
    FreeTracker,
    WordTracker,
    conjugacy_class,
    decoy_base,
    loop_future,
    plan_word_product,
    word_product,
)
from milp_opacity.ts.families import family
from milp_opacity.ts.generators import random_instance
from tests.conftest import MODELS

G, U = frozenset({"gather"}), frozenset({"upload"})


def rotation_instance() -> mo.Instance:
    """rho = q0 (qa qb qc)^ω reads (g u)^ω from its loop's start; its only decoy q0 qa2 (qb qr qa)^ω reads
    g (u g)^ω: the same word only after the decoy's prefix letter is rolled into its loop (a rotation)."""
    return mo.Instance(
        states={"q0": [], "qa": ["gather", "p"], "qa2": ["gather", "dock"], "qb": ["upload"], "qc": ["p"],
                "qr": ["recharge"]},
        initial="q0",
        edges=[("q0", "qa", 1), ("q0", "qa2", 1), ("qa", "qb", 1), ("qa2", "qb", 1), ("qb", "qc", 1),
               ("qc", "qa", 2), ("qb", "qr", 1), ("qr", "qa", 2)],
        formula="(F dock & GF recharge) | (G !recharge & G !dock)", optimize="p", observable=["gather", "upload"],
        decoys=["recharge"], observation="sequence", name="rotation")


def prefix_order_instance() -> mo.Instance:
    """rho's cheapest prefix shows surveil then tower; every decoy must show tower then surveil (it needs the
    dock), so the plan found is rho's support entered by its costlier prefix (the support check's path)."""
    return mo.Instance(
        states={"q0": [], "s1": ["surveil"], "t1": ["tower"], "y1": ["tower", "dock"], "y2": ["surveil"],
                "qa": ["gather"], "qb": ["upload"], "qr": ["recharge"]},
        initial="q0",
        edges=[("q0", "s1", 1), ("s1", "t1", 1), ("t1", "qa", 1), ("q0", "y1", 2), ("y1", "y2", 2), ("y2", "qa", 2),
               ("qa", "qb", 1), ("qb", "qa", 3), ("qb", "qr", 1), ("qr", "qa", 2)],
        formula="GF recharge -> F dock", optimize="upload", observable=["gather", "upload", "surveil", "tower"],
        decoys=["recharge"], observation="sequence", name="prefix_order")


def letter_order_instance() -> mo.Instance:
    """Two rings of period 8 with the same letters per period in another order: g s u (rho, J = 5) and g u s
    (the only decoy, J = 8).  Equal sets, equal letter counts, words of different classes."""
    return mo.Instance(
        states={"q0": [], "a": ["gather", "p"], "b": ["surveil"], "c": ["upload"], "d": ["p"],
                "a2": ["gather"], "c2": ["upload"], "b2": ["surveil"], "r": ["recharge", "p"]},
        initial="q0",
        edges=[("q0", "a", 2), ("a", "b", 2), ("b", "c", 2), ("c", "d", 1), ("d", "q0", 1),
               ("q0", "a2", 2), ("a2", "c2", 2), ("c2", "b2", 2), ("b2", "r", 1), ("r", "q0", 1)],
        formula="true", optimize="p", observable=["gather", "upload", "surveil"],
        decoys=["recharge"], observation="sequence", name="letter_order")


def test_case_study_sequence_answer_holds_for_every_period(case_study: mo.Instance) -> None:
    """The case study's sequence answer (docs/semantics.md), global: J_rho <= 7 refuted for every period."""
    inst = case_study.with_options(observation="sequence")
    r = mo.solve(inst, method="milp")
    assert r.status == mo.Status.OPTIMAL and r.bounds == {} and r.bound == 8 and r.scope == "global"
    assert r.certificate is not None and r.certificate.ok
    p = r.plan
    assert p is not None and (p.J_rho, p.period, p.gamma, p.k) == (8, 8, "recharge", 1) and p.rho == p.xi
    assert r.J_star == 4 and r.price_of_opacity == 2
    assert r.stats["set_relaxation"]["letter_sync"]["refuted"] and "for any period" in r.message


def test_case_study_sequence_answer_of_the_lazy_engine(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    r = mo.solve(inst, method="milp", set_relaxation=False)
    # J = 8 > J* = 4: optimal among the periods searched (the default max_period), certified
    assert r.status == mo.Status.OPTIMAL_WITHIN_BOUNDS and r.bounds == {"max_period": 14}
    assert r.certificate is not None and r.certificate.ok
    p = r.plan
    assert p is not None and (p.J_rho, p.period, p.gamma, p.k) == (8, 8, "recharge", 1)
    assert p.rho == p.xi and rotations_equal(p.rho.loop, ("q0", "q1", "q0", "q2", "q3")) and not p.rho.prefix
    assert r.J_star == 4 and r.price_of_opacity == 2
    assert isinstance(p.observation, ObsWord) and str(p.observation) == "({upload} {gather})^ω"
    assert r.stats["sequence"]["calls"] >= 1  # the word oracle was consulted (J = 4..7 refuted on words)


def test_sequence_is_the_milp_and_differs_from_set(case_study: mo.Instance) -> None:
    """The same TS: J = 4 under the set intruder, J = 8 under the sequence intruder (docs/semantics.md)."""
    assert mo.solve(case_study).objective == 4
    assert mo.solve(case_study.with_options(observation="sequence")).objective == 8


def test_conjugate_rotation_of_the_loop_word_is_matched() -> None:
    inst = rotation_instance()
    r = mo.solve(inst, method="milp")
    assert r.status == mo.Status.OPTIMAL and r.bounds == {} and r.certificate.ok
    p = r.plan
    assert p.rho == Lasso(["q0"], ["qa", "qb", "qc"]) and p.xi == Lasso(["q0", "qa2"], ["qb", "qr", "qa"])
    assert (p.J_rho, p.period, p.xi_period, p.k) == (2, 4, 4, 1)
    # the letters of the two canonical lassos differ, prefixes and loops alike; only a rotation matches
    letters = [[inst.observed(q) for q in part if inst.observed(q)] for part in (p.rho.prefix, p.rho.loop)]
    xletters = [[inst.observed(q) for q in part if inst.observed(q)] for part in (p.xi.prefix, p.xi.loop)]
    assert letters == [[], [G, U]] and xletters == [[G], [U, G]]
    assert observed_word(inst, p.rho) == observed_word(inst, p.xi) == ObsWord((), (G, U))
    ref = mo.solve(inst, method="reference")
    assert (ref.plan.J_rho, ref.plan.period, ref.plan.prefix_cost) == (p.J_rho, p.period, p.prefix_cost)


def test_word_product_finds_the_rotated_decoy_and_nothing_for_another_word() -> None:
    inst = rotation_instance()
    word = observed_word(inst, Lasso(["q0"], ["qa", "qb", "qc"]))
    xp = plan_word_product(inst, word)
    found = single_visit_decoy(xp, plain_loop_graph(xp), None, 4, ["recharge"])
    assert found is not None and canonical(found[0]) == Lasso(["q0", "qa2"], ["qb", "qr", "qa"])
    assert observed_word(inst, found[0]) == word
    # (u u g)^ω is not conjugate to (g u)^ω: no decoy loop reads it
    other = plan_word_product(inst, ObsWord((), (U, U, G)))
    assert single_visit_decoy(other, plain_loop_graph(other), None, 4, ["recharge"]) is None
    # the class-level product (any prefix, any phase) holds the decoy too
    free = word_product(decoy_base(inst, True), FreeTracker(conjugacy_class((U, G))[0]))
    assert single_visit_decoy(free, plain_loop_graph(free), None, 4, ["recharge"]) is not None


def test_cheapest_prefix_for_a_word_enters_the_loop_at_the_right_phase() -> None:
    inst = rotation_instance()
    prod = build_product(inst, inst.mission)
    word = ObsWord((), (G, U))
    got = cheapest_prefix_for_word(prod, ["qb", "qc", "qa"], word)  # the loop given from another phase
    assert got is not None and got[0] == Lasso(["q0"], ["qa", "qb", "qc"]) and got[1] == 1
    assert cheapest_prefix_for_word(prod, ["qa", "qb", "qc"], ObsWord((U,), (G, U))) is None  # u first: no prefix


def test_word_helpers() -> None:
    assert loop_future([G, frozenset(), U], 0) == (U, G)  # entered at position 0: the next letter is u
    assert loop_future([G, U, G, U], 1) == (G, U)  # primitive root
    assert loop_future([frozenset(), frozenset()], 1) == ()
    least, phase = conjugacy_class((U, G))
    assert least[phase:] + least[:phase] == (U, G) and conjugacy_class((G, U))[0] == least
    t = WordTracker(ObsWord((U,), (G,)))  # u g g g ...
    assert t.start(frozenset()) == [0] and t.step(0, U) == [1] and t.step(1, G) == [1] and t.step(0, G) == []
    fin = WordTracker(ObsWord((U,), ()))  # the finite word u: nothing after it
    assert fin.step(1, G) == [] and fin.step(1, frozenset()) == [1] and fin.periodic(1) and not fin.periodic(0)


def test_support_found_through_a_costlier_prefix() -> None:
    inst = prefix_order_instance()
    default = mo.solve(inst, method="milp")  # the set model's own-decoy run has the set optimum's key: global
    assert default.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and default.certificate.ok
    assert (default.plan.J_rho, default.plan.period) == (4, 4)
    r = mo.solve(inst, method="milp", set_relaxation=False)  # the lazy engine's support check on its own
    assert r.status in (mo.Status.OPTIMAL, mo.Status.OPTIMAL_JP) and r.certificate.ok  # _JP: prefix unproven
    p = r.plan
    assert (p.J_rho, p.period) == (4, 4) and p.rho.prefix == ("q0", "y1", "y2")
    assert r.stats["sequence"]["support_found"] >= 1, "the test no longer reaches the support check"
    ref = mo.solve(inst, method="reference")
    assert (ref.plan.J_rho, ref.plan.period) == (4, 4)


def test_letter_order_alone_separates_the_models() -> None:
    inst = letter_order_instance()
    assert mo.solve(inst.with_options(observation="set")).objective == 5
    r = mo.solve(inst, method="milp", set_relaxation=False)
    assert r.status.is_optimal and (r.plan.J_rho, r.plan.period) == (8, 8) and r.certificate.ok
    assert r.stats["sequence"]["support_cut"] >= 1  # rho's ring was cut on its word, not on its set or counts
    # the bigram relaxation sees the order too (g s ≠ g u): it settles the instance for every period
    g = mo.solve(inst, method="milp")
    assert g.status is mo.Status.OPTIMAL and (g.plan.J_rho, g.plan.period) == (8, 8) and g.certificate.ok
    assert g.stats["set_relaxation"]["bigrams"]["outcome"].startswith("sequence optimum")
    ref = mo.solve(inst, method="reference", max_loop_steps=10)
    assert (ref.plan.J_rho, ref.plan.period) == (8, 8)


def test_a_budget_stop_is_never_infeasible(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    for budget in (1, 6):  # the lazy engine alone (the relaxation settles the case study for every period)
        r = mo.solve(inst, method="milp", decode_budget=budget, set_relaxation=False)
        assert r.status in (mo.Status.FEASIBLE, mo.Status.UNKNOWN), (budget, r.status)
        assert r.termination == mo.Termination.BUDGET_LIMIT and r.stats["undecided_cuts"] > 0
        assert "decode_budget" in r.message
        if r.plan is not None:
            assert mo.certify(inst, r.plan).ok


# ---------------------------------------------------------------------------- cut safety, brute force
def _opaque_runs(inst: mo.Instance, loops: int = 8, prefixes: int = 4) -> list[Lasso]:
    """Every opaque run within the bounds (canonical lassos), by brute force: Definition 1 checked directly."""
    runs = list(enumerate_runs(inst, prefixes, loops))
    decoys: dict[tuple[ObsWord, int], bool] = {}
    for xi in runs:
        jp = surveillance_cost(inst, xi, inst.optimize)
        for g in inst.decoys:
            jg = surveillance_cost(inst, xi, g)
            if math.isinf(jp) or math.isinf(jg) or jp % jg:
                continue
            if accepts_lasso(inst.decoy_mission(g), [inst.label(q) for q in xi.prefix],
                             [inst.label(q) for q in xi.loop]):
                decoys[(observed_word(inst, xi), period(inst, xi))] = True
    return [r for r in runs if (observed_word(inst, r), period(inst, r)) in decoys and
            accepts_lasso(inst.mission, [inst.label(q) for q in r.prefix], [inst.label(q) for q in r.loop])]


def _vector(lasso: Lasso) -> dict[tuple[str, str], int]:
    z: dict[tuple[str, str], int] = {}
    loop = lasso.loop
    for i, q in enumerate(loop):
        te = (q, loop[(i + 1) % len(loop)])
        z[te] = z.get(te, 0) + 1
    return z


def _safety_instance(name: str) -> tuple[mo.Instance, int]:
    if name.startswith("random"):
        seed = int(name.split("_")[1])
        return random_instance(seed, n_states=5, n_aps=4, p_unlabelled=0.1, extra_edges=3, observation="sequence"), 8
    if name == "case_study":
        return mo.load_instance(MODELS / "case_study.yaml").with_options(observation="sequence"), 14
    if name == "grid3":
        return family("grid", 3, 0, observation="sequence"), 10
    if name == "prefix_order":
        return prefix_order_instance(), 8
    return letter_order_instance(), 16


@pytest.mark.parametrize("name", ["random_3", "random_96", "random_276", "case_study", "letter_order", "prefix_order",
                                  "grid3"])
def test_every_word_cut_is_safe(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each TS-vector, support and letter-count cut the sequence oracle asks for removes no opaque run
    (checked against every opaque run within reference-sized bounds: loops ≤ 10 states, prefixes ≤ 3)."""
    inst, max_period = _safety_instance(name)
    answers: list[tuple[int, milp_sequence.OracleAnswer]] = []
    real = milp_sequence.SequenceOracle.__call__

    def spy(self: milp_sequence.SequenceOracle, prop: milp_sequence.Proposal) -> milp_sequence.OracleAnswer:
        ans = real(self, prop)
        answers.append((prop.period, ans))
        return ans

    monkeypatch.setattr(milp_sequence.SequenceOracle, "__call__", spy)
    r = mo.solve(inst, method="milp", max_period=max_period, set_relaxation=False)  # the lazy oracle's cuts
    cuts = [(p, a) for p, a in answers if a.outcome == "no_support"]
    if name != "prefix_order":  # there the first support has an opaque run: nothing may be cut
        assert cuts, "no cut to check: the instance no longer exercises the word oracle"
    assert r.plan is None or r.certificate.ok
    opaque = _opaque_runs(inst, loops=10, prefixes=3)
    assert r.plan is None or opaque, "the brute force misses the plan the MILP found"
    for p, a in cuts:
        hi = a.upto if a.letter_counts is not None and a.upto is not None else p  # count cuts cover [p, upto]
        for run in opaque:
            if not p <= period(inst, run) <= hi:
                continue
            if a.period_vector is not None and period(inst, run) == p:
                z = _vector(run)
                assert not (z == a.period_vector and (a.max_gap is None or
                                                      surveillance_cost(inst, run, inst.optimize) <= a.max_gap)), run
            if a.letter_counts is not None:
                counts: dict[frozenset[str], int] = {}
                for q in run.loop:
                    if inst.observed(q):
                        counts[inst.observed(q)] = counts.get(inst.observed(q), 0) + 1
                ratio = {c / a.letter_counts.get(o, 0) if a.letter_counts.get(o) else -1 for o, c in counts.items()}
                assert not (set(counts) == set(a.letter_counts) and len(ratio) == 1 and -1 not in ratio), run


@pytest.mark.parametrize("seed", range(6))
def test_accepting_positions_agree_with_one_search_per_start(seed: int) -> None:
    """The sequence oracle's entries of a TS loop come from one graph for all positions; each answer equals the
    per-start search it replaced (random missions, so that acceptance depends on where the loop is entered)."""
    import networkx as nx

    from milp_opacity.decode.prefix import _accepting_from, accepting_positions

    inst = random_instance(seed, n_states=6, n_aps=3, p_unlabelled=0.2, extra_edges=4, observation="sequence")
    prod = build_product(inst, inst.mission)
    ts = nx.DiGraph([(e[0], e[1]) for e in inst.edges])
    loops = [c for _, c in zip(range(12), nx.simple_cycles(ts))]
    loops += [c + c for c in loops[:3]]  # loops read twice: the automaton may need both rounds
    assert loops
    for loop in loops:
        got = accepting_positions(prod, loop)
        for i, q in enumerate(loop):
            rot = loop[i:] + loop[:i]
            want = [v for v in range(len(prod.nodes)) if prod.ts_state(v) == q and _accepting_from(prod, v, rot)]
            assert got[i] == want, (loop, i)



def test_the_long_period_golden_plan_is_opaque_and_optimal_in_j() -> None:
    """models/grid_seq_n3_s0.yaml: the plan the MILP proved optimal with max_period=16 (about 250 s, FAMILIES.md)
    certifies, and its J_rho is the unconstrained optimum, so no run of any period has a smaller J_rho; its period
    16 lies beyond what a 60-s default solve searches (P <= 8)."""
    inst = mo.load_instance(Path(__file__).resolve().parent.parent / "models" / "grid_seq_n3_s0.yaml")
    rho = Lasso(["r0c0", "r0c1"], "r1c1 r1c2 r1c1 r1c2 r1c1 r1c2 r0c2 r1c2 r2c2 r1c2 r1c1 r1c2 r1c1 r1c2 r0c2 r1c2".split())
    xi = Lasso(["r0c0", "r0c1", "r1c1"], "r1c2 r1c1 r2c1 r1c1 r1c2 r2c2 r1c2 r0c2 r1c2 r1c1 r2c1 r2c2".split())
    plan = build_plan(inst, rho, xi, "recharge")
    assert mo.certify(inst, plan).ok
    assert (plan.J_rho, plan.period) == (2, 16)
    assert mo.solve(inst, method="unconstrained").objective == 2
