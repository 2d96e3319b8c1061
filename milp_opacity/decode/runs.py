"""Decoding a loop support: the circuit search on a MILP solution, rotated onto its prefix row.

The MILP sees edge counts; primitivity and the decoy's ratio depend on the order of
the circuit, so :func:`search_loop` looks through the Euler circuits of the support
(``decode/euler.py``) for one that meets them, and :func:`decode_run` turns it and
the prefix row's walk into a TS lasso (docs/formulation.md, "Decoding").
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pyomo.environ as pyo

from milp_opacity.decode.euler import find_circuit
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso, least_rotation
from milp_opacity.runs.semantics import surveillance_cost
from milp_opacity.ts.instance import Instance


def search_loop(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                 run: str, gamma_first: str | None, budget: int) -> tuple[list[int] | None, str | None, bool, int]:
    """A circuit of the loop support realising (period, multiplicity) — and for xi an integral ratio for some γ."""
    if not counts:
        return None, None, False, 0
    start = g.edges[next(iter(counts))][0]
    gamma_holder: list[str | None] = [None]
    accept = None
    if run == "xi":
        order = ([gamma_first] if gamma_first else []) + [gm for gm in inst.decoys if gm != gamma_first]  # type: ignore[union-attr]

        def accept(nodes: list[int]) -> bool:
            gamma_holder[0] = harmonic_decoy(inst, [prod.ts_state(g.node_product(i)) for i in nodes], order)
            return gamma_holder[0] is not None

    res = find_circuit(g.edges, counts, start, lambda i: prod.ts_state(g.node_product(i)),
                       lambda e: g.edge_weight[e], period, mult, accept, budget)
    return res.circuit, gamma_holder[0], res.exhausted, res.steps


def harmonic_decoy(inst: Instance, loop: list[str], order: list[str]) -> str | None:
    """The first γ in ``order`` for which the TS loop has an integral ratio ``J(π) = k·J(γ)``, if any."""
    jp = surveillance_cost(inst, loop, inst.optimize)
    for gm in order:
        jg = surveillance_cost(inst, loop, gm)
        if not math.isinf(jg) and not math.isinf(jp) and jp % jg == 0:
            return gm
    return None


def decode_run(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                walk: list[int], run: str, model: pyo.ConcreteModel,
                budget: int) -> tuple[Lasso | None, str | None, bool, int]:
    """Loop circuit (searched) + the prefix row's product walk → a TS lasso, or None if no ordering works."""
    entry = walk[-1]
    chosen = None
    if run == "xi":
        chosen = next(gm for gm in inst.decoys if pyo.value(model.decoy_choice[gm]) > 0.5)  # type: ignore[union-attr]
    circuit, gamma, exhausted, steps = search_loop(inst, prod, g, counts, mult, period, run, chosen, budget)
    if circuit is None:
        return None, None, exhausted, steps
    # rotate the circuit to start where the prefix enters (rotation keeps period, primitivity, gaps)
    at = next((k for k, i in enumerate(circuit) if g.node_product(i) == entry), None)
    if at is None:
        return None, None, False, steps
    circuit = circuit[at:] + circuit[:at]
    prefix = [prod.ts_state(v) for v in walk[:-1]]
    loop = [prod.ts_state(g.node_product(i)) for i in circuit]
    return Lasso(prefix, loop), gamma, False, steps


def _every_circuit(edges: list[tuple[int, int]], counts: dict[int, int], start: int, ts_of: Callable[[int], str],
                   weight_of: Callable[[int], int], period: int, mult: int,
                   budget: int) -> tuple[list[list[int]], bool, int]:
    """Every circuit :func:`find_circuit` accepts (``z^mult``, ``z`` primitive of weight ``period``), each cyclic
    circuit once, rotated to its least node sequence.  Returns (circuits, exhausted, steps)."""
    found: list[list[int]] = []
    seen: set[tuple[int, ...]] = set()

    def collect(nodes: list[int]) -> bool:
        k = least_rotation(nodes)
        key = tuple(nodes[k:] + nodes[:k])
        if key not in seen:
            seen.add(key)
            found.append(list(key))
        return False  # keep searching: every ordering is wanted

    res = find_circuit(edges, counts, start, ts_of, weight_of, period, mult, collect, budget)
    return found, res.exhausted, res.steps


def all_circuits(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                  budget: int) -> tuple[list[list[int]], bool, int]:
    """Every valid ordering of a loop support (circuits of :func:`_every_circuit`).

    ``exhausted`` means the budget ran out and the list may be incomplete, so nothing may be
    concluded from an ordering's absence.
    """
    if not counts:
        return [], False, 0
    start = g.edges[next(iter(counts))][0]
    return _every_circuit(g.edges, counts, start, lambda i: prod.ts_state(g.node_product(i)),
                          lambda e: g.edge_weight[e], period, mult, budget)


def ts_vector_graph(inst: Instance, z: dict[tuple[str, str], int]) -> tuple[
        list[str], list[tuple[int, int]], dict[int, int], list[int]]:
    """A TS period vector as a small graph: (states, edges, edge counts, edge weights) for the circuit search."""
    nodes = sorted({q for te in z for q in te})
    idx = {q: i for i, q in enumerate(nodes)}
    edges = [(idx[a], idx[c]) for a, c in z]
    return nodes, edges, {e: c for e, c in enumerate(z.values())}, [inst.weight(a, c) for a, c in z]


def period_orderings(inst: Instance, z: dict[tuple[str, str], int], period: int,
                      budget: int) -> tuple[list[list[str]], bool, int]:
    """Every ordering of a TS period vector ``z`` that is a primitive closed walk of weight ``period``
    (each cyclic ordering once, as a TS loop).  Returns (loops, exhausted, steps)."""
    if not z:
        return [], False, 0
    nodes, edges, counts, weights = ts_vector_graph(inst, z)
    found, exhausted, steps = _every_circuit(edges, counts, edges[0][0], lambda i: nodes[i], lambda e: weights[e],
                                             period, 1, budget)
    return [[nodes[i] for i in c] for c in found], exhausted, steps
