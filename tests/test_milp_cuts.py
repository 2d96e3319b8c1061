"""The MILP's lazy cuts in isolation: each removes what it claims and nothing a real run needs."""

from __future__ import annotations

import pyomo.environ as pyo
import pytest

import milp_opacity as mo
from milp_opacity.formulation.lifted import lifted_loop_graph, plain_loop_graph
from milp_opacity.formulation.milp_model import (
    ModelBounds,
    add_connectivity_cuts,
    add_multiplicity_layers,
    add_observation_period_nogood,
    add_period_nogood,
    build_model,
)
from milp_opacity.formulation.prefix_table import prefix_table
from milp_opacity.product.product import build_product
from milp_opacity.solvers.backends import make_solver, run_solver
from milp_opacity.ts.families import family


def _bounds(inst: mo.Instance, prod, pmax: int, gap: int) -> ModelBounds:  # type: ignore[no-untyped-def]
    return ModelBounds(max_period=pmax, max_gap=gap, max_multiplicity=prod.automaton.num_states)


def _set_loop(model: pyo.ConcreteModel, g, cycles: list[list[str]]) -> None:  # type: ignore[no-untyped-def]
    """Give xi's loop the edge counts of the given TS cycles (first matching product edges)."""
    b = model.xi
    for e in range(g.num_edges):
        b.loop_count[e].set_value(0)
        b.loop_used[e].set_value(0)
    for i in range(g.num_nodes):
        b.on_loop[i].set_value(0)
    for cyc in cycles:
        for a, c in zip(cyc, cyc[1:] + cyc[:1], strict=True):
            e = next(e for e, (x, y) in enumerate(g.edges)
                     if g.product.ts_state(g.node_product(x)) == a and g.product.ts_state(g.node_product(y)) == c
                     and pyo.value(b.loop_count[e]) == 0)
            b.loop_count[e].set_value(1)
            b.loop_used[e].set_value(1)
            b.on_loop[g.edges[e][0]].set_value(1)
            b.on_loop[g.edges[e][1]].set_value(1)


def _violated(cons: pyo.ConstraintList) -> int:
    def bad(c) -> bool:  # type: ignore[no-untyped-def]
        v = pyo.value(c.body)
        return (c.lb is not None and v < c.lb - 1e-9) or (c.ub is not None and v > c.ub + 1e-9)

    return sum(1 for c in cons.values() if bad(c))


def test_connectivity_cut_separates_a_split_loop_and_spares_a_connected_one() -> None:
    inst = family("case_copies", 2)
    prod = build_product(inst, inst.mission)
    g = plain_loop_graph(prod)
    model, _ = build_model(inst, prod, {"xi": g}, _bounds(inst, prod, 16, 16))
    a = [q for q in inst.states if inst.label(q) == frozenset({"upload"})]
    hubs = [q for q in inst.states if any(t in a for t in inst.successors[q]) and not inst.label(q)]
    # two disjoint copies of the cycle hub -> upload -> hub
    cycles = [[h, next(t for t in inst.successors[h] if t in a)] for h in hubs[:2]]
    _set_loop(model, g, cycles)
    assert add_connectivity_cuts(model, "xi", g) == 2
    assert _violated(model.xi.loop_subtour_cuts) >= 1
    _set_loop(model, g, cycles[:1])  # one piece: the same cuts must hold
    assert _violated(model.xi.loop_subtour_cuts) == 0
    assert add_connectivity_cuts(model, "xi", g) == 0


