"""The intruder's information states about one run, from the initial state (lazily explored).

The same construction as the bipartite synthesizer (Definition 2,
``synthesizer/bipartite.py``): a Y-state is the set of product states the run may be
in right after a letter, its Z-state the unobservable reach of that set, and
``NX(Z, o)`` the Y-state after the next letter ``o``.  Two differences, both because
it serves the ``sequence`` MILP (``engines/sequence/oracle.py``) rather than Algorithm 1:
it starts at the product's initial states (the run's prefix matters: the intruder sees
it), so the initial Y-state carries the initial state's letter, which may be empty; and
it is built on demand, only as far as a search asks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from milp_opacity.product.product import Product
from milp_opacity.synthesizer.bipartite import observable_reach, unobservable_reach

Letter = frozenset[str]


@dataclass
class Observer:
    """Y-states of ``product`` reached from its initial states; ``reach(y)`` is the Z-state ``UR(y)``."""

    product: Product
    y_states: list[frozenset[int]] = field(default_factory=list)
    _index: dict[frozenset[int], int] = field(default_factory=dict, repr=False)
    _reach: dict[int, frozenset[int]] = field(default_factory=dict, repr=False)
    _next: dict[int, dict[Letter, int]] = field(default_factory=dict, repr=False)
    _obs: list[Letter] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        inst = self.product.instance
        self._obs = [inst.observed(q) for q, _ in self.product.nodes]
        self.initial = self._add(frozenset(self.product.initial))

    def _add(self, states: frozenset[int]) -> int:
        i = self._index.get(states)
        if i is None:
            i = self._index[states] = len(self.y_states)
            self.y_states.append(states)
        return i

    def reach(self, y: int) -> frozenset[int]:
        """``UR(y)``: where the run may be after the letters of ``y`` and any silent moves."""
        got = self._reach.get(y)
        if got is None:
            got, _ = unobservable_reach(self.product, self.y_states[y], self._obs)
            self._reach[y] = got
        return got

    def next(self, y: int, letter: Letter) -> int | None:
        """``NX(UR(y), letter)``; None if the run cannot show ``letter`` next."""
        nxt = self._next.get(y)
        if nxt is None:
            nxt = {o: self._add(frozenset(v for _, v, _ in tr))
                   for o, tr in observable_reach(self.product, self.reach(y), self._obs).items()}
            self._next[y] = nxt
        return nxt.get(letter)

    def explore(self, limit: int = 100_000) -> bool:
        """Build every reachable Y-state (for ``info`` and drawings); False if ``limit`` stopped it."""
        todo = [self.initial]
        seen = {self.initial}
        while todo:
            if len(self.y_states) > limit:
                return False
            y = todo.pop()
            self.next(y, frozenset())
            for y2 in self._next[y].values():
                if y2 not in seen:
                    seen.add(y2)
                    todo.append(y2)
        return True

    def sizes(self) -> dict[str, int]:
        """Y-states, distinct Z-states and letter edges built so far."""
        return {"Y": len(self.y_states), "Z": len(set(self._reach.values())),
                "edges": sum(len(d) for d in self._next.values())}

    def to_dot(self) -> str:
        """Graphviz text of what has been built: Y-states (boxes) with their product states, letter edges."""
        prod = self.product
        lines = ["digraph observer {", "  rankdir=LR;"]
        for i, ys in enumerate(self.y_states):
            members = "\\n".join(f"({prod.nodes[v][0]},{prod.nodes[v][1]})" for v in sorted(ys))
            style = ", style=bold" if i == self.initial else ""
            lines.append(f'  Y{i} [shape=box{style}, label="Y{i}\\n{members}"];')
        for i, d in sorted(self._next.items()):
            for o, j in d.items():
                lines.append(f'  Y{i} -> Y{j} [label="{",".join(sorted(o))}"];')
        lines.append("}")
        return "\n".join(lines)
