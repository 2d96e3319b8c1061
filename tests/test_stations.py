"""The station engine's reductions against brute force (docs/stations.md).

Each test enumerates walks of the original TS directly — no shared code with the reductions beyond
the instance and Spot — and compares with what the reductions compute.
"""

from __future__ import annotations

import itertools
import random

import pytest

import milp_opacity as mo
from milp_opacity.buchi.translate import accepts_lasso, buchi
from milp_opacity.reduce.decoys import DecoySets
from milp_opacity.reduce.prefixes import station_prefixes
from milp_opacity.reduce.primitive import WalkCounter, divisors, mobius
from milp_opacity.reduce.relations import EmptyWordClasses, Relation
from milp_opacity.reduce.segments import RhoLoops, SegmentGraph
from milp_opacity.reduce.stations import build_station_graph, relevant_propositions
from milp_opacity.runs.lasso import primitive_root_length
from milp_opacity.runs.semantics import surveillance_cost
from milp_opacity.solvers.plan_builder import build_plan
from milp_opacity.ts.generators import random_instance, random_map_instance

BOUND = 14  # brute force enumerates TS walks of weight up to this


def _setup(inst: mo.Instance):
    aut = buchi(inst.mission)
    sg = build_station_graph(inst, aut)
    names = sorted(inst.observable)
    bits = [sum(1 << names.index(a) for a in inst.observed(q)) for q in sg.stations]
    pre = station_prefixes(sg, bits)
    pis = [i for i, q in enumerate(sg.stations) if inst.optimize in inst.label(q)]
    return aut, sg, names, bits, pre, pis


def _walks(inst: mo.Instance, start: str, bound: int, inner_ok) -> list[tuple[list[str], int]]:
    """Every TS walk from ``start`` (excluded) of weight ≤ bound whose inner states pass ``inner_ok``."""
    out = []
    stack = [([], start, 0)]
    while stack:
        path, q, w = stack.pop()
        for t in inst.successors[q]:
            w2 = w + inst.weight(q, t)
            if w2 > bound:
                continue
            out.append((path + [t], w2))
            if inner_ok(t):
                stack.append((path + [t], t, w2))
    return out


@pytest.mark.parametrize("seed", [s for s in range(27) if s not in (7, 9)])  # 7 and 9: 57 s of CI's 20 minutes
def test_station_arcs_hold_every_stretch_weight(seed: int) -> None:
    inst = random_map_instance(seed)
    aut, sg, *_ = _setup(inst)
    stations = set(sg.stations)
    classes = EmptyWordClasses.of(aut)
    for s in sg.stations:
        seen: dict[tuple[str, int], set[int]] = {}
        for path, w in _walks(inst, s, BOUND, lambda q: q not in stations):
            if path[-1] in stations:
                c = classes.of_length(len(path) - 1)
                seen.setdefault((path[-1], c), set()).add(w)
        got = {(sg.stations[a.dst], a.cls): set(a.weights.elements(1, BOUND))
               for a in sg.arcs if sg.stations[a.src] == s}
        assert {k: v for k, v in got.items() if v} == seen, (seed, s)
    for i, a in enumerate(sg.arcs):  # the inverse map: a real walk of exactly that weight
        for w in a.weights.elements(1, BOUND)[:3]:
            walk = [sg.stations[a.src]] + sg.realize(i, w)
            assert sum(inst.weight(x, y) for x, y in zip(walk, walk[1:])) == w
            assert all(q not in stations for q in walk[1:-1]) and walk[-1] == sg.stations[a.dst]
            assert classes.of_length(len(walk) - 2) == a.cls


def test_relevant_propositions_only_make_stations() -> None:
    inst = mo.load_instance("models/case_study.yaml")
    aut = buchi(inst.mission)
    assert relevant_propositions(inst, aut) >= {"upload", "gather", "recharge"}
    assert build_station_graph(inst, aut).sizes()["stations"] == 4


