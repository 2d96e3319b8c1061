"""What building a MILP and handing it to the solver will cost, projected before it is built.

Neither Pyomo's model construction nor appsi's transfer to HiGHS can be interrupted, and on maps a
decoy model or a master takes seconds to build and several times that to transfer (``gridmap_far``
20: 2.5 s to build a 218,000-row master, 11 s to transfer it).  A model started with too little time
left overruns the time limit by all of that.  So every model build first projects its cost from the
largest model built so far in this process (seconds per graph edge: the rate of one machine, stable
between solves; before the first large build, the rate measured here, :data:`PRIOR`) and, under an active
deadline (:func:`milp_opacity.limits.current`), refuses one whose build and transfer would not leave
:data:`SOLVE_SHARE` of the time left to solve it: :class:`~milp_opacity.limits.TimeLimitReached`, which
every engine turns into "stopped by its time limit", claiming only what it proved.  ``build_model`` also
checks the deadline between its constraint families, so a build that outlasts its projection stops there.
"""

from __future__ import annotations

from dataclasses import dataclass

from milp_opacity import limits
from milp_opacity.limits import TimeLimitReached

TRANSFER_FACTOR = 4.0
"""Seconds to build *and* transfer a model, per second its Pyomo build took (measured: 2.5 + 11 s)."""
SAMPLE_EDGES = 5_000
"""Only models with at least this many graph edges calibrate the rate (small ones are all overhead)."""
SOLVE_SHARE = 0.5
"""Share of the time left a model's build and transfer must leave for its solve.  The solve of a model is never
quicker than its transfer on the models this rule can refuse (hundreds of thousands of rows): one that would
start with less time than its transfer took would only end at the time limit (measured: the first master of
``roadmap_random`` 1000 s1 in the sequence model, 7 s to build and 34 s to transfer with 49 s left, stopped by
the watchdog at 65 s of a 60-s solve)."""


@dataclass
class BuildRate:
    """The largest model built in this process: its graph edges and build seconds."""

    edges: int = 0
    seconds: float = 0.0

    def projected(self, edges: int) -> float:
        """Seconds to build and transfer a model with ``edges`` graph edges; 0 before any calibration and for models
        no larger than the calibrating one (those are never refused)."""
        if self.edges == 0 or edges <= self.edges:
            return 0.0
        return TRANSFER_FACTOR * self.seconds * edges / self.edges

    def record(self, edges: int, seconds: float) -> None:
        if edges >= max(self.edges, SAMPLE_EDGES):
            self.edges, self.seconds = edges, seconds


RATE = BuildRate()
PRIOR = BuildRate(edges=SAMPLE_EDGES, seconds=SAMPLE_EDGES * 7.0 / 213_650)
"""The rate before this process built a model of :data:`SAMPLE_EDGES` edges: measured on this project's CI-sized
machine (2 cores), a 213,650-edge master built in 7.0 s.  A faster machine only refuses a little early."""


def check_affordable(edges: int, what: str) -> None:
    """Raise :class:`TimeLimitReached` if a model with ``edges`` graph edges cannot be built and transferred before the
    current deadline (none active: never)."""
    left = limits.current().left()
    cost = (RATE if RATE.edges else PRIOR).projected(edges)
    if left is not None and cost > (1.0 - SOLVE_SHARE) * left:
        raise TimeLimitReached(f"{what}: {edges} graph edges, about {cost:.0f} s to build and transfer, "
                               f"{max(0.0, left):.0f} s left (a model is built only if its solve keeps "
                               f"{SOLVE_SHARE:.0%} of that)")
