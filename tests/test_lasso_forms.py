"""The lasso helpers (primitive roots, canonical forms, rotations) against their definitions, in plain Python."""

from __future__ import annotations

import random

import pytest

from milp_opacity.runs.lasso import Lasso, canonical, least_rotation, primitive_root_length, rotations_equal


def _root_by_definition(seq: list[str]) -> int:
    n = len(seq)
    return next(d for d in range(1, n + 1) if n % d == 0 and all(seq[i] == seq[i % d] for i in range(n)))


def _canonical_by_definition(lasso: Lasso) -> Lasso:
    loop = list(lasso.loop[: _root_by_definition(list(lasso.loop))])
    prefix = list(lasso.prefix)
    while prefix and prefix[-1] == loop[-1]:  # absorb the prefix's last state into the loop, one at a time
        loop = [loop[-1], *loop[:-1]]
        prefix.pop()
    return Lasso(prefix, loop)


def _word(rng: random.Random) -> list[str]:
    """Short words over few letters, often powers, so roots, borders and rotations are all exercised."""
    root = [rng.choice("ab" if rng.random() < 0.5 else "abc") for _ in range(rng.randint(1, 5))]
    return root * rng.randint(1, 4) + ([] if rng.random() < 0.7 else [rng.choice("abc")])


@pytest.mark.parametrize("seed", range(300))
def test_linear_time_forms_match_their_definitions(seed: int) -> None:
    rng = random.Random(seed)
    loop = _word(rng)
    assert primitive_root_length(loop) == _root_by_definition(loop)
    prefix = [rng.choice("abc") for _ in range(rng.randint(0, 3))] + (loop * rng.randint(0, 2))[: rng.randint(0, 9)][::-1]
    lasso = Lasso(prefix, loop)
    assert canonical(lasso) == _canonical_by_definition(lasso)
    other = _word(rng) if rng.random() < 0.3 else loop[(shift := rng.randrange(len(loop))):] + loop[:shift]
    if rng.random() < 0.2 and other:
        other = other[:-1] + ["c" if other[-1] != "c" else "a"]
    expected = len(other) == len(loop) and any(loop[i:] + loop[:i] == other for i in range(len(loop)))
    assert rotations_equal(loop, other) == expected


def test_long_loops() -> None:
    """A 30,000-state loop that is a cube: its root, its canonical form, a rotation (linear time, no quadratic scan)."""
    root = [f"s{i}" for i in range(10_000)]
    lasso = Lasso(["s9998", "s9999"], root * 3)
    assert primitive_root_length(lasso.loop) == 10_000
    assert canonical(lasso) == Lasso([], root[-2:] + root[:-2])
    assert rotations_equal(root, root[1234:] + root[:1234]) and not rotations_equal(root, root[::-1])


@pytest.mark.parametrize("seed", range(300))
def test_least_rotation_matches_the_definition(seed: int) -> None:
    rng = random.Random(10_000 + seed)
    seq = _word(rng) if rng.random() < 0.7 else [rng.randint(0, 3) for _ in range(rng.randint(1, 12))]
    k = least_rotation(seq)
    assert 0 <= k < len(seq)
    assert seq[k:] + seq[:k] == min(seq[i:] + seq[:i] for i in range(len(seq)))
