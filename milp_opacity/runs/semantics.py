"""Run semantics (docs/semantics.md): costs, periods, observations, satisfaction.

Everything here is computed from the transition system alone (and Spot for
satisfaction), so the certificate checker can use it without trusting any solver.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from milp_opacity.buchi.translate import accepts_lasso
from milp_opacity.runs.lasso import Lasso, canonical, primitive_root_length
from milp_opacity.ts.instance import Instance

INF = math.inf


def _arc_weights(inst: Instance, path: Sequence[str], close: bool) -> list[int]:
    """Weights of the arcs along ``path`` (and back to its first state if ``close``): plain dict reads, as a
    100,000-state loop is checked several times per solve."""
    edges = inst.edges
    nxt = list(path[1:]) + [path[0]] if close else path[1:]
    return [edges[a] for a in zip(path, nxt)]  # type: ignore[index]


def loop_weight(inst: Instance, loop: Sequence[str]) -> int:
    """Total travel time of one traversal of the loop, the wrap edge included."""
    return sum(_arc_weights(inst, loop, True)) if loop else 0


def prefix_cost(inst: Instance, lasso: Lasso) -> int:
    """Travel time from ``q0`` to the first loop state (0 if the prefix is empty)."""
    return sum(_arc_weights(inst, list(lasso.prefix) + [lasso.loop[0]], False))


def run_prefix_cost(inst: Instance, lasso: Lasso) -> int:
    """Prefix cost of the *run*: that of its canonical lasso (shortest prefix), so it is representation-free."""
    return prefix_cost(inst, canonical(lasso))


def period(inst: Instance, lasso: Lasso) -> int:
    """Minimal period ``P(r)``: weight of the primitive root of the loop."""
    d = primitive_root_length(lasso.loop)
    return loop_weight(inst, lasso.loop[:d])


def gaps(inst: Instance, loop: Sequence[str], ap: str) -> list[int]:
    """Cyclic times between successive visits of ``ap``-states in the loop (wrap gap included)."""
    return _gaps_of(inst, loop, (ap,))[0]


def _gaps_of(inst: Instance, loop: Sequence[str], aps: Sequence[str]) -> list[list[int]]:
    """:func:`gaps` for several propositions, walking the loop's weights once."""
    if not loop:
        return [[] for _ in aps]
    times = [0, *itertools.accumulate(_arc_weights(inst, loop, True))]
    total = times[-1]
    labels = [inst.states[q] for q in loop]  # type: ignore[index]
    out = []
    for ap in aps:
        pos = [t for lab, t in zip(labels, times) if ap in lab]
        out.append([b - a for a, b in zip(pos, pos[1:])] + [pos[0] + total - pos[-1]] if pos else [])
    return out


def surveillance_cost(inst: Instance, lasso: Lasso | Sequence[str], ap: str) -> float:
    """``J_r(ap)``: largest time between successive ``ap`` visits in the periodic part; ``inf`` if never."""
    return surveillance_costs(inst, lasso, (ap,))[0]


def surveillance_costs(inst: Instance, lasso: Lasso | Sequence[str], aps: Sequence[str]) -> list[float]:
    """:func:`surveillance_cost` for several propositions at once (one pass over a long loop)."""
    loop = lasso.loop if isinstance(lasso, Lasso) else lasso
    return [max(g) if g else INF for g in _gaps_of(inst, loop, aps)]


def observed_set(inst: Instance, lasso: Lasso, *, loop_only: frozenset[str] = frozenset()) -> frozenset[str]:
    """``E(r)``: every observable proposition seen along the whole run, prefix included.

    Propositions in ``loop_only`` count only where the run shows them infinitely often, i.e. on its
    loop (the letter-history relaxation of the sequence model, :mod:`milp_opacity.reduce.letter_history`)."""
    out: set[str] = set()
    for q in lasso.prefix:
        out |= inst.observed(q) - loop_only
    for q in lasso.loop:
        out |= inst.observed(q)
    return frozenset(out)


@dataclass(frozen=True)
class ObsWord:
    """The observed word with empty letters deleted, as a canonical lasso of letters.

    ``loop == ()`` means the word is finite (the loop has no observable state).
    Two observed words are equal iff these canonical forms are equal.
    """

    prefix: tuple[frozenset[str], ...]
    loop: tuple[frozenset[str], ...]

    @property
    def finite(self) -> bool:
        return not self.loop

    def to_dict(self) -> dict[str, Any]:
        return {"prefix": [sorted(x) for x in self.prefix], "loop": [sorted(x) for x in self.loop]}

    @classmethod
    def from_dict(cls, data: Any) -> ObsWord:
        return cls(
            tuple(frozenset(x) for x in data.get("prefix", [])), tuple(frozenset(x) for x in data.get("loop", []))
        )

    def __str__(self) -> str:
        def let(x: frozenset[str]) -> str:
            return "{" + ",".join(sorted(x)) + "}"

        pre = " ".join(let(x) for x in self.prefix)
        if self.finite:
            return pre or "ε"
        return (pre + " " if pre else "") + "(" + " ".join(let(x) for x in self.loop) + ")^ω"


def canonical_word(prefix: Sequence[frozenset[str]], loop: Sequence[frozenset[str]]) -> ObsWord:
    if not loop:
        return ObsWord(tuple(prefix), ())
    lp = list(loop[: primitive_root_length(list(loop))])
    pre = list(prefix)
    while pre and pre[-1] == lp[-1]:
        lp = [lp[-1]] + lp[:-1]
        pre.pop()
    return ObsWord(tuple(pre), tuple(lp))


def observed_word(inst: Instance, lasso: Lasso) -> ObsWord:
    """``Obs(r)`` for the ``sequence`` model."""
    states, obs = inst.states, inst.observable
    pre = [x for x in (states[q] & obs for q in lasso.prefix) if x]  # type: ignore[index,operator]
    lp = [x for x in (states[q] & obs for q in lasso.loop) if x]  # type: ignore[index,operator]
    if not lp:
        return ObsWord(tuple(pre), ())
    return canonical_word(pre, lp)


def observation(inst: Instance, lasso: Lasso) -> frozenset[str] | ObsWord:
    """What the intruder sees under the instance's observation model."""
    return observed_set(inst, lasso) if inst.observation == "set" else observed_word(inst, lasso)


def satisfies(inst: Instance, formula: str, lasso: Lasso) -> bool:
    """Does the trace ``L(r_0) L(r_1) …`` satisfy ``formula``?  Decided by Spot."""
    return accepts_lasso(
        formula, [inst.label(q) for q in lasso.prefix], [inst.label(q) for q in lasso.loop]
    )


def structural_problems(inst: Instance, lasso: Lasso, who: str = "run") -> list[str]:
    """Why ``lasso`` is not a lasso of the TS at all (empty list: it is one)."""
    probs: list[str] = []
    if not lasso.loop:
        return [f"{who}: the loop is empty; a lasso needs a non-empty loop"]
    for q in lasso.prefix + lasso.loop:
        if q not in inst.states:
            probs.append(f"{who}: state {q!r} is not a state of the transition system")
    if probs:
        return probs
    first = lasso.prefix[0] if lasso.prefix else lasso.loop[0]
    if first != inst.initial:
        probs.append(f"{who}: starts at {first!r}, not at the initial state {inst.initial!r}")
    path = list(lasso.prefix) + list(lasso.loop) + [lasso.loop[0]]
    for a, b in zip(path, path[1:]):
        if (a, b) not in inst.edges:  # type: ignore[operator]
            probs.append(f"{who}: uses {a} -> {b}, which is not an edge of the transition system")
    return probs
