"""``formulation="synthesizer"``: one MILP per level ``λ`` over the station synthesizer (docs/synthesizer_milp.md).

The station engine (:mod:`milp_opacity.engines.stations.solve`) runs as it does by default — reduction, period sets,
cheap plans, the ladder of levels and horizons, the report — but each level is scanned by
:class:`SynthesizerLevels` instead of candidate by candidate: the level's candidate periods
``C(λ) = ⋃_E Rλ(E) ∩ D⁺(E)`` in the window (presolve: the MILP's allowed periods; an empty window needs no
MILP) go into one model of ρ's and ξ's cycles (formulation/synthesizer_model.py), minimising the common
period.  The model encodes single-visit decoys (``k = 1``) exactly; the candidates it cannot decide — a
period below its optimum lying in ``D⁺(E)`` but not in ``D¹(E)`` — are decided by the station oracle, as the
default engine decides them, and counted in ``stats["synthesizer"]["fallback"]``.  A ρ cycle that decodes
to a proper power goes to the exact count of Lemma 3; if it finds no primitive loop, the ``(E, P)`` pair is cut.
"""

from __future__ import annotations

import math
import time
from typing import Any

from milp_opacity.engines.stations.levels import LevelSearch, build_rho, more_beyond
from milp_opacity.engines.stations.milp import cheapest_by_milp
from milp_opacity.engines.stations.run import StationRun
from milp_opacity.errors import PeriodSetTooLarge, UnsupportedError
from milp_opacity.formulation.export import model_size
from milp_opacity.formulation.synthesizer_model import (
    MODEL_NAME,
    Decoded,
    build_level_model,
    cut_pair,
    decode,
    nonzeros,
)
from milp_opacity.formulation.synthesizer_walks import rho_walks, single_visit_graphs, xi_walks
from milp_opacity.reduce.periods import UPSet
from milp_opacity.runs.lasso import Lasso
from milp_opacity.runs.plan import Plan
from milp_opacity.solvers.plan_builder import build_plan, plan_key

MAX_CUTS = 50
"""(E, P) cuts per level window before the rest of the window is left undecided (each cut is one re-solve)."""


