"""The letter-history lift: a ``set`` model that sees pieces of the ``sequence`` intruder's word.

The ``set`` intruder sees which letters a run shows; the ``sequence`` intruder sees them in order.
In between sit intruders that also see which *k-grams* (``k`` consecutive observable letters, empty
letters deleted) the word shows *infinitely often*.  Each is a ``set`` intruder on a lifted TS:
state ``(q, h)`` is ``q`` entered with ``h`` = the last ``≤ k−1`` letters shown before it, and an
observable ``q`` also shows a fresh proposition naming the gram ``h·L_o(q)``; the intruder counts
the fresh propositions only on a run's loop (``solve_stations(prefix_hidden=...)``,
``observed_set(loop_only=...)``).  The lift is deterministic, so runs correspond one to one and keep
their weights, the mission's propositions, ``J``, the prefix cost and the period (a primitive lifted
loop projects to a primitive loop and back: docs/formulation.md step 0 (e)).  Equal words have equal
letters and recur on equal grams, so every ``sequence``-opaque pair of ``T`` is opaque on the lift
with the same key: the lift's optimum is a global lower bound on the ``sequence`` model's key, never
weaker than the plain ``set`` one, and stronger with ``k``.  :func:`project` maps a lifted run back.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from milp_opacity.runs.lasso import Lasso
from milp_opacity.ts.instance import Instance

Letter = frozenset[str]
GRAM_PREFIX = "_gram"
"""Name stem of the lift's fresh propositions (``_gram0``, ``_gram1``, …; a stem no input uses is picked)."""


@dataclass(frozen=True)
class HistoryLift:
    """The lifted instance and what maps its runs back."""

    instance: Instance
    source: Instance  # the TS it lifts
    order: int  # k: the grams' length
    origin: dict[str, str]  # lifted state -> state of the original TS
    grams: dict[str, tuple[Letter, ...]]  # fresh proposition -> the gram it names
    names: dict[tuple[str, tuple[Letter, ...]], str]  # (state, letters before it) -> lifted state

    @property
    def loop_only(self) -> frozenset[str]:
        """The fresh propositions: the intruder counts them on a run's loop only."""
        return frozenset(self.grams)


def lift_history(inst: Instance, order: int, *, max_states: int | None = None) -> HistoryLift | None:
    """The ``order``-gram lift of ``inst`` (its reachable part), or None above ``max_states`` states."""
    if order < 1:
        raise ValueError(f"order is a gram length ≥ 1, got {order}")
    keep = order - 1
    stem = GRAM_PREFIX
    while any(p.startswith(stem) for p in inst.propositions):  # type: ignore[union-attr]
        stem = "_" + stem
    succ: dict[str, list[tuple[str, int]]] = {q: [] for q in inst.states}
    for (s, t), w in inst.edges.items():  # type: ignore[union-attr]
        succ[s].append((t, w))
    names: dict[tuple[str, tuple[Letter, ...]], str] = {}
    grams: dict[tuple[Letter, ...], str] = {}
    labels: dict[str, list[str]] = {}
    edges: list[tuple[str, str, int]] = []
    origin: dict[str, str] = {}
    todo: deque[tuple[str, tuple[Letter, ...]]] = deque()

    def name(q: str, h: tuple[Letter, ...]) -> str:
        key = (q, h)
        got = names.get(key)
        if got is None:
            got = names[key] = f"{q}|{len(names)}"
            origin[got] = q
            aps = set(inst.states[q])  # type: ignore[index]
            letter = inst.observed(q)
            if letter:
                gram = (*h, letter)
                if gram not in grams:
                    grams[gram] = f"{stem}{len(grams)}"
                aps.add(grams[gram])
            labels[got] = sorted(aps)
            todo.append(key)
        return got

    start = name(inst.initial, ())
    while todo:
        if max_states is not None and len(names) > max_states:
            return None
        q, h = todo.popleft()
        nh = _after(h, inst.observed(q), keep)
        src = names[(q, h)]
        for t, w in succ[q]:
            edges.append((src, name(t, nh), w))
    lifted = Instance(
        states=labels, initial=start, edges=edges, formula=inst.formula, optimize=inst.optimize,  # type: ignore[arg-type]
        observable=sorted(inst.observable) + sorted(grams.values()), decoys=list(inst.decoys),  # type: ignore[arg-type]
        observation="set", name=f"{inst.name}_grams{order}",
        propositions=sorted(inst.propositions) + sorted(grams.values()),  # type: ignore[arg-type]
        mission_hoa=inst.mission_hoa)
    return HistoryLift(lifted, inst, order, origin, {v: k for k, v in grams.items()}, names)


def _after(h: tuple[Letter, ...], letter: Letter, keep: int) -> tuple[Letter, ...]:
    """The letter history after a state showing ``letter`` (the last ``keep`` letters; empty letters are deleted)."""
    if not letter:
        return h
    return (*h, letter)[-keep:] if keep else ()


def project(lift: HistoryLift, run: Lasso) -> Lasso:
    """A lifted run as the run of the original TS it stands for (same weights, same word)."""
    return Lasso([lift.origin[q] for q in run.prefix], [lift.origin[q] for q in run.loop])


def lift_run(lift: HistoryLift, run: Lasso) -> Lasso:
    """The lifted run standing for ``run`` (its loop unrolled until the letter history repeats)."""
    keep = lift.order - 1
    h: tuple[Letter, ...] = ()
    out: list[str] = []

    def step(q: str) -> None:
        nonlocal h
        out.append(lift.names[(q, h)])
        h = _after(h, lift.source.observed(q), keep)

    for q in run.prefix:
        step(q)
    starts: dict[tuple[Letter, ...], int] = {}
    while h not in starts:
        starts[h] = len(out)
        for q in run.loop:
            step(q)
    cut = starts[h]
    return Lasso(out[:cut], out[cut:])
