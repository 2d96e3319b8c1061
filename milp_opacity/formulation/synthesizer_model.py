"""The synthesizer MILP of one level ``λ``: ρ's and a decoy ξ's suffix cycles over the station synthesizer.

``formulation="synthesizer"`` (docs/synthesizer_milp.md).  Both cycles are closed walks of graphs built on the
station graph (:mod:`milp_opacity.reduce.stations`), whose states carry the summary the rest of the problem
reads — the observable bits shown so far and the automaton relation composed so far:

* ρ walks the monitor graph of its π-segments ``≤ λ`` at an entry π-station
  (:class:`~milp_opacity.reduce.segments.RhoLoops`): its arcs are whole segments, so ``J_ρ ≤ λ`` holds by
  construction and visits of π are the segment ends;
* ξ walks, from a π-station ``x``, the (station, shown, relation) graph that stops at the next π-station
  (:func:`~milp_opacity.formulation.synthesizer_walks.single_visit_graphs`): one π-position per cycle.  Its γ-positions are counted by a linear row.

A walk's *end* (a state at its start station) with a prefix row ``(b, S)`` of
:class:`~milp_opacity.reduce.prefixes.StationPrefixes` is accepted iff the end's relation accepts from ``b``
(:meth:`~milp_opacity.reduce.relations.Relation.accepts_from`), and it shows ``S ∪ shown``: the choice of
an (end, row) pair is one binary, and acceptance and the shown set are constants of it.  Arc uses are counted
per achievable weight, exactly (:func:`~milp_opacity.formulation.synthesizer_walks.weight_terms`: the finite members plus, for a periodic tail
``t + per·ℕ``, a count at ``t`` and a count of extra ``per``'s).  :func:`build_level_model` returns the
model and the map :func:`decode` reads a solution back with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pyomo.environ as pyo

from milp_opacity.formulation.synthesizer_walks import (
    Choice,
    Walks,
)

MODEL_NAME = "synthesizer_level"


@dataclass
class LevelMap:
    """What :func:`decode` needs besides the model: both roles' walks, the period values, the decoy names."""

    rho: Walks
    xi: Walks
    periods: list[int]
    n_obs: int
    decoys: list[str]
    stats: dict[str, int] = field(default_factory=dict)
    gaps: tuple[Walks, list, list] | None = None  # the several-γ class (walks, bases, segment sets), if in the model


