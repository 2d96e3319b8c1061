"""Lasso runs ``u · v^ω`` of the transition system and their canonical form.

Convention (docs/semantics.md): ``prefix`` lists the states visited before the
loop (it starts at ``q0`` when non-empty), ``loop`` is non-empty and starts
right after the prefix (at ``q0`` when the prefix is empty); the edges are the
consecutive pairs of ``prefix + loop`` plus the wrap ``loop[-1] -> loop[0]``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Lasso:
    prefix: tuple[str, ...]
    loop: tuple[str, ...]

    def __init__(self, prefix: Sequence[str], loop: Sequence[str]) -> None:
        from milp_opacity.errors import PlanError

        for part, what in ((prefix, "prefix"), (loop, "loop")):
            if isinstance(part, (str, bytes)) or not isinstance(part, Iterable):
                raise PlanError(f"a run's {what} is a list of state names, got {type(part).__name__}")
        object.__setattr__(self, "prefix", tuple(str(q) for q in prefix))
        object.__setattr__(self, "loop", tuple(str(q) for q in loop))
        if not self.loop:
            raise PlanError("a run's loop has at least one state (u · v^ω with v non-empty)")

    def to_dict(self) -> dict[str, Any]:
        return {"prefix": list(self.prefix), "loop": list(self.loop)}

    @classmethod
    def from_dict(cls, data: Any) -> Lasso:
        from milp_opacity.errors import PlanError

        if not isinstance(data, dict) or "loop" not in data:
            raise PlanError(f"a run is an object {{prefix: [...], loop: [...]}}, got {str(data)[:80]}")
        prefix, loop = data.get("prefix") or [], data["loop"]
        if not isinstance(prefix, list) or not isinstance(loop, list):
            raise PlanError("a run's prefix and loop are lists of state names")
        if not all(isinstance(q, (str, int)) and not isinstance(q, bool) for q in prefix + loop):
            raise PlanError("a run's prefix and loop are lists of state names (strings)")
        return cls(prefix, loop)

    def unroll(self, steps: int) -> list[str]:
        """The first ``steps`` states of the infinite run."""
        out = list(self.prefix[:steps])
        i = 0
        while len(out) < steps:
            out.append(self.loop[i % len(self.loop)])
            i += 1
        return out

    def __str__(self) -> str:
        pre = " ".join(self.prefix)
        return (pre + " " if pre else "") + "(" + " ".join(self.loop) + ")^ω"


def _border_lengths(seq: Sequence[Any]) -> list[int]:
    """Knuth–Morris–Pratt failure function: ``out[i]`` = the longest proper border of ``seq[: i + 1]``."""
    out = [0] * len(seq)
    k = 0
    for i in range(1, len(seq)):
        while k and seq[i] != seq[k]:
            k = out[k - 1]
        if seq[i] == seq[k]:
            k += 1
        out[i] = k
    return out


def primitive_root_length(seq: Sequence[Any]) -> int:
    """Smallest ``d`` with ``seq == z^(len/d)`` for ``z = seq[:d]`` (linear time: ``n - border`` if it divides ``n``)."""
    n = len(seq)
    if n == 0:
        return 0
    d = n - _border_lengths(seq)[-1]
    return d if n % d == 0 else n


def least_rotation(seq: Sequence[Any]) -> int:
    """An index ``k`` with ``seq[k:] + seq[:k]`` the least rotation (Booth's algorithm, linear time; the elements
    need ``<``): one representative per rotation class without building every rotation."""
    n = len(seq)
    fail = [-1] * (2 * n)
    k = 0
    for j in range(1, 2 * n):
        x = seq[j % n]
        i = fail[j - k - 1]
        while i != -1 and x != seq[(k + i + 1) % n]:
            if x < seq[(k + i + 1) % n]:
                k = j - i - 1
            i = fail[i]
        if x != seq[(k + i + 1) % n]:  # here i == -1
            if x < seq[k % n]:
                k = j
            fail[j - k] = -1
        else:
            fail[j - k] = i + 1
    return k % n if n else 0


def canonical(lasso: Lasso) -> Lasso:
    """The same infinite run with a primitive loop and the shortest prefix.

    Two lassos describe the same infinite run iff their canonical forms are equal.
    """
    loop = list(lasso.loop[: primitive_root_length(lasso.loop)])
    prefix = list(lasso.prefix)
    if not loop:
        return Lasso(prefix, loop)
    back = 0  # prefix states that the loop, rotated back by as many, absorbs
    while back < len(prefix) and prefix[-1 - back] == loop[-1 - back % len(loop)]:
        back += 1
    shift = back % len(loop)
    return Lasso(prefix[: len(prefix) - back], loop[-shift:] + loop[:-shift] if shift else loop)


def rotations_equal(a: Sequence[Any], b: Sequence[Any]) -> bool:
    """Is ``b`` a rotation of ``a``?  (``b`` occurs in ``a·a``: a linear-time search with ``b``'s borders.)"""
    if len(a) != len(b):
        return False
    if not a:
        return True
    borders, k = _border_lengths(b), 0
    for x in list(a) + list(a)[:-1]:
        while k and x != b[k]:
            k = borders[k - 1]
        if x == b[k]:
            k += 1
            if k == len(b):
                return True
    return False
