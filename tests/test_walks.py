"""walk_weights against independent brute force: weight DP and walk enumeration in pure Python,
closed forms (numerical semigroups, grid parity) for certified tails far beyond any enumeration."""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import numpy as np
import pytest

from milp_opacity.errors import OpacityError, PeriodSetTooLarge, ReductionError
from milp_opacity.reduce import recurrence
from milp_opacity.reduce.digraph import WeightedDigraph
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.walks import Walk, closed_walk_weights, walk_weights


@dataclass(frozen=True)
class Weights:
    """An arc's or an offset's weights: ``finite ∪ {start + k·step}`` (``step = 0``: no progression)."""

    finite: tuple[int, ...]
    start: int = 0
    step: int = 0

    def member(self, w: int) -> bool:
        return w in self.finite or (self.step > 0 and w >= self.start and (w - self.start) % self.step == 0)

    def upto(self, bound: int) -> list[int]:
        return [w for w in range(bound + 1) if self.member(w)]

    def upset(self) -> UPSet:
        s = UPSet.finite(self.finite)
        return s | UPSet.progression(self.start, self.step) if self.step else s


@dataclass
class Case:
    n: int
    arcs: list[tuple[int, int, Weights]]
    sources: dict[int, Weights]
    targets: list[int] | None = None
    allowed: set[int] | None = None
    min_arcs: int = 0
    graph: WeightedDigraph = field(init=False)

    def __post_init__(self) -> None:
        self.graph = WeightedDigraph(self.n)
        for u, v, w in self.arcs:
            if w.step == 0 and len(w.finite) == 1 and random.Random(u * 31 + v).random() < 0.5:
                self.graph.add_arc(u, v, w.finite[0])
            else:
                self.graph.add_arc_set(u, v, w.upset())

    def query(self, limit: int = 20_000, **kw: object):  # type: ignore[no-untyped-def]
        offsets = {x: (o.finite[0] if o.step == 0 and len(o.finite) == 1 else o.upset()) for x, o in self.sources.items()}
        return walk_weights(self.graph, offsets, limit=limit, targets=self.targets, node_filter=self.allowed,
                            min_arcs=self.min_arcs, **kw)

    def passes(self, x: int) -> bool:
        return self.allowed is None or x in self.allowed

    def counts(self, bound: int) -> list[dict[tuple[int, bool], int]]:
        """Exact walk counts: level w maps (end node, has ≥ 1 arc) to the number of valid walk prefixes."""
        levels: list[dict[tuple[int, bool], int]] = [{} for _ in range(bound + 1)]
        for x, o in self.sources.items():
            for w in o.upto(bound):
                levels[w][(x, False)] = levels[w].get((x, False), 0) + 1
        out = [(u, v, w.upto(bound)) for u, v, w in self.arcs]
        for w in range(bound + 1):
            for (x, moved), c in list(levels[w].items()):
                if moved and not self.passes(x):
                    continue  # a filtered node may only be the first or the last one
                for u, v, ws in out:
                    if u == x:
                        for a in ws:
                            if w + a <= bound:
                                levels[w + a][(v, True)] = levels[w + a].get((v, True), 0) + c
        return levels

    def reference(self, bound: int) -> tuple[dict[int, set[int]], dict[tuple[int, int], int]]:
        """Weights ≤ bound per node, and exact walk counts per (node, weight)."""
        weights: dict[int, set[int]] = {v: set() for v in range(self.n)}
        counts: dict[tuple[int, int], int] = {}
        for w, level in enumerate(self.counts(bound)):
            for (v, moved), c in level.items():
                if moved or self.min_arcs == 0:
                    weights[v].add(w)
                    counts[(v, w)] = counts.get((v, w), 0) + c
        return weights, counts

    def check_walk(self, walk: Walk, v: int, w: int) -> None:
        assert walk.weight == w and walk.nodes[-1] == v and len(walk.arcs) == len(walk.nodes) - 1
        assert walk.nodes[0] in self.sources and self.sources[walk.nodes[0]].member(walk.offset)
        assert len(walk.arcs) >= self.min_arcs
        assert all(self.passes(x) for x in walk.nodes[1:-1])
        for (idx, weight), a, b in zip(walk.arcs, walk.nodes, walk.nodes[1:]):
            u, t, ws = self.arcs[idx]
            assert (u, t) == (a, b) and ws.member(weight)


