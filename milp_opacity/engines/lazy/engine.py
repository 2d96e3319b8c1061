"""What every model of one lazy solve shares (:class:`Engine`) and how far its period-level search got
(:class:`Search`); split from ``engines/milp.py`` so the report can read both without an import circle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from milp_opacity import progress
from milp_opacity.engines.lazy.state import OracleAnswer, Proposal, State
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.product.product import Product
from milp_opacity.solvers.result import Plan, Termination
from milp_opacity.ts.instance import Instance

if TYPE_CHECKING:
    from milp_opacity.reduce.decoys import DecoyPeriods


class WordOracleReport(Protocol):
    """The sequence model's oracle as the lazy engine's report reads it: its statistics and its observer (whose
    ``sizes()`` are reported); typed here so that the lazy engine depends on no other engine."""

    stats: dict[str, Any]
    observer: Any


@dataclass
class Engine:
    """What every model of one solve shares: the instance, its product, the options and the state."""

    instance: Instance
    prod: Product
    xi_graph: LoopGraph
    bounds_base: dict[str, Any]
    bounds_kw: dict[str, Any]
    j_star: float
    pmax: int
    gap_cap: int
    opt: Any
    solver: str
    verbose: bool
    t_start: float
    time_limit: float | None
    max_iterations: int
    decode_budget: int
    formulation: str
    decoy_clocks: bool
    split_multiplicity: bool
    rho_layers: bool
    write_model: str | None
    st: State
    oracle: Callable[[Proposal], OracleAnswer] | None = None
    sequence: WordOracleReport | None = None  # the sequence model's oracle (its statistics go to the result)
    station_oracle: DecoyPeriods | None = None  # the set relaxation's station decoy oracle (sequence model)
    key_floor: tuple[int, int] | None = None  # (J, P): every opaque plan's key is ≥ it (the relaxations' optimum)


@dataclass
class Search:
    """The period-level loop's progress: the incumbent and how far the search is proven."""

    incumbent: Plan | None = None
    incumbent_exact: bool = True  # the incumbent's level was solved to optimality
    termination: Termination = Termination.COMPLETED
    written: bool = False
    stop: bool = False
    proven_level: int = 0
    prev_level: int | None = None
    raised: bool = False  # the period bound was raised past the default (adaptive)

    def offer(self, plan: Plan | None, outcome: str) -> None:
        """Keep ``plan`` if it beats the incumbent."""
        if plan is not None and (self.incumbent is None or plan_key(plan) < plan_key(self.incumbent)):
            self.incumbent, self.incumbent_exact = plan, outcome == "optimal"
            progress.report("milp", best=plan.J_rho, period=plan.period)


def plan_key(plan: Plan) -> tuple[float, int, int]:
    return (plan.J_rho, plan.period, plan.prefix_cost)

