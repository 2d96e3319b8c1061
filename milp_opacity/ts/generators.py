"""Seeded random instances for tests and benchmarks.

Deterministic given the seed (one :class:`random.Random` per call, no global
state), always valid (the :class:`Instance` constructor is the judge), and
small enough by default for the exhaustive reference solver.

Conventions shared by every generator:

* the proposition pool is ``a, b, c, …`` (``n_aps`` of them), all declared even
  if no state carries them, so missions may mention any of them;
* ``π`` is drawn from the pool and placed on at least one state;
* at least one proposition other than ``π`` is unobservable and is a decoy
  candidate, and one decoy is placed on at least one state; the remaining
  propositions are observable or not at random;
* the mission comes from :data:`MISSION_TEMPLATES` (see :func:`random_mission`);
* ``observation`` is ``"set"``, ``"sequence"`` or ``"random"`` (drawn per seed); the TS, labels and
  mission depend on the seed only, so one seed gives the same instance under both models.
"""

from __future__ import annotations

import random
import string
from collections.abc import Sequence

from milp_opacity.ts.instance import OBSERVATION_MODELS, Instance

MISSION_TEMPLATES: tuple[str, ...] = (
    "true",
    "GF {a}",
    "GF {a} & GF {b}",
    "GF {a} & G({b} -> F {c})",
    "G !{c} & GF {a}",
    "F {a}",
    "G({a} -> X !{a}) & GF {b}",
)
"""The fixed LTL family; ``{a}``, ``{b}``, ``{c}`` are filled with distinct propositions."""


def random_mission(rng: random.Random, aps: Sequence[str]) -> str:
    """One mission from :data:`MISSION_TEMPLATES` over ``aps`` (placeholders get distinct APs when possible)."""
    aps = list(aps)
    if not aps:
        return "true"
    template = rng.choice(MISSION_TEMPLATES)
    if len(aps) >= 3:
        a, b, c = rng.sample(aps, 3)
    else:
        a, b, c = (rng.choice(aps) for _ in range(3))
    return template.format(a=a, b=b, c=c)


def _ap_pool(n_aps: int) -> list[str]:
    if not 2 <= n_aps <= 26:
        raise ValueError(f"n_aps must be between 2 and 26 (π plus at least one decoy), got {n_aps}")
    return list(string.ascii_lowercase[:n_aps])


def _mission_setup(
    rng: random.Random, states: list[str], n_aps: int, p_unlabelled: float, p_two_labels: float,
) -> tuple[dict[str, list[str]], str, list[str], list[str], list[str]]:
    """Labels, π, observable set, decoys and the pool: shared by all generators."""
    pool = _ap_pool(n_aps)
    pi = rng.choice(pool)
    others = [p for p in pool if p != pi]
    decoy = rng.choice(others)
    observable = [p for p in others if p != decoy and rng.random() < 0.6]
    if rng.random() < 0.5:
        observable.append(pi)
    unobservable = [p for p in pool if p not in observable]
    decoys = [p for p in unobservable if p != pi]
    labels: dict[str, list[str]] = {}
    for q in states:
        r = rng.random()
        if r < p_unlabelled:
            labels[q] = []
        elif r < p_unlabelled + p_two_labels:
            labels[q] = sorted(rng.sample(pool, 2))
        else:
            labels[q] = [rng.choice(pool)]
    for ap in (pi, decoy):  # π and one decoy must occur somewhere
        if not any(ap in labels[q] for q in states):
            q = rng.choice(states)
            labels[q] = sorted(set(labels[q]) | {ap})
    return labels, pi, sorted(observable), decoys, pool


def _observation(seed: int, observation: str) -> str:
    """The model to use; ``"random"`` draws one per seed, from its own stream so the TS does not change."""
    if observation == "random":
        return random.Random(f"observation-{seed}").choice(OBSERVATION_MODELS)
    if observation not in OBSERVATION_MODELS:
        raise ValueError(f"observation must be one of {OBSERVATION_MODELS} or 'random', got {observation!r}")
    return observation


def random_instance(
    seed: int,
    n_states: int = 5,
    *,
    extra_edges: int | None = None,
    n_aps: int = 3,
    max_weight: int = 3,
    p_unlabelled: float = 0.35,
    p_two_labels: float = 0.1,
    observation: str = "set",
    formula: str | None = None,
) -> Instance:
    """A small strongly connected TS: a random Hamiltonian cycle plus ``extra_edges`` random edges.

    ``extra_edges`` defaults to ``n_states // 2 + 1``; weights are integers in
    ``1..max_weight``; ``formula`` defaults to a :func:`random_mission`.
    """
    if n_states < 1:
        raise ValueError(f"n_states must be at least 1, got {n_states}")
    rng = random.Random(seed)
    observation = _observation(seed, observation)
    states = [f"q{i}" for i in range(n_states)]
    order = states[:1] + rng.sample(states[1:], n_states - 1)
    edges: dict[tuple[str, str], int] = {}
    for i in range(n_states):
        edges[(order[i], order[(i + 1) % n_states])] = rng.randint(1, max_weight)
    missing = [(s, t) for s in states for t in states if s != t and (s, t) not in edges]
    n_extra = n_states // 2 + 1 if extra_edges is None else extra_edges
    for s, t in rng.sample(missing, min(n_extra, len(missing))):
        edges[(s, t)] = rng.randint(1, max_weight)
    labels, pi, observable, decoys, pool = _mission_setup(rng, states, n_aps, p_unlabelled, p_two_labels)
    mission = formula if formula is not None else random_mission(rng, pool)
    return Instance(
        states=labels, initial="q0", edges=[(s, t, w) for (s, t), w in sorted(edges.items())], formula=mission,
        optimize=pi, observable=observable, decoys=decoys, observation=observation,
        name=f"random_n{n_states}_s{seed}", propositions=pool,
    )


def grid_instance(
    rows: int,
    cols: int,
    seed: int,
    *,
    n_aps: int = 3,
    max_weight: int = 3,
    p_unlabelled: float = 0.6,
    p_two_labels: float = 0.05,
    symmetric: bool = True,
    observation: str = "set",
    formula: str | None = None,
) -> Instance:
    """A ``rows × cols`` 4-neighbour grid, edges in both directions, random labels and weights.

    States are ``r{i}c{j}``; the initial state is ``r0c0``.  With ``symmetric``
    both directions of a road share one weight.
    """
    if rows < 1 or cols < 1 or rows * cols < 2:
        raise ValueError(f"a grid needs at least 2 cells, got {rows} x {cols}")
    rng = random.Random(seed)
    observation = _observation(seed, observation)
    states = [f"r{i}c{j}" for i in range(rows) for j in range(cols)]
    edges: dict[tuple[str, str], int] = {}
    for i in range(rows):
        for j in range(cols):
            for di, dj in ((0, 1), (1, 0)):
                if i + di < rows and j + dj < cols:
                    s, t = f"r{i}c{j}", f"r{i + di}c{j + dj}"
                    w = rng.randint(1, max_weight)
                    edges[(s, t)] = w
                    edges[(t, s)] = w if symmetric else rng.randint(1, max_weight)
    labels, pi, observable, decoys, pool = _mission_setup(rng, states, n_aps, p_unlabelled, p_two_labels)
    mission = formula if formula is not None else random_mission(rng, pool)
    return Instance(
        states=labels, initial="r0c0", edges=[(s, t, w) for (s, t), w in edges.items()], formula=mission,
        optimize=pi, observable=observable, decoys=decoys, observation=observation,
        name=f"grid_{rows}x{cols}_s{seed}", propositions=pool,
    )