def random_weights(rng: random.Random, tails: bool) -> Weights:
    if tails and rng.random() < 0.3:
        step = rng.choice([2, 3, 4, 5, 7])
        return Weights(tuple(rng.sample(range(1, 9), rng.randrange(0, 3))), rng.randrange(1, 12), step)
    return Weights((rng.choice([1, 1, 2, 3, 4, 5, 7, 11]),))


def random_case(seed: int) -> Case:
    """Several SCCs (cycles whose weights share a factor d), bridges, multi-arcs, self-loops, spare nodes."""
    rng = random.Random(seed)
    arcs: list[tuple[int, int, Weights]] = []
    nodes, comps = 0, []
    for _ in range(rng.randrange(1, 4)):
        size, d = rng.randrange(1, 4), rng.choice([1, 2, 3, 5, 7, 11])
        comp = list(range(nodes, nodes + size))
        nodes += size
        comps.append(comp)
        for a, b in zip(comp, comp[1:] + comp[:1]):
            arcs.append((a, b, Weights((d * rng.randrange(1, 3),))))
        if rng.random() < 0.4:
            x = rng.choice(comp)
            arcs.append((x, x, Weights((d * rng.randrange(1, 4),))))
    for a, b in zip(comps, comps[1:]):
        arcs.append((rng.choice(a), rng.choice(b), random_weights(rng, True)))
    n = nodes + rng.randrange(0, 3)  # spare nodes: unreachable, or only leaving
    for _ in range(rng.randrange(0, 4)):
        arcs.append((rng.randrange(n), rng.randrange(n), random_weights(rng, True)))
    if arcs and rng.random() < 0.5:
        u, v, w = rng.choice(arcs)
        arcs.append((u, v, w if rng.random() < 0.5 else random_weights(rng, False)))  # a parallel arc
    sources = {}
    for x in rng.sample(range(n), rng.randrange(1, min(n, 3) + 1)):
        if rng.random() < 0.25:
            sources[x] = Weights(tuple(rng.sample(range(0, 5), rng.randrange(0, 2))), rng.randrange(0, 6),
                                 rng.choice([1, 2, 3, 4]))
        else:
            sources[x] = Weights((rng.randrange(0, 5),))
    targets = None if rng.random() < 0.5 else rng.sample(range(n), rng.randrange(1, n + 1))
    allowed = None if rng.random() < 0.6 else set(rng.sample(range(n), rng.randrange(0, n + 1)))
    return Case(n, arcs, sources, targets, allowed, rng.choice([0, 0, 1]))


@pytest.mark.parametrize("seed", range(250))
def test_weights_match_brute_force(seed: int) -> None:
    case = random_case(seed)
    ww = case.query()
    assert ww.certified and ww.exact_upto is None and ww.stopped_by is None
    assert ww.threshold is not None and ww.period is not None
    bound = max(200, 3 * (ww.threshold + ww.period))
    ref, counts = case.reference(bound)
    rng = random.Random(seed)
    for v in ww.targets:
        got = ww.weights(v)
        assert got.elements(0, bound) == sorted(ref[v]), f"node {v}: {got}"
        assert ww[v].weights == got and ww[v].exact_upto is None
        for w in rng.sample(range(bound + 1), 6) + sorted(ref[v])[:3]:
            walk = ww.walk(v, w)
            assert (walk is None) == (w not in ref[v])
            if walk is not None:
                case.check_walk(walk, v, w)
            assert ww.walk_count(v, w) == min(2, counts.get((v, w), 0))
    assert set(ww.targets) == set(range(case.n) if case.targets is None else case.targets)


