"""Safe cuts of the MILP engine: support no-goods, TS period-vector cuts, path-floor (E, P) cuts.

Every cut removes only points that no valid ordering (or no decoy) can realise;
the checks that make each one safe live next to it (docs/formulation.md, "What is
order-dependent, and how it is made exact").
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import pyomo.environ as pyo

from milp_opacity.decode.euler import find_circuit
from milp_opacity.decode.runs import _harmonic_decoy, _search_loop, _ts_vector_graph
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.milp_model import add_nogood
from milp_opacity.product.product import Product
from milp_opacity.solvers.decoy_search import BitsetTooLarge, admissible_decoy_periods, inadmissible_intervals
from milp_opacity.solvers.milp_state import _Cut, _State
from milp_opacity.solvers.station_oracle import DecoyOracle
from milp_opacity.synthesizer.word import conjugacy_class, loop_future
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")


def _apply_cut(model: pyo.ConcreteModel, graphs: dict[str, LoopGraph], keys: dict[str, dict[Any, int]],
               cut: list[_Cut]) -> None:
    parts = []
    for c in cut:
        if c.run not in keys:
            return  # this model has no such run (decoy-only model): the cut does not apply
        idx = keys[c.run]
        if any(k not in idx for k in c.counts):
            return  # that support does not exist in this model: nothing to cut
        parts.append((c.run, graphs[c.run], {idx[k]: n for k, n in c.counts.items()}, c.mult))
    add_nogood(model, parts)


def _unrealisable_period_vector(inst: Instance, model: pyo.ConcreteModel, run: str, period: int, budget: int,
                                st: _State, word_class: tuple[frozenset[str], ...] | None = None
                                ) -> dict[tuple[str, str], int] | None:
    """The run's TS period vector ``z`` if no ordering of it gives a valid period (proven, budget
    not hit); else None.

    A product loop projecting onto ``m·z`` runs some ordering of ``z`` ``m`` times, so if no
    ordering of ``z`` alone is a primitive closed walk of weight ``period`` (and, for the
    decoy, has an integral ratio for some γ), no product lift of ``z`` is valid either: the
    whole vector can be cut (:func:`add_period_nogood`), not one product support at a time.
    With ``word_class`` (a decoy model on a word product) the ordering must also read a loop
    word of that conjugacy class: such a cut holds for that model only.
    """
    b = getattr(model, run)
    z = {te: int(round(pyo.value(b.period_count[te]))) for te in b.period_count}
    z = {te: c for te, c in z.items() if c > 0}
    if not z:
        return None
    nodes, edges, counts, weights = _ts_vector_graph(inst, z)
    accept = None
    if run == "xi":
        def accept(loop_nodes: list[int]) -> bool:
            loop = [nodes[i] for i in loop_nodes]
            if word_class is not None and \
                    conjugacy_class(loop_future([inst.observed(q) for q in loop], 0))[0] != word_class:
                return False
            return _harmonic_decoy(inst, loop, list(inst.decoys)) is not None  # type: ignore[arg-type]
    res = find_circuit(edges, counts, edges[0][0], lambda i: nodes[i], lambda e: weights[e], period, 1, accept, budget)
    st.decode_steps += res.steps
    return z if res.circuit is None and not res.exhausted else None


def _failed_family(inst: Instance, prod: Product, g: LoopGraph, counts: dict[int, int], mult: int, period: int,
                   run: str, max_mult: int, budget: int, st: _State) -> list[tuple[dict[int, int], int]]:
    """(counts, mult) plus the scaled copies ``(i·x0, i·m0)`` that the circuit search also rejects.

    If ``(x, m)`` can be realised, so can ``(i·x, i·m)`` (go round i times); the converse
    need not hold, so each scaled copy is checked before it is cut — nothing unverified is removed.
    """
    d = mult
    for c in counts.values():
        d = math.gcd(d, c)
    base = {e: c // d for e, c in counts.items()}
    m0 = mult // d
    out = [(counts, mult)]
    for i in range(1, max_mult // m0 + 1):
        if i * m0 == mult:
            continue
        cand = {e: i * c for e, c in base.items()}
        if any(i * c * g.edge_weight[e] > max_mult * period for e, c in base.items()):
            continue
        circuit, _, exhausted, steps = _search_loop(inst, prod, g, cand, i * m0, period, run, None, budget)
        st.decode_steps += steps
        if circuit is None and not exhausted:
            out.append((cand, i * m0))
    return out


MAX_FLOOR_OBSERVATIONS = 256  # observation sets whose decoy periods are screened before the first master
MAX_FLOOR_INTERVALS = 16  # per observation set: the longest inadmissible period intervals become master cuts


def _admissible(inst: Instance, prod: Product, xi_graph: LoopGraph, mult: int, observed: frozenset[str], hi: int,
                st: _State) -> int:
    """:func:`admissible_decoy_periods` for ``P ≤ hi``, cached per ``E`` (a larger ``hi`` answers a smaller one)."""
    known = st.admissible.get(observed)
    if known is None or known[0] < hi:
        known = (hi, admissible_decoy_periods(prod, xi_graph, observed, hi, list(inst.decoys), mult))  # type: ignore[arg-type]
        st.admissible[observed] = known
    return known[1] & ((1 << (hi + 1)) - 1)


def _floor_cuts(inst: Instance, prod: Product, xi_graph: LoopGraph, mult: int, done: int, pmax: int,
                st: _State) -> int:
    """Master cuts from the decoys' path conditions, for every observation set at once.

    For each ``E ⊆ Π_o`` the periods ``P ≤ pmax`` (the new period level) that no closed
    walk pair can give a decoy (:func:`admissible_decoy_periods`) are refuted before the
    level's master is solved, so the master does not propose them one ``E`` at a time
    (each proposal is a master solve and an oracle call).  Intervals inside ``[1, done]``
    (an earlier level's) are not repeated; only the longest are kept; the oracle's own
    floor covers the rest when asked.  Returns the number of cuts added.
    """
    def refuted(observed: frozenset[str]) -> list[tuple[int, int]]:
        return inadmissible_intervals(_admissible(inst, prod, xi_graph, mult, observed, pmax, st), pmax)

    return _add_floor_cuts(inst, st, done, pmax, refuted, "path floor")


def _station_floor_cuts(inst: Instance, oracle: DecoyOracle, done: int, pmax: int, st: _State) -> int:
    """:func:`_floor_cuts` from the set relaxation's station decoy sets (sequence model), for every ``E`` at once.

    ``oracle.upper_set(E)`` holds every period a decoy showing ``E`` can have, for every period
    (docs/stations.md): its gaps in ``[1, pmax]`` are exact ``(E, P-interval)`` cuts, read off the
    station graph instead of the product's weight bitsets (which took 20 of 30 s on ``gridmap_far`` 20).
    """
    if not set(inst.observable) <= set(oracle.names):  # type: ignore[arg-type]
        return 0
    return _add_floor_cuts(inst, st, done, pmax, lambda e: oracle.upper_set(oracle.bits_of(e)).gaps(1, pmax),
                           "station floor")


def _add_floor_cuts(inst: Instance, st: _State, done: int, pmax: int,
                    refuted: Callable[[frozenset[str]], list[tuple[int, int]]], what: str) -> int:
    """For every ``E ⊆ Π_o``: the longest of ``refuted(E)``'s period intervals not inside ``[1, done]`` become
    ``(E, P-interval)`` cuts (``st.ep_cuts``); returns how many were added."""
    obs = sorted(inst.observable)  # type: ignore[arg-type]
    if 2 ** len(obs) > MAX_FLOOR_OBSERVATIONS:
        return 0
    t0 = time.perf_counter()
    before = len(st.ep_cuts)
    for r in range(len(obs) + 1):
        for e in itertools.combinations(obs, r):
            observed = frozenset(e)
            try:
                fresh = [iv for iv in refuted(observed) if iv[1] > done]
            except BitsetTooLarge as exc:
                st.log.append(f"{what}s up to P = {pmax} skipped: {exc}")
                return len(st.ep_cuts) - before
            gaps = sorted(fresh, key=lambda iv: iv[0] - iv[1])[:MAX_FLOOR_INTERVALS]
            for lo, hi in sorted(gaps):
                st.ep_cuts.append((observed, lo, hi))
                st.log.append(f"  cut E = {{{', '.join(sorted(observed))}}}, {lo} ≤ P ≤ {hi}: no decoy has them "
                              f"({what})")
    st.oracle_time += time.perf_counter() - t0
    st.log.insert(len(st.log) - (len(st.ep_cuts) - before),
                  f"{what}s up to P = {pmax}: {len(st.ep_cuts) - before} (E, P-interval) cuts for "
                  f"{2 ** len(obs)} observation sets ({time.perf_counter() - t0:.2f} s)")
    log.info("%ss up to P = %d: %d cuts (%.2f s)", what, pmax, len(st.ep_cuts) - before, time.perf_counter() - t0)
    return len(st.ep_cuts) - before
