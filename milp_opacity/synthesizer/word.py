"""The decoy's product with a word tracker: "ξ shows this word" as a property of a graph.

The ``sequence`` intruder sees the word of observable letters (empty letters
deleted, docs/semantics.md).  A *tracker* is a small automaton over those
letters that says what the intruder may see next; its product with the decoy's
product ``T × B`` is again a :class:`~milp_opacity.product.product.Product`
(TS moves, TS weights), so every decoy search of the set model (path floor,
relaxed and exact clock models, single-visit witness) runs on it unchanged:

* a move into a state with no observable proposition leaves the tracker where it is;
* a move into an observable state must read the tracker's next letter;
* a node is accepting when ``B``'s state is and the tracker is in its *periodic*
  part, so an accepting loop reads the word's loop (or, for a finite word, nothing
  after the last letter).

Two trackers: :class:`WordTracker` follows one canonical word (prefix letters, then
the primitive loop: a decoy may enter the loop word at any phase its prefix leads
to), :class:`LoopClassTracker` follows every prefix the intruder could see from the
plan ρ (its observer, ``synthesizer/observer.py``) and then ρ's loop word from the
phase at which ρ enters it.  Why a decoy loop goes at most ``|B|`` times round its
TS loop here too: one round of the TS loop reads a whole number of rounds of the
primitive loop word, so the tracker is back where it was after every round.
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import primitive_root_length
from milp_opacity.runs.semantics import ObsWord
from milp_opacity.synthesizer.observer import Observer

Letter = frozenset[str]


class Tracker(Protocol):
    """What the intruder may see next, as a (possibly nondeterministic) automaton over letters."""

    def start(self, letter: Letter) -> list[Hashable]:
        """States after the initial state's letter (empty: nothing observable there)."""

    def step(self, state: Hashable, letter: Letter) -> list[Hashable]:
        """States after a move into a state showing ``letter`` (empty letter: a silent move)."""

    def periodic(self, state: Hashable) -> bool:
        """In the part of the word a loop may read forever."""

    def describe(self, state: Hashable) -> str:
        """A short name for drawings."""

    def loop_class(self) -> tuple[Letter, ...]:
        """The conjugacy class (least rotation) of the loop word every accepted loop reads."""


@dataclass(frozen=True)
class WordTracker:
    """One canonical word: state = letters consumed, loop positions wrapping (``n + m`` states).

    For a finite word (``m = 0``) state ``n`` means "all letters seen" and nothing observable may follow.
    """

    word: ObsWord

    def start(self, letter: Letter) -> list[Hashable]:
        return self.step(0, letter)

    def step(self, state: Hashable, letter: Letter) -> list[Hashable]:
        assert isinstance(state, int)
        if not letter:
            return [state]
        n, m = len(self.word.prefix), len(self.word.loop)
        if state < n:
            expected = self.word.prefix[state]
        elif m:
            expected = self.word.loop[state - n]
        else:
            return []
        if letter != expected:
            return []
        nxt = state + 1
        return [n if m and nxt == n + m else nxt]

    def periodic(self, state: Hashable) -> bool:
        assert isinstance(state, int)
        return state >= len(self.word.prefix)

    def future(self, state: int) -> tuple[Letter, ...] | None:
        """The primitive loop word read from here on (``()``: nothing more), or None in the prefix part."""
        n = len(self.word.prefix)
        if state < n:
            return None
        j = state - n
        return self.word.loop[j:] + self.word.loop[:j]

    def describe(self, state: Hashable) -> str:
        assert isinstance(state, int)
        n = len(self.word.prefix)
        return f"w{state}" if state < n else f"w{state}°"

    def loop_class(self) -> tuple[Letter, ...]:
        """The conjugacy class (least rotation) of the loop word every accepted loop reads."""
        return conjugacy_class(self.word.loop)[0]


def loop_future(letters: Sequence[Letter], entry: int) -> tuple[Letter, ...]:
    """The primitive loop word a run reads after entering its loop at position ``entry``.

    ``letters[i]`` is what loop position ``i`` shows; the run has already read the entry's
    own letter, so the word starts at ``entry + 1`` (empty letters deleted, primitive root).
    """
    return LoopFutures(letters).at(entry)


class LoopFutures:
    """:func:`loop_future` for every entry of one loop, each in time proportional to the word (not the loop).

    Entries between two letter positions read the same word, so it is computed once per letter position
    (the next one after the entry), when first asked: a loop of 20,000 states with 5 letters costs 5 words,
    not 20,000 scans of the loop."""

    def __init__(self, letters: Sequence[Letter]) -> None:
        self.n = len(letters)
        self.pos = [i for i, x in enumerate(letters) if x]
        self.seq = [letters[i] for i in self.pos]
        self.root = primitive_root_length(self.seq) if self.seq else 0
        self._memo: dict[int, tuple[Letter, ...]] = {}

    def at(self, entry: int) -> tuple[Letter, ...]:
        if not self.seq:
            return ()
        i = bisect.bisect_right(self.pos, entry % self.n)  # the first letter position after the entry, cyclically
        i %= len(self.pos)
        got = self._memo.get(i)
        if got is None:
            rot = self.seq[i:] + self.seq[:i]
            got = self._memo[i] = tuple(rot[:self.root])
        return got


