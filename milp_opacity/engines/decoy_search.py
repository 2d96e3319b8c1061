"""Combinatorial decoy questions answered by reachability with weight bitsets.

The decoy oracle (``engines/milp.py``) asks, for an observation ``E`` and a period
``P``, whether a decoy exists.  Two parts of that question are path conditions that
need no MILP:

* :func:`decoy_period_floor` — a **refutation**: every decoy loop of period ``P`` is a
  closed TS walk of weight ``P`` through a π-state and a γ-state showing only ``E``
  (plus a prefix showing the rest), and its product loop is a closed product walk of
  weight ``m·P`` (``m ≤`` automaton states) through an accepting state.  The least
  ``P ≥ lo`` meeting both is a floor: no decoy with this ``E`` has a period below it.
  (The MILP relaxation without the ratio condition solves its circulation without
  connectivity and can pad small pieces to any weight; on road networks with a π
  behind a dead end it proposed decoys at periods no connected loop has.)
* :func:`single_visit_decoy` — a **witness**, exhaustive for its class: one π- and one
  γ-position per period gives ``J_xi(π) = J_xi(γ) = P`` (condition (5), ``k = 1``) and a
  primitive loop, so only path conditions remain (where the same question as a MILP spent
  its time on connectivity cuts).

Each search keeps, per (node, flags) state, the set of weights of walks reaching it
from the start as one integer bitset, and closes walks back at the start.  Bitsets grow
with the period bound (weights in milliseconds make it huge): a search whose bitsets
would hold more than :data:`MAX_BITSET_BITS` bits raises :class:`BitsetTooLarge` and
the caller goes on without it (the MILP models decide alone).  The searches also stop
at the current deadline (:mod:`milp_opacity.limits`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import TypeVar

import numpy as np

from milp_opacity import limits
from milp_opacity.decode.prefix import cheapest_prefix
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.prefix_table import prefix_table
from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso

S = TypeVar("S", bound=tuple[Hashable, ...])  # a search state; element 0 is the node
MAX_BITSET_BITS = 1 << 30  # all bitsets of one search together (128 MiB)


class BitsetTooLarge(Exception):  # noqa: N818 - a signal to fall back, not an error
    """The weight bitsets of a search would exceed :data:`MAX_BITSET_BITS` (the period bound is too large)."""

    def __init__(self, width: int) -> None:
        super().__init__(f"weight bitsets of {width} bits per state exceed the {MAX_BITSET_BITS}-bit budget")
        self.width = width


def _limit(width: int) -> int:
    """The all-ones mask of ``width`` bits, refused when one bitset alone would exceed the budget."""
    if width > MAX_BITSET_BITS // 64:
        raise BitsetTooLarge(width)
    return (1 << width) - 1


def _reach(start: S, out: Callable[[S], Iterable[tuple[Hashable, int]]], enter: Callable[[S, Hashable], S | None],
           is_start: Callable[[Hashable], bool], limit: int,
           through: bool = False) -> tuple[dict[S, int], list[tuple[S, int]]]:
    """Weight bitsets of walks from ``start`` (bit w: some walk of weight w reaches the state).

    A step into a node with ``is_start`` is recorded as a closing step ``(state, weight)``
    and, with ``through``, also taken (walks may pass the start again); ``enter`` gives
    the state after stepping into a node (None: forbidden).
    """
    mask: dict[S, int] = {start: 1}
    todo: deque[S] = deque([start])
    queued = {start}
    closing: set[tuple[S, int]] = set()
    deadline = limits.current()
    width = limit.bit_length()
    held, pops = 1, 0
    while todo:
        s = todo.popleft()
        queued.discard(s)
        pops += 1
        if pops % 256 == 0:
            deadline.check("decoy path search")
            if held > MAX_BITSET_BITS:
                raise BitsetTooLarge(width)
        m = mask[s]
        for node, w in out(s):
            if is_start(node):
                closing.add((s, w))
                if not through:
                    continue
            t = enter(s, node)
            if t is None or w >= width:  # heavier than the bound: no walk through it counts
                continue
            new = (m << w) & limit
            old = mask.get(t, 0)
            if new & ~old:
                mask[t] = old | new
                held += mask[t].bit_length() - old.bit_length()
                if t not in queued:
                    queued.add(t)
                    todo.append(t)
    return mask, sorted(closing, key=repr)


def _graph_steps(graph: LoopGraph) -> Callable[[tuple[Hashable, ...]], Iterable[tuple[Hashable, int]]]:
    """Out-steps ``(node, weight)`` of a search state on ``graph`` (its node is element 0)."""
    return lambda s: ((graph.edges[e][1], graph.edge_weight[e]) for e in graph.out_edges[s[0]])  # type: ignore[index]


def _some_subset(options: int, loop_bits: int) -> bool:
    """Is some required set ``T`` (a set bit of ``options``, indexed by T's bits) inside ``loop_bits``?"""
    t = 0
    while options:
        if options & 1 and t & ~loop_bits == 0:
            return True
        options >>= 1
        t += 1
    return False


class _Observations:
    """Bit encodings of ``E`` and of what a prefix can add, per product state.

    ``need[v]``: a bitset over subsets ``T ⊆ E`` (index = T's bits); bit ``T`` is set when
    a prefix entering the loop at ``v`` can show exactly ``E \\ T``, so a loop through
    ``v`` showing ``⊇ T`` completes ``E``.  ``observed=None``: no condition on ``E`` (the
    product already pins what the run shows, e.g. a word product): every state and every
    prefix row is allowed.
    """

    def __init__(self, prod: Product, observed: frozenset[str] | None) -> None:
        inst = prod.instance
        free = observed is None
        observed = frozenset() if observed is None else observed
        self.bit = {a: 1 << i for i, a in enumerate(sorted(observed))}
        full = (1 << len(self.bit)) - 1
        self.need: dict[int, int] = {}
        if free:  # any prefix will do: the table's entries are the reachable nodes (no Dijkstra over shown sets)
            self.need = dict.fromkeys(sorted(prod.reachable), 1)
        else:
            for (v, shown) in prefix_table(prod).cost:
                if shown <= observed:
                    t = full & ~sum(self.bit[a] for a in shown)
                    self.need[v] = self.need.get(v, 0) | (1 << t)
        self.ts_need: dict[str, int] = {}
        for v, opts in self.need.items():
            q = prod.ts_state(v)
            self.ts_need[q] = self.ts_need.get(q, 0) | opts
        self.state_bits: dict[str, int | None] = {}
        for q in inst.states:
            seen = inst.observed(q)
            self.state_bits[q] = 0 if free else sum(self.bit[a] for a in seen) if seen <= observed else None


def decoy_period_floor(prod: Product, graph: LoopGraph, observed: frozenset[str] | None, lo: int, hi: int,
                       decoys: Sequence[str], max_multiplicity: int) -> int | None:
    """The least ``P`` in ``[lo, hi]`` that passes the path conditions of a decoy with ``E = observed``; None if none.

    A necessary condition only: a decoy with ``E(xi) = observed`` and period ``P`` has
    ``P ≥`` this floor.  ``graph`` is ``plain_loop_graph(prod)``.
    """
    return least_admissible(admissible_decoy_periods(prod, graph, observed, hi, decoys, max_multiplicity), lo, hi)


def least_admissible(admissible: int, lo: int, hi: int) -> int | None:
    """The least ``P`` in ``[lo, hi]`` whose bit is set in ``admissible``; None if none."""
    ok = (admissible >> lo) & ((1 << (hi - lo + 1)) - 1) if hi >= lo else 0
    return None if ok == 0 else lo + (ok & -ok).bit_length() - 1


def inadmissible_intervals(admissible: int, hi: int) -> list[tuple[int, int]]:
    """The maximal intervals ``[a, b] ⊆ [1, hi]`` with no bit set in ``admissible``."""
    if hi < 1:
        return []
    free = np.concatenate(([False], ~_bits(admissible, hi + 1)[1:], [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(free))  # starts (0 -> 1) and ends (1 -> 0) alternate
    return [(int(a) + 1, int(b)) for a, b in zip(edges[::2], edges[1::2])]


def _bits(x: int, width: int) -> np.ndarray:
    """Bits 0..width-1 of ``x`` as a boolean array (bit i at index i); wider than the budget is refused."""
    if width > MAX_BITSET_BITS:  # weights of 10^12 once asked for a 10^13-bit array here (MemoryError)
        raise BitsetTooLarge(width)
    raw = np.frombuffer((x & ((1 << width) - 1)).to_bytes((width + 7) // 8, "little"), dtype=np.uint8)
    return np.unpackbits(raw, bitorder="little")[:width].astype(bool)


def _from_bits(arr: np.ndarray) -> int:
    return int.from_bytes(np.packbits(arr.astype(np.uint8), bitorder="little").tobytes(), "little")


def admissible_decoy_periods(prod: Product, graph: LoopGraph, observed: frozenset[str] | None, hi: int,
                             decoys: Sequence[str], max_multiplicity: int) -> int:
    """Bitset of the periods ``P ≤ hi`` that pass the path conditions of :func:`decoy_period_floor`."""
    inst = prod.instance
    pi = inst.optimize
    ob = _Observations(prod, observed)
    gbit = {g: 1 << i for i, g in enumerate(decoys)}

    def gbits_of(lab: frozenset[str]) -> int:
        return sum(b for g, b in gbit.items() if g in lab)

    # TS level: closed walks through a π-state x of weight P visiting some γ
    ts_ok = 0
    for x in inst.states:
        if pi not in inst.label(x) or ob.state_bits[x] is None:
            continue

        def ts_enter(s: tuple[str, int, int, int], q: object) -> tuple[str, int, int, int] | None:
            assert isinstance(q, str)
            bits = ob.state_bits[q]
            if bits is None:
                return None
            return (q, s[1] | gbits_of(inst.label(q)), s[2] | bits, s[3] | ob.ts_need.get(q, 0))

        x0 = ob.state_bits[x]
        assert x0 is not None
        start = (x, gbits_of(inst.label(x)), x0, ob.ts_need.get(x, 0))
        mask, closing = _reach(start, lambda s: ((q, inst.weight(s[0], q)) for q in inst.successors[s[0]]),
                               ts_enter, lambda q, x=x: q == x, _limit(hi + 1), through=True)
        for s, w in closing:
            if w <= hi and s[1] and _some_subset(s[3], s[2]):
                ts_ok |= mask[s] << w
    # product level: closed product walks through a π-node, a γ and an accepting node, weight m·P
    nodes = [graph.node_product(i) for i in range(graph.num_nodes)]
    top = max_multiplicity * hi
    prod_ok = 0
    for x in range(graph.num_nodes):
        q0 = prod.ts_state(nodes[x])
        if pi not in inst.label(q0) or ob.state_bits[q0] is None:
            continue

        def enter(s: tuple[int, int, bool, int, int], i: object) -> tuple[int, int, bool, int, int] | None:
            assert isinstance(i, int)
            q = prod.ts_state(nodes[i])
            bits = ob.state_bits[q]
            if bits is None:
                return None
            return (i, s[1] | gbits_of(inst.label(q)), s[2] or nodes[i] in prod.accepting, s[3] | bits,
                    s[4] | ob.need.get(nodes[i], 0))

        x0 = ob.state_bits[q0]
        assert x0 is not None
        pstart = (x, gbits_of(inst.label(q0)), nodes[x] in prod.accepting, x0, ob.need.get(nodes[x], 0))
        pmask, pclosing = _reach(pstart, _graph_steps(graph), enter, lambda i, x=x: i == x, _limit(top + 1),
                                 through=True)
        for s, w in pclosing:
            if w <= top and s[1] and s[2] and _some_subset(s[4], s[3]):
                prod_ok |= pmask[s] << w
    prod_bits = _bits(prod_ok, top + 1)
    lifted = np.zeros(hi + 1, dtype=bool)
    for m in range(1, max_multiplicity + 1):  # P is admissible when some m·P is a product-walk weight
        lifted |= prod_bits[::m][: hi + 1]
    ok = _bits(ts_ok, hi + 1) & lifted
    ok[0] = False
    return _from_bits(ok)


def single_visit_decoy(prod: Product, graph: LoopGraph, observed: frozenset[str] | None, period: int,
                       decoys: Iterable[str]) -> tuple[Lasso, str] | None:
    """A decoy with one π- and one γ-position per period, ``E(xi) = observed``, ``P(xi) = period``; None if none.

    Exhaustive over such decoys whose product loop goes once round (``m = 1``).
    ``graph`` is ``plain_loop_graph(prod)``.  The lasso returned still goes through the
    certificate checker with the plan it serves.
    """
    pi = prod.instance.optimize
    ob = _Observations(prod, observed)
    nodes = [graph.node_product(i) for i in range(graph.num_nodes)]
    limit = _limit(period + 1)
    for gamma in decoys:
        for x in range(graph.num_nodes):
            q0 = prod.ts_state(nodes[x])
            if pi not in prod.label(nodes[x]) or ob.state_bits[q0] is None:
                continue

            def enter(s: tuple[int, bool, bool, int, int], i: object,
                      gamma: str = gamma) -> tuple[int, bool, bool, int, int] | None:
                assert isinstance(i, int)
                q = prod.ts_state(nodes[i])
                lab = prod.label(nodes[i])
                bits = ob.state_bits[q]
                if bits is None or pi in lab or (gamma in lab and s[1]):
                    return None
                return (i, s[1] or gamma in lab, s[2] or nodes[i] in prod.accepting, s[3] | bits,
                        s[4] | ob.need.get(nodes[i], 0))

            x0 = ob.state_bits[q0]
            assert x0 is not None
            start = (x, gamma in prod.label(nodes[x]), nodes[x] in prod.accepting, x0, ob.need.get(nodes[x], 0))
            mask, closing = _reach(start, _graph_steps(graph), enter, lambda i, x=x: i == x, limit)
            for s, w in closing:
                if not (s[1] and s[2] and _some_subset(s[4], s[3])) or w > period or not (mask[s] >> (period - w)) & 1:
                    continue
                walk = _walk_back(graph, mask, start, s, period - w, enter)
                lasso = cheapest_prefix(prod, [prod.ts_state(nodes[i]) for i in walk], observed)
                if lasso is not None:
                    return lasso[0], gamma
    return None


def _walk_back(graph: LoopGraph, mask: dict[S, int], start: S, s: S, weight: int,
               enter: Callable[[S, Hashable], S | None]) -> list[int]:
    """The graph nodes of a walk ``start → … → s`` of exactly ``weight`` (each set bit was reached)."""
    by_node: dict[Hashable, list[S]] = {}
    for t in mask:
        by_node.setdefault(t[0], []).append(t)
    path = [s[0]]
    while s != start or weight != 0:
        for e in graph.in_edges[s[0]]:  # type: ignore[index]
            i = graph.edges[e][0]
            w = graph.edge_weight[e]
            if w > weight:
                continue
            prev = next((t for t in by_node.get(i, ()) if (mask[t] >> (weight - w)) & 1 and enter(t, s[0]) == s),
                        None)
            if prev is not None:
                s, weight = prev, weight - w
                path.append(s[0])
                break
        else:  # pragma: no cover - the bitsets are closed under predecessors
            raise AssertionError("single-visit decoy: a reached state has no predecessor")
    return [int(i) for i in path[::-1]]  # type: ignore[call-overload]
