"""What a finite word does to the mission automaton: a relation on its states, with acceptance.

Between two stations a run passes only unlabelled states, where the Büchi automaton reads the empty
letter; what matters of such a stretch is therefore not the walk but the *relation* it induces on the
automaton's states: from ``b``, which ``b'`` can be reached reading the stretch, and can the automaton
pass an accepting state on the way.  Relations compose like the words they stand for, so a whole
segment (several stations) or a whole loop has one relation, and a lasso ``u·z^ω`` is accepted iff the
state reached after ``u`` can reach a cycle of ``z``'s relation that passes an accepting state
(:meth:`Relation.accepts_from`).  This is what lets the station engine decide acceptance on a handful of
stations instead of on the product with the whole map (docs/formulation.md, "Station engine").

``Relation.rows[b] = (reach, accept)``: bitmasks over automaton states; ``accept ⊆ reach`` are the
targets reachable while passing (entering) an accepting state.  The automaton is state-based and reads
a state's label on *entering* it (docs/semantics.md, "Product labelling convention"), so "passing" means
one of the states entered after a letter is accepting; the start state of the word does not count.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

from milp_opacity.buchi.translate import Buchi

MAX_EMPTY_CLASSES = 256
"""At most this many distinct relations of ``ε^k`` (k = 0, 1, …) before the station engine gives up
(formulas such as ``X X … X a`` count steps; the lifted formulations still handle them)."""


def bit_indices(mask: int) -> Iterable[int]:
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


_THEN: dict[tuple[Relation, Relation], Relation] = {}
_THEN_MAX = 200_000


@dataclass(frozen=True)
class Relation:
    """``rows[b] = (reach, accept)``: the automaton states reachable from ``b`` reading a word, and those
    reachable while entering an accepting state on the way."""

    rows: tuple[tuple[int, int], ...]

    @classmethod
    def identity(cls, n: int) -> Relation:
        return cls(tuple((1 << b, 0) for b in range(n)))

    @classmethod
    def letter(cls, aut: Buchi, aps_true: Iterable[str]) -> Relation:
        """One step of the automaton reading the letter that sets exactly ``aps_true``."""
        rows = []
        acc = sum(1 << b for b in aut.accepting)
        for b in range(aut.num_states):
            reach = sum(1 << d for d in set(aut.successors(b, aps_true)))
            rows.append((reach, reach & acc))
        return cls(tuple(rows))

    def then(self, other: Relation) -> Relation:
        """The relation of ``self``'s word followed by ``other``'s (memoised: monitors compose few distinct
        relations millions of times)."""
        key = (self, other)
        hit = _THEN.get(key)
        if hit is None:
            if len(_THEN) >= _THEN_MAX:
                _THEN.clear()
            hit = _THEN[key] = self._then(other)
        return hit

    def _then(self, other: Relation) -> Relation:
        out = []
        for reach, accept in self.rows:
            r2 = a2 = 0
            for mid in bit_indices(reach):
                r, a = other.rows[mid]
                r2 |= r
                a2 |= a
                if (accept >> mid) & 1:
                    a2 |= r
            out.append((r2, a2))
        return Relation(tuple(out))

    @property
    def size(self) -> int:
        return len(self.rows)

    def reach(self, b: int) -> int:
        return self.rows[b][0]

    @cached_property
    def good_starts(self) -> int:
        """Bitmask of states ``b`` from which the word repeated forever can be accepted.

        In the graph ``b → b'`` (``b'`` in ``reach(b)``) an accepting cycle is one inside a strongly
        connected component with an edge ``b → b'`` in ``accept(b)``; ``b`` is good iff it reaches one.
        """
        n = self.size
        succ = [list(bit_indices(r)) for r, _ in self.rows]
        comp = _scc(n, succ)
        good_comp = set()
        for b, (_, accept) in enumerate(self.rows):
            for d in bit_indices(accept):
                if comp[d] == comp[b]:
                    good_comp.add(comp[b])
        good = 0
        # reverse reachability from the good components
        pred: list[list[int]] = [[] for _ in range(n)]
        for b in range(n):
            for d in succ[b]:
                pred[d].append(b)
        todo = [b for b in range(n) if comp[b] in good_comp]
        for b in todo:
            good |= 1 << b
        while todo:
            d = todo.pop()
            for b in pred[d]:
                if not (good >> b) & 1:
                    good |= 1 << b
                    todo.append(b)
        return good

    def accepts_from(self, b: int) -> bool:
        """Is ``z^ω`` accepted from automaton state ``b`` (``z`` the word of this relation)?"""
        return bool((self.good_starts >> b) & 1)

    def dominates(self, other: Relation) -> bool:
        """Every move of ``other`` is a move of ``self`` (so ``self`` can replace ``other`` in any run)."""
        return all(r & r2 == r2 and a & a2 == a2 for (r, a), (r2, a2) in zip(self.rows, other.rows, strict=True))


def _scc(n: int, succ: list[list[int]]) -> list[int]:
    """Component id per node (Tarjan, iterative)."""
    index = [-1] * n
    low = [0] * n
    on = [False] * n
    comp = [-1] * n
    stack: list[int] = []
    counter = 0
    ncomp = 0
    for root in range(n):
        if index[root] != -1:
            continue
        work = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on[v] = True
            if i < len(succ[v]):
                work.append((v, i + 1))
                w = succ[v][i]
                if index[w] == -1:
                    work.append((w, 0))
                elif on[w]:
                    low[v] = min(low[v], index[w])
                continue
            for w in succ[v]:
                if on[w] and comp[w] == -1:
                    low[v] = min(low[v], low[w])
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on[w] = False
                    comp[w] = ncomp
                    if w == v:
                        break
                ncomp += 1
    return comp


@dataclass(frozen=True)
class EmptyWordClasses:
    """The relations of ``ε^k`` for every ``k``: ``classes[c]`` for the class ``c`` of ``k``.

    ``ε^0, ε^1, …`` is eventually periodic (finitely many relations): ``classes[k]`` for ``k < len``, and
    past that the classes repeat from ``start`` with period ``len - start``.  The station engine tracks
    only the class of the number of unlabelled states a walk has passed, which is all the automaton can
    tell about it.
    """

    classes: tuple[Relation, ...]
    start: int  # first class of the repeating part

    @classmethod
    def of(cls, aut: Buchi) -> EmptyWordClasses:
        eps = Relation.letter(aut, ())
        seen: dict[Relation, int] = {}
        cur = Relation.identity(aut.num_states)
        out: list[Relation] = []
        while cur not in seen:
            if len(out) >= MAX_EMPTY_CLASSES:
                from milp_opacity.errors import UnsupportedError

                raise UnsupportedError(
                    f"the automaton of the mission distinguishes more than {MAX_EMPTY_CLASSES} lengths of "
                    "unlabelled stretches (a formula counting steps, e.g. with many X): the station engine "
                    "cannot compress it; use formulation='lazy'")
            seen[cur] = len(out)
            out.append(cur)
            cur = cur.then(eps)
        return cls(tuple(out), seen[cur])

    def __len__(self) -> int:
        return len(self.classes)

    def of_length(self, k: int) -> int:
        """The class of ``ε^k``."""
        if k < len(self.classes):
            return k
        per = len(self.classes) - self.start
        return self.start + (k - self.start) % per

    def next(self, c: int) -> int:
        """The class of ``ε^(k+1)`` when ``ε^k`` has class ``c``."""
        return c + 1 if c + 1 < len(self.classes) else self.start
