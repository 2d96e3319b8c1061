"""CLI commands beyond solve/check/info/methods: waypoints, export, compare; and the mission flags.

Kept apart from :mod:`milp_opacity.cli` (the parser and the entry point) so each stays small;
both build on :mod:`milp_opacity.cli_base` (exit codes, argument types, output files), so
neither imports the other.  The conventions are the same: one answer on stdout (or
``--out``, written atomically, checked before any work), everything else on stderr, bad
input as one ``milp-opacity: error: ...`` line, ``--time-limit`` for the whole command.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from milp_opacity.cli_base import (
    EXIT_FAIL,
    EXIT_OK,
    PROG,
    UsageError,
    check_out_path,
    load_plan,
    note,
    periods_arg,
    time_limit_arg,
    warn,
    within,
    write_output,
)
from milp_opacity.errors import PlanError

# ---------------------------------------------------------------------------
# the mission flags: for files without a mission (LOMAP, GraphML) and to override ours


def add_mission_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("mission (for files that have none, e.g. LOMAP's; overrides the file's fields)")
    g.add_argument("--formula", metavar="PHI", help="the LTL mission φ in Spot syntax (the solver adds GF π)")
    g.add_argument("--optimize", metavar="PI", help="the proposition π whose revisit time is minimised")
    g.add_argument("--observable", metavar="A,B", help="comma-separated observable propositions ('' for none)")
    g.add_argument("--decoys", metavar="G,H", help="comma-separated decoy candidates Γ")
    g.add_argument("--mission-hoa", metavar="FILE", help="an automaton for φ in HOA format (used instead of, "
                   "or with, --formula; see docs/instance_format.md)")
    g.add_argument("--initial", metavar="Q", help="the initial state (for graph files that name none)")


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    return [x.strip() for x in text.split(",") if x.strip()]


def mission_overrides(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "formula": getattr(args, "formula", None), "optimize": getattr(args, "optimize", None),
        "observable": _names(getattr(args, "observable", None)), "decoys": _names(getattr(args, "decoys", None)),
        "mission_hoa": getattr(args, "mission_hoa", None), "initial": getattr(args, "initial", None),
    }


def load_from_args(args: argparse.Namespace, path: str | None = None) -> Any:
    """The instance of ``path`` (default ``args.file``) with the mission flags applied."""
    from milp_opacity.ts.io import load_instance

    return load_instance(path or args.file, **{k: v for k, v in mission_overrides(args).items() if v is not None})


def other_instance_note(instance: Any, path: str) -> str | None:
    """One line when ``path`` is a saved Result made for another instance (content hash), else None."""
    from milp_opacity.errors import OpacityError
    from milp_opacity.files import read_text

    try:
        data = json.loads(read_text(path, "result file", OpacityError))  # a FIFO or /dev/zero: no note
    except (OpacityError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or not data.get("instance_hash"):
        return None  # a bare plan, or a result from before results carried the hash
    mine = instance.content_hash()
    if data["instance_hash"] == mine:
        return None
    return (f"this result is for another instance: it was solved for {data.get('instance')!r} "
            f"(hash {str(data['instance_hash'])[:12]}), {instance.name!r} has hash {mine[:12]}")


# ---------------------------------------------------------------------------
# waypoints


def cmd_waypoints(args: argparse.Namespace) -> int:
    from milp_opacity.certify.checker import certify
    from milp_opacity.export.waypoints import to_csv, to_json, waypoints

    out = check_out_path(args.out, args)
    with within(args.deadline, args.time_limit):
        instance = load_from_args(args)
        plan = load_plan(args.plan)
        other = other_instance_note(instance, args.plan)
        if other:
            warn(other)
        if args.run == "xi" and plan.xi is None:
            raise PlanError("the plan has no decoy run xi (an unconstrained plan?); use --run rho")
        cert = certify(instance, plan, opacity=plan.xi is not None)
        if not cert.ok:  # a robot gets only plans that hold on this instance
            print(f"{PROG}: the plan fails certification on {instance.name}, no waypoints written: "
                  + "; ".join(f.message for f in cert.failures), file=sys.stderr)
            return EXIT_FAIL
        if args.format == "json":
            text = to_json(instance, plan, periods=args.periods, run=args.run)
        else:
            text = to_csv(waypoints(instance, plan, periods=args.periods, run=args.run))
    write_output(text, out, args)
    return EXIT_OK


def _finish(p: argparse.ArgumentParser, func: Any, time_limit: bool = True) -> None:
    """The flags every command shares: the mission, -v/-q, --time-limit; and the function that runs it."""
    add_mission_args(p)
    if time_limit:
        p.add_argument("--time-limit", "-t", type=time_limit_arg, metavar="S",
                       help="give up (exit 1) after S seconds for the whole command")
    p.add_argument("--verbose", "-v", action="count", default=0, help="more detail on stderr")
    p.add_argument("--quiet", "-q", action="store_true", help="errors only on stderr")
    p.set_defaults(func=func)


def add_commands(sub: Any, common: Any) -> None:
    """Register waypoints, export and compare on the CLI's subparsers."""
    p = sub.add_parser("waypoints", help="timed waypoints of a plan (prefix + N periods), CSV or JSON",
                       description="Timed waypoints (t, state, propositions, observable?, position) of a plan's "
                                   "run: the prefix and N periods of its loop. The plan is certified first.")
    p.add_argument("file", metavar="INSTANCE", help="instance file")
    p.add_argument("plan", metavar="RESULT.json", help="a result written by 'solve --out', or a plan file")
    p.add_argument("--periods", "-n", type=periods_arg, default=1, metavar="N",
                   help="periods of the loop (1; at most 1,000,000 waypoints in all)")
    p.add_argument("--format", "-f", choices=("csv", "json"), default="csv", help="output format (csv)")
    p.add_argument("--run", choices=("rho", "xi"), default="rho", help="the plan's run rho (default) or decoy xi")
    p.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of stdout")
    _finish(p, cmd_waypoints)
    add_export_command(sub, common)
    add_compare_command(sub, common)


