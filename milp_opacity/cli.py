"""The ``milp-opacity`` command line: solve, check, info, methods.

Contract (README.md, docs/semantics.md): ``solve`` exits 0 on a global answer
(a globally optimal plan, or a proof that no opaque plan exists), 4 on a bounded
answer (optimal, or infeasible, within the reported bounds), 5 on a certified
plan whose optimality is not proven, 6 on a plan optimal in ``(J_rho, P)`` over every run
whose prefix cost is not proven minimal (status ``optimal_jp``), 1 when there is no plan and no proof (or the
plan fails certification; for ``check``: the plan fails), 2 on bad input or usage
(one line ``milp-opacity: error: <message>`` on stderr, never a traceback), 3 on
an internal error (a bug; ``--verbose`` shows the traceback), 130 when
interrupted (SIGINT), 143 when terminated (SIGTERM).  ``check`` exits 0 when the plan
certifies.  ``--out`` is written atomically (:mod:`milp_opacity.outputs`: never onto an
input or a special file) and only when ``solve`` has an answer (a plan or a proof),
so a failed run leaves no file.  ``--time-limit`` covers the whole command.
stdout carries only the answer; everything else goes through :mod:`logging`
to stderr (``-q``, default, ``-v``, ``-vv``: see :mod:`milp_opacity.logsetup`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any, NoReturn

from milp_opacity.cli_base import (
    DEFAULT_METHOD,
    EXIT_FAIL,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    PROG,
    CommandTimeLimit,
    UsageError,
    check_out_path,
    dumps,
    exit_code,
    forget_handled_interrupt,
    interrupted_code,
    jsonable,
    load_plan,
    note,
    time_left,
    time_limit_arg,
    warn,
    within,
    write_output,
)
from milp_opacity.errors import OpacityError, UnknownMethodError

__all__ = ["main", "build_parser", "exit_code", "UsageError", "PROG"]


def _solve_with_progress(args: argparse.Namespace, instance: Any, method: str, options: dict[str, Any]) -> Any:
    """Solve with the live progress line on stderr (none with -q).

    No stdout redirection: the package never prints, and solver output is logged
    (milp_opacity.solver.*), so --json stays clean without fighting Pyomo's own capture.
    """
    from milp_opacity import progress
    from milp_opacity.logsetup import ProgressLine
    from milp_opacity.solvers.registry import solve

    if getattr(args, "quiet", False):
        return solve(instance, method, **options)
    line = ProgressLine()
    try:
        with progress.listen(line):
            return solve(instance, method, **options)
    finally:
        line.close()


def _parse_option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE``; VALUE is read as a YAML scalar (12 → int, 0.5 → float, true → bool, else a string)."""
    import yaml

    key, sep, raw = text.partition("=")
    key = key.strip().replace("-", "_")
    if not sep or not key or not key.isidentifier():
        raise UsageError(f"--option {text!r}: expected KEY=VALUE, e.g. --option max_loop=12")
    try:
        value = yaml.safe_load(raw) if raw.strip() else raw
    except yaml.YAMLError:
        value = raw
    return key, value


def _saved_result(path: str) -> Any:
    """The saved Result at ``path`` (None for a bare plan file): ``check`` shows its claim."""
    from milp_opacity.solvers.result import Result

    try:
        return Result.load(path)
    except OpacityError:
        return None


# ---------------------------------------------------------------------------
# commands