@pytest.mark.parametrize("seed", range(40))
def test_relations_decide_lasso_acceptance_like_spot(seed: int) -> None:
    rng = random.Random(seed)
    formula = rng.choice(["GF a & GF b", "G(a -> X !a) & GF b", "F a & GF b", "G(a -> X(!a U b)) & GF a",
                          "X X a & GF b", "a U b & GF a"])
    aut = buchi(formula)
    letters = [frozenset(x) for x in ([], ["a"], ["b"], ["a", "b"])]
    prefix = [rng.choice(letters) for _ in range(rng.randint(1, 3))]
    loop = [rng.choice(letters) for _ in range(rng.randint(1, 4))]
    rel = Relation.identity(aut.num_states)
    for x in loop:
        rel = rel.then(Relation.letter(aut, x))
    start = 0
    for b in aut.successors(aut.initial, prefix[0]):
        start |= 1 << b
    for x in prefix[1:]:
        nxt = 0
        for b in range(aut.num_states):
            if (start >> b) & 1:
                for d in aut.successors(b, x):
                    nxt |= 1 << d
        start = nxt
    ours = any(rel.accepts_from(b) for b in range(aut.num_states) if (start >> b) & 1)
    assert ours == accepts_lasso(formula, prefix, loop), (formula, prefix, loop)


def _closed_loops(inst: mo.Instance, start: str, bound: int) -> list[tuple[list[str], int]]:
    """Closed TS walks at ``start`` of weight ≤ bound, as loops starting at ``start``."""
    return [([start] + path[:-1], w) for path, w in _walks(inst, start, bound, lambda q: q != start)
            if path[-1] == start] + _longer(inst, start, bound)


def _longer(inst: mo.Instance, start: str, bound: int) -> list[tuple[list[str], int]]:
    """Closed walks that pass ``start`` again in between (concatenations of first returns)."""
    first = [([start] + path[:-1], w) for path, w in _walks(inst, start, bound, lambda q: q != start)
             if path[-1] == start]
    out, frontier = [], first
    while frontier:
        nxt = []
        for loop, w in frontier:
            for l2, w2 in first:
                if w + w2 <= bound:
                    nxt.append((loop + l2, w + w2))
        out += nxt
        frontier = nxt
    return out


@pytest.mark.parametrize("seed", range(30))
def test_rho_periods_and_decoy_sets_match_brute_force(seed: int) -> None:
    """Rλ(E), D⁺(E) and D¹(E) against every closed TS walk up to a weight bound (with Spot)."""
    inst = random_instance(seed, n_states=4, observation="set")
    aut, sg, names, bits, pre, pis = _setup(inst)
    segs = SegmentGraph(sg, bits, pis)
    decoys = DecoySets(sg, pre, bits, pis, list(inst.decoys))
    pi = inst.optimize
    lam = random.Random(seed).randint(2, 8)
    rl = RhoLoops(segs, pre, lam)
    bound = 12
    want_r: dict[int, set[int]] = {}
    want_up: dict[int, set[int]] = {}
    want_sv: dict[int, set[int]] = {}
    prefixes = _prefixes(inst, 6)
    for s in sg.stations:
        if pi not in inst.label(s):
            continue
        for loop, w in _closed_loops(inst, s, bound):
            for pre_states in prefixes.get(s, []):
                lasso = mo.Lasso(pre_states, loop)
                if not accepts_lasso(inst.mission, [inst.label(q) for q in pre_states], [inst.label(q) for q in loop]):
                    continue
                e = sum(1 << names.index(a) for a in set().union(*(inst.observed(q) for q in pre_states + loop)))
                if surveillance_cost(inst, lasso, pi) <= lam:
                    want_r.setdefault(e, set()).add(w)
                npi = sum(pi in inst.label(q) for q in loop)
                for g in inst.decoys:
                    ng = sum(g in inst.label(q) for q in loop)
                    if ng >= 2 or (ng == 1 and npi == 1):  # one γ-position forces one π-position (k ≥ 1)
                        want_up.setdefault(e, set()).add(w)
                    if ng == 1 and npi == 1:
                        want_sv.setdefault(e, set()).add(w)
    for e in set(want_r) | rl.observations():
        got = set(rl.periods(e).elements(1, bound))
        want = want_r.get(e, set())
        # single-cycle pruning keeps only the primitive weight: every brute-force weight is a multiple of one kept
        assert got <= want and all(any(w % g == 0 for g in got) for w in want), (seed, e, got, want)
    for e in set(want_up) | decoys.observations():
        got_up = set(decoys.upper(e).elements(1, bound))
        assert got_up <= want_up.get(e, set())
        assert all(any(w % g == 0 for g in got_up) for w in want_up.get(e, set())), (seed, e)
        assert set(decoys.single_visit(e).elements(1, bound)) == want_sv.get(e, set()), (seed, e)
        for p in decoys.single_visit(e).elements(1, bound):
            xi, gamma = decoys.witness(e, p)  # type: ignore[misc]
            assert mo.certify(inst, build_plan(inst, xi, xi, gamma)).ok