# ---------------------------------------------------------------------------
# export


def cmd_export(args: argparse.Namespace) -> int:
    from milp_opacity.export.automata import export_text

    out = check_out_path(args.out, args)
    with within(args.deadline, args.time_limit):
        instance = load_from_args(args)
        text = export_text(instance, args.format, args.automaton, args.gamma)
    write_output(text, out, args)
    return EXIT_OK


def add_export_command(sub: Any, common: Any) -> None:
    from milp_opacity.export.names import AUTOMATA, FORMATS

    p = sub.add_parser("export", help="the instance as YAML/JSON/GraphML/node-link, or its automata in HOA",
                       description="Write the instance in another format, or (--format hoa) the Büchi automata "
                                   "and products the solvers use, in Spot's HOA format.")
    p.add_argument("file", metavar="FILE", help="instance file")
    p.add_argument("--format", "-f", choices=FORMATS, default="yaml", help="output format (yaml)")
    p.add_argument("--automaton", "-a", choices=AUTOMATA, default="mission",
                   help="with --format hoa: phi, mission (default), decoy, product or decoy-product")
    p.add_argument("--gamma", "-g", metavar="G", help="the decoy proposition for decoy/decoy-product (default: "
                   "the first candidate)")
    p.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of stdout")
    _finish(p, cmd_export)


# ---------------------------------------------------------------------------
# compare


def _solver_list(text: str) -> list[str]:
    from milp_opacity.solvers.backends import BACKENDS, backend_available

    names = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in names if s not in BACKENDS]
    if unknown:
        raise UsageError(f"--solvers: unknown solver {unknown[0]!r}; known: {', '.join(BACKENDS)}")
    present = []
    for s in names:
        if backend_available(s):
            present.append(s)
        else:
            warn(f"solver {s!r} is not available on this machine ({BACKENDS[s][1]}); its runs are left out")
    if not present:
        raise UsageError(f"none of the solvers {', '.join(names)} is available here")
    return present


def cmd_compare(args: argparse.Namespace) -> int:
    from milp_opacity.compare import compare, disagreements, failed, table, to_csv
    from milp_opacity.solvers.registry import method_options

    out = check_out_path(args.csv, args, "--csv")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        method_options(m)  # an unknown method is named before any work
    solvers = _solver_list(args.solvers)
    formulations = [f.strip() for f in args.formulations.split(",")] if args.formulations else None
    instances = [(f, load_from_args(args, f)) for f in args.files]  # every file is checked before solving
    rows = compare(instances, methods=methods, solvers=solvers, formulations=formulations,
                   time_limit=args.time_limit, threads=args.threads,
                   on_run=lambda text: note(args, f"compare: {text}…"))
    print(table(rows), end="")
    notes = disagreements(rows)
    for n in notes:
        print(f"DISAGREEMENT: {n}")
    bad = [r for r in rows if failed(r)]
    for r in bad:
        print(f"FAILED: {r.file}: {'/'.join(x for x in (r.method, r.solver, r.formulation) if x)}: status {r.status}, "
              f"termination {r.termination}: {r.message}")
    if out is not None:
        write_output(to_csv(rows), out, args, "--csv")
        print(f"{len(rows)} rows written to {out}")
    if notes or bad:
        print(f"compare: exit 1: {len(notes)} disagreement(s), {len(bad)} failed run(s)")
    return EXIT_FAIL if notes or bad else EXIT_OK


def add_compare_command(sub: Any, common: Any) -> None:
    p = sub.add_parser("compare", help="compare MILP backends, formulations and methods on your files",
                       description="Solve every FILE with every method × MILP backend × formulation and print "
                                   "a table (status, termination, J, P, prefix cost, bound, gap, time, MILP time, "
                                   "size of the deciding model); --csv writes it too. Exit 1 if a run fails "
                                   "(status or termination error) or proven optima disagree on J, P or, between "
                                   "backends, the prefix cost.")
    p.add_argument("files", metavar="FILE", nargs="+", help="instance files")
    p.add_argument("--solvers", default="highs", metavar="S,T", help="MILP backends, comma-separated (highs); "
                   "absent ones are reported and left out")
    p.add_argument("--methods", default="milp", metavar="M,N", help="methods, comma-separated (milp)")
    p.add_argument("--formulations", default=None, metavar="F,G",
                   help="MILP formulations, comma-separated (default: the method's default)")
    p.add_argument("--time-limit", "-t", type=time_limit_arg, metavar="S", help="time limit per run, seconds")
    p.add_argument("--threads", type=_thread_count, metavar="N", help="MILP backend threads per run (default: "
                   "each backend's own; the same N for every backend makes times comparable)")
    p.add_argument("--csv", metavar="OUT.csv", help="also write the rows as CSV (atomically)")
    _finish(p, cmd_compare, time_limit=False)


def _thread_count(text: str) -> int:
    """``--threads``: a whole number from 1 to 64 (the ``threads`` option's range)."""
    import argparse as ap

    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 64:
        raise ap.ArgumentTypeError(f"--threads must be a whole number from 1 to 64, got {text!r}")
    return n
