"""milp_opacity: opacity-preserving optimal path planning, exact, by mixed-integer programming.

Pipeline: TS (:mod:`milp_opacity.ts`) → Büchi (:mod:`milp_opacity.buchi`) →
product (:mod:`milp_opacity.product`) → synthesizer
(:mod:`milp_opacity.synthesizer`) → formulation
(:mod:`milp_opacity.formulation`) → solve (:mod:`milp_opacity.engines`, sharing
:mod:`milp_opacity.solvers`) →
decode (:mod:`milp_opacity.decode`) → certify (:mod:`milp_opacity.certify`).
"""

from __future__ import annotations

import importlib
import sys
import types

from milp_opacity import early_signals  # noqa: F401 - first: the command line's start-up signals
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
from milp_opacity.version import __version__

# The public API, imported on first use (PEP 562): ``import milp_opacity`` stays light, so the command line
# installs its signal handlers before Spot, networkx and Pyomo are loaded (a Ctrl-C then never shows a traceback).
_LAZY = {
    "Certificate": "milp_opacity.certify.checker", "Failure": "milp_opacity.certify.checker",
    "certify": "milp_opacity.certify.checker", "Waypoint": "milp_opacity.export.waypoints",
    "waypoints": "milp_opacity.export.waypoints", "Lasso": "milp_opacity.runs.lasso",
    "METHODS": "milp_opacity.solvers.registry", "available_methods": "milp_opacity.solvers.registry",
    "method_options": "milp_opacity.solvers.registry", "solve": "milp_opacity.solvers.registry",
    "Plan": "milp_opacity.solvers.result", "Result": "milp_opacity.solvers.result",
    "Status": "milp_opacity.solvers.result", "Termination": "milp_opacity.solvers.result",
    "Instance": "milp_opacity.ts.instance", "load_instance": "milp_opacity.ts.io", "save_instance": "milp_opacity.ts.io",
}


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'milp_opacity' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


def clear_caches(*instances: object) -> None:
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
        if not hasattr(instance, "clear_cache"):
            raise InstanceError(f"clear_caches takes Instance objects, got {type(instance).__name__}")
        instance.clear_cache()  # type: ignore[attr-defined]


class _Package(types.ModuleType):
    """``milp_opacity.certify`` is the function (as when it was imported eagerly), not the subpackage that
    importing ``milp_opacity.certify.checker`` would otherwise bind in its place."""

    @property
    def certify(self) -> object:
        return __getattr__("certify")

    @certify.setter
    def certify(self, value: object) -> None:
        pass  # the import system binding the subpackage: it stays in sys.modules


sys.modules[__name__].__class__ = _Package


__all__ = [
    "Certificate", "Failure", "certify", "FormulaError", "InstanceError", "InstanceFileError", "OpacityError",
    "OptionError", "PlanError", "SolverNotAvailableError", "UnknownMethodError", "UnsupportedError", "Lasso",
    "METHODS", "available_methods", "method_options", "solve", "Plan", "Result", "Status", "Termination",
    "Instance", "load_instance", "save_instance", "__version__", "Waypoint", "waypoints", "clear_caches",
]
