"""Proposition names that Spot would read as operators (once a wrong answer).

``Fuel`` is ``F uel`` to Spot, ``Xcharge`` is ``X charge``, ``false`` is the constant:
before the fix every method answered ``infeasible`` on the renamed case study and
``check`` rejected the correct plan.  Each name must reach Spot as the proposition
(docs/semantics.md, "Proposition names in formulas").
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

import milp_opacity as mo
from milp_opacity.buchi.translate import buchi, formula_aps, quote_names
from milp_opacity.cli import main

ROOT = Path(__file__).resolve().parent.parent
CASE = yaml.safe_load((ROOT / "models" / "case_study.yaml").read_text())
METHODS = ["milp", "reference", "enumeration"]


def renamed(names: dict[str, str], formula: str) -> dict[str, Any]:
    """The case study with propositions renamed and the given formula text."""
    d = copy.deepcopy(CASE)
    d.pop("expected")
    d["states"] = {q: [names.get(a, a) for a in aps] for q, aps in d["states"].items()}
    d["observable"] = [names.get(a, a) for a in d["observable"]]
    d["optimize"] = names.get(d["optimize"], d["optimize"])
    d["decoys"] = [names.get(a, a) for a in d["decoys"]]
    d["formula"] = formula
    return d


RENAMINGS = [
    pytest.param({"recharge": "Fuel"}, "GF gather & GF upload", id="decoy_Fuel"),
    pytest.param({"recharge": "Fuel", "gather": "Gate", "upload": "Xcharge"}, "GF Gate & GF Xcharge",
                 id="Fuel_Gate_Xcharge_bare"),
    pytest.param({"recharge": "Fuel", "gather": "Gate", "upload": "Xcharge"}, 'GF "Gate" & GF "Xcharge"',
                 id="Fuel_Gate_Xcharge_quoted"),
    pytest.param({"recharge": "false", "gather": "F", "upload": "true"}, 'GF "F" & GF "true"', id="false_F_true"),
    pytest.param({"recharge": "U", "gather": "GF", "upload": "X"}, 'G F "GF" & G F "X"', id="U_GF_X"),
    pytest.param({"recharge": "W", "gather": "M", "upload": "R"}, 'GF "M" & GF "R"', id="W_M_R"),
    # Spot prints the proposition V bare and reads it back as the release operator (found by tests/test_hostile.py)
    pytest.param({"recharge": "Fuel", "gather": "Xcharge", "upload": "V"}, 'GF Xcharge & GF "V"', id="V"),
]


@pytest.mark.parametrize("names, formula", RENAMINGS)
@pytest.mark.parametrize("method", METHODS)
def test_operator_like_names_solve_like_the_case_study(method: str, names: dict[str, str], formula: str) -> None:
    inst = mo.Instance(**renamed(names, formula))
    res = mo.solve(inst, method)
    assert res.status.is_optimal, res.message
    assert res.objective == 4 and res.plan is not None and res.plan.period == 8
    assert res.certificate is not None and res.certificate.ok
    assert res.plan.gamma == names.get("recharge", "recharge")
    assert res.J_star == 4


def test_check_accepts_the_plan_on_renamed_instance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    names = {"recharge": "Fuel", "gather": "Gate", "upload": "Xcharge"}
    path = tmp_path / "renamed.yaml"
    path.write_text(yaml.safe_dump(renamed(names, "GF Gate & GF Xcharge")))
    out = tmp_path / "result.json"
    assert main(["solve", str(path), "--out", str(out), "-q"]) == 0
    assert json.loads(out.read_text())["objective"] == 4
    assert main(["check", str(path), str(out)]) == 0
    assert "certificate: OK" in capsys.readouterr().out


def test_formula_keeps_user_text_and_spot_sees_the_propositions() -> None:
    inst = mo.Instance(**renamed({"gather": "Gate", "upload": "Xcharge"}, "GF Gate & GF Xcharge"))
    assert inst.formula == "GF Gate & GF Xcharge"  # round-trips as written
    assert inst.spot_formula == 'GF "Gate" & GF "Xcharge"'
    assert set(formula_aps(inst.mission)) == {"Gate", "Xcharge"}
    assert set(buchi(inst.decoy_mission("recharge")).aps) == {"Gate", "Xcharge", "recharge"}
    assert mo.Instance(**inst.to_dict()).spot_formula == inst.spot_formula


def test_words_that_name_nothing_keep_spots_meaning() -> None:
    # no proposition "GFa": the word is G F a, as in Spot
    assert quote_names("GFa & Fuel", {"a", "uel"}) == "GFa & Fuel"
    assert quote_names("GFa & Fuel", {"a", "Fuel"}) == 'GFa & "Fuel"'
    assert quote_names('"Fuel" U x2y', {"Fuel", "x2y"}) == '"Fuel" U x2y'


@pytest.mark.parametrize("name, formula, fragment", [
    ("false", "GF false & GF upload", '"false" (in double quotes)'),
    ("true", "true", "or 1 for the constant"),
    ("F", "F gather", "or <> for the operator"),
    ("GF", "GF gather", "separate the operators"),
    ("U", "gather U upload", "rename the proposition"),
])
def test_bare_operator_word_that_is_also_a_name_is_refused(name: str, formula: str, fragment: str) -> None:
    d = renamed({"recharge": name}, formula)
    with pytest.raises(mo.FormulaError, match="both Spot's") as info:
        mo.Instance(**d)
    assert fragment in str(info.value)


def test_unknown_word_split_by_spot_is_explained() -> None:
    d = renamed({"recharge": "fuel"}, "GF Fuel & GF upload")
    with pytest.raises(mo.FormulaError, match="mentions 'uel'.*Spot reads the word 'Fuel' as F uel"):
        mo.Instance(**d)
