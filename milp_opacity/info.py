"""What ``milp-opacity info`` reports about an instance: its TS, its automata and products, the synthesizers (the
paper's bipartite ones and the station graph the default engine decides on) and,
for the ``sequence`` model, the coupling structures the MILP builds (docs/formulation.md, "Inspecting it")."""

from __future__ import annotations

from typing import Any

from milp_opacity.errors import OpacityError
from milp_opacity.ts.instance import Instance


def _listing(items: Any) -> str:
    items = sorted(items)
    return "{" + ", ".join(items) + "}"


def _synthesizer_sizes(instance: Instance, gamma: str) -> dict[str, Any] | str:
    """Sizes of the bipartite synthesizer, or why it cannot be built for this instance."""
    from milp_opacity.synthesizer.bipartite import build_synthesizer

    try:
        return dict(build_synthesizer(instance, gamma).sizes())
    except OpacityError as exc:
        return f"not available: {exc}"


def instance_info(instance: Instance, *, file: str | None = None, synthesizer: bool = True) -> dict[str, Any]:
    """Sizes of everything the solvers build for ``instance`` (``synthesizer=False``: skip the synthesizers, bipartite and
    station, and the sequence coupling, which can be large), as a JSON-ready dict."""
    from milp_opacity.buchi.translate import buchi
    from milp_opacity.product.product import build_product

    missions = [("phi & GF pi", None, instance.mission)] + [
        (f"phi & GF pi & GF {g}", g, instance.decoy_mission(g)) for g in instance.decoys
    ]
    automata = []
    for label, gamma, formula in missions:
        aut = buchi(formula)
        prod = build_product(instance, formula)
        entry: dict[str, Any] = {
            "mission": label, "gamma": gamma, "formula": formula,
            "buchi": {"states": aut.num_states, "edges": aut.num_edges, "accepting": len(aut.accepting)},
            "product": prod.sizes(),
        }
        if gamma is not None and synthesizer:
            entry["synthesizer"] = _synthesizer_sizes(instance, gamma)
        automata.append(entry)
    info: dict[str, Any] = {
        "name": instance.name,
        "file": file,
        "states": instance.num_states,
        "edges": instance.num_edges,
        "initial": instance.initial,
        "propositions": sorted(instance.propositions),
        "observable": sorted(instance.observable),
        "unobservable": sorted(instance.unobservable),
        "optimize": instance.optimize,
        "decoys": list(instance.decoys),
        "observation": instance.observation,
        "formula": instance.formula,
        "mission_hoa": instance.mission_hoa is not None,
        "automata": automata,
    }
    if synthesizer:
        from milp_opacity.synthesizer.report import station_report

        info["station_synthesizer"] = station_report(instance)
    if instance.observation == "sequence" and synthesizer:
        from milp_opacity.engines.sequence.relaxation import LIFT_MAX_STATES
        from milp_opacity.reduce.letter_history import lift_history
        from milp_opacity.synthesizer.word import coupling_sizes

        info["sequence_coupling"] = coupling_sizes(instance)
        lift = lift_history(instance, 2, max_states=LIFT_MAX_STATES)
        info["bigram_lift"] = None if lift is None else {
            "states": lift.instance.num_states, "edges": lift.instance.num_edges, "bigrams": len(lift.grams)}
    return info


def format_info(info: dict[str, Any]) -> list[str]:
    """The lines ``milp-opacity info`` prints for :func:`instance_info`'s dict."""
    out = [f"instance: {info['name']} ({info['file']})",
           f"transition system: {info['states']} states, {info['edges']} edges, initial {info['initial']}",
           f"propositions: {_listing(info['propositions'])}",
           f"  observable:   {_listing(info['observable'])}",
           f"  unobservable: {_listing(info['unobservable'])}",
           f"  optimize pi:  {info['optimize']}",
           f"  decoys Gamma: {_listing(info['decoys'])}",
           f"observation model: {info['observation']}",
           f"formula phi: {info['formula']}" + ("  (and the HOA mission automaton)" if info["mission_hoa"] else "")]
    automata = info["automata"]
    width = max(len(e["mission"]) for e in automata)
    out.append("Büchi automata (Spot, state-based) and products T x B (reachable part):")
    for e in automata:
        b, p = e["buchi"], e["product"]
        out.append(f"  {e['mission']:<{width}}  Büchi {b['states']} states / {b['edges']} edges / {b['accepting']} "
                   f"accepting;  product {p['states']} states / {p['edges']} edges / {p['accepting']} accepting")
    if any("synthesizer" in e for e in automata[1:]):
        out.append("bipartite synthesizers:")
        for e in automata[1:]:
            s = e["synthesizer"]
            shown = s if isinstance(s, str) else ", ".join(f"{k} {v}" for k, v in s.items())
            out.append(f"  gamma = {e['gamma']}: {shown}")
    if "station_synthesizer" in info:
        from milp_opacity.synthesizer.report import format_station_report

        out += format_station_report(info["station_synthesizer"], info["observation"])
    if "sequence_coupling" in info:
        c = info["sequence_coupling"]
        d, o, pp = c["decoy_product"], c["observer"], c["prefix_pairs"]
        out.append("sequence coupling (method milp: the decoy's word products):")
        out.append(f"  decoy product T x B(phi & GF pi & GF observable): {d['states']} states / {d['edges']} edges")
        out.append(f"  observer of rho from q0: {o['Y']} Y-states, {o['Z']} Z-states, {o['edges']} letter edges"
                   + ("" if c["complete"] else " (exploration stopped at its limit)"))
        if pp is not None:
            out.append(f"  prefix pairs (decoy state, observer state) with equal words: {pp['states']} states / "
                       f"{pp['edges']} edges (each loop word adds its positions)")
        lift = info["bigram_lift"]
        out.append("  bigram lift (the set model that also sees recurring letter pairs, docs/formulation.md step 0 "
                   "(e)): " + (f"{lift['states']} states / {lift['edges']} edges, {lift['bigrams']} gram "
                               "propositions" if lift else "above its size cap, not built"))
    return out