@pytest.mark.parametrize("seed", [*range(12), *(pytest.param(s, marks=pytest.mark.slow) for s in range(12, 60))])
def test_certified_tails_far_beyond(seed: int) -> None:
    """Plain-arc graphs: the certified sets agree with the DP far past threshold + period, and the
    certificate's period is a period of every target's set."""
    case = random_case(10_000 + seed)
    case.arcs = [(u, v, Weights((w.finite[0] if w.finite else w.start,))) for u, v, w in case.arcs]
    case.sources = {x: Weights((o.finite[0] if o.finite else o.start,)) for x, o in case.sources.items()}
    case.__post_init__()
    ww = case.query()
    assert ww.certified
    bound = 2500
    ref, _ = case.reference(bound)
    assert bound > 5 * (ww.threshold + ww.period)
    for v in ww.targets:
        got = ww.weights(v)
        assert got.elements(0, bound) == sorted(ref[v])
        assert ww.period % got.period == 0 and got.threshold <= ww.threshold
    v = ww.targets[0]
    w = ww.weights(v).min_geq(4000)  # beyond the DP: a walk realises it
    if w is not None:
        walk = ww.walk(v, w)
        assert walk is not None
        case.check_walk(walk, v, w)
    # a second, independent computation at weights around 10^12: Boolean companion-matrix powers
    far = 10**12
    reached = boolean_power_rows(case, bound, far, 120)
    for v in ww.targets:
        assert [far + i in ww.weights(v) for i in range(120)] == [
            row[2 * v + 1] or (case.min_arcs == 0 and row[2 * v]) for row in reached]


def boolean_power_rows(case: Case, start: int, far: int, count: int) -> list[np.ndarray]:
    """Reached states ``(node, has ≥ 1 arc)`` at weights ``far … far + count - 1`` by squaring the
    companion matrix of the level recurrence (plain arcs, no start after ``start``)."""
    n2, order = 2 * case.n, max(w.finite[0] for _, _, w in case.arcs) if case.arcs else 1
    levels = case.counts(start)
    window = np.zeros(order * n2, dtype=np.float32)  # block j holds level start - order + 1 + j
    for j in range(order):
        for (x, moved), c in levels[start - order + 1 + j].items():
            window[j * n2 + 2 * x + moved] = c > 0
    comp = np.zeros((order * n2, order * n2))
    comp[: (order - 1) * n2, n2:] = np.eye((order - 1) * n2)  # blocks shift down by one level
    for u, v, w in case.arcs:
        for moved in (0, 1):
            if not moved or case.passes(u):
                comp[(order - 1) * n2 + 2 * v + 1, (order - w.finite[0]) * n2 + 2 * u + moved] = 1
    power, e = comp.astype(np.float32), far - start  # 0/1 entries, sums ≤ dimension: exact in float32
    while e:
        if e & 1:
            window = np.minimum(power @ window, 1)  # powers of one matrix commute
        e >>= 1
        if e:
            power = np.minimum(power @ power, 1)
    rows = []
    for _ in range(count):
        rows.append(window[(order - 1) * n2:] > 0)
        window = np.minimum(comp @ window, 1)
    return rows


def test_dfs_enumeration_agrees_with_the_count_reference() -> None:
    """The brute-force DP above is itself checked against explicit enumeration of walks."""
    for seed in range(40):
        case = random_case(20_000 + seed)
        bound = 14
        _, counts = case.reference(bound)
        found: dict[tuple[int, int], int] = {}

        def dfs(x: int, w: int, arcs: int, case: Case = case, bound: int = bound, found: dict = found) -> None:
            if arcs >= case.min_arcs:
                found[(x, w)] = found.get((x, w), 0) + 1
            if arcs and not case.passes(x):
                return
            for u, v, ws in case.arcs:
                if u == x:
                    for a in ws.upto(bound - w):
                        if a:
                            dfs(v, w + a, arcs + 1)

        for x, o in case.sources.items():
            for w in o.upto(bound):
                dfs(x, w, 0)
        assert found == {k: c for k, c in counts.items() if c}
        ww = case.query()
        for (v, w), c in found.items():
            if v in ww.targets:
                assert ww.walk_count(v, w) == min(c, 2) and w in ww.weights(v)


def test_two_cycles_give_the_numerical_semigroup() -> None:
    g = WeightedDigraph(3, [(0, 1, 3), (1, 0, 4), (0, 2, 5), (2, 0, 6)])  # cycles of weight 7 and 11 through 0
    ww = closed_walk_weights(g, 0, limit=10_000)
    want = (UPSet.progression(0, 7) + UPSet.progression(0, 11)) - UPSet.finite([0])
    assert ww.certified and ww.weights(0) == want  # exact for every weight, e.g. 10**12 and 59:
    assert 10**12 in ww.weights(0) and 59 not in ww.weights(0) and ww.weights(0).threshold == 60
    walk = ww.walk(0, 60)
    assert walk is not None and walk.weight == 60 and walk.nodes[0] == walk.nodes[-1] == 0
    assert ww.walk_count(0, 7) == 1 and ww.walk_count(0, 18) == 2  # 7+11 and 11+7
    assert ww.walk_count(0, 77) == 2 and ww.walk_count(0, 59) == 0


