"""Benchmark suites: which instances × methods × solvers a sweep runs, and under which limits.

A suite is a plain list of :class:`Task` objects, so that a sweep is
reproducible from its name alone and a run id names one measurement for good
(resumption keys on it).  Sizes grow within a *group* (same family, seed,
method, solver); a group whose runs keep failing is closed early
(``stop_after``), because every further size would only burn the time limit
again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

MILP_THREADS = 1
"""One thread per MILP run: a sweep with two workers then uses the machine's two cores and no more."""


@dataclass(frozen=True)
class Task:
    """One run: an instance (family member) solved by one method (and MILP backend) under one time limit."""

    suite: str
    family: str
    size: int
    seed: int
    method: str
    solver: str | None = None  # the MILP backend; None for methods that have no backend choice
    time_limit: float = 60.0
    options: tuple[tuple[str, Any], ...] = ()  # extra solve() options, sorted, hashable
    stop_after: int | None = None  # close the group after this many consecutive failures

    @property
    def run_id(self) -> str:
        """Stable key of the measurement: everything that changes what is measured is in it."""
        parts = [self.suite, self.family, f"n{self.size}", f"s{self.seed}", self.method, self.solver or "-",
                 f"tl{self.time_limit:g}"]
        if self.options:
            parts.append(options_text(self.options))
        return "/".join(parts)

    @property
    def group(self) -> tuple[str, str, int, str, str | None, tuple[tuple[str, Any], ...]]:
        """Runs that differ only in size: the unit of the early-stop rule (two formulations are two groups)."""
        return (self.suite, self.family, self.seed, self.method, self.solver, self.options)

    @property
    def series(self) -> str:
        """The label a report gives this run's method (see :func:`series_label`)."""
        return series_label(self.method, self.solver, options_text(self.options))

    def solve_options(self) -> dict[str, Any]:
        """Keyword arguments for :func:`milp_opacity.solve` (the time limit included where the method takes one)."""
        opts: dict[str, Any] = dict(self.options)
        if opts.get("max_loop_steps") == "fit":  # the known optimum's loop length (suites.FIT)
            from milp_opacity.ts.families import known_optimum

            known = known_optimum(self.family, self.size)
            if known is None or "loop_states" not in known:
                raise ValueError(f"max_loop_steps='fit' needs a known optimum's loop length; {self.family} has none")
            opts["max_loop_steps"] = known["loop_states"]
        if self.method in ("milp", "enumeration", "reference"):
            opts.setdefault("time_limit", self.time_limit)
        if self.method == "milp":
            opts.setdefault("solver", self.solver or "highs")
            opts.setdefault("threads", MILP_THREADS)
        return opts


def _opts(**kw: Any) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted(kw.items()))


def options_text(options: tuple[tuple[str, Any], ...]) -> str:
    """Options as they appear in a run id: ``k=v!r`` joined by ``;`` (empty for none)."""
    return ";".join(f"{k}={v!r}" for k, v in options)


METHOD_OPTIONS: dict[str, tuple[tuple[str, Any], ...]] = {
    # Enumeration without its cycle budget: it gets the whole time limit, as the MILP does.
    "enumeration": _opts(max_cycles=None),
    # The reference at its fixed default loop bound: without it, it raises the bound until the time
    # limit, and "finished within the limit" would never hold (docs/semantics.md, bounds table).
    "reference": _opts(max_loop_steps=8),
}

CURRENT_FORMULATION: tuple[tuple[str, Any], ...] = _opts(formulation="lazy")
"""The MILP options of "the current formulation" that the maps suite compares the default against.

The only place to change when the default changes: ``milp`` with no options
is "the new default", ``milp`` with these options is "the current one".
"""


def series_label(method: str, solver: str | None, options: str = "") -> str:
    """What a report calls a run's method: ``milp (highs)``, ``enumeration``, ``milp (highs) [formulation='lazy']``.

    ``options`` is the options part of the run id; the suite-wide defaults of
    :data:`METHOD_OPTIONS` are left out, so a label names only what sets a
    series apart.
    """
    base = f"{method} ({solver})" if method == "milp" and solver else method
    implied = set(options_text(METHOD_OPTIONS.get(method, ())).split(";")) - {""}
    extra = [o for o in options.split(";") if o and o not in implied]
    return base + (f" [{';'.join(extra)}]" if extra else "")


