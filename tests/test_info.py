"""``milp_opacity.info``: the sizes ``milp-opacity info`` reports, as an API."""

from __future__ import annotations

import milp_opacity as mo
from milp_opacity.info import format_info, instance_info
from milp_opacity.product.product import build_product


def test_info_reports_what_the_solvers_build(case_study: mo.Instance) -> None:
    inst = case_study.with_options(observation="sequence")
    info = instance_info(inst, file="x.yaml")
    assert [e["gamma"] for e in info["automata"]] == [None, *inst.decoys]
    assert info["automata"][0]["product"] == build_product(inst, inst.mission).sizes()
    assert all("synthesizer" in e for e in info["automata"][1:])
    assert info["sequence_coupling"]["decoy_product"]["states"] > 0 and info["bigram_lift"]["states"] > 0
    lines = format_info(info)
    assert lines[0] == f"instance: {inst.name} (x.yaml)" and any("sequence coupling" in line for line in lines)


def test_info_without_synthesizers_skips_them(case_study: mo.Instance) -> None:
    info = instance_info(case_study.with_options(observation="sequence"), synthesizer=False)
    assert not any("synthesizer" in e for e in info["automata"]) and "sequence_coupling" not in info
    assert not any(line.startswith("bipartite") for line in format_info(info))
