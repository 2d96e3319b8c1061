"""The solver registry behind :func:`milp_opacity.solve`.

Solvers are imported lazily by module path so that importing the package is
cheap and a solver with a heavy dependency costs nothing until it is used.
"""

from __future__ import annotations

import importlib
import inspect
import math
import time
from collections.abc import Callable
from typing import Any

from milp_opacity import limits
from milp_opacity.errors import InstanceError, OpacityError, UnknownMethodError
from milp_opacity.solvers.options import OptionSpec, option_specs, validate_options
from milp_opacity.solvers.prefix_claim import settle_prefix
from milp_opacity.solvers.result import Result, Status, Termination
from milp_opacity.solvers.scaling import scale_options, scaled_instance, unscale_result, weight_gcd
from milp_opacity.ts.instance import Instance

METHODS: dict[str, str] = {
    "milp": "milp_opacity.engines.milp:solve_milp",
    "reference": "milp_opacity.engines.reference:solve_reference",
    "enumeration": "milp_opacity.engines.enumeration.solve:solve_enumeration",
    "unconstrained": "milp_opacity.engines.unconstrained:solve_unconstrained",
}
DEFAULT_METHOD = "milp"
SEQUENCE_DEFAULT_METHOD = "milp"


def default_method_for(instance: Instance) -> str:
    """The method ``solve`` uses when none is given: ``milp`` for both observation models."""
    return DEFAULT_METHOD if instance.observation == "set" else SEQUENCE_DEFAULT_METHOD


def available_methods() -> list[str]:
    """Registered methods whose implementation is importable."""
    out = []
    for name in METHODS:
        try:
            load_method(name)
            out.append(name)
        except UnknownMethodError:
            pass
    return out


def load_method(method: str) -> Callable[..., Result]:
    """The solve function registered for ``method``, imported on first use (an unknown name lists the known)."""
    if not isinstance(method, str) or method not in METHODS:
        raise UnknownMethodError(f"unknown method {method!r}; registered methods: {', '.join(METHODS)}")
    mod_name, fn_name = METHODS[method].split(":")
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        if exc.name == mod_name:
            raise UnknownMethodError(
                f"method {method!r} is registered but not available in this build; available: "
                + ", ".join(m for m in METHODS if m != method and _importable(m))
            ) from None
        raise
    return getattr(mod, fn_name)


def _importable(method: str) -> bool:
    try:
        importlib.import_module(METHODS[method].split(":")[0])
        return True
    except ModuleNotFoundError:
        return False


def method_options(method: str) -> dict[str, Any]:
    """The options a method accepts, with their defaults."""
    return {name: spec.default for name, spec in method_option_specs(method).items()}


def method_option_specs(method: str) -> dict[str, OptionSpec]:
    """The declared options of a method: type, default, what is allowed, one-line help."""
    fn = load_method(method)
    specs = option_specs(fn)
    if not specs:  # an undeclared solver: its keyword parameters, unchecked
        sig = inspect.signature(fn)
        specs = {n: OptionSpec(object, "(undeclared)", name=n, default=p.default)
                 for n, p in list(sig.parameters.items())[1:] if p.kind == p.KEYWORD_ONLY}
    return specs