@pytest.mark.parametrize(("upto", "expected_period"), [(None, 6), (7, 8)])
def test_observation_period_cut_removes_exactly_its_interval(case_study: mo.Instance, upto: int | None,
                                                            expected_period: int) -> None:
    """rho alone (J <= 4): P = 4 is best; cutting E = {gather, upload} with P = 4 leaves P = 6, with 4..7 leaves 8."""
    prod = build_product(case_study, case_study.mission)
    g = lifted_loop_graph(prod, 4)
    model, _ = build_model(case_study, prod, {"rho": g}, _bounds(case_study, prod, 16, 4))
    opt = make_solver("highs", time_limit=30, mip_gap=0, threads=1, verbose=False)
    assert run_solver(opt, "highs", model, verbose=False, time_limit=30).status == "optimal"
    assert round(pyo.value(model.period)) == 4
    add_observation_period_nogood(model, frozenset({"gather", "upload"}), 4, upto)
    assert run_solver(opt, "highs", model, verbose=False, time_limit=30).status == "optimal"
    assert round(pyo.value(model.period)) == expected_period


def test_connectivity_modes_agree(case_study: mo.Instance) -> None:
    for inst in (case_study, family("case_copies", 2), family("road", 5, 0)):
        a = mo.solve(inst, method="milp", connectivity="cuts")
        b = mo.solve(inst, method="milp", connectivity="flow")
        assert a.status == b.status and a.status.is_optimal
        assert (a.plan.J_rho, a.plan.period) == (b.plan.J_rho, b.plan.period)


def test_bad_connectivity_is_refused(case_study: mo.Instance) -> None:
    with pytest.raises(mo.OptionError, match="mixed, cuts, flow"):
        mo.solve(case_study, method="milp", connectivity="subtours")


@pytest.mark.parametrize(("observed", "upto", "expected_period"),
                         [(None, 7, 8), (frozenset({"gather"}), 7, 4)])
def test_any_observation_period_cut(case_study: mo.Instance, observed: frozenset[str] | None, upto: int,
                                    expected_period: int) -> None:
    """E = None cuts the interval whatever E is; a cut for an E rho does not have leaves rho alone."""
    prod = build_product(case_study, case_study.mission)
    model, _ = build_model(case_study, prod, {"rho": lifted_loop_graph(prod, 4)}, _bounds(case_study, prod, 16, 4))
    opt = make_solver("highs", time_limit=30, mip_gap=0, threads=1, verbose=False)
    add_observation_period_nogood(model, observed, 4, upto)
    assert run_solver(opt, "highs", model, verbose=False, time_limit=30).status == "optimal"
    assert round(pyo.value(model.period)) == expected_period


def test_multiplicity_layers_drop_a_loop_counted_twice_and_keep_it_once() -> None:
    """An m = 1 decoy loop, doubled and claimed with m = 2, satisfies the model without the
    layers constraint and violates it with; the m = 1 loop itself satisfies it."""
    inst = family("case_copies", 2)
    prod = build_product(inst, inst.mission)
    g = plain_loop_graph(prod)
    model, _ = build_model(inst, prod, {"xi": g}, _bounds(inst, prod, 16, 16))
    assert max(model.xi.multiplicity) >= 2
    opt = make_solver("highs", time_limit=30, mip_gap=0, threads=1, verbose=False)
    for k in model.xi.multiplicity:
        model.xi.multiplicity[k].fix(1 if k == 1 else 0)
    assert run_solver(opt, "highs", model, verbose=False, time_limit=30).status == "optimal"
    counts = {e: round(pyo.value(model.xi.loop_count[e])) for e in model.xi.loop_count}
    period = round(pyo.value(model.period))

    def fixed_model(layers: bool, rounds: int) -> pyo.ConcreteModel:
        m, _ = build_model(inst, prod, {"xi": g}, _bounds(inst, prod, 16, 16))
        if layers:
            add_multiplicity_layers(m, "xi", prod)
        for k in m.xi.multiplicity:
            m.xi.multiplicity[k].fix(1 if k == rounds else 0)
        for e, c in counts.items():
            m.xi.loop_count[e].fix(rounds * c)
        m.period.fix(period)
        return m

    status = {(lay, r): run_solver(opt, "highs", fixed_model(lay, r), verbose=False, time_limit=30).status
              for lay in (False, True) for r in (1, 2)}
    assert status[(False, 1)] == status[(True, 1)] == "optimal"
    assert status[(False, 2)] == "optimal"
    assert status[(True, 2)] == "infeasible"


