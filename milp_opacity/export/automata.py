"""Büchi automata and products in Spot's HOA format, and the ``export`` command.

The automata are the ones the solvers and the checker use (Spot's state-based Büchi
automata, :func:`milp_opacity.buchi.translate.buchi`), written by Spot.  The product
``T × B`` is written as a Spot automaton too: one state per reachable product state
``(q, b)`` (named so), plus a start state ``init`` whose edges read ``L(q0)`` (the
product convention of docs/semantics.md: the automaton reads ``L(q)`` on entering
``q``, the initial state included); the edge into ``(q', b')`` reads the full letter
``L(q')`` over the instance's propositions; acceptance is state-based Büchi on the
accepting product states.  Its language is the set of label words of the TS's runs
that satisfy the mission.
"""

from __future__ import annotations

from typing import Any

import spot
from spot import buddy

from milp_opacity.buchi.translate import buchi
from milp_opacity.errors import InstanceError
from milp_opacity.export.names import AUTOMATA, FORMATS  # noqa: F401 - FORMATS: re-exported
from milp_opacity.product.product import Product, build_product
from milp_opacity.ts.instance import Instance


def _mission_text(instance: Instance, which: str, gamma: str | None) -> str:
    if which == "phi":
        return instance._hoa_part() + f"({instance.formula})"
    if which in ("mission", "product"):
        return instance.mission
    g = gamma or instance.decoys[0]  # type: ignore[index]
    if g not in instance.decoys:  # type: ignore[operator]
        raise InstanceError(f"--gamma {g!r} is not a decoy candidate; candidates: {', '.join(instance.decoys)}")
    return instance.decoy_mission(g)


def product_automaton(prod: Product) -> spot.twa_graph:
    """The product as a Spot automaton (see the module docstring), its states named ``(q, b)``."""
    inst = prod.instance
    aut = spot.make_twa_graph(prod.automaton.aut.get_dict())
    aps = sorted(inst.propositions)  # type: ignore[arg-type]
    vars_ = {a: aut.register_ap(a) for a in aps}

    def letter(q: str) -> Any:
        b = buddy.bddtrue
        for a in aps:
            b &= buddy.bdd_ithvar(vars_[a]) if a in inst.label(q) else buddy.bdd_nithvar(vars_[a])
        return b

    aut.set_buchi()
    aut.prop_state_acc(True)
    n = prod.num_states
    aut.new_states(n + 1)
    start = n
    aut.set_init_state(start)
    for v in prod.initial:
        aut.new_edge(start, v, letter(inst.initial))
    for u, v in prod.edges():
        aut.new_edge(u, v, letter(prod.ts_state(v)), [0] if u in prod.accepting else [])
    aut.set_state_names([f"({q},{b})" for q, b in prod.nodes] + ["init"])
    return aut


def hoa(instance: Instance, which: str = "mission", gamma: str | None = None) -> str:
    """HOA text of ``which``: ``phi`` (φ alone: re-importable with ``--mission-hoa``), ``mission``
    (B(φ ∧ GF π)), ``decoy`` (B(φ ∧ GF π ∧ GF γ)), ``product`` / ``decoy-product`` (T × those)."""
    if which not in AUTOMATA:
        raise InstanceError(f"automaton {which!r}: choose one of {', '.join(AUTOMATA)}")
    text = _mission_text(instance, which, gamma)
    if which.endswith("product"):
        return product_automaton(build_product(instance, text)).to_str("hoa") + "\n"
    return buchi(text).to_hoa()


def export_text(instance: Instance, fmt: str, which: str = "mission", gamma: str | None = None) -> str:
    import json

    import yaml

    from milp_opacity.export import graphfiles

    if fmt == "hoa":
        return hoa(instance, which, gamma)
    if fmt == "graphml":
        return graphfiles.graphml_text(instance)
    if fmt == "node-link":
        return json.dumps(graphfiles.node_link(instance), indent=2) + "\n"
    if fmt == "json":
        return json.dumps(instance.to_dict(), indent=2) + "\n"
    from milp_opacity.ts.io import InstanceDumper

    return yaml.dump(instance.to_dict(), Dumper=InstanceDumper, sort_keys=False, default_flow_style=None, allow_unicode=True)