def test_long_global_period_lcm_7_11() -> None:
    g = WeightedDigraph(3, [(0, 1, 1), (0, 2, 1), (1, 1, 7), (2, 2, 11)])
    ww = walk_weights(g, {0: 0}, limit=10_000)
    assert ww.certified and ww.period % 77 == 0
    assert ww.weights(1) == UPSet.progression(1, 7) and ww.weights(2) == UPSet.progression(1, 11)
    assert ww.weights(0) == UPSet.finite([0])
    # SCC chain with gcd 7 then 11: weights 2 + <7, 11>
    g2 = WeightedDigraph(2, [(0, 0, 7), (0, 1, 2), (1, 1, 11)])
    assert walk_weights(g2, {0: 0}, limit=10_000).weights(1) == (
        UPSet.progression(0, 7) + UPSet.progression(0, 11)).shift(2)


def test_arc_sets_and_offset_sets_with_tails_are_exact() -> None:
    arc = UPSet.finite([3]) | UPSet.progression(10, 4)
    g = WeightedDigraph(3)
    i = g.add_arc_set(0, 1, arc)
    j = g.add_arc_set(1, 2, UPSet.progression(1, 1))  # a tail starting at 1 (plain arc 1 + gadget from 2)
    g.add_arc(1, 2, 1)
    ww = walk_weights(g, {0: 0}, limit=10_000)
    assert ww.weights(1) == arc and ww.weights(2) == arc + UPSet.naturals(1)
    assert ww.walk(1, 30) == Walk((0, 1), ((i, 30),), 0)
    assert ww.walk_count(2, 5) == 1 and ww.walk_count(2, 4) == 2  # 3 + 1: arc j or the plain arc; 3 + 2: j only
    assert ww.walk(2, 1000).arcs[0] == (i, ww.walk(2, 1000).arcs[0][1]) and ww.walk(2, 1000).weight == 1000
    assert {a for a, _ in ww.walk(2, 5).arcs} <= {i, j, 2}
    offs = UPSet.finite([1]) | UPSet.progression(0, 3)  # a tail starting at 0
    ww2 = walk_weights(g, {0: offs}, limit=10_000)
    assert ww2.weights(0) == offs and ww2.weights(1) == offs + arc
    walk = ww2.walk(1, 3 * 1000 + 10)
    assert walk is not None and walk.offset in offs and walk.nodes == (0, 1)
    with pytest.raises(ReductionError, match="positive"):
        g.add_arc_set(0, 1, UPSet.naturals())


def test_unreachable_and_empty() -> None:
    g = WeightedDigraph(4, [(0, 1, 2), (2, 3, 1)])
    ww = walk_weights(g, {0: 1}, limit=100)
    assert ww.certified and ww.weights(3).is_empty() and ww.weights(2).is_empty()
    assert ww.weights(1) == UPSet.finite([3]) and ww.walk(3, 5) is None and ww.walk_count(3, 5) == 0
    empty = walk_weights(WeightedDigraph(0), {}, limit=10)
    assert empty.certified and empty.targets == ()
    assert walk_weights(g, {}, limit=10, targets=[1]).weights(1).is_empty()


def test_grid_parity_closed_form() -> None:
    """50×50 unit grid from a corner: the weights to (r, c) are exactly {r + c + 2k : k ≥ 0}."""
    side = 50
    arcs = []
    for r in range(side):
        for c in range(side):
            for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                if 0 <= r + dr < side and 0 <= c + dc < side:
                    arcs.append((r * side + c, (r + dr) * side + c + dc, 1))
    ww = walk_weights(WeightedDigraph(side * side, arcs), {0: 0}, limit=5000)
    assert ww.certified and ww.period == 2
    for r in range(side):
        for c in range(side):
            assert ww.weights(r * side + c) == UPSet.progression(r + c, 2)
    walk = ww.walk(side * side - 1, 10_001 - 1 + 0 * 2)  # 98 + 2k: 10000 is even
    assert walk is not None and walk.weight == 10_000 and len(walk.nodes) == 10_001