def _prefixes(inst: mo.Instance, steps: int) -> dict[str, list[list[str]]]:
    """Every walk from q0 with ≤ steps states before the loop state, by the loop state it reaches."""
    out: dict[str, list[list[str]]] = {inst.initial: [[]]}
    frontier = [[inst.initial]]
    for _ in range(steps):
        nxt = []
        for walk in frontier:
            for t in inst.successors[walk[-1]]:
                out.setdefault(t, []).append(walk)
                nxt.append(walk + [t])
        frontier = nxt
    return out


def test_mobius_inversion_counts_primitive_words() -> None:
    """Binary words of length n: the primitive ones are counted by Möbius inversion (necklace theory)."""
    for n in range(1, 13):
        brute = sum(primitive_root_length(w) == n for w in itertools.product("ab", repeat=n))
        assert sum(mobius(n // d) * 2 ** d for d in divisors(n)) == brute


@pytest.mark.parametrize("seed", range(20))
def test_walk_counter_matches_enumeration(seed: int) -> None:
    inst = random_instance(seed, n_states=4, observation="set")
    aut, sg, names, bits, pre, pis = _setup(inst)
    segs = SegmentGraph(sg, bits, pis)
    rl = RhoLoops(segs, pre, 10)
    for s, (mg, answer) in rl.graphs.items():
        start = 0
        counter = WalkCounter(mg, start, 12)
        for t in mg.at(s):
            for d in range(1, 13):
                n = counter.total(d, [t])
                assert (n > 0) == (d in answer.weights(t)), (seed, s, t, d)


def test_oversized_decoy_monitors_give_way_to_the_lifted_formulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where nearly every state is a station the monitors outgrow the lifted model: the engine projects their
    size after the first π-station and falls back (saying so), with the same exact answer."""
    import milp_opacity.reduce.decoys as decoys
    from milp_opacity.ts.families import family

    inst = family("case_copies", 3)
    full = mo.solve(inst, method="milp")
    assert full.stats.get("formulation") == "stations" and "not applicable" not in full.message
    monkeypatch.setattr(decoys, "MAX_DECOY_ARCS", 10)
    small = mo.solve(inst, method="milp")
    assert "station engine not applicable" in small.message and "decoy monitor graphs" in small.message
    assert small.status == full.status == mo.Status.OPTIMAL
    assert (small.objective, small.plan.period) == (full.objective, full.plan.period)
    assert small.certificate.ok


@pytest.mark.parametrize("observation", ["set", "sequence"])
def test_loops_heavier_than_the_first_horizon_are_not_lost(observation: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The monitor recurrences start with a weight horizon (200,000); a chain of 196,608 cells has decoy loops of
    weight 262,152, and an uncertified answer was read as exact: no decoy loop, "infeasible for every period".
    Shrunk: a horizon of 8 on ``case_chain_seq`` 16 (loops of weight 68 and more).  The horizon now grows until
    the answer is certified (the same optimum), and where it may not grow enough the station engine gives way
    (the lazy engine answers; never a false infeasibility)."""
    from milp_opacity.reduce import monitor, stations
    from milp_opacity.ts.families import family

    inst = family("case_chain_seq", 16, 0).with_options(observation=observation)
    want = mo.solve(inst, price_of_opacity=False, time_limit=60)
    assert want.status == mo.Status.OPTIMAL and want.objective == (68 if observation == "set" else 136)
    monkeypatch.setattr(monitor, "DEFAULT_LIMIT", 8)
    monkeypatch.setattr(stations, "DEFAULT_LIMIT", 8)
    grown = mo.solve(inst, price_of_opacity=False, time_limit=60)
    assert (grown.status, grown.objective, grown.bound) == (want.status, want.objective, want.bound)
    assert grown.proven_global
    monkeypatch.setattr(monitor, "MAX_LIMIT", 8)
    capped = mo.solve(inst, price_of_opacity=False, time_limit=60 if observation == "set" else 10)
    assert not capped.status.is_infeasible
    if observation == "set":  # the lazy set engine proves it; the lazy sequence engine runs to its limit
        assert capped.objective == want.objective
        assert "station engine not applicable" in capped.message and "did not become periodic" in capped.message