def run_id_options(run_id: str) -> str:
    """The options part of a run id (``suite/family/nN/sS/method/solver/tlT[/options]``), or ``""``."""
    parts = run_id.split("/", 7)
    return parts[7] if len(parts) == 8 else ""


NEW_DEFAULT_SERIES = series_label("milp", "highs")
CURRENT_SERIES = series_label("milp", "highs", options_text(CURRENT_FORMULATION))
UNCONSTRAINED_SERIES = series_label("unconstrained", None)


@dataclass(frozen=True)
class Suite:
    """A named sweep: ``build(time_limit)`` gives its tasks; ``time_limit`` is the default."""

    name: str
    description: str
    time_limit: float
    build: Callable[[float], list[Task]] = field(repr=False)

    def tasks(self, time_limit: float | None = None) -> list[Task]:
        return self.build(self.time_limit if time_limit is None else time_limit)


def _sweep(suite: str, sizes: dict[str, Iterable[int]], seeds: Iterable[int], runs: Iterable[tuple[str, str | None]],
           time_limit: float, stop_after: int | None) -> list[Task]:
    """Tasks ordered smallest size first across all groups, so a partial sweep covers every family."""
    tasks = [
        Task(suite, fam, n, s, method, solver, time_limit, METHOD_OPTIONS.get(method, ()), stop_after)
        for fam, ns in sizes.items() for n in ns for s in seeds for method, solver in runs
    ]
    rank = {fam: {n: i for i, n in enumerate(sorted(ns))} for fam, ns in ((f, list(v)) for f, v in sizes.items())}
    return sorted(tasks, key=lambda t: (rank[t.family][t.size], t.family, t.seed, t.method, t.solver or ""))


SEEDLESS = ("case_chain", "case_copies")
TINY_SIZES: dict[str, tuple[int, ...]] = {"case_chain": (0,), "random": (4,), "grid": (3,)}
SCALING_SIZES: dict[str, tuple[int, ...]] = {
    "grid": (3, 4, 5, 6, 8, 10, 12, 16),
    "road": (5, 8, 12, 16, 24, 32, 48, 64, 80, 96, 128),
    "case_copies": (1, 2, 3, 4, 6, 8, 12, 16, 20, 24, 32, 40, 48, 64),
    "case_chain": (1, 2, 4, 8, 16, 32, 64),
}
SCALING_SEEDS: tuple[int, ...] = (0, 1)  # case_chain and case_copies ignore the seed: one member per size
SOLVER_SIZES: dict[str, tuple[int, ...]] = {
    "grid": (3, 4, 5),
    "road": (5, 8, 12, 24),
    "case_copies": (1, 2, 4, 8, 12),
    "case_chain": (1, 4, 16, 64),
}


def _tiny(tl: float) -> list[Task]:
    runs = [("milp", "highs"), ("enumeration", None), ("reference", None), ("unconstrained", None)]
    return _sweep("tiny", TINY_SIZES, (0,), runs, tl, None)


def _scaling(tl: float) -> list[Task]:
    out = _sweep("scaling", SCALING_SIZES, SCALING_SEEDS, [("milp", "highs"), ("enumeration", None)], tl, 2)
    return [t for t in out if t.seed == 0 or t.family not in SEEDLESS]


def solver_backends() -> list[str]:
    """The MILP backends the solvers suite compares: the free ones that are installed here."""
    from milp_opacity.solvers.backends import available_backends  # Pyomo: imported only when a suite needs it

    have = available_backends()
    return [b for b in ("highs", "cbc", "glpk", "scip") if b in have]


def _solvers(tl: float) -> list[Task]:
    return _sweep("solvers", SOLVER_SIZES, (0,), [("milp", b) for b in solver_backends()], tl, 2)


MAPS_GRID_SIZES: tuple[int, ...] = (10, 20, 30, 50)
MAPS_ROAD_SIZES: tuple[int, ...] = (250, 500, 1000)
MAPS_SEEDS: tuple[int, ...] = (0, 1, 2)
MAPS_GRID_FAMILIES: tuple[str, ...] = tuple(f"gridmap{st}_{pl}" for st in ("", "6")
                                            for pl in ("far", "close", "spur", "random"))
MAPS_ROAD_FAMILIES: tuple[str, ...] = ("roadmap_far", "roadmap_random")


