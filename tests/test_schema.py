"""The instance JSON Schema: made from the loader's key lists, accepts every bundled model, rejects bad structure."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

import milp_opacity as mo
from milp_opacity.cli import main
from milp_opacity.schema import FIELDS, instance_schema
from milp_opacity.ts import io as ts_io
from milp_opacity.ts.instance import OBSERVATION_MODELS
from tests.conftest import MODELS
from tests.test_bad_input import CASES, materialize

jsonschema = pytest.importorskip("jsonschema")

# the bad-input cases the schema must reject: their fault is the file's structure (keys, value types)
STRUCTURAL = {"initial_missing", "missing_key", "unknown_key", "states_not_mapping", "label_not_a_list",
              "list_not_mapping", "empty_file", "weight_zero", "weight_negative", "weight_inf", "weight_nan",
              "weight_not_integer", "weight_not_a_number", "ltl_empty"}
# well-formed files whose fault needs the whole instance (declared states, known propositions, Γ, Spot): the loader's
SEMANTIC = {"formula_misspelt_ap", "observable_misspelt_ap", "decoys_misspelt_ap", "decoys_observable_ap",
            "optimize_not_in_pi", "edge_to_undeclared_state", "edge_from_undeclared_state", "initial_not_declared",
            "initial_misspelt", "ltl_unparsable", "gamma_empty_only_pi_unobservable",
            "gamma_empty_nothing_unobservable", "gamma_empty_explicit", "observable_unobservable_overlap"}
NOT_PARSED = {"not_yaml", "not_json", "binary_file", "missing_file", "directory"}  # never reach a schema


def _validator() -> object:
    schema = instance_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_schema_is_a_valid_draft_2020_12_schema() -> None:
    assert instance_schema()["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    _validator()


def test_the_schema_has_exactly_the_loaders_keys() -> None:
    """One definition per key the loader knows (io.REQUIRED + io.OPTIONAL), none other: they cannot drift."""
    schema = instance_schema()
    assert set(FIELDS) == set(ts_io.KNOWN) == set(schema["properties"])
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) | {"formula"} == set(ts_io.REQUIRED)
    assert {"required": ["formula"]} in schema["anyOf"] and {"required": ["mission_hoa"]} in schema["anyOf"]
    assert schema["properties"]["observation"]["enum"] == list(OBSERVATION_MODELS)


@pytest.mark.parametrize("path", sorted(MODELS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_bundled_model_is_valid(path: Path) -> None:
    data = yaml.safe_load(path.read_text())
    errors = [e.message for e in _validator().iter_errors(data)]
    assert not errors, errors


def test_saved_instances_are_valid(tmp_path: Path) -> None:
    """What save_instance writes (positions, node ids, declared propositions) passes, as YAML and as JSON."""
    import networkx as nx

    g = nx.grid_2d_graph(2, 2)
    g.nodes[(1, 1)]["aps"] = ["upload"]
    g.nodes[(0, 1)]["aps"] = ["gather"]
    g.nodes[(1, 0)]["aps"] = ["dock"]
    inst = mo.Instance.from_networkx(g, initial=(0, 0), formula="GF gather", optimize="upload",
                                     observable=["gather", "upload"], default_weight=1, pos={n: n for n in g})
    mo.save_instance(inst, tmp_path / "grid.yaml")
    assert not list(_validator().iter_errors(yaml.safe_load((tmp_path / "grid.yaml").read_text())))
    assert not list(_validator().iter_errors(json.loads(json.dumps(inst.to_dict()))))


def test_a_mission_automaton_may_stand_for_the_formula() -> None:
    data = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    del data["formula"]
    v = _validator()
    assert list(v.iter_errors(data))  # neither formula nor mission_hoa
    data["mission_hoa"] = "mission.hoa"
    assert not list(v.iter_errors(data))


def test_every_bad_input_case_is_classified() -> None:
    """A new bad-input case must be put in one of the sets above (so the schema's reach is decided, not drifted)."""
    ids = {c.id for c in CASES}
    assert ids == STRUCTURAL | SEMANTIC | NOT_PARSED
    assert not (STRUCTURAL & SEMANTIC) and not (STRUCTURAL & NOT_PARSED) and not (SEMANTIC & NOT_PARSED)


@pytest.mark.parametrize("case", [c for c in CASES if c.id in STRUCTURAL | SEMANTIC], ids=lambda c: c.id)
def test_bad_inputs_structural_ones_rejected(case, tmp_path: Path) -> None:
    """Structural faults fail the schema; the others pass it (and the loader still rejects them, unchanged)."""
    path = materialize(case, tmp_path)
    data = yaml.safe_load(path.read_text())
    errors = list(_validator().iter_errors(data))
    assert bool(errors) == (case.id in STRUCTURAL), [e.message for e in errors]
    with pytest.raises(case.error):
        mo.load_instance(path)


def test_the_schema_command_prints_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out) == instance_schema()
