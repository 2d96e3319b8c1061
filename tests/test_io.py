"""Instance files: YAML/JSON round trips, the networkx bridge, atomic saves."""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx
import pytest
import yaml

import milp_opacity as mo
from milp_opacity.ts.io import KNOWN, instance_from_dict

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def test_case_study_loads(case_study: mo.Instance) -> None:
    assert case_study.name == "case_study"
    assert case_study.initial == "q0"
    assert case_study.num_states == 4 and case_study.num_edges == 6
    assert case_study.label("q1") == {"upload"} and case_study.label("q0") == frozenset()
    assert case_study.weight("q0", "q2") == 2
    assert case_study.observable == {"gather", "upload"}
    assert case_study.unobservable == {"recharge"}
    assert case_study.decoys == ("recharge",)
    assert case_study.observation == "set"
    assert case_study.mission == "(GF gather & GF upload) & GF upload"
    assert case_study._cache["expected"]["J_rho"] == 4


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
def test_round_trip(case_study: mo.Instance, tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"copy{suffix}"
    mo.save_instance(case_study, path)
    assert not list(tmp_path.glob("*.tmp")), "the temporary file of the atomic save was left behind"
    if suffix == ".json":
        json.loads(path.read_text())  # real JSON, not YAML
    again = mo.load_instance(path)
    assert again.to_dict() == case_study.to_dict()
    assert again._cache.get("expected") == case_study._cache.get("expected")
    # and once more: saving is stable
    path2 = tmp_path / f"copy2{suffix}"
    mo.save_instance(again, path2)
    assert path2.read_text() == path.read_text()


def test_round_trip_keeps_optional_fields(tmp_path: Path) -> None:
    data = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    data.update(
        description="a copy", propositions=["gather", "recharge", "upload", "idle"],
        unobservable=["recharge", "idle"], observation="sequence", decoys=["recharge", "idle"],
    )
    inst = instance_from_dict(data, "x.yaml")
    assert inst.propositions == {"gather", "recharge", "upload", "idle"}
    assert inst.decoys == ("recharge", "idle")
    path = tmp_path / "opt.yaml"
    mo.save_instance(inst, path)
    again = mo.load_instance(path)
    assert again.to_dict() == inst.to_dict()
    assert again._cache["description"] == "a copy"
    assert again.observation == "sequence"


def test_json_file_and_yaml_reader_agree(tmp_path: Path) -> None:
    data = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    (tmp_path / "cs.json").write_text(json.dumps(data))
    (tmp_path / "cs_json_content.yaml").write_text(json.dumps(data))  # YAML reads JSON too
    a, b = mo.load_instance(tmp_path / "cs.json"), mo.load_instance(tmp_path / "cs_json_content.yaml")
    assert a.to_dict() | {"name": "x"} == b.to_dict() | {"name": "x"}
    assert a.name == "case_study"  # from the file's name key, not its file name


def test_name_defaults_to_file_stem(tmp_path: Path) -> None:
    data = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    del data["name"]
    (tmp_path / "my_map.yaml").write_text(yaml.safe_dump(data))
    assert mo.load_instance(tmp_path / "my_map.yaml").name == "my_map"


def test_integral_float_weight_accepted(tmp_path: Path) -> None:
    data = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    data["edges"][0][2] = 1.0
    inst = instance_from_dict(data)
    assert inst.weight("q0", "q1") == 1 and isinstance(inst.weight("q0", "q1"), int)


def test_known_keys_are_documented() -> None:
    doc = (ROOT / "docs" / "instance_format.md").read_text()
    for key in KNOWN:
        assert f"`{key}`" in doc, f"key {key!r} is not documented in docs/instance_format.md"


def test_every_model_file_loads_and_is_documented() -> None:
    readme = (MODELS / "README.md").read_text()
    files = sorted(MODELS.glob("*.yaml")) + sorted(MODELS.glob("*.json"))
    assert files
    for path in files:
        mo.load_instance(path)
        assert path.name in readme, f"models/{path.name} is not listed in models/README.md"


# ---------------------------------------------------------------------------
# networkx


def test_from_networkx_round_trip(case_study: mo.Instance) -> None:
    g = case_study.graph()
    assert g.number_of_nodes() == 4 and g["q0"]["q2"]["weight"] == 2
    again = mo.Instance.from_networkx(
        g, initial="q0", formula=case_study.formula, optimize="upload", observable=["gather", "upload"],
    )
    assert again.edges == case_study.edges  # same edges and weights (networkx may order them differently)
    a, b = again.to_dict(), case_study.to_dict()
    assert {k: v for k, v in a.items() if k != "edges"} == {k: v for k, v in b.items() if k != "edges"}


def test_from_networkx_custom_attributes() -> None:
    g = nx.DiGraph(name="grid")
    g.add_node(0, ap=[])
    g.add_node(1, ap="upload")  # a single AP as a string
    g.add_node(2, ap=["gather", "recharge"])  # several APs per state
    g.add_edge(0, 1, t=1)
    g.add_edge(1, 0, t=1)
    g.add_edge(0, 2, t=3)
    g.add_edge(2, 0, t=3)
    inst = mo.Instance.from_networkx(
        g, initial=0, formula="GF gather", optimize="upload", observable=["gather"],
        ap_attr="ap", weight_attr="t",
    )
    assert inst.name == "grid"
    assert inst.states == {"0": frozenset(), "1": {"upload"}, "2": {"gather", "recharge"}}
    assert inst.weight("0", "2") == 3
    assert inst.decoys == ("recharge",)  # default: unobservable APs except optimize


def test_from_networkx_rejects_bad_graphs() -> None:
    g = nx.DiGraph()
    g.add_node("a", aps=["p"])
    g.add_node("b", aps=["q"])
    g.add_edge("a", "b")
    with pytest.raises(mo.InstanceError, match="edge a -> b has no 'weight' attribute"):
        mo.Instance.from_networkx(g, initial="a", formula="true", optimize="p", observable=[])
    with pytest.raises(mo.InstanceError, match="multigraph"):
        mo.Instance.from_networkx(nx.MultiDiGraph(g), initial="a", formula="true", optimize="p", observable=[])
    g["a"]["b"]["weight"] = 0.5
    with pytest.raises(mo.InstanceError, match="not an integer"):
        mo.Instance.from_networkx(g, initial="a", formula="true", optimize="p", observable=[])


def _full_path(inst: mo.Instance, changes: dict) -> mo.Instance:
    d = inst.to_dict()
    d.update(changes)
    return mo.Instance(**d)


@pytest.mark.parametrize("seed", range(40))
def test_with_options_keeps_the_states_and_checks_the_mission_like_a_new_instance(seed: int) -> None:
    """``with_options`` on mission fields skips re-validating states and edges; what it returns (or the error it
    raises) is what a new instance from ``to_dict()`` with the changes gives."""
    import random

    from milp_opacity.ts.generators import random_instance

    rng = random.Random(seed)
    inst = random_instance(seed, n_states=rng.randrange(3, 8), n_aps=rng.randrange(3, 5))
    props = sorted(inst.propositions)
    before = inst.to_dict()
    options = [{"observation": "sequence"}, {"observation": "set"}, {"observation": "both"},
               {"formula": "GF " + rng.choice(props)}, {"formula": "G F ("}, {"formula": "GF nosuch"},
               {"optimize": rng.choice(props)}, {"decoys": [rng.choice(props)]}, {"decoys": []},
               {"optimize": rng.choice(props), "decoys": [rng.choice(props)], "observation": "sequence"}]
    for changes in options:
        try:
            want = _full_path(inst, changes)
        except mo.OpacityError as exc:
            with pytest.raises(type(exc)) as got:
                inst.with_options(**changes)
            assert str(got.value) == str(exc)
            continue
        got_inst = inst.with_options(**changes)
        assert got_inst.to_dict() == want.to_dict() and got_inst.content_hash() == want.content_hash()
        assert got_inst.unobservable == want.unobservable and got_inst.decoys == want.decoys
    assert inst.to_dict() == before  # the original is untouched (the copies share its states and edges)