def _maps(tl: float) -> list[Task]:
    """The maps sweep: every map × {new default, current formulation, unconstrained}.

    The current formulation's groups close after two failed sizes (it is the
    baseline, known to fail early: its skipped rows say so); the default runs
    every size, because the target is a proof on every one.
    """
    runs = [("milp", "highs", (), None), ("milp", "highs", CURRENT_FORMULATION, 2), ("unconstrained", None, (), None)]
    sizes = {**{f: MAPS_GRID_SIZES for f in MAPS_GRID_FAMILIES}, **{f: MAPS_ROAD_SIZES for f in MAPS_ROAD_FAMILIES}}
    tasks = [Task("maps", fam, n, s, method, solver, tl, opts, stop)
             for fam, ns in sizes.items() for n in ns for s in MAPS_SEEDS for method, solver, opts, stop in runs]
    rank = {n: i for i, n in enumerate(MAPS_GRID_SIZES)} | {n: i for i, n in enumerate(MAPS_ROAD_SIZES)}
    return sorted(tasks, key=lambda t: (rank[t.size], t.family, t.seed, t.method, t.options))


SEQUENCE_SIZES: dict[str, tuple[int, ...]] = {f"{fam}_seq": ns for fam, ns in SCALING_SIZES.items()}
SEQUENCE_SIZES["case_chain_seq"] = SCALING_SIZES["case_chain"] + (128, 256, 512, 1024, 2048, 4096, 6144, 8192, 16384,
                                                                 32768, 65536, 98304)
FIT = "fit"
"""``max_loop_steps=FIT``: the reference's loop bound is the known optimum's loop length (``loop_states``), the least
that lets it find the optimum: with its default of 8 it answers ``case_chain_seq`` "infeasible within bounds" at
once at every size (no chain loop has 8 states), which says nothing about the instance."""


def _sequence(tl: float) -> list[Task]:
    """The sequence sweep: the scaling families in the sequence model, milp vs the bounded reference.

    ``case_chain_seq`` also runs the reference with room for its known optimum's loop (:data:`FIT`).  The MILP runs
    every size: its global proofs come where a relaxation's optimum has a sequence-opaque plan, which a smaller size
    failing to give says nothing about (``road_seq`` 12 and 16 end ``feasible``, 24 and 48 are global)."""
    out = _sweep("sequence", SEQUENCE_SIZES, SCALING_SEEDS, [("milp", "highs"), ("reference", None)], tl, 2)
    out = [replace(t, stop_after=None) if t.method == "milp" else t for t in out]
    out = [t for t in out if t.seed == 0 or t.family.removesuffix("_seq") not in SEEDLESS]
    fitted = [Task("sequence", "case_chain_seq", n, 0, "reference", None, tl, _opts(max_loop_steps=FIT), 2)
              for n in SEQUENCE_SIZES["case_chain_seq"]]
    at = {(t.family, t.size): i for i, t in reversed(list(enumerate(out)))}  # each instance's first task
    place = {t.run_id: float(i) for i, t in enumerate(out)} | {t.run_id: at[t.family, t.size] + 0.5 for t in fitted}
    return sorted(out + fitted, key=lambda t: place[t.run_id])


SUITES: dict[str, Suite] = {
    "tiny": Suite("tiny", "three tiny known-optimum instances x milp/enumeration/reference/unconstrained (CI, < 1 min)",
                  10.0, _tiny),
    "scaling": Suite("scaling", "growing sizes per family, milp (HiGHS) vs enumeration", 60.0, _scaling),
    "solvers": Suite("solvers", "milp with every installed free backend (highs/cbc/glpk/scip) on the same instances",
                     60.0, _solvers),
    "maps": Suite("maps", "grid maps 10..50 (4/6 stations, 4 placements) and road maps 250..1000, 3 seeds: "
                  "milp default vs current formulation vs unconstrained", 60.0, _maps),
    "sequence": Suite("sequence", "the scaling families in the sequence model, milp vs reference",
                      60.0, _sequence),
}


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise KeyError(f"unknown suite {name!r}; suites: {', '.join(SUITES)}")
    return SUITES[name]


def with_time_limit(tasks: list[Task], time_limit: float) -> list[Task]:
    return [replace(t, time_limit=time_limit) for t in tasks]
