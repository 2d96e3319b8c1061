"""milp_opacity: opacity-preserving optimal path planning, exact, by mixed-integer programming.

Pipeline: TS (:mod:`milp_opacity.ts`) → Büchi (:mod:`milp_opacity.buchi`) →
product (:mod:`milp_opacity.product`) → synthesizer
(:mod:`milp_opacity.synthesizer`) → formulation
(:mod:`milp_opacity.formulation`) → solve (:mod:`milp_opacity.solvers`) →
decode (:mod:`milp_opacity.decode`) → certify (:mod:`milp_opacity.certify`).
"""

from milp_opacity.certify.checker import Certificate, Failure, certify
from milp_opacity.errors import (
    FormulaError,
    InstanceError,
    InstanceFileError,
    OpacityError,
    OptionError,
    PlanError,
    SolverNotAvailableError,
    UnknownMethodError,
    UnsupportedError,
)
from milp_opacity.export.waypoints import Waypoint, waypoints
from milp_opacity.runs.lasso import Lasso
from milp_opacity.solvers.registry import METHODS, available_methods, method_options, solve
from milp_opacity.solvers.result import Plan, Result, Status, Termination
from milp_opacity.ts.instance import Instance
from milp_opacity.ts.io import load_instance, save_instance
from milp_opacity.version import __version__


def clear_caches(*instances: Instance) -> None:
    """Free the memory that solves keep for later ones: a long-running service calls this between jobs.

    Clears the process-wide memos (parsed formulas, translated Büchi automata, lasso verdicts,
    registered HOA automata, weight-set splits) and, for each instance given, the products and
    synthesizers built on it (:meth:`Instance.clear_cache`).  Everything is rebuilt on the next
    solve that needs it; results do not change.
    """
    from milp_opacity.buchi import translate
    from milp_opacity.reduce import digraph

    translate.clear_caches()
    digraph.clear_caches()
    for instance in instances:
        instance.clear_cache()


__all__ = [
    "Certificate", "Failure", "certify", "FormulaError", "InstanceError", "InstanceFileError", "OpacityError",
    "OptionError", "PlanError", "SolverNotAvailableError", "UnknownMethodError", "UnsupportedError", "Lasso",
    "METHODS", "available_methods", "method_options", "solve", "Plan", "Result", "Status", "Termination",
    "Instance", "load_instance", "save_instance", "__version__", "Waypoint", "waypoints", "clear_caches",
]