class SynthesizerLevels:
    """The level scan of ``formulation="synthesizer"`` (a ``decide`` for
    :func:`~milp_opacity.engines.stations.levels.lexicographic_search`); one instance per solve."""

    def __init__(self, solver: str = "highs", threads: int | None = None, verbose: bool = False,
                 several_gamma: bool = True) -> None:
        self.solver, self.threads, self.verbose = solver, threads, verbose
        self._xi_graphs: dict[int, Any] | None = None
        self._segsets: list[Any] | None = None  # γ-segments per decoy proposition (several-γ cycles)
        self._gaps: tuple[Any, list, list] | None = None  # this window's several-γ walks, bases, segment sets
        self.several_gamma = several_gamma

    def __call__(self, run: StationRun, ls: LevelSearch) -> None:
        st = _stats(run)
        level, inc = ls.level, run.incumbent
        # at the incumbent's own level its period is included: the model re-decides the cheap plans' (J, P)
        cap = inc.period if inc is not None and level.lam == inc.J_rho else math.inf
        hi = int(min(cap, run.horizon))
        lo = ls.next_p
        window = UPSet.empty()
        for s in ls.sets.values():
            window = window | s
        window = window.restrict(lo, hi) if hi >= lo else UPSet.empty()
        entry: dict[str, Any] = {"lambda": level.lam, "window": [lo, hi], "candidate_periods": 0,
                                 "incumbent": None if inc is None else [inc.J_rho, inc.period]}
        st["levels"].append(entry)
        plan = None
        if window:
            periods = window.elements(lo, hi)
            entry["candidate_periods"] = len(periods)
            best, open_at = self._solve_window(run, ls, periods, entry)
            if open_at is not None:  # the model could not decide from this period on
                ls.first_open = open_at if ls.first_open is None else min(ls.first_open, open_at)
            below = best[0] if best is not None else open_at
            plan = self._fallback(run, ls, periods, below, entry) if below != periods[0] else None
            if plan is None and best is not None:
                plan = best
        if run.stopped is not None:
            level.upto = max(level.upto, lo - 1) if ls.first_open is None else ls.first_open - 1
            return
        if plan is not None:
            p, pl, e = plan
            self._accept(run, ls, p, pl, e)
            return
        finished = hi == cap or not more_beyond(ls.sets, hi)
        reached = math.inf if finished else hi
        level.upto = reached if ls.first_open is None else ls.first_open - 1
        ls.next_p = hi + 1
        ls.done = finished

    # ---------------------------------------------------------------- the model
    def _solve_window(self, run: StationRun, ls: LevelSearch, periods: list[int],
                      entry: dict[str, Any]) -> tuple[tuple[int, Plan, int] | None, int | None]:
        """The level's MILP over ``periods``: (least period, its plan, E) or None; and the first undecided period."""
        from milp_opacity.solvers.backends import make_solver, run_solver

        rl, sg = ls.loops, ls.loops.segs.sg
        self._gaps = None
        # the allowed periods are the window's candidates C(λ); not narrowed to ⋃_E Rλ(E) ∩ D¹(E), which would
        # be exact too but leave the model only the witness to build (the sets would have refuted for it)
        allowed = periods
        tb = time.perf_counter()
        rho = rho_walks(rl, allowed[-1], UPSet.finite(allowed))
        xi = xi_walks(self._graphs(run, ls), run.oracle.decoys.prefixes, allowed[-1])
        if not rho.choices:
            entry["model"] = "not built: no rho cycle can close"
            return None, None
        gam = [{s for s in range(len(sg.stations)) if g in sg.label(s)} for g in run.oracle.decoys.decoys]
        self._gaps = self._gap_class(ls, allowed[-1], entry)
        if not xi.choices and self._gaps is None:
            entry["model"] = "not built: no one-π decoy cycle can close"
            return None, None
        model, lmap = build_level_model(rho, xi, allowed, len(run.oracle.names), set(ls.loops.segs.pi), gam,
                                        list(run.oracle.decoys.decoys), self._gaps)
        if lmap.gaps is None:
            self._gaps = None
        build = time.perf_counter() - tb
        size = model_size(model) | {"nonzeros": nonzeros(model)} | lmap.stats
        entry.update(model=MODEL_NAME, size=size, build_time=round(build, 4), solves=0, cuts=0, solve_time=0.0)
        st = _stats(run)
        st["build_time"] += build
        opt = make_solver(self.solver, time_limit=run.left(), mip_gap=0.0, threads=self.threads or 1,
                          verbose=self.verbose)  # one thread unless asked, as the station MILP
        for _ in range(MAX_CUTS + 1):
            if run.out_of_time():
                return None, periods[0]
            ts = time.perf_counter()
            out = run_solver(opt, self.solver, model, verbose=self.verbose, time_limit=run.left())
            dt = time.perf_counter() - ts
            entry["solves"] += 1
            entry["solve_time"] = round(entry["solve_time"] + dt, 4)
            st["milp_time"] += dt
            st["solves"] += 1
            if out.status == "infeasible":
                entry["outcome"] = "infeasible: no rho with a one-π decoy in the window"
                return None, None
            if out.status != "optimal":
                entry["outcome"] = f"not solved ({out.status})"
                run.undecided.append(f"synthesizer MILP λ={ls.level.lam} stopped ({out.status})")
                return None, periods[0]
            sol = decode(model, lmap)
            got = self._plan(run, ls, sol)
            if isinstance(got, Plan):
                entry["outcome"] = f"optimal P = {sol.period}"
                if run.write_model:  # the model that decided the level: its optimum is the answer's period
                    _write_decision(model, run, ls.level.lam, sol)
                return (sol.period, got, sol.shown), None
            cut_pair(model, lmap, sol.shown, sol.period)
            entry["cuts"] += 1
            if got == "undecided":
                entry["outcome"] = f"rho at P = {sol.period} undecided"
                return None, sol.period
        entry["outcome"] = f"stopped after {MAX_CUTS} cuts"
        return None, periods[0]

    def _gap_class(self, ls: LevelSearch, hi: int, entry: dict[str, Any]) -> tuple[Any, list, list] | None:
        """The several-γ cycles of this window (None: switched off, none closes, or too many terms)."""
        from milp_opacity.formulation.synthesizer_gaps import MAX_GAP_TERMS, GammaSegments, gap_terms, gap_walks

        if not self.several_gamma:
            return None
        segs = ls.loops.segs
        try:
            if self._segsets is None:
                decoys = ls.loops.prefixes.graph.instance.decoys
                self._segsets = [GammaSegments(segs.sg, segs.obs_bits, set(segs.pi), g) for g in decoys]
            walks, bases = gap_walks(self._segsets, ls.loops.prefixes, hi)
        except (UnsupportedError, PeriodSetTooLarge) as exc:  # too large to compress: the oracle decides them
            self.several_gamma = False
            entry["several_gamma"] = f"left out: {exc}"
            return None
        terms = gap_terms(walks)
        if terms > MAX_GAP_TERMS:
            entry["several_gamma"] = f"left out: {terms} (segment arc, weight) terms > {MAX_GAP_TERMS}"
            return None
        return (walks, bases, self._segsets) if walks.choices else None

    def _graphs(self, run: StationRun, ls: LevelSearch) -> dict[int, Any]:
        if self._xi_graphs is None:
            segs = ls.loops.segs
            self._xi_graphs = single_visit_graphs(segs.sg, segs.obs_bits, segs.pi)
        return self._xi_graphs

    def _plan(self, run: StationRun, ls: LevelSearch, sol: Decoded) -> Plan | str | None:
        """The decoded plan; a ρ that is a proper power goes to the exact count (None: no primitive ρ there)."""
        rl, sg = ls.loops, ls.loops.segs.sg
        rho: Lasso | str | None = rl.lasso_of(sol.rho_choice.end, sol.rho_choice.row, sol.rho_steps)  # type: ignore[arg-type]
        if rho is None:
            _stats(run)["rho_power_decodes"] += 1
            rho = build_rho(run, rl, sol.shown, sol.period)
            if not isinstance(rho, Lasso):
                return rho
        if sol.several:  # entered at a γ-station, walked by γ-segments
            assert self._gaps is not None
            x = self._gaps[0].labels[sol.xi_choice.part][1]
            loop = [sg.stations[x]]
            for base, w in sol.xi_steps:
                gi, seg = self._gaps[1][base]
                loop += self._gaps[2][gi].realize(seg, w)
            _stats(run)["several_gamma_decodes"] = _stats(run).get("several_gamma_decodes", 0) + 1
        else:
            x = sol.xi_choice.part
            loop = [sg.stations[x]]
            for arc, w in sol.xi_steps:
                loop += sg.realize(arc, w)
        xi = Lasso(run.oracle.decoys.prefixes.states((x, sol.xi_choice.row[0], sol.xi_choice.row[1])), loop[:-1])
        return build_plan(run.instance, rho, xi, sol.gamma)

    # ---------------------------------------------------------------- what the model cannot decide
    def _fallback(self, run: StationRun, ls: LevelSearch, periods: list[int], below: int | None,
                  entry: dict[str, Any]) -> tuple[int, Plan, int] | None:
        """Candidates ``(E, P)`` with ``P`` below the model's optimum in ``D⁺(E)`` but not ``D¹(E)`` (a decoy
        with ``k ≥ 2`` or several visits, which the model does not encode): the station oracle decides them."""
        st = _stats(run)["fallback"]
        n = 0
        for p in periods:
            if below is not None and p >= below:
                break
            for e, s in ls.sets.items():
                if p not in s or p in run.oracle.single_set(e):
                    continue
                if self._gaps is not None and p not in self._several_pi(run, e):
                    continue  # every decoy at (E, p) has one π-position: the model decided it
                if run.out_of_time():
                    ls.first_open = p if ls.first_open is None else ls.first_open
                    return None
                n += 1
                st["candidates"] += 1
                rho = build_rho(run, ls.loops, e, p)
                if not isinstance(rho, Lasso):
                    if rho == "undecided" and ls.first_open is None:
                        ls.first_open = p
                    continue
                ans = run.oracle.ask(e, p, run.horizon)
                st[ans.how] = st.get(ans.how, 0) + 1
                if ans.outcome == "undecided":
                    run.undecided.append(f"decoy E={sorted(run.oracle.names_of(e))} P={p}: {ans.how}")
                    ls.first_open = p if ls.first_open is None else ls.first_open
                elif ans.outcome == "found":
                    assert ans.decoy is not None and ans.gamma is not None
                    st["plans"] += 1
                    entry["fallback_candidates"] = n
                    return p, build_plan(run.instance, rho, ans.decoy, ans.gamma), e
        entry["fallback_candidates"] = n
        return None

    def _several_pi(self, run: StationRun, e: int) -> UPSet:
        cache = self.__dict__.setdefault("_several_cache", {})
        if e not in cache:
            cache[e] = run.oracle.decoys.several_pi(e)
        return cache[e]

    def _accept(self, run: StationRun, ls: LevelSearch, p: int, plan: Plan, e: int) -> None:
        """The level's plan at its least period, then the prefix tie-break as the default engine does it."""
        from milp_opacity.certify.checker import certify

        level = ls.level
        level.checked += 1
        cert = certify(run.instance, plan)  # every model plan, kept or not (offer certifies only improvements)
        st = _stats(run)
        st["plans_certified" if cert.ok else "plans_failed"] = st.get("plans_certified" if cert.ok else
                                                                      "plans_failed", 0) + 1
        if not cert.ok:
            run.cert_failed = True
            run.log.append("synthesizer MILP plan failed its certificate: " + "; ".join(
                f.message for f in cert.failures))
            return
        plans = [plan]
        run.offer(plan, f"λ = {level.lam}, P = {p} (synthesizer MILP)")
        best_loop = cheapest_by_milp(run, ls.loops, e, p) if run.prefix_milp else None
        if best_loop is not None:
            plans.append(build_plan(run.instance, best_loop, plan.xi, plan.gamma))
        run.offer(min(plans, key=lambda pl: plan_key(run.instance, pl)), f"λ = {level.lam}, P = {p}")
        level.plan_period = p
        level.upto = p - 1 if ls.first_open is None else ls.first_open - 1
        ls.done = True