def conjugacy_class(word: tuple[Letter, ...]) -> tuple[tuple[Letter, ...], int]:
    """(least rotation of a primitive word, the phase ``p`` with ``least[p:] + least[:p] == word``)."""
    if not word:
        return (), 0
    n = len(word)

    def key(r: int) -> list[tuple[str, ...]]:
        return [tuple(sorted(word[(r + j) % n])) for j in range(n)]

    best = min(range(n), key=key)
    least = word[best:] + word[:best]
    return least, (n - best) % n


def _loop_step(loop: tuple[Letter, ...], p: int, letter: Letter) -> list[Hashable]:
    """Loop part of a tracker: at phase ``p`` a silent move stays, ``loop[p]`` advances, any other letter fails."""
    if not letter:
        return [("L", p)]
    if loop and letter == loop[p]:
        return [("L", (p + 1) % len(loop))]
    return []


class _PhasedLoop:
    """Trackers whose periodic part is one loop word ``loop`` read from a phase: states ``("L", p)``."""

    loop: tuple[Letter, ...]

    def periodic(self, state: Hashable) -> bool:
        return state[0] == "L"  # type: ignore[index,no-any-return]

    def describe(self, state: Hashable) -> str:
        kind, x = state  # type: ignore[misc]
        return f"{kind}{x}"

    def loop_class(self) -> tuple[Letter, ...]:
        return self.loop


@dataclass
class LoopClassTracker(_PhasedLoop):
    """Every prefix the plan ρ may take, then ρ's loop word (one conjugacy class) from its entry phase.

    Prefix part: ``("Y", y)`` — the intruder's information state ``y`` about ρ (``observer``):
    the set of ρ's product states consistent with the letters seen so far.  When ρ may be at a
    loop entry ``v`` (``v`` in the unobservable reach of ``y``), the tracker may hand over to
    ``("L", p)``: ρ's next letter is ``loop[p]`` (``phases[v]`` lists the ``p``).  Loop part:
    deterministic, ``loop`` read round and round (nothing observable if ``loop`` is empty).
    """

    observer: Observer
    loop: tuple[Letter, ...]
    phases: dict[int, set[int]]  # ρ's product state at a loop entry -> phases of its next letter
    _phases_of: dict[int, frozenset[int]] = field(default_factory=dict, repr=False)

    def start(self, letter: Letter) -> list[Hashable]:
        return [("Y", self.observer.initial)]

    def phases_of(self, y: int) -> frozenset[int]:
        got = self._phases_of.get(y)
        if got is None:
            got = frozenset(p for v in self.observer.reach(y) for p in self.phases.get(v, ()))
            self._phases_of[y] = got
        return got

    def step(self, state: Hashable, letter: Letter) -> list[Hashable]:
        kind, x = state  # type: ignore[misc]
        if kind == "L":
            return _loop_step(self.loop, x, letter)
        out: list[Hashable] = []
        if not letter:
            out.append(state)
        else:
            y2 = self.observer.next(x, letter)
            if y2 is not None:
                out.append(("Y", y2))
        for p in sorted(self.phases_of(x)):
            out.extend(_loop_step(self.loop, p, letter))
        return out



@dataclass(frozen=True)
class FreeTracker(_PhasedLoop):
    """Any prefix at all, then ``loop`` (a least rotation) from any phase: the class-level question.

    A decoy accepted here has an eventually periodic word whose loop is conjugate to
    ``loop``; with no decoy here, no run whose loop word is in that class has a decoy at
    all, whatever its prefix (a necessary condition for every prefix at once).
    """

    loop: tuple[Letter, ...]

    def start(self, letter: Letter) -> list[Hashable]:
        return [("F", 0)]

    def step(self, state: Hashable, letter: Letter) -> list[Hashable]:
        kind, x = state  # type: ignore[misc]
        if kind == "L":
            return _loop_step(self.loop, x, letter)
        out: list[Hashable] = [state]
        for p in range(max(1, len(self.loop))):
            out.extend(_loop_step(self.loop, p, letter))
        return out



