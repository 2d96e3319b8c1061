"""One run's block of the opaque-planning MILP: its loop, visits, period, prefix and observation.

:func:`milp_opacity.formulation.milp_model.build_model` adds one block per run (``m.rho``,
``m.xi``); the families here are declared in a fixed order (loop, connectivity, visits, period,
prefix, observation), which is also the order the solver sees the columns in, so a build is
reproducible.  The family names are the ones solver logs and infeasibility reports print.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from milp_opacity.formulation.lifted import LoopGraph
from milp_opacity.formulation.prefix_table import PrefixTable
from milp_opacity.limits import Deadline
from milp_opacity.product.product import Product
from milp_opacity.ts.instance import Instance


@dataclass(frozen=True)
class RunContext:
    """What every run's families read: the instance, its product, the bounds and the prefix table."""

    inst: Instance
    prod: Product
    max_period: int
    max_multiplicity: int
    connectivity: str  # "cuts", "flow" or "mixed" (see ModelBounds)
    table: PrefixTable
    obs_aps: list[str]


def add_run(m: pyo.ConcreteModel, run: str, g: LoopGraph, ctx: RunContext, deadline: Deadline) -> None:
    """One run's loop, prefix and observation coupling, as the block ``m.<run>``."""
    deadline.check(f"model build ({run})")
    b = pyo.Block()
    setattr(m, run, b)
    _add_loop(b, run, g, ctx)
    loop_products = _add_loop_visits(b, g, ctx)
    deadline.check(f"model build ({run})")
    _add_period(m, b, g, ctx)
    deadline.check(f"model build ({run})")
    _add_prefix_and_observation(m, b, ctx, loop_products)


