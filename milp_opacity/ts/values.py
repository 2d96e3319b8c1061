"""The values an instance holds, checked at the boundary: travel times (weights) and names.

Weights are positive integers (costs are compared exactly) whose sum, in units of their common
factor, fits the engines' 64-bit arrays; names are printable so every file format writes them and
reads them back (GraphML is XML 1.0, which has no control characters).
"""

from __future__ import annotations

import math
import numbers
import reprlib
import unicodedata
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from milp_opacity.errors import InstanceError


def _short(value: Any) -> str:
    return reprlib.repr(value)


def as_weight(value: Any, where: str) -> int:
    """Integer travel time; exact integral floats (numpy's too) accepted, everything else rejected."""
    if type(value) is int and value > 0:  # the common case, without the abstract-class checks below
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or type(value).__name__ == "bool_":
        raise InstanceError(f"{where}: weight {_short(value)} is not a number; weights are positive integers")
    if isinstance(value, numbers.Integral):
        value = int(value)
    elif not isinstance(value, Fraction):
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise InstanceError(f"{where}: weight {value!r} is not finite; weights are positive integers")
    if value <= 0:
        raise InstanceError(f"{where}: weight {value!r} is not positive; weights are positive integers")
    if isinstance(value, int):
        return value
    frac = Fraction(value).limit_denominator(10**6)
    if frac.denominator == 1 and frac == value:
        return int(frac)
    raise InstanceError(
        f"{where}: weight {value!r} is not an integer. Costs are compared exactly (periods must be equal), "
        f"so weights must be positive integers: scale every weight by a common factor "
        f"(e.g. x{frac.denominator} makes this one {frac.numerator}) and round to the resolution you need"
    )


MAX_WEIGHT_SUM = 2**63 - 1
"""Largest sum of all weights (in units of their gcd, as the solvers see them): the engines keep weights, periods
and walk lengths in 64-bit integer arrays, where a larger sum would wrap around silently."""


def check_weight_range(edges: Mapping[tuple[str, str], int]) -> None:
    if not edges:
        return
    unit = math.gcd(*edges.values())
    total = sum(edges.values()) // unit
    if total > MAX_WEIGHT_SUM:
        (s, t), w = max(edges.items(), key=lambda item: item[1])
        digits = len(str(total)) - len(str(MAX_WEIGHT_SUM)) + 1
        raise InstanceError(
            f"weights: the weights sum to {total} units of their common factor {unit}, above 2^63 - 1 (the largest "
            f"edge is {s} -> {t} with {w}); divide every weight by a common factor (e.g. 10^{digits}) and round to "
            "the time resolution you need; the answer is then in the scaled unit")


NAME_FORM = ("a non-empty string of printable characters (letters, digits, spaces, punctuation; no control "
             "characters such as tab or newline, no lone surrogates)")


def check_name(name: str, what: str) -> None:
    """State and instance names must be written to and read back from every format (GraphML is XML 1.0)."""
    if name.isprintable() and "\ufffe" not in name and "\uffff" not in name:
        if name:
            return  # the common case, in C (printable excludes every Cc and Cs character)
    bad = next((c for c in name if unicodedata.category(c) in ("Cc", "Cs") or c in "\ufffe\uffff"), None)
    if not name or bad is not None:
        why = "is empty" if not name else f"holds the character U+{ord(bad):04X}"  # type: ignore[arg-type]
        raise InstanceError(f"{what} {_short(name)} {why}; a name is {NAME_FORM}")