def test_node_filter_and_closed_walks() -> None:
    # 0 -> 1 -> 2 -> 0 (weights 1, 2, 3) and 0 -> 3 -> 0 (weights 5, 5); node 1 filtered out
    g = WeightedDigraph(4, [(0, 1, 1), (1, 2, 2), (2, 0, 3), (0, 3, 5), (3, 0, 5)])
    assert closed_walk_weights(g, 0, limit=1000).weights(0) == (UPSet.progression(0, 6) + UPSet.progression(0, 10)
                                                                 ) - UPSet.finite([0])
    assert closed_walk_weights(g, 0, limit=1000, node_filter={0, 2, 3}).weights(0) == UPSet.progression(10, 10)
    # 0 itself filtered: first returns only
    assert closed_walk_weights(g, 0, limit=1000, node_filter={1, 2, 3}).weights(0) == UPSet.finite([6, 10])
    # filtered source and target are allowed at the ends
    ww = walk_weights(g, {1: 0}, limit=1000, targets=[3], node_filter=lambda x: x in (0, 2))
    assert ww.weights(3) == UPSet.finite([10])


def test_uncertified_answers_say_so() -> None:
    g = WeightedDigraph(2, [(0, 0, 97), (0, 1, 1), (1, 1, 89)])  # transient longer than the limit
    ww = walk_weights(g, {0: 0}, limit=300)
    assert not ww.certified and ww.stopped_by == "limit" and ww.exact_upto == 300 == ww.horizon
    assert ww[1].exact_upto == 300 and ww.weights(1).is_finite()
    assert ww.weights(1).elements(0, 300) == sorted(1 + 97 * a + 89 * b for a in range(4) for b in range(4)
                                                    if 1 + 97 * a + 89 * b <= 300)
    with pytest.raises(ReductionError, match="beyond the exact horizon"):
        ww.walk(1, 301)
    with pytest.raises(ReductionError, match="beyond the exact horizon"):
        ww.walk_count(1, 400)
    assert ww.walk(1, 187).weight == 187
    full = walk_weights(g, {0: 0}, limit=100_000)
    assert full.certified and full.weights(1) == (UPSet.progression(0, 97) + UPSet.progression(0, 89)).shift(1)


def test_memory_cap_and_release() -> None:
    g = WeightedDigraph(3, [(0, 1, 2), (1, 0, 3), (1, 2, 1)])
    slow = WeightedDigraph(2, [(0, 0, 97), (0, 1, 1), (1, 1, 89)])  # one byte per row, 97 rows of window
    capped = walk_weights(slow, {0: 0}, limit=10_000, max_bytes=300)
    assert not capped.certified and capped.stopped_by == "memory" and capped.exact_upto == capped.horizon
    assert 150 < capped.horizon <= 300 - 97 and capped.weights(1).elements(0, 300) == [1, 90, 98, 179, 187, 195]
    with pytest.raises(PeriodSetTooLarge):  # a window of 5,000 rows (weights 4,999 and 5,000 share no factor)
        walk_weights(WeightedDigraph(2, [(0, 1, 5000), (0, 1, 4999)]), {0: 0}, limit=10, max_bytes=1000)
    one = walk_weights(WeightedDigraph(2, [(0, 1, 5000)]), {0: 0}, limit=10_000, max_bytes=1000)
    assert one.scale == 5000 and one.weights(1) == UPSet.finite([5000])  # one row per 5,000: no window to refuse
    ww = walk_weights(g, {0: 0}, limit=10_000)
    before = ww.walk(2, 503)
    ww.release_rows()
    assert before is not None and ww.walk(2, 503) == before and ww.weights(2) == UPSet.progression(3, 5)
    assert ww.weights(1) == UPSet.progression(2, 5) and ww.walk_count(1, 502) == 1


def test_bad_input_is_a_package_error() -> None:
    g = WeightedDigraph(2, [(0, 1, 1)])
    for call in (lambda: WeightedDigraph(-1), lambda: WeightedDigraph(2, [(0, 2, 1)]),
                 lambda: WeightedDigraph(2, [(0, 1, 0)]), lambda: WeightedDigraph(2, [(0, 1)]),
                 lambda: g.add_arc_set(0, 1, {1, 2}), lambda: walk_weights(g, {5: 0}, limit=3),
                 lambda: walk_weights(g, {0: -1}, limit=3), lambda: walk_weights(g, {0: 0}, limit=-1),
                 lambda: walk_weights(g, {0: 0}, limit=3, targets=[2]),
                 lambda: walk_weights(g, {0: 0}, limit=3, min_arcs=2), lambda: walk_weights(g, [0], limit=3),
                 lambda: walk_weights(g, {0: 0}, limit=3, targets=[1]).weights(0),
                 lambda: walk_weights(g, {0: 0}, limit=3).walk(1, -1)):
        with pytest.raises(OpacityError):
            call()