def role_vars(m: pyo.ConcreteModel, w: Walks, hi: int) -> tuple[list[pyo.Expression], pyo.Expression]:
    """Arc-use counts per weight for one role; returns each arc's use and the cycle's total weight."""
    plain = [(a, j) for a, arc in enumerate(w.arcs) for j in range(len(arc.terms.plain))]
    tails = [(a, j) for a, arc in enumerate(w.arcs) for j in range(len(arc.terms.tails))]
    r = w.role
    x = pyo.Var(plain, within=pyo.NonNegativeIntegers, bounds=lambda _, a, j: (0, hi // w.arcs[a].terms.plain[j]))
    t = pyo.Var(tails, within=pyo.NonNegativeIntegers, bounds=lambda _, a, j: (0, hi // w.arcs[a].terms.tails[j]))
    e = pyo.Var(tails, within=pyo.NonNegativeIntegers, bounds=lambda _, a, j: (0, hi // w.arcs[a].terms.per))
    for name, var, doc in ((f"{r}_uses", x, "uses of arc a at its j-th plain weight"),
                           (f"{r}_tail_uses", t, "uses of arc a at the start of its j-th periodic tail"),
                           (f"{r}_tail_periods", e, "extra tail periods added to those uses (any split is a walk)")):
        var.doc = doc
        m.add_component(name, var)
    use: list[list] = [[] for _ in w.arcs]
    weight = []
    for a, j in plain:
        use[a].append(x[a, j])
        weight.append(w.arcs[a].terms.plain[j] * x[a, j])
    for a, j in tails:
        use[a].append(t[a, j])
        weight.append(w.arcs[a].terms.tails[j] * t[a, j] + w.arcs[a].terms.per * e[a, j])
    m.add_component(f"{r}_tail_periods_need_uses", pyo.Constraint(
        tails, rule=lambda _, a, j: e[a, j] <= (hi // w.arcs[a].terms.per) * t[a, j]))
    return [sum(u) for u in use], sum(weight)


def walk_constraints(m: pyo.ConcreteModel, w: Walks, use: list, hi: int, active: object = 1) -> None:
    """flow_<role>, one closed walk from a chosen root (single-commodity connectivity), its accepted end;
    ``active`` (1 or a binary) says whether this role's cycle exists at all."""
    r, A, N, C = w.role, range(len(w.arcs)), range(len(w.node_part)), range(len(w.choices))
    parts = sorted(w.starts)
    close = pyo.Var(C, within=pyo.Binary, doc="the (end, prefix row) pair the cycle closes with")
    enter = pyo.Var(parts, within=pyo.Binary, doc="the entry station (root) of the cycle")
    taken = pyo.Var(A, within=pyo.Binary, doc="arc a is in the cycle's support")
    m.add_component(f"{r}_close", close)
    m.add_component(f"{r}_enter", enter)
    m.add_component(f"{r}_taken", taken)
    m.add_component(f"{r}_accepting_end", pyo.Constraint(expr=sum(close[c] for c in C) == active))
    m.add_component(f"{r}_entry", pyo.Constraint(parts, rule=lambda _, p: enter[p] == sum(
        close[c] for c in C if w.choices[c].part == p)))
    cap = [max(1, hi // min(w.arcs[a].terms.plain + w.arcs[a].terms.tails)) for a in A]
    m.add_component(f"{r}_use_needs_taken", pyo.Constraint(A, rule=lambda _, a: use[a] <= cap[a] * taken[a]))
    m.add_component(f"{r}_taken_needs_use", pyo.Constraint(A, rule=lambda _, a: taken[a] <= use[a]))
    m.add_component(f"{r}_in_its_entry", pyo.Constraint(A, rule=lambda _, a: taken[a] <= enter[w.arcs[a].part]))
    into: list[list[int]] = [[] for _ in N]
    out: list[list[int]] = [[] for _ in N]
    for a, arc in enumerate(w.arcs):
        out[arc.u].append(a)
        into[arc.v].append(a)
    root = {v: p for p, v in w.starts.items()}
    ends: list[list[int]] = [[] for _ in N]
    for c, ch in enumerate(w.choices):
        ends[ch.node].append(c)

    def balance(_: pyo.ConcreteModel, v: int) -> pyo.Expression:
        src = enter[root[v]] if v in root else 0
        return sum(use[a] for a in into[v]) - sum(use[a] for a in out[v]) == sum(close[c] for c in ends[v]) - src

    m.add_component(f"flow_{r}", pyo.Constraint(N, rule=balance))
    size = {p: sum(1 for q in w.node_part if q == p) for p in parts}
    conn = pyo.Var(A, within=pyo.NonNegativeReals, bounds=lambda _, a: (0, size[w.arcs[a].part]),
                   doc="single-commodity flow from the root: the support is one connected walk")
    visited = pyo.Var(N, within=pyo.Binary, doc="node on the cycle")
    m.add_component(f"{r}_conn", conn)
    m.add_component(f"{r}_visited", visited)
    m.add_component(f"{r}_conn_on_support", pyo.Constraint(
        A, rule=lambda _, a: conn[a] <= size[w.arcs[a].part] * taken[a]))
    m.add_component(f"{r}_visited_if_entered", pyo.Constraint(A, rule=lambda _, a: visited[w.arcs[a].v] >= taken[a]))
    m.add_component(f"connected_{r}", pyo.Constraint(
        [v for v in N if v not in root], rule=lambda _, v: sum(conn[a] for a in into[v]) - sum(
            conn[a] for a in out[v]) == visited[v]))


def build_level_model(rho: Walks, xi: Walks, periods: list[int], n_obs: int, pi_stations: set[int],
                      gamma_stations: list[set[int]], decoys: list[str],
                      gaps: tuple[Walks, list, list] | None = None) -> tuple[pyo.ConcreteModel, LevelMap]:
    """One MILP for level ``λ`` (built into ``rho``) over the allowed ``periods``: minimise the common period.

    ``gaps`` (:func:`~milp_opacity.formulation.synthesizer_gaps.gap_walks`' walks and bases, and the segment
    sets): decoys with one π-position and several γ-positions as a second class of ξ cycles (``k ≥ 2``)."""
    hi = max(periods)
    m = pyo.ConcreteModel(name=MODEL_NAME)
    blocks = period_blocks(periods)
    Y = range(len(blocks))
    m.y = pyo.Var(Y, within=pyo.Binary, doc="the period lies in blocks[i] (runs of the level's candidate periods)")
    m.P = pyo.Var(within=pyo.NonNegativeIntegers, bounds=(min(periods), hi), doc="the common period")
    m.period_domain = pyo.Constraint(expr=sum(m.y[i] for i in Y) == 1)
    m.period_value = pyo.Constraint(["from", "to"], rule=lambda m, side: (
        m.P >= sum(blocks[i][0] * m.y[i] for i in Y)) if side == "from" else (
        m.P <= sum(blocks[i][1] * m.y[i] for i in Y)))
    several = gaps is not None and bool(gaps[0].choices)
    if several:
        m.several_gamma = pyo.Var(within=pyo.Binary, doc="xi has one pi-position and several gamma-positions")
    cls = m.several_gamma if several else 0
    use_r, weight_r = role_vars(m, rho, hi)
    use_x, weight_x = role_vars(m, xi, hi)
    walk_constraints(m, rho, use_r, hi)
    walk_constraints(m, xi, use_x, hi, active=1 - cls)
    xi_roles = [xi]
    mu = None
    if several:
        from milp_opacity.formulation.synthesizer_gaps import gap_constraints

        assert gaps is not None
        use_b, weight_b = role_vars(m, gaps[0], hi)
        walk_constraints(m, gaps[0], use_b, hi, active=cls)
        mu = gap_constraints(m, gaps[0], gaps[1], gaps[2], hi, cls)
        weight_x = weight_x + weight_b
        xi_roles.append(gaps[0])
    m.equal_period = pyo.Constraint(["rho", "xi"], rule=lambda m, r: (weight_r if r == "rho" else weight_x) == m.P)
    obs = range(n_obs)
    m.E = pyo.Var(obs, within=pyo.Binary, doc="observable proposition o is shown (by rho iff by xi)")
    m.observation_coupling = pyo.Constraint(
        [(r, o) for r in ("rho", "xi") for o in obs],
        rule=lambda m, r, o: m.E[o] == sum(getattr(m, f"{w.role}_close")[c] for w in (
            [rho] if r == "rho" else xi_roles) for c, ch in enumerate(w.choices) if (ch.shown >> o) & 1))
    into_pi = [a for a, arc in enumerate(xi.arcs) if xi.node_station[arc.v] in pi_stations]
    m.visit_pi = pyo.Constraint(expr=sum(use_x[a] for a in into_pi) == 1 - cls)  # one π-position per cycle
    G = range(len(decoys))
    m.gamma = pyo.Var(G, within=pyo.Binary, doc="the decoy proposition gamma a single-visit cycle serves")
    m.one_gamma = pyo.Constraint(expr=sum(m.gamma[g] for g in G) == 1 - cls)
    into_g = [[a for a, arc in enumerate(xi.arcs) if xi.node_station[arc.v] in gamma_stations[g]] for g in G]
    big = max(1, hi)
    m.visit_gamma = pyo.Constraint(G, rule=lambda m, g: sum(use_x[a] for a in into_g[g]) >= m.gamma[g])
    m.visit_gamma_once = pyo.Constraint(G, rule=lambda m, g: sum(use_x[a] for a in into_g[g]) <= 1 + big * (
        1 - m.gamma[g]))
    # the ratio J_xi(pi) = k * J_xi(gamma): one pi-position makes J_xi(pi) = P; one gamma-position too gives
    # J_xi(gamma) = P and k = 1; several give J_xi(gamma) = mu and P = k * mu (synthesizer_gaps.py)
    kmax = max(m.gap_k.index_set()) if several else 1
    m.k = pyo.Var(within=pyo.PositiveIntegers, bounds=(1, kmax), doc="the harmonic ratio")
    m.J_xi_pi = pyo.Var(within=pyo.NonNegativeReals, doc="xi's largest pi-gap")
    m.J_xi_gamma = pyo.Var(within=pyo.NonNegativeReals, doc="xi's largest gamma-gap")
    m.gaps_single_visit = pyo.Constraint(["pi", "gamma_le", "gamma_ge"], rule=lambda m, a: (
        m.J_xi_pi == m.P) if a == "pi" else (m.J_xi_gamma <= m.P) if a == "gamma_le" else (
        m.J_xi_gamma >= m.P - big * cls))
    if several:
        m.gaps_several_gamma = pyo.Constraint(["le", "ge"], rule=lambda m, a: (
            m.J_xi_gamma <= mu + big * (1 - cls)) if a == "le" else (m.J_xi_gamma >= mu - big * (1 - cls)))
        m.ratio = pyo.Constraint(expr=m.k == 1 - cls + sum(k * m.gap_k[k] for k in m.gap_k))
    else:
        m.ratio = pyo.Constraint(expr=m.J_xi_pi == m.J_xi_gamma)  # = k * J_xi_gamma with k = 1
    m.objective = pyo.Objective(expr=m.P, sense=pyo.minimize)
    m.cuts = pyo.ConstraintList(doc="(E, P) pairs whose rho cycles are all proper powers (Lemma 3)")
    lmap = LevelMap(rho, xi, periods, n_obs, decoys, {"rho_arcs": len(rho.arcs), "xi_arcs": len(xi.arcs),
                                                      "rho_nodes": len(rho.node_part), "xi_nodes": len(xi.node_part),
                                                      "periods": len(periods), "period_blocks": len(blocks)},
                    gaps=gaps if several else None)
    if several:
        lmap.stats |= {"xi_several_gamma_arcs": len(gaps[0].arcs), "xi_several_gamma_terms": sum(
            len(a.terms.plain) for a in gaps[0].arcs)}
    return m, lmap


VALUE_BINARIES = 5_000
"""Up to this many allowed periods the model has one binary per value; above, one per run of consecutive values.
Measured on the level models of roadmap_far 500 (3,559 values, one run): values 2.0 s, runs 9.5 s of MILP time;
roadmap_random 500 (2,483 values): 2.4 s and 1.6 s; gridmap_far 30: 2.7 s and 2.1 s (docs/synthesizer_milp.md)."""


def period_blocks(periods: list[int]) -> list[tuple[int, int]]:
    """The allowed periods as blocks ``[a, b]``: one per value, or maximal runs of consecutive values when there
    are more than :data:`VALUE_BINARIES` values."""
    if len(periods) <= VALUE_BINARIES:
        return [(p, p) for p in periods]
    runs: list[list[int]] = []
    for p in periods:
        if runs and runs[-1][1] == p - 1:
            runs[-1][1] = p
        else:
            runs.append([p, p])
    return [(a, b) for a, b in runs]


def cut_pair(m: pyo.ConcreteModel, lmap: LevelMap, shown: int, period: int) -> None:
    """Exclude observation ``shown`` together with period ``period`` (and nothing else): some ``E[o]`` differs,
    or ``P ≤ period - 1`` (``below``), or ``P ≥ period + 1`` (``above``)."""
    i = len(m.cuts)
    below, above = pyo.Var(within=pyo.Binary), pyo.Var(within=pyo.Binary)
    m.add_component(f"cut_below_{i}", below)
    m.add_component(f"cut_above_{i}", above)
    big = max(lmap.periods) + 1
    m.cuts.add(m.P <= period - 1 + big * (1 - below))
    m.cuts.add(m.P >= period + 1 - big * (1 - above))
    diff = [(1 - m.E[o]) if (shown >> o) & 1 else m.E[o] for o in range(lmap.n_obs)]
    m.cuts.add(sum(diff) + below + above >= 1)


def nonzeros(m: pyo.ConcreteModel) -> int:
    """Coefficients of the constraint matrix (variables per active row, fixed ones included)."""
    from pyomo.core.expr.visitor import identify_variables

    return sum(len(list(identify_variables(c.body, include_fixed=True)))
               for c in m.component_data_objects(pyo.Constraint, active=True))


@dataclass
class Decoded:
    shown: int
    period: int
    gamma: str
    rho_choice: Choice
    rho_steps: list[tuple[int, int]]  # (segment, weight), from the entry
    xi_choice: Choice
    xi_steps: list[tuple[int, int]]  # (station arc, weight) from the entry; several-γ cycles: (segment base, weight)
    several: bool = False  # ξ is a several-γ cycle (its entry is a γ-station, its γ the part's)


def _steps(m: pyo.ConcreteModel, w: Walks, choice: Choice) -> list[tuple[int, int]]:
    """An Euler trail of the chosen counts from the root to the end, each use given one weight of its arc."""
    from milp_opacity.decode.euler import euler_trail

    r = w.role
    pools: dict[int, list[int]] = {}
    for (a, j), var in getattr(m, f"{r}_uses").items():
        pools.setdefault(a, []).extend([w.arcs[a].terms.plain[j]] * int(round(pyo.value(var))))
    for (a, j), var in getattr(m, f"{r}_tail_uses").items():
        n = int(round(pyo.value(var)))
        if n:
            extra = int(round(pyo.value(getattr(m, f"{r}_tail_periods")[a, j])))
            t = w.arcs[a].terms.tails[j]
            pools.setdefault(a, []).extend([t + extra * w.arcs[a].terms.per] + [t] * (n - 1))
    counts = {a: len(p) for a, p in pools.items() if p}
    edges = [(arc.u, arc.v) for arc in w.arcs]
    nodes = euler_trail(edges, counts, w.starts[choice.part], choice.node)
    steps = []
    for x, y in zip(nodes, nodes[1:]):
        a = next(a for a, c in counts.items() if c > 0 and edges[a] == (x, y))
        counts[a] -= 1
        steps.append((w.arcs[a].base, pools[a].pop()))
    return steps


def decode(m: pyo.ConcreteModel, lmap: LevelMap) -> Decoded:
    """The solution as (E, P, γ) and both cycles as base-arc steps with weights."""
    shown = sum(1 << o for o in range(lmap.n_obs) if pyo.value(m.E[o]) > 0.5)
    period = int(round(pyo.value(m.P)))
    several = lmap.gaps is not None and pyo.value(m.several_gamma) > 0.5
    xi = lmap.gaps[0] if several and lmap.gaps is not None else lmap.xi
    picks = []
    for w in (lmap.rho, xi):
        c = next(c for c in range(len(w.choices)) if pyo.value(getattr(m, f"{w.role}_close")[c]) > 0.5)
        picks.append((w.choices[c], _steps(m, w, w.choices[c])))
    if several:
        gamma = xi.labels[picks[1][0].part][0]
    else:
        gamma = lmap.decoys[next(g for g in range(len(lmap.decoys)) if pyo.value(m.gamma[g]) > 0.5)]
    return Decoded(shown, period, gamma, picks[0][0], picks[0][1], picks[1][0], picks[1][1], several)