def _add_loop(b: pyo.Block, run: str, g: LoopGraph, ctx: RunContext) -> None:
    """The loop: an integer circulation, its support, the nodes on it, one closed walk."""
    N, E = range(g.num_nodes), range(g.num_edges)
    ucap = [max(1, (ctx.max_multiplicity * ctx.max_period) // w) for w in g.edge_weight]
    b.loop_count = pyo.Var(E, within=pyo.NonNegativeIntegers, bounds=lambda _, e: (0, ucap[e]),
                           doc="times the loop uses each edge")
    b.loop_used = pyo.Var(E, within=pyo.Binary, doc="edge in the loop's support")
    b.count_needs_used = pyo.Constraint(E, rule=lambda b, e: b.loop_count[e] <= ucap[e] * b.loop_used[e])
    b.used_needs_count = pyo.Constraint(E, rule=lambda b, e: b.loop_used[e] <= b.loop_count[e])
    b.flow_conservation = pyo.Constraint(
        N, rule=lambda b, i: sum(b.loop_count[e] for e in g.in_edges[i]) == sum(b.loop_count[e] for e in g.out_edges[i]))
    b.on_loop = pyo.Var(N, within=pyo.Binary, doc="node visited by the loop")
    b.on_loop_if_entered = pyo.Constraint(
        [(i, e) for i in N for e in g.in_edges[i]], rule=lambda b, i, e: b.on_loop[i] >= b.loop_used[e])
    b.on_loop_only_if_entered = pyo.Constraint(
        N, rule=lambda b, i: b.on_loop[i] <= sum(b.loop_used[e] for e in g.in_edges[i]))
    # one closed walk: connectivity from a root
    b.root = pyo.Var(N, within=pyo.Binary, doc="root of the connectivity flow")
    b.one_root = pyo.Constraint(expr=sum(b.root[i] for i in N) == 1)
    b.root_on_loop = pyo.Constraint(N, rule=lambda b, i: b.root[i] <= b.on_loop[i])
    cap = max(1, g.num_nodes - 1)
    if ctx.connectivity == "flow" or (ctx.connectivity == "mixed" and run == "rho"):
        b.conn_flow = pyo.Var(E, within=pyo.NonNegativeReals, bounds=(0, cap), doc="connectivity commodity")
        b.conn_flow_on_support = pyo.Constraint(E, rule=lambda b, e: b.conn_flow[e] <= cap * b.loop_used[e])
        b.connectivity = pyo.Constraint(N, rule=lambda b, i: sum(b.conn_flow[e] for e in g.in_edges[i])
                                        - sum(b.conn_flow[e] for e in g.out_edges[i]) >= b.on_loop[i] - g.num_nodes * b.root[i])
    b.loop_subtour_cuts = pyo.ConstraintList(doc="a loop whose support splits must leave each piece")


def _add_loop_visits(b: pyo.Block, g: LoopGraph, ctx: RunContext) -> list[int]:
    """The loop visits an accepting state and π; which product states it visits (returned, sorted)."""
    N, prod = range(g.num_nodes), ctx.prod
    acc = [i for i in N if g.node_product(i) in prod.accepting]
    b.accepting_visit = pyo.Constraint(expr=sum(b.on_loop[i] for i in acc) >= 1)
    pi_nodes = [i for i in N if ctx.inst.optimize in prod.label(g.node_product(i))]
    b.pi_visit = pyo.Constraint(expr=sum(b.on_loop[i] for i in pi_nodes) >= 1)
    loop_products = sorted({g.node_product(i) for i in N})
    by_product: dict[int, list[int]] = {v: [] for v in loop_products}
    for i in N:
        by_product[g.node_product(i)].append(i)
    b.product_on_loop = pyo.Var(loop_products, within=pyo.Binary, doc="product state visited by the loop")
    b.product_on_loop_lb = pyo.Constraint(
        [(v, i) for v in loop_products for i in by_product[v]], rule=lambda b, v, i: b.product_on_loop[v] >= b.on_loop[i])
    b.product_on_loop_ub = pyo.Constraint(
        loop_products, rule=lambda b, v: b.product_on_loop[v] <= sum(b.on_loop[i] for i in by_product[v]))
    return loop_products


def _add_period(m: pyo.ConcreteModel, b: pyo.Block, g: LoopGraph, ctx: RunContext) -> None:
    """Loop weight = m·P.

    The TS loop of one period, z: a TS circulation of weight exactly P; the product loop projects
    onto z repeated m times.  This makes "loop weight = m·P" linear and rules out claims like
    "period 4" for a loop whose TS edge counts are not m-fold."""
    prod, pmax, mult = ctx.prod, ctx.max_period, ctx.max_multiplicity
    E = range(g.num_edges)
    b.loop_weight = pyo.Expression(expr=sum(g.edge_weight[e] * b.loop_count[e] for e in E))
    M = range(1, mult + 1)
    b.multiplicity = pyo.Var(M, within=pyo.Binary, doc="the product loop goes m times round the TS loop")
    b.one_multiplicity = pyo.Constraint(expr=sum(b.multiplicity[k] for k in M) == 1)
    ts_edges = sorted({(prod.ts_state(g.node_product(a)), prod.ts_state(g.node_product(c))) for a, c in g.edges})
    ts_w = {te: ctx.inst.weight(*te) for te in ts_edges}
    over: dict[tuple[str, str], list[int]] = {te: [] for te in ts_edges}
    for e, (a, c) in enumerate(g.edges):
        over[(prod.ts_state(g.node_product(a)), prod.ts_state(g.node_product(c)))].append(e)
    b.period_count = pyo.Var(ts_edges, within=pyo.NonNegativeIntegers, bounds=lambda _, *te: (0, pmax // ts_w[te]),
                             doc="times one period z of the TS loop uses each TS edge")
    b.period_weight_is_P = pyo.Constraint(expr=sum(ts_w[te] * b.period_count[te] for te in ts_edges) == m.period)
    ts_nodes = sorted({q for te in ts_edges for q in te})
    ts_in: dict[str, list[tuple[str, str]]] = {q: [] for q in ts_nodes}
    ts_out: dict[str, list[tuple[str, str]]] = {q: [] for q in ts_nodes}
    for te in ts_edges:  # indexed once: scanning every edge per node is quadratic on maps
        ts_out[te[0]].append(te)
        ts_in[te[1]].append(te)
    b.period_conservation = pyo.Constraint(ts_nodes, rule=lambda b, q: sum(
        b.period_count[te] for te in ts_in[q]) == sum(b.period_count[te] for te in ts_out[q]))
    big = {te: mult * pmax // ts_w[te] for te in ts_edges}
    pairs = [(k, te) for k in M for te in ts_edges]
    b.projection_le = pyo.Constraint(pairs, rule=lambda b, k, *te: sum(b.loop_count[e] for e in over[te])
                                     - k * b.period_count[te] <= big[te] * (1 - b.multiplicity[k]))
    b.projection_ge = pyo.Constraint(pairs, rule=lambda b, k, *te: sum(b.loop_count[e] for e in over[te])
                                     - k * b.period_count[te] >= -big[te] * (1 - b.multiplicity[k]))


def _add_prefix_and_observation(m: pyo.ConcreteModel, b: pyo.Block, ctx: RunContext, loop_products: list[int]) -> None:
    """The prefix, one row (entry v, shown set S) of the cheapest-prefix table; E(run) = observed."""
    table, obs_aps, prod = ctx.table, ctx.obs_aps, ctx.prod
    rows = table.rows(loop_products)
    b.prefix_rows = rows  # row r of prefix_choice is rows[r] = (v, S)
    R = range(len(rows))
    b.prefix_choice = pyo.Var(R, within=pyo.Binary,
                              doc="the prefix: cheapest walk from q0 entering the loop at v, showing exactly S")
    b.one_prefix = pyo.Constraint(expr=sum(b.prefix_choice[r] for r in R) == 1)
    rows_at: dict[Any, list[int]] = {v: [] for v in loop_products}
    for r in R:
        rows_at.setdefault(rows[r][0], []).append(r)
    b.entry_on_loop = pyo.Constraint(loop_products, rule=lambda b, v: sum(
        b.prefix_choice[r] for r in rows_at[v]) <= b.product_on_loop[v])
    b.prefix_cost = pyo.Expression(expr=sum(table.cost[rows[r]] * b.prefix_choice[r] for r in R))
    # observation coupling E(rho) = E(xi) = observed
    b.observed_by_prefix = pyo.Constraint(obs_aps, rule=lambda b, a: m.observed[a] >= sum(
        b.prefix_choice[r] for r in R if a in rows[r][1]))
    loop_obs_pairs = [(a, v) for a in obs_aps for v in loop_products if a in prod.label(v)]
    b.observed_by_loop = pyo.Constraint(loop_obs_pairs, rule=lambda b, a, v: m.observed[a] >= b.product_on_loop[v])
    b.observed_only_if_seen = pyo.Constraint(obs_aps, rule=lambda b, a: m.observed[a] <= sum(
        b.prefix_choice[r] for r in R if a in rows[r][1]) + sum(
        b.product_on_loop[v] for aa, v in loop_obs_pairs if aa == a))