@pytest.mark.parametrize("seed", range(30))
def test_hash_collisions_cost_time_not_correctness(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every row hashes alike: each earlier window is a candidate, and only the byte-for-byte check decides."""
    monkeypatch.setattr(recurrence, "_row_hashes", lambda packed: np.zeros(packed.shape[0], dtype=np.uint64))
    test_weights_match_brute_force(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(250, 1250))
def test_weights_match_brute_force_sweep(seed: int) -> None:
    test_weights_match_brute_force(seed)


def _naive_rows(n: int, arcs: list[tuple[int, int, int]], injections: dict[int, list[int]], cap: int,
                upto: int) -> list[list[int]]:
    """``X_s(v) = min(cap, Σ_{(u, v, w)} X_{s-w}(u) + [v ∈ I_s])``, one row at a time, in plain Python."""
    rows: list[list[int]] = []
    for s in range(upto + 1):
        row = [0] * n
        for u, v, w in arcs:
            if s >= w:
                row[v] += rows[s - w][u]
        for v in injections.get(s, ()):
            row[v] += 1
        rows.append([min(cap, x) for x in row])
    return rows


@pytest.mark.parametrize("seed", range(40))
def test_heavy_arcs_are_computed_in_batches_exactly(seed: int) -> None:
    """Arcs weighing ≥ ``lo`` let ``run`` compute ``lo`` rows per sparse product; every row, the certificate's
    start and period, and the rows it implies far past the horizon equal the one-row-at-a-time recurrence."""
    rng = random.Random(7_000 + seed)
    n = rng.randint(1, 9)
    lo = rng.choice((1, 2, 5, 17, 40))
    arcs = [(rng.randrange(n), rng.randrange(n), rng.randint(lo, lo + rng.choice((0, 3, 25))))
            for _ in range(rng.randint(1, 3 * n))]
    injections = {s: sorted({rng.randrange(n) for _ in range(rng.randint(1, 2))}) for s in rng.sample(range(60), 3)}
    cap = rng.choice((1, 2))
    system = recurrence.System(n, np.array([a[0] for a in arcs]), np.array([a[1] for a in arcs]),
                               np.array([a[2] for a in arcs]), {s: np.array(v) for s, v in injections.items()})
    got = recurrence.run(system, cap, 50_000, 1 << 26)
    assert got.certified and got.stopped_by is None
    upto = got.horizon + 3 * got.period + 200
    ref = _naive_rows(n, arcs, injections, cap, upto)
    assert all(got.value(v, s) == ref[s][v] for s in range(upto + 1) for v in range(n))
    assert not got.hist[got.pad + got.horizon + 1:].any()  # nothing stored past the horizon
    for limit in (0, lo // 2, lo + 1):  # a limit inside a batch stops at the limit, exact up to it
        short = recurrence.run(system, cap, limit, 1 << 26)
        if not short.certified:
            assert short.horizon == limit and short.stopped_by == "limit"
        assert all(short.value(v, s) == ref[s][v] for s in range(short.horizon + 1) for v in range(n))
    row_bytes = cap * ((n + 7) // 8)
    tight = recurrence.run(system, cap, 50_000, (system.order + 3) * row_bytes)  # the memory cap inside a batch
    assert tight.certified or tight.stopped_by == "memory"
    assert all(tight.value(v, s) == ref[s][v] for s in range(min(tight.horizon, upto) + 1) for v in range(n))


def subdivided_case(seed: int) -> Case:
    """A random case whose plain arcs of weight ≥ 2 become corridors of unit arcs through new nodes (as a map's
    unlabelled cells between two junctions), some of the new nodes also targets or filtered."""
    case = random_case(20_000 + seed)
    rng = random.Random(seed)
    arcs: list[tuple[int, int, Weights]] = []
    n = case.n
    allowed = None if case.allowed is None else set(case.allowed)
    extra_targets: list[int] = []
    for u, v, w in case.arcs:
        if w.step or len(w.finite) != 1 or w.finite[0] < 2 or rng.random() < 0.2:
            arcs.append((u, v, w))
            continue
        parts = [1] * w.finite[0] if rng.random() < 0.7 else [1, w.finite[0] - 1]
        chain = [u, *range(n, n + len(parts) - 1), v]
        n += len(parts) - 1
        for a, b, p in zip(chain, chain[1:], parts):
            arcs.append((a, b, Weights((p,))))
        for x in chain[1:-1]:
            if allowed is not None and rng.random() < 0.9:
                allowed.add(x)
            if rng.random() < 0.05:
                extra_targets.append(x)
    targets = None if case.targets is None and not extra_targets else (
        list(range(case.n)) if case.targets is None else case.targets) + extra_targets
    return Case(n, arcs, case.sources, targets, allowed, case.min_arcs)


@pytest.mark.parametrize("seed", range(150))
def test_corridors_are_contracted_exactly(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Chains of corridor nodes become single arcs inside the recurrence (reduce/corridors.py); the weight sets,
    capped walk counts and concrete walks (expanded back through the corridors) are the brute force's, and the
    same as with the contraction switched off."""
    from milp_opacity.reduce import corridors, query

    case = subdivided_case(seed)
    ww = case.query()
    assert ww.certified
    bound = max(200, 3 * (ww.threshold + ww.period))
    ref, counts = case.reference(bound)
    monkeypatch.setattr(query, "contract", lambda n, src, dst, wt, fixed: corridors.identity(n, src, dst, wt))
    plain = case.query()
    rng = random.Random(seed)
    for v in ww.targets:
        assert ww.weights(v).elements(0, bound) == sorted(ref[v]) and ww.weights(v) == plain.weights(v)
        for w in rng.sample(range(bound + 1), 5) + sorted(ref[v])[:3]:
            walk = ww.walk(v, w)
            assert (walk is None) == (w not in ref[v])
            if walk is not None:
                case.check_walk(walk, v, w)
                three = ww.walks(v, w, k=3)  # up to 3 distinct walks (which ones depends on the arc order)
                assert len(set(three)) == len(three) == len(plain.walks(v, w, k=3))
                for other in three:
                    case.check_walk(other, v, w)
            assert ww.walk_count(v, w) == min(2, counts.get((v, w), 0))


def test_corridors_contract_in_most_subdivided_cases() -> None:
    """The test above exercises the contraction: most subdivided cases have a query that uses it."""

    used = 0
    for seed in range(150):
        ww = subdivided_case(seed).query()
        used += ww._query.corridors.n < ww._query.corridors.renumber.size
    assert used >= 75, used


def test_a_long_corridor_costs_few_rows() -> None:
    """A cycle of 20,000 unit arcs: the contracted recurrence keeps the start, end and middle copies of 0 and 1."""
    n = 20_000
    g = WeightedDigraph(n)
    for x in range(n):
        g.add_arc(x, (x + 1) % n, 1)
    ww = closed_walk_weights(g, 0, limit=100_000)
    assert ww.certified and ww.weights(0) == UPSet.progression(n, n)
    assert ww._query.system.n <= 4 and ww._query.corridors.renumber.size >= n  # the copies of 0, its successor
    walk = ww.walk(0, 2 * n)
    assert walk is not None and len(walk.nodes) == 2 * n + 1 and walk.nodes[n] == 0


@pytest.mark.parametrize("seed", range(20))
def test_window_hashes_agree_whatever_the_batches(seed: int) -> None:
    """The window hashes are ``Σ_{i<W} h_{t-i}·B^i mod 2^64`` whether a batch is hashed row by row (short batches)
    or in one vectorised step (long ones): equal windows in different batches must get equal hashes."""
    rng = random.Random(seed)
    pad = rng.randrange(1, 60)
    hashes = [rng.getrandbits(64) for _ in range(rng.randrange(200, 600))]
    win = recurrence._Windows(pad, 12345, 8)
    got: list[int] = []
    i = 0
    while i < len(hashes):
        k = rng.choice([1, 2, 5, 31, 32, 33, 100])
        got += win.append(np.array(hashes[i: i + k], dtype=np.uint64))
        i += k
    rows = [12345] * pad + hashes
    for t in range(pad, len(rows)):
        want = sum(rows[t - j] * pow(recurrence._B, j, 1 << 64) for j in range(pad)) % (1 << 64)
        assert got[t - pad] == want


def _scaled(w: Weights, g: int) -> Weights:
    return Weights(tuple(g * x for x in w.finite), g * w.start, g * w.step)


def scaled_case(seed: int) -> tuple[Case, int]:
    """:func:`random_case` with every weight (arcs, offsets) multiplied by a random factor ``g``."""
    base = random_case(seed)
    g = random.Random(-seed - 1).choice([2, 3, 5, 12])
    return Case(base.n, [(u, v, _scaled(w, g)) for u, v, w in base.arcs],
                {x: _scaled(o, g) for x, o in base.sources.items()}, base.targets, base.allowed, base.min_arcs), g


@pytest.mark.parametrize("seed", range(120))
def test_a_common_factor_of_the_weights_is_divided_out_exactly(seed: int) -> None:
    """Every weight (arcs, offsets) times ``g``: the query runs on weights divided by their gcd (``Query.scale``) and
    its answers (weight sets, walks, capped counts, what is exact) are the brute force's on the scaled case."""
    case, g = scaled_case(seed)
    rng = random.Random(seed)
    ww = case.query(limit=20_000 * g)
    plain = any(w.step for _, _, w in case.arcs) or any(o.step or len(o.finite) != 1 for o in case.sources.values())
    empty = ww._query.system.src.size == 0  # no arc left after pruning: nothing to scale
    assert ww.scale % g == 0 or plain or empty  # offset and arc-set gadgets have unit arcs: no factor then
    assert ww.certified and ww.threshold is not None and ww.period is not None
    bound = max(200, 3 * (ww.threshold + ww.period))
    ref, counts = case.reference(bound)
    for v in ww.targets:
        assert ww.weights(v).elements(0, bound) == sorted(ref[v]), f"node {v}: {ww.weights(v)}"
        for w in rng.sample(range(bound + 1), 6) + sorted(ref[v])[:3]:
            walk = ww.walk(v, w)
            assert (walk is None) == (w not in ref[v])
            if walk is not None:
                case.check_walk(walk, v, w)
                for other in ww.walks(v, w, k=3):
                    case.check_walk(other, v, w)
            assert ww.walk_count(v, w) == min(2, counts.get((v, w), 0))


def test_most_scaled_cases_use_the_factor() -> None:
    """The test above exercises the division: a good share of its cases run in units of their factor."""
    used = 0
    for seed in range(120):
        case, g = scaled_case(seed)
        used += case.query(limit=20_000 * g).scale > 1
    assert used >= 30, used


def test_an_uncertified_scaled_answer_is_exact_up_to_its_horizon() -> None:
    """Rows 0..h of a system in units of g cover every weight below (h + 1)·g: that is the horizon it reports."""
    g = WeightedDigraph(2, [(0, 0, 970), (0, 1, 10), (1, 1, 890)])
    ww = walk_weights(g, {0: 0}, limit=2_000)
    assert ww.scale == 10 and not ww.certified and ww.stopped_by == "limit"
    assert ww.horizon == 2_009 and ww.exact_upto == 2_009
    assert ww.weights(1).elements(0, 2_009) == [10, 900, 980, 1_790, 1_870, 1_950]
    assert ww.walk(1, 1_955) is None and ww.walk_count(1, 1_870) == 1
    with pytest.raises(ReductionError):
        ww.walk(1, 2_010)


def test_a_huge_common_factor_is_refused_before_anything_huge_is_allocated() -> None:
    """Weights of 10⁹: the system has a handful of rows, but a weight set reaching 10⁹ would need 10⁹ bits: the
    same refusal as before (:class:`PeriodSetTooLarge`), raised before the caller's indicator is built; walks
    and counts, which need no set, still answer."""
    g = WeightedDigraph(3, [(0, 1, 10**9), (1, 0, 2 * 10**9), (0, 2, 3 * 10**9)])
    ww = walk_weights(g, {0: 0}, limit=2**40)
    assert ww.scale == 10**9 and ww.certified and ww.period == 3 * 10**9
    with pytest.raises(PeriodSetTooLarge):
        ww.weights(1)
    walk = ww.walk(1, 4 * 10**9)
    assert walk is not None and walk.weight == 4 * 10**9 and walk.nodes == (0, 1, 0, 1)
    assert ww.walk(1, 4 * 10**9 + 1) is None and ww.walk_count(2, 3 * 10**9) == 1
