"""What building a MILP and handing it to the solver will cost, projected before it is built.

Neither Pyomo's model construction nor appsi's transfer to HiGHS can be interrupted, and on maps a
decoy model or a master takes seconds to build and several times that to transfer (``gridmap_far``
20: 2.5 s to build a 218,000-row master, 11 s to transfer it).  A model started with too little time
left overruns the time limit by all of that.  So every model build first projects its cost from the
largest model of its kind built so far in this process (seconds per graph edge: the rate of one machine, stable
between solves; before the first large build, the rate measured here, :data:`PRIORS`) and, under an active
deadline (:func:`milp_opacity.limits.current`), refuses one whose build and transfer would not leave
:data:`SOLVE_SHARE` of the time left to solve it: :class:`~milp_opacity.limits.TimeLimitReached`, which
every engine turns into "stopped by its time limit", claiming only what it proved.  ``build_model`` also
checks the deadline between its constraint families, so a build that outlasts its projection stops there.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from milp_opacity import limits
from milp_opacity.limits import BudgetRefused

TRANSFER_FACTOR = 4.0
"""Seconds to build *and* transfer a model, per second its Pyomo build took.  Measured 5.4 (``gridmap_far`` 20: 2.5 s to
build, 11 s to transfer) and 5.9 (``roadmap_random`` 1000 s1: 7 s and 34 s); 4 errs on the side of building, since
:data:`SOLVE_SHARE` already keeps half the time left for the solve."""
SAMPLE_EDGES = 5_000
"""Only models with at least this many graph edges calibrate the rate (small ones are all overhead)."""
SOLVE_SHARE = 0.5
"""Share of the time left a model's build and transfer must leave for its solve.  On the models this rule can refuse
(hundreds of thousands of rows) no solve we measured was quicker than the transfer: one that would start with less
time than its transfer took only ended at the time limit, or past it (measured: the first master of
``roadmap_random`` 1000 s1 in the sequence model, 7 s to build and 34 s to transfer with 49 s left, stopped by
the watchdog at 65 s of a 60-s solve)."""


@dataclass
class BuildRate:
    """The largest model built in this process: its graph edges and build seconds."""

    edges: int = 0
    seconds: float = 0.0

    def projected(self, edges: int) -> float:
        """Seconds to build and transfer a model with ``edges`` graph edges; 0 before any calibration and for models
        below :data:`SAMPLE_EDGES` (those are never refused: their cost is overhead, not edges)."""
        if self.edges == 0 or edges < SAMPLE_EDGES:
            return 0.0
        return TRANSFER_FACTOR * self.seconds * edges / self.edges

    def record(self, edges: int, seconds: float) -> None:
        if edges >= max(self.edges, SAMPLE_EDGES):
            self.edges, self.seconds = edges, seconds


RATES: dict[str, BuildRate] = {}
"""The calibrated rate of each kind of model (:func:`model_kind`): a decoy model with its clock copies costs several
times a master per graph edge, so one rate for both mis-projects one of them."""
PRIORS: dict[str, BuildRate] = {
    "master": BuildRate(edges=SAMPLE_EDGES, seconds=SAMPLE_EDGES * 7.0 / 213_650),
    "decoy": BuildRate(edges=SAMPLE_EDGES, seconds=SAMPLE_EDGES * 2.5 / 19_600),
    "station": BuildRate(edges=SAMPLE_EDGES, seconds=SAMPLE_EDGES * 1.74 / 18_789),
}
"""The rates before this process built a model of its kind with :data:`SAMPLE_EDGES` edges, measured on this project's
CI-sized machine (2 cores): a 213,650-edge master built in 7.0 s, a 19,600-edge decoy model (with its clock copies)
in 2.0–2.5 s (``gridmap_close`` 50 s0 in the sequence model), the station engine's prefix MILP
(:mod:`milp_opacity.formulation.station_model`, one arc per segment weight) with 18,789 arcs in 1.74 s (a road
network of 2,945 junctions, ``λ = 1337``).  A faster machine only refuses a little early."""


def model_kind(graphs: Iterable[str]) -> str:
    """``"master"`` for a model with rho's graph, ``"decoy"`` for a decoy-only one."""
    return "master" if "rho" in graphs else "decoy"


def rate(kind: str) -> BuildRate:
    """The rate that projects a model of ``kind``: its calibration in this process, else its prior."""
    got = RATES.get(kind)
    return got if got is not None and got.edges else PRIORS[kind]


def record(kind: str, edges: int, seconds: float) -> None:
    RATES.setdefault(kind, BuildRate()).record(edges, seconds)


def check_affordable(edges: int, what: str, kind: str = "master") -> None:
    """Raise :class:`~milp_opacity.limits.BudgetRefused` if a model of ``kind`` with ``edges`` graph edges cannot be built and transferred
    before the current deadline with :data:`SOLVE_SHARE` of the time left to spare (none active: never)."""
    left = limits.current().left()
    cost = rate(kind).projected(edges)
    if left is not None and cost > (1.0 - SOLVE_SHARE) * left:
        raise BudgetRefused(f"{what}: {edges} graph edges, about {cost:.0f} s to build and transfer, "
                               f"{max(0.0, left):.0f} s left (a model is built only if its solve keeps "
                               f"{SOLVE_SHARE:.0%} of that)")


MIN_REFUSED_BUILD = 1.0
"""Models built faster than this (seconds) are always transferred: their transfer is overhead, not a risk."""


def transfer_fits(build_seconds: float, left: float | None) -> bool:
    """May a model whose Pyomo build took ``build_seconds`` be handed to the solver with ``left`` seconds to go?

    The projection before the build (:func:`check_affordable`) reads a rate per graph edge, which models of one kind
    but another shape miss (a chain's master with a 72,014-long period bound: 12 s to build, 25 s to transfer, where
    the rate said a few).  The build's own time is the better estimate of its transfer, ``TRANSFER_FACTOR − 1``
    times as long, so it is checked again, with the same :data:`SOLVE_SHARE`, before the transfer starts."""
    if left is None or build_seconds < MIN_REFUSED_BUILD:
        return True
    return (TRANSFER_FACTOR - 1.0) * build_seconds <= (1.0 - SOLVE_SHARE) * left


def affordable_edges(kind: str = "master") -> int | None:
    """The most graph edges a model of ``kind`` may have to pass :func:`check_affordable` now (None: no deadline),
    so that a graph's construction can stop before it outgrows any model that would be built from it."""
    left = limits.current().left()
    if left is None:
        return None
    r = rate(kind)
    budget = (1.0 - SOLVE_SHARE) * left / TRANSFER_FACTOR  # seconds of build
    return max(SAMPLE_EDGES, int(budget * r.edges / r.seconds)) if r.seconds > 0 else None
