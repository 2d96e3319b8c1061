"""What ``milp-opacity info`` says about the station synthesizer (:mod:`milp_opacity.synthesizer.stations`)."""

from __future__ import annotations

from typing import Any

from milp_opacity.errors import OpacityError
from milp_opacity.synthesizer.stations import station_synthesizer
from milp_opacity.ts.instance import Instance

ENGINE_LINE = {
    "set": "  this is the graph the default engine (method milp, formulation stations) decides on: its periods, "
           "observations and decoys are walks on these arcs (docs/stations.md)",
    "sequence": "  the default engine decides the set relaxations of this sequence instance on it (step 0); the "
                "sequence intruder also sees the order of the letters, which it does not record",
}
NAMES_SHOWN = 12
ARCS_SHOWN = 6


def station_report(instance: Instance) -> dict[str, Any] | str:
    """The station synthesizer as JSON (sizes, Y/Z states, arcs, and per decoy candidate its stations), or why the
    station reduction refuses this instance (then the default engine gives way to the lifted formulation)."""
    try:
        syn = station_synthesizer(instance)
    except OpacityError as exc:
        return f"not available: {exc}"
    out = syn.to_dict()
    del out["gamma"], out["gamma_stations"]
    out["decoys"] = {g: list(station_synthesizer(instance, g, graph=syn.graph).gamma_stations)
                     for g in instance.decoys}
    return out


def _names(states: list[str]) -> str:
    more = f", … (+{len(states) - NAMES_SHOWN})" if len(states) > NAMES_SHOWN else ""
    return "{" + ", ".join(states[:NAMES_SHOWN]) + more + "}"


def format_station_report(report: dict[str, Any] | str, observation: str = "set") -> list[str]:
    """The lines ``info`` prints for :func:`station_report` (``observation``: the instance's model)."""
    head = "station synthesizer (the set intruder's synthesizer, exact for every weight):"
    if isinstance(report, str):
        return [head, f"  {report}"]
    s = report["sizes"]
    out = [head,
           f"  {s['Y']} Y-states (stations showing an observable proposition), {s['Z']} Z-states (other stations), "
           f"{s['arcs']} arcs (stretches through the {s['unlabelled_states']} unlabelled states, by "
           f"{s['empty_word_classes']} empty-word classes)",
           f"  weight sets: {s['weight_set_terms']} terms in all ({s['infinite_weight_sets']} infinite sets, "
           f"{s['weight_set_bits']} bits)",
           f"  Y: {_names(report['Y'])}",
           f"  Z: {_names(report['Z'])}"]
    arcs = report["arcs"]
    for a in arcs[:ARCS_SHOWN]:
        out.append(f"    {a['src']} -> {a['dst']} (class {a['class']}): weights {a['weights']}")
    if s["arcs"] > ARCS_SHOWN:
        out.append(f"    … {s['arcs'] - ARCS_SHOWN} more arcs (all of them{'' if report['arcs_complete'] else ', up to a cap,'}"
                   " in info --json)")
    for g, holders in report["decoys"].items():
        out.append(f"  gamma = {g}: {len(holders)} station(s) {_names(holders)} (its decoy walks the same graph, "
                   "counting visits to them)")
    out.append(ENGINE_LINE.get(observation, ENGINE_LINE["set"]))
    return out
