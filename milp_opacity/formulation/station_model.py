"""The station engine's MILP: ρ's loop on the station-compressed graph at a fixed ``(E, P)``.

Once the search (:mod:`milp_opacity.engines.stations.solve`) has proven the level — the least ``J_ρ`` and, for
it, the least period ``P`` — what is left is the third criterion: among all runs with ``J_ρ ≤ λ``, period
``P`` and observation ``E``, the cheapest prefix.  That is a small integer program on the monitor graph
of ρ's segments (:class:`~milp_opacity.reduce.segments.RhoLoops`, whose states carry the shown set and
the automaton relation, so acceptance needs no product and no multiplicity):

* ``use[a, w]`` (integer) — how often the loop takes monitor arc ``a`` with segment weight ``w ≤ λ``;
  ``taken[a, w]`` (binary) its support;
* ``end[t]`` (binary) — the loop's summary state ``t`` (a valid end: its relation accepts from the
  prefix row's automaton state and shows ``E`` with it); ``flow_balance``: a walk from the entry's start
  state to the chosen end (a closed walk of the stations);
* ``period_is_P``: ``Σ w·use = P``; ``J_covers_segments``: ``J ≥ w·taken``, ``J ≤ λ``;
* ``one_walk`` (a single-commodity flow from the start): the support is one connected walk;
* objective ``K·J + prefix cost of the chosen end`` (``K`` larger than any prefix cost).

Its optimum *is* the answer at that level: ``J = λ`` (a smaller ``J`` at a period with a decoy would
contradict the level's proof) and the cheapest prefix among loops entering at a π-station.  Decoding:
an Euler trail of ``use`` from the start to the end, checked primitive (a power describes a shorter
period; such a support is cut and the model re-solved).  This is also what ``write_model`` exports.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pyomo.environ as pyo

from milp_opacity.reduce.relations import Relation
from milp_opacity.reduce.segments import LoopEnd, RhoLoops


@dataclass
class LoopModelMap:
    """What maps a solution back: the arcs, the ends and their prefix rows."""

    station: int
    start: int
    arcs: list[tuple[int, int, int, int]]  # (state u, state v, segment weight, digraph arc)
    ends: dict[int, tuple[LoopEnd, tuple[int, int, int]]]  # state -> (end, its cheapest fitting row)
    weight_of_J: int
    stats: dict[str, int] = field(default_factory=dict)


def loop_model_arcs(rl: RhoLoops, station: int, period: int) -> int:
    """How many arcs (monitor arc, segment weight) :func:`build_loop_model` would give the model at ``station``:
    its size, known before it is built (one arc per weight ``≤ min(λ, P)`` of each monitor arc's set)."""
    mg, _ = rl.graphs[station]
    lam = min(rl.lam, period)
    total = 0
    for i in range(mg.digraph.num_arcs):
        ws = mg.digraph.arc(i)[2]
        total += 1 if isinstance(ws, int) else len(ws.elements(1, lam))
    return total


def loop_model_ends(rl: RhoLoops, station: int, observed: int,
                    period: int) -> dict[int, tuple[LoopEnd, tuple[int, int, int]]]:
    """The valid ends of loops of weight ``period`` entering at ``station`` (summary state -> end, cheapest row)."""
    ends: dict[int, tuple[LoopEnd, tuple[int, int, int]]] = {}
    for e in rl.ends:
        if e.station == station and period in e.weights:
            row = rl._row(e, observed)
            if row is not None:
                ends[e.state] = (e, row)
    return ends


def build_loop_model(rl: RhoLoops, station: int, observed: int, period: int) -> tuple[pyo.ConcreteModel, LoopModelMap] | None:
    """The model for loops entering at ``station`` (None if no valid end exists there)."""
    mg, _ = rl.graphs[station]
    ends = loop_model_ends(rl, station, observed, period)
    if not ends:
        return None
    start = mg.index[(station, (0, Relation.identity(rl.segs.sg.automaton.num_states)))]
    lam = min(rl.lam, period)
    arcs: list[tuple[int, int, int, int]] = []
    for i in range(mg.digraph.num_arcs):
        u, v, ws = mg.digraph.arc(i)
        weights = [ws] if isinstance(ws, int) else ws.elements(1, lam)
        arcs += [(u, v, w, i) for w in weights]
    nodes = sorted({x for a in arcs for x in a[:2]} | {start} | set(ends))
    k_j = max(row[2] for _, row in ends.values()) + 1
    m = pyo.ConcreteModel(name=f"station_loop_{rl.segs.sg.instance.name}")
    A = range(len(arcs))
    m.use = pyo.Var(A, within=pyo.NonNegativeIntegers, bounds=lambda _, a: (0, period // arcs[a][2]),
                    doc="times the loop takes monitor arc a (a segment with its weight)")
    m.taken = pyo.Var(A, within=pyo.Binary, doc="arc a is in the loop's support")
    m.use_needs_taken = pyo.Constraint(A, rule=lambda m, a: m.use[a] <= (period // arcs[a][2]) * m.taken[a])
    m.taken_needs_use = pyo.Constraint(A, rule=lambda m, a: m.taken[a] <= m.use[a])
    m.end = pyo.Var(sorted(ends), within=pyo.Binary, doc="the loop's summary state (shown set, relation)")
    m.one_end = pyo.Constraint(expr=sum(m.end[t] for t in ends) == 1)
    into: dict[int, list[int]] = {x: [] for x in nodes}
    out: dict[int, list[int]] = {x: [] for x in nodes}
    for a, (u, v, _, _) in enumerate(arcs):
        out[u].append(a)
        into[v].append(a)

    def balance(m: pyo.ConcreteModel, x: int) -> pyo.Expression:
        sink = m.end[x] if x in ends else 0
        return sum(m.use[a] for a in into[x]) - sum(m.use[a] for a in out[x]) == sink - (1 if x == start else 0)

    m.flow_balance = pyo.Constraint(nodes, rule=balance)
    m.period_is_P = pyo.Constraint(expr=sum(arcs[a][2] * m.use[a] for a in A) == period)
    m.J = pyo.Var(within=pyo.NonNegativeReals, bounds=(0, lam), doc="J_rho: the heaviest segment taken")
    m.J_covers_segments = pyo.Constraint(A, rule=lambda m, a: m.J >= arcs[a][2] * m.taken[a])
    cap = len(nodes)
    m.conn = pyo.Var(A, within=pyo.NonNegativeReals, bounds=(0, cap), doc="connectivity commodity from the start")
    m.conn_on_support = pyo.Constraint(A, rule=lambda m, a: m.conn[a] <= cap * m.taken[a])
    m.visited = pyo.Var(nodes, within=pyo.Binary, doc="state on the walk")
    m.visited_if_entered = pyo.Constraint(
        [(x, a) for x in nodes for a in into[x]], rule=lambda m, x, a: m.visited[x] >= m.taken[a])
    m.one_walk = pyo.Constraint(
        [x for x in nodes if x != start],
        rule=lambda m, x: sum(m.conn[a] for a in into[x]) - sum(m.conn[a] for a in out[x]) == m.visited[x])
    m.objective = pyo.Objective(expr=k_j * m.J + sum(row[2] * m.end[t] for t, (_, row) in ends.items()),
                                sense=pyo.minimize)
    m.cuts = pyo.ConstraintList(doc="supports whose walks are all proper powers (a smaller period)")
    mmap = LoopModelMap(station, start, arcs, ends, k_j, {"arcs": len(arcs), "states": len(nodes)})
    return m, mmap


def solution_walk(m: pyo.ConcreteModel, mmap: LoopModelMap) -> tuple[int, list[tuple[int, int]]]:
    """The chosen end and one walk realising the counts: ``[(digraph arc, weight)]`` from the start."""
    from milp_opacity.decode.euler import euler_trail

    end = next(t for t in mmap.ends if pyo.value(m.end[t]) > 0.5)
    counts = {a: int(round(pyo.value(m.use[a]))) for a in range(len(mmap.arcs))}
    counts = {a: c for a, c in counts.items() if c > 0}
    edges = [(u, v) for u, v, _, _ in mmap.arcs]
    nodes = euler_trail(edges, counts, mmap.start, end)
    # map consecutive node pairs back to arcs (several arcs may join a pair: take them in turn)
    left = dict(counts)
    steps = []
    for x, y in zip(nodes, nodes[1:]):
        a = next(a for a, c in left.items() if c > 0 and edges[a] == (x, y))
        left[a] -= 1
        steps.append((mmap.arcs[a][3], mmap.arcs[a][2]))
    return end, steps


def cut_support(m: pyo.ConcreteModel, mmap: LoopModelMap) -> None:
    """Remove this exact vector of counts (every walk of it is a proper power of a shorter loop)."""
    terms = []
    for a in range(len(mmap.arcs)):
        x = int(round(pyo.value(m.use[a])))
        if x == 0:
            terms.append(m.taken[a])
        else:
            up = pyo.Var(within=pyo.Binary)
            down = pyo.Var(within=pyo.Binary)
            m.add_component(f"cut_up_{len(m.cuts)}_{a}", up)
            m.add_component(f"cut_down_{len(m.cuts)}_{a}", down)
            ub = m.use[a].ub
            m.cuts.add(m.use[a] >= (x + 1) * up) if x + 1 <= ub else up.fix(0)
            m.cuts.add(m.use[a] <= x - 1 + (ub - x + 1) * (1 - down))
            terms += [up, down]
    m.cuts.add(sum(terms) >= 1)