def _solve_options(args: argparse.Namespace, instance: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """The method's options from the flags (checked: bad input is one line, before any solving), and its legal ones."""
    from milp_opacity.solvers.options import validate_options
    from milp_opacity.solvers.registry import default_method_for, method_option_specs, method_options

    if args.method is None:
        args.method = default_method_for(instance)
    legal = method_options(args.method)  # UnknownMethodError names the registered methods
    options: dict[str, Any] = {}
    for text in args.option or []:
        key, value = _parse_option(text)
        options[key] = value
    ignored = []
    for flag, key, value in (("--solver", "solver", args.solver), ("--time-limit", "time_limit", args.time_limit)):
        if value is None:
            continue
        if key not in legal:
            ignored.append(f"method {args.method!r} has no {key!r} option; {flag} ignored")
            continue
        if key in options and options[key] != value:
            raise UsageError(f"{flag} {value!r} contradicts --option {key}={options[key]!r}; give it once")
        options[key] = value
    if args.verbose >= 2 and "verbose" in legal:  # -vv: the raw solver log (logged at INFO by the method)
        options.setdefault("verbose", True)
    options = validate_options(args.method, method_option_specs(args.method), options)
    for text in ignored:
        warn(text)
    return options, legal


def cmd_solve(args: argparse.Namespace) -> int:
    from milp_opacity.commands import load_from_args
    from milp_opacity.limits import stop_signal
    out = check_out_path(args.out, args)
    instance = None
    try:
        with within(args.deadline, args.time_limit):  # loading counts against --time-limit
            instance = load_from_args(args)  # bad input is reported first, whatever the method
            options, legal = _solve_options(args, instance)
        if options.get("time_limit") is not None and args.deadline.at is not None:
            options["time_limit"] = time_left(args.deadline, args.time_limit, "loading")  # the rest: the solve's
    except CommandTimeLimit as stop:  # no time left to solve: still a result (unknown, time_limit)
        from milp_opacity.solvers.result import Result, Status, Termination

        result = Result(method=args.method or "-", status=Status.UNKNOWN, termination=Termination.TIME_LIMIT,
                        stats={"stopped_in": stop.phase}, message=str(stop),
                        wall_time=time.monotonic() - args.deadline_start)
    else:
        backend = options.get("solver", legal.get("solver"))
        note(args, f"solving {instance.name} with {args.method} ({backend})…" if backend else
             f"solving {instance.name} with {args.method}…")
        result = _solve_with_progress(args, instance, args.method, options)
        solve_limit = options.get("time_limit")
        if (args.time_limit is not None and solve_limit is not None and solve_limit < args.time_limit
                and result.message and result.termination.value == "time_limit"):
            result.message += (f" (--time-limit {args.time_limit:g} s is the whole command's: loading took "
                               f"{args.time_limit - solve_limit:.2f} s of it)")
    from milp_opacity.solvers.result import Status, Termination

    if args.verbose and result.log:
        print(result.log, file=sys.stderr)
    if args.json:
        sys.stdout.write(dumps(result.to_dict()))
    else:
        print(f"instance: {instance.name} ({instance.num_states} states, {instance.num_edges} edges) from {args.file}"
              if instance is not None else f"instance: not loaded in time from {args.file}")
        print(result.summary())
        if args.verbose and result.certificate is not None:
            print("recomputed: " + json.dumps(result.certificate.to_dict()["computed"], default=jsonable))
    if result.termination == Termination.INTERRUPTED or stop_signal() is not None:  # shown, never written
        print(f"{PROG}: interrupted" + (" (the plan shown is the best found so far; --out not written)"
                                        if result.plan is not None and out is not None else ""), file=sys.stderr)
        return interrupted_code()
    code = exit_code(result.status)
    if result.status.is_optimal or result.status == Status.FEASIBLE:
        assert result.plan is not None, "a plan-carrying status without a plan"
    if code == EXIT_FAIL:
        if not args.json:
            print(f"{PROG}: no plan (status {result.status.value})" + (f": {result.message}" if result.message else ""),
                  file=sys.stderr)
        return EXIT_FAIL
    if out is not None:
        write_output(dumps(result.to_dict()), out, args)
        if not args.json:
            print(f"result written to {out}")
    return code


def cmd_check(args: argparse.Namespace) -> int:
    from milp_opacity.certify.checker import certify
    from milp_opacity.commands import load_from_args, other_instance_note

    instance = load_from_args(args)
    plan = load_plan(args.plan)
    other = other_instance_note(instance, args.plan)
    if other:
        warn(other)
    cert = certify(instance, plan, opacity=not args.run_only)
    saved = _saved_result(args.plan)  # a saved Result: what it claims about the plan, shown beside the certificate
    if args.json:
        out = cert.to_dict()
        if saved is not None:
            out["claim"] = {"status": saved.status.value, "prefix_proven": saved.prefix_proven,
                            "prefix_bound": saved.prefix_bound, "text": saved.claim()}
        sys.stdout.write(dumps(out))
    else:
        print(f"instance: {instance.name} from {args.file}")
        print(f"plan: {args.plan}")
        if saved is not None:
            print(f"claim of the saved result: {saved.claim()}")
        print(plan.summary())
        print(cert)
        if args.verbose:
            print("recomputed: " + json.dumps(cert.to_dict()["computed"], default=jsonable))
    return EXIT_OK if cert.ok else EXIT_FAIL


def cmd_info(args: argparse.Namespace) -> int:
    from milp_opacity.commands import load_from_args
    from milp_opacity.info import format_info, instance_info

    with within(args.deadline, args.time_limit):
        instance = load_from_args(args)
        note(args, f"building automata and products for {instance.name}…")
        info = instance_info(instance, file=args.file, synthesizer=not args.no_synthesizer)
    if args.json:
        sys.stdout.write(dumps(info))
    else:
        print("\n".join(format_info(info)))
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    from milp_opacity.schema import instance_schema

    sys.stdout.write(json.dumps(instance_schema(), indent=2, ensure_ascii=False) + "\n")
    return EXIT_OK


def cmd_methods(args: argparse.Namespace) -> int:
    from milp_opacity.solvers import registry

    rows = []
    for name in registry.METHODS:
        row: dict[str, Any] = {"method": name, "default": name == registry.DEFAULT_METHOD}
        try:
            fn = registry.load_method(name)
            row["available"] = True
            row["options"] = registry.method_options(name)
            row["option_specs"] = {k: {"type": spec.type.__name__, "default": spec.default, "allowed": spec.allowed(),
                                       "help": spec.help}
                                   for k, spec in registry.method_option_specs(name).items()}
            row["description"] = ((fn.__doc__ or "").strip().splitlines() or [""])[0]
        except UnknownMethodError:
            row.update(available=False, options={}, description="not available in this build")
        except Exception as exc:  # a half-written solver module must not break the listing
            row.update(available=False, options={}, description=f"broken: {type(exc).__name__}: {exc}")
        rows.append(row)
    if args.json:
        sys.stdout.write(dumps(rows))
        return EXIT_OK
    for row in rows:
        head = row["method"] + (" (default)" if row["default"] else "")
        print(f"{head}: {row['description']}")
        if row["available"]:
            if not row["option_specs"]:
                print("    (no options)")
            for k, spec in row["option_specs"].items():
                print(f"    --option {k}=...  {spec['allowed']}, default {spec['default']!r}: {spec['help']}")
    return EXIT_OK


# ---------------------------------------------------------------------------
# parser and entry point


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error contract: ``milp-opacity: error: ...`` and exit 2, no usage block."""

    def error(self, message: str) -> NoReturn:
        where = self.prog[len(PROG):].strip()
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"{PROG}: error: {where + ': ' if where else ''}{text} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    from milp_opacity.commands import add_commands, add_mission_args
    from milp_opacity.version import __version__

    parser = _Parser(
        prog=PROG,
        description="Opacity-preserving optimal path planning for LTL missions (see README.md and docs/).",
        epilog="exit codes (solve): 0 global answer (optimal, or infeasible), 4 bounded answer (optimal or infeasible "
               "within the reported bounds), 5 feasible plan (optimality not proven), 6 optimal in (J, P) over every run, "
               "prefix cost not proven minimal, 1 no plan and no proof / plan "
               "fails certification, 2 bad input or usage, 3 internal error, 130 interrupted (SIGINT), 143 terminated "
               "(SIGTERM); check: 0 the plan certifies, 1 it does not",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def common(p: argparse.ArgumentParser, json_help: str) -> None:
        p.add_argument("--json", action="store_true", help=json_help)
        p.add_argument("--verbose", "-v", action="count", default=0,
                       help="more detail on stderr: -v what the engine does, -vv also the raw solver log")
        p.add_argument("--quiet", "-q", action="store_true", help="errors only on stderr (no progress line)")

    p = sub.add_parser("solve", help="find an optimal opaque plan", description="Find an optimal opaque plan.")
    p.add_argument("file", metavar="FILE", help="instance file (ours in YAML/JSON, LOMAP !Ts YAML, GraphML, "
                   "node-link JSON; see docs/instance_format.md)")
    p.add_argument("--method", "-m", default=None,
                   help=f"solver method (default: {DEFAULT_METHOD}, for both observation models; see "
                        "'milp-opacity methods')")
    p.add_argument("--solver", "-s", help="MILP backend for methods with a 'solver' option (e.g. highs, cbc, glpk)")
    p.add_argument("--time-limit", "-t", type=time_limit_arg, metavar="S",
                   help="time limit in seconds for the whole command (loading and start-up included), for methods "
                        "with a 'time_limit' option; inf and values above 1e7 mean 1e7")
    p.add_argument("--option", "-o", action="append", metavar="KEY=VALUE",
                   help="a method option, repeatable (see 'milp-opacity methods')")
    p.add_argument("--out", metavar="PLAN.json",
                   help="write the result (with its plan) as JSON, atomically, only on success")
    common(p, "print the result as JSON (Result.to_dict())")
    add_mission_args(p)
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("check", help="certify a plan against an instance",
                       description="Recompute every condition of a plan (or of a saved result's plan).")
    p.add_argument("file", metavar="FILE", help="instance file")
    p.add_argument("plan", metavar="PLAN.json", help="plan file, or a result file written by 'solve --out'")
    p.add_argument("--run-only", action="store_true",
                   help="check only the run rho (mission and costs), not opacity (for unconstrained plans)")
    common(p, "print the certificate as JSON")
    add_mission_args(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("info", help="sizes of the instance, its automata, products and synthesizers",
                       description="Sizes of the TS, the Büchi automata, the products and the synthesizers.")
    p.add_argument("file", metavar="FILE", help="instance file")
    p.add_argument("--no-synthesizer", action="store_true", help="skip the (possibly large) synthesizers: bipartite and station")
    p.add_argument("--time-limit", "-t", type=time_limit_arg, metavar="S",
                   help="give up (exit 1) after S seconds for the whole command")
    common(p, "print the sizes as JSON")
    add_mission_args(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("methods", help="list the registered methods and their options")
    common(p, "print the list as JSON")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("schema", help="print the JSON Schema (draft 2020-12) of the instance file format",
                       description="Print the JSON Schema of the instance file format (docs/instance_format.md): "
                                   "keys and value types; the loader checks the rest.")
    p.set_defaults(func=cmd_schema)
    add_commands(sub, common)  # waypoints, export, compare (milp_opacity.commands)
    return parser


def _safe_streams() -> None:
    """Never die on a non-UTF-8 terminal because of a ρ or an ω."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
        except (AttributeError, ValueError):
            pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``milp-opacity``; returns the exit code (see the module docstring).

    The SIGINT/SIGTERM handlers come first, before the parser and the heavy imports it pulls in, so that
    a signal at any moment ends in 130/143 and one line, never a traceback.
    """
    from milp_opacity.limits import install_stop_handlers, stop_if_interrupted

    restore = install_stop_handlers()
    code = EXIT_INTERNAL
    try:
        started = time.monotonic()  # the command's clock: --time-limit counts from here
        try:
            stop_if_interrupted()  # a signal recorded during the start-up imports
            code = _run(argv, started)
        except KeyboardInterrupt:  # while parsing, or while reporting another outcome
            sys.stderr.write(f"{PROG}: interrupted\n")
            code = interrupted_code()
        return code
    finally:
        restore()
        if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
            forget_handled_interrupt()


def _run(argv: Sequence[str] | None, started: float) -> int:
    from milp_opacity.limits import Deadline, stop_signal

    _safe_streams()
    parser = build_parser()
    args = parser.parse_args(argv)  # usage errors: one line, exit 2 (_Parser.error)
    if args.command != "compare":  # compare's --time-limit is per run
        args.deadline = Deadline.after(getattr(args, "time_limit", None), start=started)
        args.deadline_start = started
    from milp_opacity.logsetup import configured

    try:
        with configured(-1 if getattr(args, "quiet", False) else getattr(args, "verbose", 0)):
            code = int(args.func(args))
        if stop_signal() is not None and code not in (EXIT_INTERRUPTED, EXIT_TERMINATED):
            raise KeyboardInterrupt  # an interrupt something swallowed: never an exit 0 after it
        return code
    except OpacityError as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"{PROG}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except CommandTimeLimit as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return interrupted_code()
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # a bug, not bad input: one line, the traceback only on request
        if getattr(args, "verbose", False):
            import traceback

            traceback.print_exc()
        text = " ".join(str(exc).split())[:500]
        print(f"{PROG}: internal error: {type(exc).__name__}: {text} (this is a bug; --verbose shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
