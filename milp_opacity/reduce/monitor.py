"""Walks of an arc-labelled graph watched by a finite monitor, with every weight they can have.

The station engine asks the same kind of question again and again: which weights can a walk have that
starts here, ends there, and whose *summary* (the observable propositions it shows, the automaton
relation it induces, how often it met π or γ) is such-and-such?  The summary is a finite monitor state
updated arc by arc, so the walks are those of a finite graph on (node, monitor) pairs, and their weights
are what :func:`milp_opacity.reduce.walks.walk_weights` computes exactly (arcs carry weight *sets*).
:func:`explore` builds that graph by search from the start states; :class:`MonitorGraph` maps weights
and concrete walks back to the base graph's arcs.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field

from milp_opacity import limits
from milp_opacity.errors import UnsupportedError
from milp_opacity.reduce.digraph import WeightedDigraph
from milp_opacity.reduce.periods import UPSet
from milp_opacity.reduce.walks import MAX_LIMIT as WALKS_MAX_LIMIT
from milp_opacity.reduce.walks import WalkWeights, walk_weights_until_certified

State = tuple[int, Hashable]  # (base node, monitor)
DEFAULT_LIMIT = 200_000
"""The first weight horizon of a monitor query; a query not certified periodic below it is run again with a
horizon four times larger, up to ``MAX_LIMIT`` (a chain of 196,608 cells has decoy loops of weight 262,152)."""
MAX_LIMIT = WALKS_MAX_LIMIT
"""Beyond this horizon an uncertified query is refused (:class:`~milp_opacity.errors.UnsupportedError`): its
weights would be exact only below the horizon, and every caller reads them as exact for every weight."""
MAX_STATES = 200_000
"""Monitor graphs larger than this are refused (the caller falls back to another formulation)."""


@dataclass
class MonitorGraph:
    """The reachable (node, monitor) states, the arcs between them, and the weighted digraph they form."""

    states: list[State]
    index: dict[State, int]
    base_arc: list[int]  # digraph arc index -> base arc id
    digraph: WeightedDigraph
    _answers: dict[tuple[int, tuple[int, ...]], WalkWeights] = field(default_factory=dict, repr=False)

    def at(self, node: int) -> list[int]:
        """State indices whose base node is ``node``."""
        return [i for i, (v, _) in enumerate(self.states) if v == node]

    def weights_from(self, start: int, targets: Iterable[int], *, limit: int | None = None,
                     min_arcs: int = 0) -> WalkWeights:
        """Walk weights from state ``start`` to each of ``targets`` (cached per query)."""
        tgts = tuple(sorted(set(targets)))
        key = (start * 2 + min_arcs, tgts)
        if key not in self._answers:
            ww = walk_weights_until_certified(self.digraph, {start: 0}, limit=DEFAULT_LIMIT if limit is None else limit,
                                              max_limit=MAX_LIMIT, targets=list(tgts), min_arcs=min_arcs)
            if not ww.certified:
                raise UnsupportedError(
                    f"the station engine's monitor walks did not become periodic below weight {ww.horizon} (stopped "
                    f"by its {ww.stopped_by} cap), so their weights are not certified for every period "
                    "(use formulation='lazy')")
            self._answers[key] = ww
        return self._answers[key]

    def arcs_of(self, answer: WalkWeights, target: int, w: int) -> list[tuple[int, int]] | None:
        """One walk of weight ``w`` to ``target`` as ``[(base arc, weight), …]``; None if there is none."""
        walk = answer.walk(target, w)
        if walk is None:
            return None
        return [(self.base_arc[a], x) for a, x in walk.arcs]


def explore(starts: Iterable[State], out_arcs: Callable[[int], Iterable[int]], arc_head: Callable[[int], int],
            arc_weights: Callable[[int], UPSet], step: Callable[[Hashable, int], Hashable | None],
            expand: Callable[[State], bool] | None = None, max_states: int = MAX_STATES) -> MonitorGraph:
    """All states reachable from ``starts``; ``step(monitor, arc)`` is the monitor after ``arc`` (None:
    the arc is not allowed); a state is expanded if it is a start or ``expand(state)`` holds."""
    states: list[State] = []
    index: dict[State, int] = {}
    arcs: list[tuple[int, int, int]] = []
    todo: list[int] = []
    start_ids = set()

    def add(s: State) -> int:
        i = index.get(s)
        if i is None:
            if len(states) >= max_states:
                raise UnsupportedError(f"more than {max_states} (station, summary) states: the station engine "
                                       "cannot compress this instance (use formulation='lazy')")
            i = index[s] = len(states)
            states.append(s)
            todo.append(i)
        return i

    for s in starts:
        start_ids.add(add(s))
    deadline = limits.current()
    popped = 0
    while todo:
        i = todo.pop()
        popped += 1
        if not popped & 4095:
            deadline.check("station monitor graphs")
        node, mon = states[i]
        if i not in start_ids and expand is not None and not expand(states[i]):
            continue
        for a in out_arcs(node):
            new = step(mon, a)
            if new is None:
                continue
            arcs.append((i, add((arc_head(a), new)), a))
    g = WeightedDigraph(len(states))
    base = []
    for u, v, a in arcs:
        w = arc_weights(a)
        if w:
            g.add_arc_set(u, v, w)
            base.append(a)
    return MonitorGraph(states, index, base, g)


def union_of(answer: WalkWeights, targets: Iterable[int]) -> UPSet:
    """The union of the weight sets of ``targets``."""
    out = UPSet.empty()
    for t in targets:
        out = out | answer.weights(t)
    return out