def _write_decision(model: Any, run: StationRun, lam: int, sol: Decoded) -> None:
    """Export the level model that decided ``(J, P)`` (``write_model``); the station prefix model is then not
    written over it (``run.milp["decision_model"]``)."""
    import pyomo.environ as pyo

    from milp_opacity.formulation.export import write_model_file

    write_model_file(model, str(run.write_model), header=(
        f"milp_opacity synthesizer decision model of {run.instance.name} at the level J_rho <= {lam}: rho's and "
        "the decoy's suffix cycles over the station synthesizer (flow_*, connected_*, *_accepting_end), the "
        "observation coupling with E free (observation_coupling), the equal period with P free (equal_period, "
        "period_domain), the visits of pi and gamma (visit_pi, visit_gamma; several_gamma: P = k * mu with k "
        f"integer); objective = P, whose optimum {sol.period} is the least period at this level (J_rho = {lam} "
        "when every lower level is refuted, as the result's status says); E = {sorted(run.oracle.names_of(sol.shown))} at the "
        f"optimum. (E, P) cuts: pairs whose rho the certificate or the word check refused. The prefix cost is "
        "not in this model (the station prefix model breaks that tie, docs/stations.md)"))
    run.milp.update(written=str(run.write_model), decision_model=[lam, sol.period],
                    exported_objective=pyo.value(model.objective))


def _stats(run: StationRun) -> dict[str, Any]:
    st = run.synthesizer
    if not st:
        st.update(model=MODEL_NAME, ratio="encoded exactly for decoys with one π-position: k = 1 (one γ-position, D1) "
                  "and k >= 2 (several, P = k·μ); candidates below the model's optimum whose decoys need two or more "
                  "π-positions are decided by the station oracle (fallback)", levels=[], solves=0,
                  milp_time=0.0, build_time=0.0, rho_power_decodes=0, fallback={"candidates": 0, "plans": 0})
    return st
