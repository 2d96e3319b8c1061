"""The decoy oracle for the ``sequence`` intruder (docs/formulation.md, "The sequence model").

rho's master is the set model's: its observed-set coupling stays a valid necessary
condition (equal words show equal sets).  Once rho decodes, the question is whether
rho's *master point* — its loop support ``(x, m)`` on the clock-lifted product — has an
opaque run: some valid ordering of the support, entered from some prefix, with a decoy
showing the same word.  Cheap answers first:

1. rho is its own decoy (its loop has an integral ratio for some γ): ``xi = rho``;
2. the set oracle (``engines/lazy/oracle.py``): no decoy with rho's ``(E, P)`` means
   none with any word of that ``E`` — an (E, P) cut, as in the set model; a decoy it
   found that shows rho's word is used;
3. the single-visit witness on the decoy product of rho's own word;
4. the support check, on rho's TS period vector ``z``: letter counts first (equal words have
   proportional counts: no decoy with counts proportional to ``z``'s over a period interval
   cuts every rho there with such counts); then every ordering of ``z`` (circuit
   enumeration, budgeted) by increasing ``J``, grouped by the conjugacy class of its loop
   word; per class the class-level word product (any prefix, cached), then the word product
   with the intruder's observer of rho's prefixes handing over to the class's loop word at
   each entry's phase (``synthesizer/word.py``), each searched by the set oracle's decoy
   steps.  A decoy found gives the run it serves (a rotation of one ordering with the
   cheapest prefix showing the decoy's word).  None: ``z`` is cut (for ``J`` below the first
   ordering that has one).  If the enumeration of ``z`` hit its budget, the lifted support's
   own circuits decide and only that support is cut — undecided if that enumeration is
   incomplete too, and then the result is not claimed optimal.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pyomo.environ as pyo

from milp_opacity.decode.prefix import accepting_positions, cheapest_prefix_for_word
from milp_opacity.decode.runs import all_circuits, harmonic_decoy, period_orderings
from milp_opacity.engines.decoy_search import single_visit_decoy
from milp_opacity.engines.lazy.loop import solve_by_multiplicity
from milp_opacity.engines.lazy.oracle import (
    decoy_at_period,
    decoy_exact,
    fixed_decoy_model,
    merge_sub,
    oracle_state,
)
from milp_opacity.engines.lazy.state import OracleAnswer, Proposal, State
from milp_opacity.formulation.lifted import LoopGraph, plain_loop_graph
from milp_opacity.formulation.milp_model import letter_counts
from milp_opacity.product.product import Product
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.semantics import observed_word, surveillance_cost
from milp_opacity.synthesizer.observer import Observer
from milp_opacity.synthesizer.word import (
    FreeTracker,
    Letter,
    LoopClassTracker,
    LoopFutures,
    WordProduct,
    conjugacy_class,
    decoy_base,
    plan_word_product,
    word_product,
)
from milp_opacity.ts.instance import Instance

_Class = tuple[dict[int, set[int]], list[list[str]]]  # entries (product state -> phases), TS loops of the orderings


@dataclass
class SequenceOracle:
    """Answers :class:`Proposal` s of rho's master under the ``sequence`` model (steps in the module docstring)."""

    inst: Instance
    prod: Product  # rho's product T × B(φ ∧ GF π), the master's
    ts_prod: Product  # T × B(true): the decoy's clock copies
    xi_graph: LoopGraph  # the decoy's loop graph on prod (the set oracle's)
    bounds_kw: dict[str, Any]  # max_multiplicity, connectivity
    opt: Any
    solver: str
    st: State
    verbose: bool
    t_start: float
    time_limit: float | None
    max_iterations: int
    decode_budget: int
    set_oracle: Callable[[frozenset[str], int, int], OracleAnswer]
    stats: dict[str, Any] = field(default_factory=lambda: {
        "calls": 0, "rho_is_decoy": 0, "set_found_word": 0, "word_witness": 0, "support_checks": 0,
        "orderings": 0, "classes": 0, "class_cache_hits": 0, "count_cuts": 0, "count_cache_hits": 0,
        "support_found": 0, "support_cut": 0, "support_undecided": 0,
        "largest_word_product": {"states": 0, "edges": 0, "periodic": 0}})
    _observer: Observer | None = field(default=None, repr=False)
    _classes_seen: dict[tuple[tuple[Letter, ...], int], bool] = field(default_factory=dict, repr=False)
    # primitive letter counts -> (refuted period intervals, periods with a decoy)
    _counts_seen: dict[tuple[tuple[tuple[str, ...], int], ...], tuple[list[tuple[int, int]], set[int]]] = field(
        default_factory=dict, repr=False)
    _accepts: dict[tuple[str, ...], dict[int, list[int]]] = field(default_factory=dict, repr=False)

    @property
    def observer(self) -> Observer:
        """The intruder's observer of rho's runs (shared by every support check: built on demand)."""
        if self._observer is None:
            self._observer = Observer(self.prod)
        return self._observer

    def __call__(self, prop: Proposal) -> OracleAnswer:
        inst = self.inst
        assert prop.rho is not None
        self.stats["calls"] += 1
        word = observed_word(inst, prop.rho)
        gamma = harmonic_decoy(inst, list(prop.rho.loop), list(inst.decoys))  # type: ignore[arg-type]
        if gamma is not None:
            self.stats["rho_is_decoy"] += 1
            self.st.log.append(f"  sequence oracle: rho is its own decoy (gamma = {gamma})")
            return OracleAnswer("found", prop.rho, gamma)
        ans = self.set_oracle(prop.observed, prop.period, prop.top)
        if ans.outcome != "found":
            return ans  # "none": no decoy with this (E, P), so none with any word of that E
        assert ans.decoy is not None
        if observed_word(inst, ans.decoy) == word:
            self.stats["set_found_word"] += 1
            return ans
        if self._out_of_time():
            return OracleAnswer("time_limit")
        xw = plan_word_product(inst, word)
        self._note(xw)
        graph = plain_loop_graph(xw)
        found = single_visit_decoy(xw, graph, prop.observed, prop.period, list(inst.decoys))  # type: ignore[arg-type]
        if found is not None:
            self.stats["word_witness"] += 1
            self.st.log.append(f"  sequence oracle: single-visit decoy with rho's word {word}")
            return OracleAnswer("found", found[0], found[1])
        return self._support(prop)

    def _out_of_time(self) -> bool:
        return self.time_limit is not None and time.perf_counter() - self.t_start >= self.time_limit

    def _note(self, xp: WordProduct) -> None:
        best = self.stats["largest_word_product"]
        if xp.num_states > best["states"]:
            self.stats["largest_word_product"] = xp.sizes() | {"edges": xp.num_edges}

    def _add_ordering(self, classes: dict[tuple[Letter, ...], _Class], loop: list[str],
                      entries_of: Callable[[int, list[str]], list[int]]) -> None:
        """File one ordering (a TS loop) under its loop word's class, with its entries and their phases."""
        futures = LoopFutures([self.inst.observed(q) for q in loop])
        least, _ = conjugacy_class(futures.at(0))  # every entry of one ordering: one class
        entries, loops = classes.setdefault(least, ({}, []))
        loops.append(loop)
        phases: dict[tuple[Letter, ...], int] = {}  # one per letter position, not per state of the loop
        for i in range(len(loop)):
            word = futures.at(i)
            phase = phases.get(word)
            if phase is None:
                phase = phases[word] = conjugacy_class(word)[1]
            for v in entries_of(i, loop):
                entries.setdefault(v, set()).add(phase)

    def _support(self, prop: Proposal) -> OracleAnswer:
        """Step 4: does a run of rho's support — or better, of its TS period vector — have a decoy with its word?

        First every ordering of rho's TS period vector ``z`` (TS loops of period ``P``), entered at
        any product state from which the automaton accepts it, by increasing ``J``: none has a
        decoy ⇒ ``z`` is cut (every product and clock lift at once); the first that has one, if
        its ``J`` exceeds the model's ``J_rho``, still refutes ``z`` for every smaller ``J``.  If
        that enumeration is incomplete, the lifted support's own orderings decide.
        """
        self.stats["support_checks"] += 1
        g = prop.graph
        assert g is not None and prop.rho is not None
        inst, prod = self.inst, self.prod
        z: dict[tuple[str, str], int] = {}
        for e, c in prop.counts.items():
            te = (prod.ts_state(g.node_product(g.edges[e][0])), prod.ts_state(g.node_product(g.edges[e][1])))
            z[te] = z.get(te, 0) + c
        z = {te: c // prop.mult for te, c in z.items()}
        base = _primitive_counts(inst, z)
        hi = self._counts_refuted(base, prop.period, prop.top)
        if hi is not None:
            self.stats["count_cuts"] += 1
            return OracleAnswer("no_support", letter_counts=base, upto=hi)
        # the model's J_rho, not rho's own J (the model may overstate it, e.g. to escape a cut)
        j = max(int(surveillance_cost(inst, prop.rho, inst.optimize)), prop.max_gap or 0)
        loops, exhausted, steps = period_orderings(inst, z, prop.period, self.decode_budget)
        self.st.decode_steps += steps
        self.stats["orderings"] += len(loops)
        if not exhausted:
            by_gap: dict[int, list[list[str]]] = {}
            for loop in loops:
                by_gap.setdefault(int(surveillance_cost(inst, loop, inst.optimize)), []).append(loop)
            undecided = False
            for gap in sorted(by_gap):
                classes: dict[tuple[Letter, ...], _Class] = {}
                for loop in by_gap[gap]:
                    if self._out_of_time():  # orderings of long loops are many: pure Python, no backend limit
                        return OracleAnswer("time_limit")
                    self._add_ordering(classes, loop, self._entries)
                ans, unsure = self._check_classes(classes, prop.period)
                undecided = undecided or unsure
                if ans.outcome == "found" and gap <= j:
                    return ans  # a run with J ≤ the model's J_rho, its lower bound: as good as rho
                if ans.outcome == "found" and not undecided:
                    self.stats["support_cut"] += 1
                    return OracleAnswer("no_support", period_vector=z, max_gap=gap - 1)
                if ans.outcome not in ("none", "found"):
                    return ans
                if undecided:
                    break
            if not undecided:
                self.stats["support_cut"] += 1
                return OracleAnswer("no_support", period_vector=z)
        circuits, exhausted, steps = all_circuits(inst, prod, g, prop.counts, prop.mult, prop.period,
                                                   self.decode_budget)
        self.st.decode_steps += steps
        self.stats["orderings"] += len(circuits)
        classes = {}
        for c in circuits:
            if self._out_of_time():
                return OracleAnswer("time_limit")
            self._add_ordering(classes, [prod.ts_state(g.node_product(i)) for i in c],
                               lambda i, _, c=c: [g.node_product(c[i])])
        ans, undecided = self._check_classes(classes, prop.period)
        if ans.outcome != "none":
            return ans
        undecided = undecided or exhausted
        self.stats["support_undecided" if undecided else "support_cut"] += 1
        return OracleAnswer("no_support", undecided=undecided)

    def _entries(self, i: int, loop: list[str]) -> list[int]:
        """rho's product states at position ``i`` of a TS loop from which the automaton accepts the loop."""
        key = tuple(loop)
        if key not in self._accepts:
            self._accepts[key] = accepting_positions(self.prod, loop)
        return self._accepts[key][i]

    def _check_classes(self, classes: dict[tuple[Letter, ...], _Class], period: int) -> tuple[OracleAnswer, bool]:
        """Per class of loop words: the class-level check (cached), then the word product with rho's prefixes.

        Returns the first decoy found (with the run it serves), or "none" (and whether a decoy
        was found that serves no run: then "none" is not a proof), or the limit that stopped it.
        """
        self.stats["classes"] += len(classes)
        undecided = False
        for least, (entries, loops) in classes.items():
            name = f"loop class ({' '.join(_show(x) for x in least) or 'ε'})"
            if not self._class_has_decoy(least, period, name):
                continue  # no decoy reads this loop word at this period, whatever the prefixes
            xp = word_product(decoy_base(self.inst, bool(least)), LoopClassTracker(self.observer, least, entries))
            self._note(xp)
            ans = self._decoy_on(xp, period, name + " from rho's prefixes")
            if ans.outcome == "found":
                assert ans.decoy is not None
                rho = _serving_run(self.prod, loops, ans.decoy)
                if rho is not None:
                    self.stats["support_found"] += 1
                    return OracleAnswer("found", ans.decoy, ans.gamma, rho=rho), False
                # cannot happen if the word product is right; never cut on it as if proven
                self.st.log.append("  sequence oracle: a decoy of the class serves no run of the support (bug?)")
                undecided = True
            elif ans.outcome != "none":
                return ans, undecided
        return OracleAnswer("none"), undecided

    def _counts_refuted(self, base: dict[Letter, int], period: int, top: int) -> int | None:
        """``hi`` if no decoy with a period in ``[period, hi]`` has letter counts per period that are a
        multiple of ``base`` (``hi ≥ period``); None if one has (at ``period``) or it is not known.

        Equal words have proportional counts (rho reads the word's primitive loop ``a`` times per
        period, its decoy ``b`` times), so a refuted interval holds for every rho of those periods
        with counts proportional to ``base``, whatever the order of its letters and its prefix.
        The relaxed decoy model (no ratio) minimises ``P`` over ``[period, top]`` with
        ``letter_count = t·base``: its least period refutes the periods below it; at that
        period the exact clock model decides (at one period: over an interval its clock
        copies grow with ``top``).  Cached per ``base`` (intervals refuted, periods with a decoy).
        """
        key = tuple(sorted((tuple(sorted(o)), c) for o, c in base.items()))
        known = self._counts_seen.setdefault(key, ([], set()))
        for lo, hi in known[0]:
            if lo <= period <= hi:
                self.stats["count_cache_hits"] += 1
                return hi
        if period in known[1]:
            self.stats["count_cache_hits"] += 1
            return None
        t0 = time.perf_counter()
        sub, seen = oracle_state(self.st)
        inst = self.inst

        def proportional(model: Any) -> None:
            keys, var = letter_counts(model, "xi", inst)
            model.count_multiple = pyo.Var(within=pyo.PositiveIntegers, bounds=(1, top))
            model.counts_proportional = pyo.ConstraintList()
            if any(o not in keys for o in base):
                model.counts_proportional.add(model.count_multiple <= 0)  # a letter no decoy loop shows
            for i, o in enumerate(keys):
                model.counts_proportional.add(var[i] == model.count_multiple * base.get(o, 0))

        relaxed, _ = fixed_decoy_model(inst, self.prod, {"xi": self.xi_graph}, self.bounds_kw, None, period, upto=top)
        proportional(relaxed)
        out = solve_by_multiplicity(self.opt, self.solver, relaxed, self.verbose, self._left())
        sub.iterations += 1
        hi: int | None = None
        if out.status == "infeasible":
            hi, how = top, "relaxed model (no ratio): none"
        elif out.status == "optimal" and int(round(pyo.value(relaxed.period))) > period:
            hi, how = int(round(pyo.value(relaxed.period))) - 1, "relaxed model (no ratio): least period above"
        else:
            # at this period only: over [period, top] the clock copies grow with top (measured: 40 s vs < 1 s)
            ans = decoy_exact(inst, self.prod, self.ts_prod, self.xi_graph, self.bounds_kw, None, period, period,
                               self.opt, self.solver, sub, self.verbose, self.t_start, self.time_limit,
                               self.max_iterations, self.decode_budget, extra=proportional)
            how = f"exact model: {ans.outcome}"
            if ans.outcome == "none":
                hi = period
            elif ans.outcome == "found":
                known[1].add(period)
        if hi is not None:
            known[0].append((period, hi))
        shown = ", ".join(f"{_show(o)}×{c}" for o, c in sorted(base.items(), key=lambda kv: sorted(kv[0]))) or "none"
        merge_sub(self.st, sub, seen, t0, f"sequence oracle (letter counts ∝ {shown}, {period} ≤ P ≤ {top}): "
                   + (f"none up to P = {hi}" if hi is not None else "a decoy (or not known)") + f" [{how}]")
        return hi

    def _left(self) -> float | None:
        return None if self.time_limit is None else self.time_limit - (time.perf_counter() - self.t_start)

    def _class_has_decoy(self, least: tuple[Letter, ...], period: int, name: str) -> bool:
        """Is there a decoy of this period whose loop word is in the class (any prefix)?  Cached; a limit
        counts as "maybe" (the exact check with rho's prefixes decides, or reports the limit)."""
        key = (least, period)
        got = self._classes_seen.get(key)
        if got is None:
            xp = word_product(decoy_base(self.inst, bool(least)), FreeTracker(least))
            self._note(xp)
            got = self._decoy_on(xp, period, name + " from any prefix").outcome != "none"
            self._classes_seen[key] = got
        else:
            self.stats["class_cache_hits"] += 1
        return got

    def _decoy_on(self, xp: WordProduct, period: int, what: str) -> OracleAnswer:
        """The set oracle's quick checks and exact clock model, on a word product, at one period."""
        t0 = time.perf_counter()
        sub, known = oracle_state(self.st)
        ans = decoy_at_period(self.inst, xp, self.ts_prod, period, self.opt, self.solver, sub,
                              connectivity=self.bounds_kw["connectivity"], verbose=self.verbose, t_start=self.t_start,
                              time_limit=self.time_limit, max_iterations=self.max_iterations,
                              decode_budget=self.decode_budget)
        merge_sub(self.st, sub, known, t0, f"sequence oracle ({what}, P = {period}, word product "
                   f"{xp.num_states} states): {ans.outcome}")
        return ans


def _primitive_counts(inst: Instance, z: dict[tuple[str, str], int]) -> dict[Letter, int]:
    """Letters one period ``z`` shows, divided by their gcd (a word's loop read once, in counts)."""
    counts: dict[Letter, int] = {}
    for (_, q), c in z.items():
        o = inst.observed(q)
        if o:
            counts[o] = counts.get(o, 0) + c
    d = 0
    for c in counts.values():
        d = math.gcd(d, c)
    return {o: c // d for o, c in counts.items()} if d else counts


def _show(letter: Letter) -> str:
    return "{" + ",".join(sorted(letter)) + "}"


def _serving_run(prod: Product, loops: list[list[str]], decoy: Lasso) -> Lasso | None:
    """The cheapest run on one of ``loops`` (any rotation, any prefix) that shows the decoy's word."""
    word = observed_word(prod.instance, decoy)
    best: tuple[int, Lasso] | None = None
    for loop in loops:
        got = cheapest_prefix_for_word(prod, loop, word)
        if got is not None and (best is None or got[1] < best[0]):
            best = (got[1], got[0])
    return None if best is None else best[1]
