"""The MILP engine's path-floor cuts: ``(E, P-interval)`` cuts refuting, before a level's master is solved, the
decoy periods no decoy showing ``E`` can have (from the product's weight bitsets or the station graph).

Apart from :mod:`milp_opacity.engines.lazy.cuts` because the station form needs the station oracle, which
itself falls back on the MILP oracle (that uses ``lazy.cuts``): here, no import circle.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable

from milp_opacity.engines.decoy_search import BitsetTooLarge, inadmissible_intervals
from milp_opacity.engines.lazy.cuts import admissible_periods
from milp_opacity.engines.lazy.state import State
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.product.product import Product
from milp_opacity.reduce.decoys import DecoyPeriods
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.milp")

MAX_FLOOR_OBSERVATIONS = 256  # observation sets whose decoy periods are screened before the first master
MAX_FLOOR_INTERVALS = 16  # per observation set: the longest inadmissible period intervals become master cuts


def floor_cuts(inst: Instance, prod: Product, xi_graph: LoopGraph, mult: int, done: int, pmax: int,
                st: State) -> int:
    """Master cuts from the decoys' path conditions, for every observation set at once.

    For each ``E ⊆ Π_o`` the periods ``P ≤ pmax`` (the new period level) that no closed
    walk pair can give a decoy (:func:`admissible_decoy_periods`) are refuted before the
    level's master is solved, so the master does not propose them one ``E`` at a time
    (each proposal is a master solve and an oracle call).  Intervals inside ``[1, done]``
    (an earlier level's) are not repeated; only the longest are kept; the oracle's own
    floor covers the rest when asked.  Returns the number of cuts added.
    """
    def refuted(observed: frozenset[str]) -> list[tuple[int, int]]:
        return inadmissible_intervals(admissible_periods(inst, prod, xi_graph, mult, observed, pmax, st), pmax)

    return _add_floor_cuts(inst, st, done, pmax, refuted, "path floor")


def station_floor_cuts(inst: Instance, oracle: DecoyPeriods, done: int, pmax: int, st: State) -> int:
    """:func:`floor_cuts` from the set relaxation's station decoy sets (sequence model), for every ``E`` at once.

    ``oracle.upper_set(E)`` holds every period a decoy showing ``E`` can have, for every period
    (docs/stations.md): its gaps in ``[1, pmax]`` are exact ``(E, P-interval)`` cuts, read off the
    station graph instead of the product's weight bitsets (which took 20 of 30 s on ``gridmap_far`` 20).
    """
    if not set(inst.observable) <= set(oracle.names):  # type: ignore[arg-type]
        return 0
    return _add_floor_cuts(inst, st, done, pmax, lambda e: oracle.upper_set(oracle.bits_of(e)).gaps(1, pmax),
                           "station floor")


def _add_floor_cuts(inst: Instance, st: State, done: int, pmax: int,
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
