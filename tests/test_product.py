"""The product's graph questions (computed with scipy) against networkx on the same successor lists."""

from __future__ import annotations

import random

import networkx as nx
import pytest

from milp_opacity.product.product import Product, build_product
from milp_opacity.synthesizer.word import decoy_base
from milp_opacity.ts.generators import MISSION_TEMPLATES, random_instance


def _nx_loop_components(prod: Product) -> list[frozenset[int]]:
    g = nx.DiGraph()
    g.add_nodes_from(range(prod.num_states))
    g.add_edges_from(prod.edges())
    out = []
    for comp in nx.strongly_connected_components(g):
        if len(comp) == 1 and not g.has_edge(next(iter(comp)), next(iter(comp))):
            continue
        if comp & prod.accepting:
            out.append(frozenset(comp))
    return sorted(out, key=min)


@pytest.mark.parametrize("seed", range(60))
def test_loop_components_and_reachability_match_networkx(seed: int) -> None:
    rng = random.Random(seed)
    inst = random_instance(seed, rng.randrange(3, 9), formula=rng.choice(MISSION_TEMPLATES))
    for prod in (build_product(inst, inst.mission), decoy_base(inst, True)):
        comp_of = prod.loop_components
        assert list(comp_of) == sorted(comp_of)
        groups: dict[int, set[int]] = {}
        for v, c in comp_of.items():
            groups.setdefault(c, set()).add(v)
        assert sorted(map(frozenset, groups.values()), key=min) == _nx_loop_components(prod)
        assert prod.accepting_scc_nodes == frozenset(comp_of)
        g = nx.DiGraph(prod.edges())
        g.add_nodes_from(range(prod.num_states))
        seen = set(prod.initial).union(*(nx.descendants(g, v) for v in prod.initial))
        assert prod.reachable == frozenset(seen) == frozenset(range(prod.num_states))  # products are built reachable


def test_a_self_loop_is_a_cycle_and_a_lone_node_is_not() -> None:
    """b -> a, a -> a (accepting), c alone and accepting, d -> c: only a lies on an accepting cycle."""
    nodes = [("b", 0), ("a", 0), ("c", 0), ("d", 0)]
    prod = Product(None, None, nodes, {n: i for i, n in enumerate(nodes)}, [0], [[1], [1], [], [2]],  # type: ignore[arg-type]
                   frozenset({1, 2}))
    assert list(prod.loop_components) == [1] and prod.reachable == frozenset({0, 1})
