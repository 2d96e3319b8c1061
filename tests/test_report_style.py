"""Benchmark plots: every family keeps one colour-marker pair, and no two families share one."""

from __future__ import annotations

from benchmarks.report import FAMILY_ORDER, family_style
from milp_opacity.ts.families import FAMILIES


def test_every_family_has_its_own_pair_everywhere() -> None:
    names = sorted(set(FAMILY_ORDER) | set(FAMILIES) | {"someday_new", "another_new"})
    style = family_style(names)
    pairs = [(s["color"], s["marker"]) for s in style.values()]
    assert len(set(pairs)) == len(pairs)
    assert family_style(["road"])["road"] == family_style(["road", "grid"])["road"] == style["road"]  # fixed
    assert style["road"] != style["grid"]


def test_the_registry_families_are_in_the_fixed_order() -> None:
    """A new family added to the registry gets a fixed place (else its pair would depend on its neighbours)."""
    assert set(FAMILIES) <= set(FAMILY_ORDER), set(FAMILIES) - set(FAMILY_ORDER)