@dataclass
class WordProduct(Product):
    """``(T × B) × tracker``: node ``k`` is the pair ``pairs[k] = (node of base, tracker state)``."""

    base: Product | None = None
    tracker: Any = None
    pairs: list[tuple[int, Hashable]] = field(default_factory=list)

    def sizes(self) -> dict[str, int]:
        out = super().sizes()
        out["periodic"] = sum(1 for _, t in self.pairs if self.tracker.periodic(t))
        return out

    @property
    def loop_class(self) -> tuple[Letter, ...]:
        """The conjugacy class of the loop word of every accepted loop (least rotation; ``()``: silent)."""
        return self.tracker.loop_class()  # type: ignore[no-any-return]

    def dot_node(self, v: int) -> tuple[str, str]:
        """(label, extra attributes) of node ``v`` in :meth:`to_dot`: ``(q, b | tracker state)``, periodic shaded."""
        assert self.base is not None
        q, _ = self.nodes[v]
        b, t = self.base.nodes[self.pairs[v][0]][1], self.pairs[v][1]
        obs = ",".join(sorted(self.instance.observed(q)))
        return f"({q},{b}|{self.tracker.describe(t)})\\n{obs}", (
            ', style=filled, fillcolor="#e8f5e9"' if self.tracker.periodic(t) else "")


def word_product(base: Product, tracker: Tracker) -> WordProduct:
    """The reachable part of ``base × tracker`` (breadth first from the initial states)."""
    inst = base.instance
    obs = [inst.observed(q) for q, _ in base.nodes]
    pairs: list[tuple[int, Hashable]] = []
    index: dict[tuple[int, Hashable], int] = {}
    succ: list[list[int]] = []
    queue: deque[int] = deque()

    def node(v: int, t: Hashable) -> int:
        key = (v, t)
        k = index.get(key)
        if k is None:
            k = index[key] = len(pairs)
            pairs.append(key)
            succ.append([])
            queue.append(k)
        return k

    moves: dict[tuple[Hashable, frozenset[str]], list[Hashable]] = {}  # trackers are functions of (state, letter)

    def step(t: Hashable, letter: frozenset[str]) -> list[Hashable]:
        got = moves.get((t, letter))
        if got is None:
            got = moves[(t, letter)] = tracker.step(t, letter)
        return got

    initial = [node(v, t) for v in base.initial for t in tracker.start(obs[v])]
    base_succ = base.succ
    while queue:
        k = queue.popleft()
        v, t = pairs[k]
        succ[k] = [node(u, t2) for u in base_succ[v] for t2 in step(t, obs[u])]
    nodes = [(base.ts_state(v), k) for k, (v, _) in enumerate(pairs)]
    accepting = frozenset(k for k, (v, t) in enumerate(pairs) if v in base.accepting and tracker.periodic(t))
    return WordProduct(inst, base.automaton, nodes, {n: k for k, n in enumerate(nodes)}, sorted(set(initial)), succ,
                       accepting, base=base, tracker=tracker, pairs=pairs)


def decoy_base(inst: Any, infinite: bool) -> Product:
    """The decoy's ``T × B`` under the ``sequence`` model, before the tracker.

    For an infinite word ``B = B(φ ∧ GF π ∧ GF (o₁ | … | o_k))`` over the observable
    propositions: an accepting loop must read letters, so a silent loop inside the
    tracker's periodic part (which would show a finite word) is never accepting.  For a
    finite word the mission's own product: the tracker forbids letters after the last one.
    """
    from milp_opacity.product.product import build_product

    if infinite and inst.observable:
        # appended, as decoy_mission does, so that an HOA mission's leading token stays in front
        return build_product(inst, f"{inst.mission} & GF ({' | '.join(sorted(inst.observable))})")
    return build_product(inst, inst.mission)


def coupling_sizes(inst: Any, limit: int = 200_000) -> dict[str, Any]:
    """Sizes of what the ``sequence`` MILP couples rho and its decoy through (``milp-opacity info``).

    The decoy's product (infinite words), the intruder's observer of rho from ``q0``, and
    their prefix part: pairs (decoy product state, observer state) reachable with equal
    words — the part every loop-class word product shares (each class adds its loop
    positions).  ``complete`` is False when ``limit`` states stopped the exploration.
    """
    from milp_opacity.product.product import build_product

    base = decoy_base(inst, True)
    observer = Observer(build_product(inst, inst.mission))
    complete = observer.explore(limit)
    pairs = word_product(base, LoopClassTracker(observer, (), {})) if complete else None
    return {"decoy_product": Product.sizes(base), "observer": observer.sizes(),
            "prefix_pairs": {"states": pairs.num_states, "edges": pairs.num_edges} if pairs is not None else None,
            "complete": complete}


def plan_word_product(inst: Any, word: ObsWord) -> WordProduct:
    """The decoy's word product for one observed word (e.g. a plan's): what the oracle searches for that word."""
    return word_product(decoy_base(inst, bool(word.loop)), WordTracker(word))
