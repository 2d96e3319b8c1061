"""What building a MILP and handing it to the solver will cost, projected before it is built.

Neither Pyomo's model construction nor appsi's transfer to HiGHS can be interrupted, and on maps a
decoy model or a master takes seconds to build and several times that to transfer (``gridmap_far``
20: 2.5 s to build a 218,000-row master, 11 s to transfer it).  A model started with too little time
left overruns the time limit by all of that.  So every model build first projects its cost from the
largest model built so far in this process (seconds per graph edge: the rate of one machine, stable
between solves) and, under an active deadline (:func:`milp_opacity.limits.current`), refuses one that
would not be built and transferred in the time left: :class:`~milp_opacity.limits.TimeLimitReached`,
which every engine turns into "stopped by its time limit", claiming only what it proved.
"""

from __future__ import annotations

from dataclasses import dataclass

from milp_opacity import limits
from milp_opacity.limits import TimeLimitReached

TRANSFER_FACTOR = 4.0
"""Seconds to build *and* transfer a model, per second its Pyomo build took (measured: 2.5 + 11 s)."""
SAMPLE_EDGES = 5_000
"""Only models with at least this many graph edges calibrate the rate (small ones are all overhead)."""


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


def check_affordable(edges: int, what: str) -> None:
    """Raise :class:`TimeLimitReached` if a model with ``edges`` graph edges cannot be built and transferred before the
    current deadline (none active: never)."""
    left = limits.current().left()
    cost = RATE.projected(edges)
    if left is not None and cost > left:
        raise TimeLimitReached(f"{what}: {edges} graph edges, about {cost:.0f} s to build and transfer, "
                               f"{max(0.0, left):.0f} s left")