def solve(instance: Instance, method: str | None = None, *, certify_plan: bool = True,
          price_of_opacity: bool = True, **options: Any) -> Result:
    """Solve ``instance`` with a registered method; every returned plan has gone through the checker.

    ``method=None`` picks :func:`default_method_for` the instance (``milp``).

    Options are checked against the method's declared specs before anything is solved
    (:mod:`milp_opacity.solvers.options`): an unknown name or a bad value raises
    :class:`OptionError` saying what is allowed.  ``time_limit`` covers every phase
    (automaton, product, search); the phase that stopped is ``stats["stopped_in"]``.
    Weights are divided by their gcd for solving and the answer given in the
    instance's units (:mod:`milp_opacity.solvers.scaling`).  A plan that fails
    certification is never returned as a solution: the result becomes
    ``Status.ERROR`` with the failing conditions in ``message``.
    """
    if not isinstance(instance, Instance):
        raise InstanceError(f"solve() needs an Instance, got {type(instance).__name__} "
                            "(see milp_opacity.load_instance / Instance.from_networkx)")
    if method is not None and not isinstance(method, str):
        raise UnknownMethodError(f"method must be a name such as {DEFAULT_METHOD!r}, got {method!r}")
    t0, start = time.perf_counter(), time.monotonic()  # the call's clock: loading the method's modules counts
    chosen_by_default = method is None
    if method is None:
        method = default_method_for(instance)
    fn = load_method(method)
    specs = method_option_specs(method)
    options = validate_options(method, specs, options)
    if options.get("time_limit") is not None:  # 1e10 s overflows timers and backends: saturate
        options["time_limit"] = limits.saturated(options["time_limit"])
    deadline = limits.Deadline.after(options.get("time_limit"), start=start)
    run_options = dict(options)
    if deadline.at is not None:  # the method's own clock starts now: give it what is left of the call's limit
        run_options["time_limit"] = max(1e-3, deadline.left() or 0.0)
    g = weight_gcd(instance)
    solved_on = scaled_instance(instance, g) if g > 1 else instance  # the product the method built is cached on it
    result = _solve_scaled(instance, solved_on, g, method, fn, specs, run_options, deadline, options.get("time_limit"))
    if chosen_by_default and method != DEFAULT_METHOD:
        result.message = (f"method {method!r} chosen by default: 'milp' encodes the set observation model and "
                          f"this instance uses {instance.observation!r}" + ("; " + result.message if result.message else ""))
    result.stamp(instance)
    if result.plan is not None and certify_plan:
        _certify(instance, method, result)
    if price_of_opacity and method != "unconstrained" and result.J_star is None and \
            result.termination != Termination.INTERRUPTED and deadline.left() != 0:
        try:
            with limits.active(deadline), limits.watchdog(deadline):  # J* is extra: it never extends the time limit
                result.J_star = load_method("unconstrained")(instance).objective
        except (OpacityError, limits.TimeLimitReached):
            pass
    _settle_bounds(result)
    settle_prefix(solved_on, method, result, deadline, g)  # optimal = (J_rho, P, prefix cost); else optimal_jp
    result.wall_time = time.perf_counter() - t0  # the whole call, certificate and J* included, interrupted or not
    return result


def _settle_bounds(result: Result) -> None:
    """One place for what a result's numbers promise: the status names its scope, ``bound`` is global.

    A proof with non-empty ``bounds`` becomes a bounded status.  ``bound`` is a lower bound on
    ``J_rho`` over every run (methods set it only with that meaning); where a method gave none, the
    unconstrained optimum ``J*``, always a global lower bound, is used.
    """
    result.settle_scope()
    if result.bound is None and result.J_star is not None and not math.isinf(result.J_star):
        result.bound = result.J_star
    if result.plan is not None and result.bound is not None and result.objective:
        result.gap = (result.objective - result.bound) / result.objective


def _solve_scaled(instance: Instance, target: Instance, g: int, method: str, fn: Callable[..., Result], specs: dict[str, OptionSpec],
                  options: dict[str, Any], deadline: limits.Deadline, limit: float | None = None) -> Result:
    """Run the method on ``target`` (the instance with weights divided by their gcd ``g``), within ``deadline``;
    the answer in the original units."""
    if g > 1:
        options = scale_options(options, [k for k, spec in specs.items() if spec.unit == "time"], g)
    shown = "none" if limit is None else f"{round(limit, 2):g}"
    with limits.active(deadline), limits.interrupt_guard(), limits.watchdog(deadline):
        try:
            result = fn(target, **options)
        except limits.TimeLimitReached as stop:  # a phase with no incumbent to offer (automaton, product, ...)
            result = Result(method=method, status=Status.UNKNOWN, termination=Termination(limits.stop_termination(stop)),
                            stats={"stopped_in": stop.phase},
                            message=(f"a build budget refused a model during {stop.phase} (time limit {shown} s)"
                                     if isinstance(stop, limits.BudgetRefused)
                                     else f"time limit {shown} s reached during {stop.phase}"))
        except KeyboardInterrupt:  # SIGINT where the method keeps no incumbent
            result = Result(method=method, status=Status.UNKNOWN, termination=Termination.INTERRUPTED,
                            message="interrupted (SIGINT) before a plan or a proof")
    if result.termination == Termination.TIME_LIMIT:
        result.stats.setdefault("stopped_in", f"{method} search")
    return unscale_result(result, instance, g) if g > 1 else result


def _certify(instance: Instance, method: str, result: Result) -> None:
    """Certify the plan on the instance as given; a failing plan is withheld (status error)."""
    from milp_opacity.certify.checker import certify

    assert result.plan is not None
    cert = certify(instance, result.plan, opacity=(method != "unconstrained"))
    result.certificate = cert
    if not cert.ok:
        result.message = (result.message + "; " if result.message else "") + (
            "the plan FAILED certification and is withheld: " + "; ".join(f.message for f in cert.failures)
        )
        result.stats["withheld_plan"] = result.plan.to_dict()
        result.plan, result.status, result.objective = None, Status.ERROR, None
        result.termination = Termination.ERROR