def test_prefix_table_rows_are_the_cheapest_walks() -> None:
    """Against a brute force over all walks of up to 6 steps: same (entry, shown) rows reachable that
    way and never a dearer cost; each row's walk starts at an initial state, shows S, costs C."""
    inst = family("grid", 3, 0)
    prod = build_product(inst, inst.mission)
    table = prefix_table(prod)
    assert prefix_table(prod) is table  # cached on the product
    best: dict[tuple[int, frozenset[str]], int] = {}
    frontier = [(v, inst.observed(prod.ts_state(v)), 0) for v in prod.initial]
    for _ in range(7):
        nxt = []
        for v, shown, cost in frontier:
            if cost < best.get((v, shown), 10**9):
                best[(v, shown)] = cost
            for u in prod.succ[v]:
                nxt.append((u, shown | inst.observed(prod.ts_state(u)), cost + prod.weight(v, u)))
        frontier = nxt
    for key, cost in best.items():
        assert key in table.cost and table.cost[key] <= cost, key
    for (v, shown), cost in table.cost.items():
        walk = table.walk(v, shown)
        assert walk[0] in prod.initial and walk[-1] == v
        assert all(b in prod.succ[a] for a, b in zip(walk, walk[1:]))
        assert frozenset().union(*(inst.observed(prod.ts_state(x)) for x in walk)) == shown
        assert sum(prod.weight(a, b) for a, b in zip(walk, walk[1:])) == cost


@pytest.mark.parametrize(("cycle", "period", "run", "unrealisable"), [
    (["q0", "q2", "q1", "q0", "q2", "q1"], 8, "rho", True),  # only ordering: (q0 q2 q1)^2, period 4 not 8
    (["q0", "q2", "q1", "q0", "q1"], 6, "rho", False),  # primitive, weight 6
    (["q0", "q2", "q1", "q0", "q1"], 6, "xi", True),  # never visits recharge: no ratio for any gamma
    (["q0", "q2", "q3", "q0", "q1"], 8, "xi", False),  # the case study's decoy
])
def test_ts_period_vector_cut_only_when_no_ordering_works(case_study: mo.Instance, cycle: list[str], period: int,
                                                          run: str, unrealisable: bool) -> None:
    from milp_opacity.engines.lazy.cuts import unrealisable_period_vector
    from milp_opacity.engines.lazy.state import State

    prod = build_product(case_study, case_study.mission)
    g = lifted_loop_graph(prod, 8) if run == "rho" else plain_loop_graph(prod)
    model, _ = build_model(case_study, prod, {run: g}, _bounds(case_study, prod, 16, 8))
    b = getattr(model, run)
    for te in b.period_count:
        b.period_count[te].set_value(0)
    for a, c in zip(cycle, cycle[1:] + cycle[:1], strict=True):
        b.period_count[(a, c)].set_value(pyo.value(b.period_count[(a, c)]) + 1)
    assert (unrealisable_period_vector(case_study, model, run, period, 10_000, State()) is not None) is unrealisable
    if unrealisable:  # the cut removes exactly that vector
        z = {te: round(pyo.value(b.period_count[te])) for te in b.period_count if pyo.value(b.period_count[te]) > 0}
        add_period_nogood(model, run, z)
        for v in model.cut_vars.values():  # at z every up/down indicator is forced to 0 ...
            v.set_value(0)
        assert _violated(model.cuts) == 1  # ... and the no-good itself fails
        te = next(iter(z))  # one more use of one edge: its "up" indicator may be 1, all cuts hold
        b.period_count[te].set_value(z[te] + 1)
        model.cut_vars[1].set_value(1)
        assert _violated(model.cuts) == 0
