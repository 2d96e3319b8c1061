"""The Pyomo model of the opaque-planning MILP (set observation model).

Two runs share the model: ``rho`` (the plan) and ``xi`` (the decoy).  Each has
a *loop* (an integer circulation on a :class:`LoopGraph`, kept one closed walk
by a connectivity flow or lazy subtour cuts) and a *prefix*, one row of the
cheapest-prefix table (:mod:`milp_opacity.formulation.prefix_table`: entry state
on the loop, observable propositions shown, cost).
They are coupled by the observed set ``E`` (one binary per observable
proposition) and the period ``P``: loop weight ``= m · P`` with the product
multiplicity ``m`` chosen by binaries (a product loop may go round the TS loop
``m`` times).  ``rho`` lives on the clock-lifted product, so its surveillance
cost ``J_rho`` is linear; ``xi``'s ratio condition and both runs' primitivity
are order-dependent and are checked on the decoded circuits (docs/formulation.md).

Every variable and constraint family has a name that reads like the
formulation; ``ModelMap`` is what turns a solution back into runs.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import pyomo.environ as pyo

from milp_opacity import limits
from milp_opacity.formulation import build_budget
from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.prefix_table import PrefixTable, prefix_table
from milp_opacity.formulation.run_block import RunContext, add_run
from milp_opacity.product.product import Product
from milp_opacity.ts.instance import Instance

log = logging.getLogger("milp_opacity.formulation")


@dataclass
class ModelBounds:
    """Bounds the model is exact within (all reported in the result)."""

    max_period: int  # P ≤ max_period
    max_gap: int  # J_rho ≤ max_gap (the clock bound of rho's lifted graph)
    max_multiplicity: int  # product loop = TS loop repeated m ≤ this many times (|B| makes it exact)
    # how each loop is kept one closed walk: "cuts" (lazy subtour cuts added after a solve, see
    # add_connectivity_cuts) or "flow" (a single-commodity flow in the model); "mixed": flow for rho
    connectivity: str = "cuts"


@dataclass
class ModelMap:
    """What is needed to map a solution back to TS runs and to add cuts."""

    instance: Instance
    product: Product
    graphs: dict[str, LoopGraph]
    bounds: ModelBounds
    weights: tuple[int, int]  # (K_J, K_P): objective = K_J*J_rho + K_P*P + prefix_cost_rho
    prefixes: PrefixTable | None = None  # the rows prefix_choice picks from (their walks decode the prefix)
    cuts: int = 0
    stats: dict[str, Any] = field(default_factory=dict)


RUNS = ("rho", "xi")


def build_model(inst: Instance, prod: Product, graphs: dict[str, LoopGraph], bounds: ModelBounds,
                prefixes: PrefixTable | None = None) -> tuple[pyo.ConcreteModel, ModelMap]:
    """The model over ``graphs`` (keys ``rho``/``xi`` and the decoy's clock copies); ``prefixes``
    defaults to :func:`prefix_table` of ``prod`` (cached on the product)."""
    edges = sum(g.num_edges for g in graphs.values())
    kind = build_budget.model_kind(graphs)
    build_budget.check_affordable(edges, f"model build ({', '.join(graphs)}, max_period={bounds.max_period})", kind)
    t_build = time.perf_counter()
    m = pyo.ConcreteModel(name=f"opacity_{inst.name}")
    pmax, mult = bounds.max_period, bounds.max_multiplicity
    obs_aps = sorted(inst.observable)  # type: ignore[arg-type]
    table = prefixes if prefixes is not None else prefix_table(prod)
    k_p = table.max_cost + 1  # the prefix cost is a table entry, so it never exceeds the largest one
    k_j = (pmax + 1) * k_p

    m.period = pyo.Var(within=pyo.PositiveIntegers, bounds=(1, pmax), doc="P: the common minimal period")
    m.observed = pyo.Var(obs_aps, within=pyo.Binary, doc="E: observable propositions seen by the intruder")
    m.decoy_choice = pyo.Var(list(inst.decoys), within=pyo.Binary, doc="the decoy proposition gamma")  # type: ignore[arg-type]
    m.one_decoy = pyo.Constraint(expr=sum(m.decoy_choice[g] for g in inst.decoys) == 1)  # type: ignore[union-attr]

    deadline = limits.current()  # checked between families: a build that outlasts its projection stops there

    ctx = RunContext(inst, prod, pmax, mult, bounds.connectivity, table, obs_aps)
    for run in (r for r in RUNS if r in graphs):
        add_run(m, run, graphs[run], ctx, deadline)

    deadline.check("model build")
    # --- rho: surveillance cost on the lifted graph -------------------------
    if "rho" in graphs:
        g = graphs["rho"]
        gap_edges = [e for e in range(g.num_edges) if g.edge_gap[e] is not None]
        m.J_rho = pyo.Var(within=pyo.NonNegativeReals, bounds=(0, bounds.max_gap), doc="J_rho(pi): max gap of rho")
        m.J_rho_covers_gaps = pyo.Constraint(gap_edges, rule=lambda m, e: m.J_rho >= g.edge_gap[e] * m.rho.loop_used[e])
    # --- xi: visits the chosen decoy ----------------------------------------
    if "xi" in graphs:
        gx = graphs["xi"]
        m.xi_visits_decoy = pyo.Constraint(list(inst.decoys), rule=lambda m, gam: sum(  # type: ignore[arg-type]
            m.xi.on_loop[i] for i in range(gx.num_nodes) if gam in prod.label(gx.node_product(i))) >= m.decoy_choice[gam])
    if "xi_pi" in graphs:
        _add_ratio(m, inst, prod, graphs, pmax, mult)
    # --- objective: J_rho, then P, then the prefix cost (exact integer weights) --
    if "rho" in graphs:
        m.objective = pyo.Objective(expr=k_j * m.J_rho + k_p * m.period + m.rho.prefix_cost, sense=pyo.minimize)
    else:  # decoy-only model: the best decoy is itself an opaque plan (rho = xi), an upper bound
        jx = m.xi_pi_clock.max_gap if "xi_pi" in graphs else 0
        m.objective = pyo.Objective(expr=k_j * jx + k_p * m.period + m.xi.prefix_cost, sense=pyo.minimize)
    m.cuts = pyo.ConstraintList(doc="safe no-good cuts on loop supports no circuit can realise")
    m.cut_vars = pyo.VarList(within=pyo.Binary)
    mm = ModelMap(inst, prod, graphs, bounds, (k_j, k_p), table)
    secs = time.perf_counter() - t_build
    build_budget.record(kind, edges, secs)
    m.build_seconds = secs  # the backend checks its transfer against the time left (build_budget.transfer_fits)
    log.debug("built a %s model: %d graph edges in %.2f s", kind, edges, secs)
    return m, mm


def _add_clock_copy(m: pyo.ConcreteModel, name: str, g: LoopGraph, pmax: int, active: Any) -> pyo.Block:
    """A copy of one period ``z`` of xi's TS loop on the TS lifted by a clock (when ``active``).

    Its counts project exactly onto ``xi.period_count`` (one period, so the product
    multiplicity cannot blur the gaps); the lifted counts carry exact gaps.  The
    relaxation: the π- and γ-copies may come from different orderings of ``z`` —
    the decoder checks one real ordering.
    """
    b = pyo.Block()
    setattr(m, name, b)
    E = range(g.num_edges)
    ucap = [max(1, pmax // w) for w in g.edge_weight]
    ts_edges = set(m.xi.period_count.index_set())
    over: dict[tuple[str, str], list[int]] = {te: [] for te in ts_edges}
    stray = []
    for e, (a, c) in enumerate(g.edges):
        te = (g.product.ts_state(g.node_product(a)), g.product.ts_state(g.node_product(c)))
        (over[te] if te in over else stray).append(e)
    b.count = pyo.Var(E, within=pyo.NonNegativeIntegers, bounds=lambda _, e: (0, ucap[e]))
    b.used = pyo.Var(E, within=pyo.Binary)
    b.count_needs_used = pyo.Constraint(E, rule=lambda b, e: b.count[e] <= ucap[e] * b.used[e])
    b.used_needs_count = pyo.Constraint(E, rule=lambda b, e: b.used[e] <= b.count[e])
    b.flow_conservation = pyo.Constraint(range(g.num_nodes), rule=lambda b, i: sum(
        b.count[e] for e in g.in_edges[i]) == sum(b.count[e] for e in g.out_edges[i]))
    for e in stray:
        b.count[e].fix(0)
    tes = sorted(ts_edges)
    big = {te: max(1, pmax // g.product.instance.weight(*te)) for te in tes}
    b.projects_on_period_le = pyo.Constraint(tes, rule=lambda b, *te: sum(
        b.count[j] for j in over[te]) - m.xi.period_count[te] <= big[te] * (1 - active))
    b.projects_on_period_ge = pyo.Constraint(tes, rule=lambda b, *te: sum(
        b.count[j] for j in over[te]) - m.xi.period_count[te] >= -big[te] * (1 - active))
    if not isinstance(active, int):
        b.off_when_inactive = pyo.Constraint(E, rule=lambda b, e: b.count[e] <= ucap[e] * active)
    gaps = [e for e in E if g.edge_gap[e] is not None]
    b.max_gap = pyo.Var(within=pyo.NonNegativeReals, bounds=(0, pmax), doc="the loop's max gap of this clock")
    b.max_gap_covers = pyo.Constraint(gaps, rule=lambda b, e: b.max_gap >= g.edge_gap[e] * b.used[e])
    b.attains = pyo.Var(gaps, within=pyo.Binary, doc="the gap-closing edge that attains the max gap")
    if gaps:
        b.one_attains = pyo.Constraint(expr=sum(b.attains[e] for e in gaps) == active)
    elif isinstance(active, int):
        b.one_attains = pyo.Constraint(rule=lambda b: pyo.Constraint.Infeasible)  # no loop fits the clock bound
    else:
        b.one_attains = pyo.Constraint(expr=active == 0)
    b.attains_used = pyo.Constraint(gaps, rule=lambda b, e: b.attains[e] <= b.used[e])
    b.max_gap_attained = pyo.Constraint(gaps, rule=lambda b, e: b.max_gap <= g.edge_gap[e] + pmax * (1 - b.attains[e]))
    if not isinstance(active, int):
        b.max_gap_off = pyo.Constraint(expr=b.max_gap <= pmax * active)
    return b


def _add_ratio(m: pyo.ConcreteModel, inst: Instance, prod: Product, graphs: dict[str, LoopGraph], pmax: int,
               mult: int) -> None:
    """Condition (5), J_xi(pi) = k * J_xi(gamma), on exact clock copies of xi's loop."""
    bp = _add_clock_copy(m, "xi_pi_clock", graphs["xi_pi"], pmax, 1)
    gam_blocks = []
    for gi, gam in enumerate(inst.decoys):  # type: ignore[union-attr]
        gg = graphs.get(f"xi_gamma:{gam}")
        if gg is None or gg.num_edges == 0:
            m.decoy_choice[gam].fix(0)
            continue
        gam_blocks.append(_add_clock_copy(m, f"xi_gamma_clock_{gi}", gg, pmax, m.decoy_choice[gam]))
    G = range(1, pmax + 1)
    m.xi_gamma_gap_is = pyo.Var(G, within=pyo.Binary, doc="J_xi(gamma) = g")
    m.xi_gamma_gap_one = pyo.Constraint(expr=sum(m.xi_gamma_gap_is[g] for g in G) == 1)
    m.xi_gamma_gap_value = pyo.Constraint(expr=sum(g * m.xi_gamma_gap_is[g] for g in G) == sum(b.max_gap for b in gam_blocks))
    m.ratio_k = pyo.Var(G, within=pyo.NonNegativeIntegers, bounds=lambda _, g: (0, pmax // g), doc="k where J_xi(gamma) = g")
    m.ratio_k_on = pyo.Constraint(G, rule=lambda m, g: m.ratio_k[g] >= m.xi_gamma_gap_is[g])
    m.ratio_k_off = pyo.Constraint(G, rule=lambda m, g: m.ratio_k[g] <= (pmax // g) * m.xi_gamma_gap_is[g])
    m.harmonic_decoy = pyo.Constraint(expr=bp.max_gap == sum(g * m.ratio_k[g] for g in G))


def loop_solution(m: pyo.ConcreteModel, run: str, g: LoopGraph) -> tuple[dict[int, int], int]:
    """(edge -> count, multiplicity m) of a run's loop in the incumbent."""
    b = getattr(m, run)
    counts = {e: int(round(pyo.value(b.loop_count[e]))) for e in range(g.num_edges)}
    counts = {e: c for e, c in counts.items() if c > 0}
    mult = next(k for k in b.multiplicity if pyo.value(b.multiplicity[k]) > 0.5)
    return counts, mult


def prefix_solution(m: pyo.ConcreteModel, run: str) -> tuple[int, frozenset[str]]:
    """(entry product state, shown set) of the prefix row a run's solution picked."""
    b = getattr(m, run)
    return b.prefix_rows[next(r for r in b.prefix_choice if pyo.value(b.prefix_choice[r]) > 0.5)]


def nogood_terms(m: pyo.ConcreteModel, run: str, g: LoopGraph, counts: dict[int, int], mult: int) -> list[Any]:
    """Terms whose sum is ≥ 1 exactly when the run's loop differs from (counts, mult).

    ``Σ_{e∉supp} used_e + Σ_{e∈supp} (up_e + down_e) + (1 - multiplicity_m)`` with
    ``up_e ⇒ count_e ≥ x*_e+1`` and ``down_e ⇒ count_e ≤ x*_e-1``: nothing but that one
    vector is excluded, so a cut never removes another support or multiplicity.
    """
    b = getattr(m, run)
    terms: list[Any] = [1 - b.multiplicity[mult]]
    for e in range(g.num_edges):
        x = counts.get(e, 0)
        if x == 0:
            terms.append(b.loop_used[e])
            continue
        terms.extend(_count_differs(m, b.loop_count[e], x))
    return terms


def _count_differs(m: pyo.ConcreteModel, var: Any, x: int) -> list[Any]:
    """``[up, down]`` with ``up ⇒ var ≥ x+1`` and ``down ⇒ var ≤ x-1`` (``x ≥ 1``, ``var`` a bounded integer)."""
    ub = var.ub
    up, down = m.cut_vars.add(), m.cut_vars.add()
    if x + 1 <= ub:
        m.cuts.add(var >= (x + 1) * up)
    else:
        up.fix(0)
    m.cuts.add(var <= x - 1 + (ub - x + 1) * (1 - down))
    return [up, down]


def observation_period_terms(m: pyo.ConcreteModel, observed: frozenset[str] | None, period: int,
                             upto: int | None = None) -> list[Any]:
    """Terms whose sum is ≥ 1 exactly when ``E ≠ observed`` or ``P ∉ [period, upto]``
    (``observed=None``: when ``P ∉ [period, upto]``, whatever ``E``).

    ``P ∉ [period, upto]`` is ``below + above`` with ``below ⇒ P ≤ period-1`` and
    ``above ⇒ P ≥ upto+1`` (``upto`` defaults to ``period``: one pair).
    """
    pmax = int(m.period.ub)
    upto = period if upto is None else upto
    below, above = m.cut_vars.add(), m.cut_vars.add()
    if period > 1:
        m.cuts.add(m.period <= period - 1 + (pmax - period + 1) * (1 - below))
    else:
        below.fix(0)
    if upto < pmax:
        m.cuts.add(m.period >= (upto + 1) * above)
    else:
        above.fix(0)
    terms: list[Any] = [below, above]
    for a in m.observed if observed is not None else ():
        terms.append(1 - m.observed[a] if a in observed else m.observed[a])
    return terms


def add_nogood(m: pyo.ConcreteModel, parts: list[tuple[str, LoopGraph, dict[int, int], int]],
               extra: list[Any] | None = None) -> None:
    """Cut off one combination of loops (one part: that loop alone; several: that joint choice).

    ``extra`` terms (e.g. :func:`observation_period_terms`) narrow the cut to that case too.
    """
    terms: list[Any] = list(extra or [])
    for run, g, counts, mult in parts:
        terms += nogood_terms(m, run, g, counts, mult)
    m.cuts.add(sum(terms) >= 1)


def add_observation_period_nogood(m: pyo.ConcreteModel, observed: frozenset[str] | None, period: int,
                                  upto: int | None = None) -> None:
    """Cut off every solution with ``E = observed`` (any ``E`` if None) and ``period ≤ P ≤ upto`` (no decoy has them)."""
    m.cuts.add(sum(observation_period_terms(m, observed, period, upto)) >= 1)


def add_connectivity_cuts(m: pyo.ConcreteModel, run: str, g: LoopGraph) -> int:
    """Lazy loop connectivity: cut the incumbent's split loop support; return how many cuts.

    For a piece ``S`` of the support and nodes ``i ∈ S``, ``j`` in another piece,
    ``Σ_{e leaving S} loop_used[e] ≥ on_loop[i] + on_loop[j] − 1``: every connected closed walk
    through ``i`` and ``j`` leaves ``S``, so the cut is exact (it removes only split supports).
    """
    b = getattr(m, run)
    added = 0
    und = nx.Graph()
    for e in range(g.num_edges):
        if pyo.value(b.loop_count[e]) > 0.5:
            und.add_edge(*g.edges[e])
    pieces = [set(c) for c in nx.connected_components(und)]
    if len(pieces) > 1:
        for k, piece in enumerate(pieces):
            i = min(piece)
            j = min(pieces[(k + 1) % len(pieces)])
            leaving = [e for x in piece for e in g.out_edges[x] if g.edges[e][1] not in piece]
            b.loop_subtour_cuts.add(sum(b.loop_used[e] for e in leaving) >= b.on_loop[i] + b.on_loop[j] - 1)
            added += 1
    return added


def add_multiplicity_layers(m: pyo.ConcreteModel, run: str, prod: Product) -> None:
    """Symmetry breaking for decoy-existence models: an m-fold loop meets every TS state in ≥ m automaton states.

    If a product loop ``L`` going ``m`` times round ``z`` met some TS position of ``z`` twice
    in the same product state, it would split there into two closed walks over powers of
    ``z`` with fewer rounds, one of them accepting: the same TS loop ``z``, hence the same
    ``E``, period and gaps, with a prefix extended along the other piece (its labels are
    ``z``'s).  So whenever some decoy exists, one exists whose loop meets each TS state
    on ``z`` in at least ``m`` product states; the constraint keeps those and drops, for
    instance, an ``m = 1`` loop counted twice.  Only for models where the run's prefix
    cost does not matter (the decoy oracle's): the extended prefix may cost more.
    """
    b = getattr(m, run)
    by_ts: dict[str, list[Any]] = {}
    for v in b.product_on_loop:
        by_ts.setdefault(prod.ts_state(v), []).append(v)
    kmax = max(b.multiplicity)
    if kmax == 1:
        return
    rounds = sum(k * b.multiplicity[k] for k in b.multiplicity)
    pairs = [(q, v) for q, vs in by_ts.items() for v in vs]
    b.multiplicity_layers = pyo.Constraint(pairs, rule=lambda b, q, v: sum(
        b.product_on_loop[u] for u in by_ts[q]) >= rounds - kmax * (1 - b.product_on_loop[v]))


def add_period_nogood(m: pyo.ConcreteModel, run: str, z: dict[tuple[str, str], int],
                      extra: list[Any] | None = None) -> None:
    """Cut off one TS period vector: ``period_count ≠ z`` (every product lift of it at once).

    ``Σ_{t ∉ supp z} period_count[t] + Σ_{t ∈ supp z} (up_t + down_t) ≥ 1`` with
    ``up_t ⇒ period_count[t] ≥ z_t + 1`` and ``down_t ⇒ period_count[t] ≤ z_t − 1``
    (off the support the integer count itself is the indicator).  Safe exactly when no
    ordering of ``z`` is a valid period: the caller checks that on the TS.  ``extra`` terms
    (e.g. :func:`gap_above_terms`) narrow the cut to that case too.
    """
    b = getattr(m, run)
    terms: list[Any] = list(extra or [])
    for te in b.period_count:
        x = z.get(te, 0)
        terms.extend([b.period_count[te]] if x == 0 else _count_differs(m, b.period_count[te], x))
    m.cuts.add(sum(terms) >= 1)


def add_key_floor(m: pyo.ConcreteModel, j: int, p: int) -> None:
    """``(J_rho, P) ≥ (j, p)`` lexicographically: ``J_rho ≥ j``, and ``P ≥ p`` unless ``J_rho ≥ j + 1``.

    A global lower bound on the key of every opaque plan (the sequence model's relaxations:
    docs/formulation.md step 0 (f)); it removes no opaque plan, only proposals below it."""
    m.key_floor_above = pyo.Var(within=pyo.Binary, doc="J_rho lies above the key floor's J")
    jmax = m.J_rho.ub
    m.key_floor_J = pyo.Constraint(expr=m.J_rho >= j, doc="key floor: J_rho ≥ the relaxations' optimum J")
    if jmax is None or j + 1 <= jmax:
        m.key_floor_above_J = pyo.Constraint(expr=m.J_rho >= (j + 1) * m.key_floor_above,
                                             doc="key floor: 'above' means J_rho ≥ J + 1")
    else:
        m.key_floor_above.fix(0)
    m.key_floor_P = pyo.Constraint(expr=m.period >= p * (1 - m.key_floor_above),
                                   doc="key floor: at the relaxations' J, P ≥ their optimum P")


def gap_above_terms(m: pyo.ConcreteModel, j: int) -> list[Any]:
    """``[above]`` with ``above ⇒ J_rho ≥ j + 1``: a cut with this term only binds plans with ``J_rho ≤ j``."""
    above = m.cut_vars.add()
    if j + 1 <= m.J_rho.ub:
        m.cuts.add(m.J_rho >= (j + 1) * above)
    else:
        above.fix(0)
    return [above]



def letter_counts(m: pyo.ConcreteModel, run: str, inst: Instance) -> tuple[list[frozenset[str]], Any]:
    """(letters, ``<run>.letter_count``): how often one period of the run's loop shows each letter.

    A letter is an observation ``L(q) ∩ Π_o ≠ ∅`` of a TS state; one period ``z`` shows it
    ``Σ_{t = (q, q'): o(q') = letter} z_t`` times (integer variables, built once per block).
    Used by the ``sequence`` model: equal words have proportional letter counts.
    """
    b = getattr(m, run)
    if not hasattr(b, "letter_count"):
        into: dict[frozenset[str], list[Any]] = {}
        for te in b.period_count:
            o = inst.observed(te[1])
            if o:
                into.setdefault(o, []).append(te)
        keys = sorted(into, key=sorted)
        b.letter_keys = keys
        b.letter_count = pyo.Var(range(len(keys)), within=pyo.NonNegativeIntegers, bounds=(0, int(m.period.ub)),
                                 doc="times one period shows each observable letter")
        b.letter_count_is = pyo.Constraint(range(len(keys)), rule=lambda b, i: b.letter_count[i] == sum(
            b.period_count[te] for te in into[keys[i]]))
    return b.letter_keys, b.letter_count


def add_proportional_counts_nogood(m: pyo.ConcreteModel, run: str, inst: Instance, base: dict[frozenset[str], int],
                                   lo: int, hi: int) -> None:
    """Cut off every point with ``lo ≤ P ≤ hi`` whose letter counts per period are ``t·base`` for an integer
    ``t ≥ 1`` (all zero when ``base`` is empty: a silent loop).

    With ``i₀`` a letter of ``base``: the counts are such a multiple iff letters outside ``base`` are
    absent, ``base[i₀]·count_i = base_i·count_{i₀}`` for every ``i`` and ``count_{i₀} ≥ 1`` (``base``
    has gcd 1, so the multiplier is an integer).  Each of those is a term of the no-good (a
    differing pair by an up/down indicator on the integer difference).  Nothing is added when the
    model cannot show a letter of ``base`` at all (no such point).
    """
    keys, var = letter_counts(m, run, inst)
    if any(o not in keys for o in base):
        return
    terms = observation_period_terms(m, None, lo, hi)
    inside = [i for i, o in enumerate(keys) if o in base]
    terms.extend(var[i] for i, o in enumerate(keys) if o not in base)
    if inside:
        i0 = inside[0]
        n0 = base[keys[i0]]
        big = max(base.values()) * int(m.period.ub) + 1
        for i in inside[1:]:
            diff = n0 * var[i] - base[keys[i]] * var[i0]
            up, down = m.cut_vars.add(), m.cut_vars.add()
            m.cuts.add(diff >= 1 - big * (1 - up))
            m.cuts.add(diff <= -1 + big * (1 - down))
            terms.extend([up, down])
        zero = m.cut_vars.add()
        m.cuts.add(var[i0] <= int(m.period.ub) * (1 - zero))
        terms.append(zero)
    m.cuts.add(sum(terms) >= 1)
