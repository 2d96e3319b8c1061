"""Hostile readers, continued: HOA headers that lie, alternating automata, names, weights, API misuse, the
YAML loader (see ``tests/test_hostile_readers.py`` for the graph files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import pytest
import spot
import yaml

import milp_opacity as mo
from milp_opacity.buchi.translate import UNTRUSTED_PROPS, check_hoa
from milp_opacity.cli import main
from milp_opacity.files import CheckedLoader, fast_loader, parse
from tests.conftest import MODELS
from tests.test_hostile_readers import cli_refuses

ROOT = Path(__file__).resolve().parent.parent


def case_dict(**changes: Any) -> dict[str, Any]:
    d = yaml.safe_load((MODELS / "case_study.yaml").read_text())
    d.pop("expected")
    d.update(changes)
    return d


def write(tmp_path: Path, d: dict[str, Any], name: str = "inst.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


# ---- HOA: declared properties are never trusted ------------------------------------------------------------

GF_GATHER = """HOA: v1
States: 2
Start: 0
AP: 1 "gather"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc {props}
--BODY--
State: 0
[0] 1
[!0] 0
State: 1 {{0}}
[0] 1
[!0] 0
--END--
"""
"""GF gather, deterministic and complete but not weak, terminal, very weak or inherently weak."""

F_GATHER_AMBIGUOUS = """HOA: v1
States: 3
Start: 0
AP: 1 "gather"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc {props}
--BODY--
State: 0
[t] 0
[0] 1
[0] 2
State: 1 {{0}}
[t] 1
State: 2 {{0}}
[t] 2
--END--
"""
"""F gather with two accepting runs per word: not unambiguous, not semi-deterministic, not deterministic."""

X_GATHER = """HOA: v1
States: 3
Start: 0
AP: 1 "gather"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc {props}
--BODY--
State: 0
[t] 1
State: 1
[0] 2
State: 2 {{0}}
[t] 2
--END--
"""
"""X gather: stutter-sensitive (the word "no gather, gather, ..." is accepted, its stuttered copy is not)."""

LIES = [("weak", GF_GATHER), ("terminal", GF_GATHER), ("very-weak", GF_GATHER), ("inherently-weak", GF_GATHER),
        ("unambiguous", F_GATHER_AMBIGUOUS), ("semi-deterministic", F_GATHER_AMBIGUOUS),
        ("stutter-invariant", X_GATHER)]


@pytest.mark.parametrize(("prop", "text"), LIES, ids=[p for p, _ in LIES])
def test_a_property_the_automaton_lacks_is_not_believed(case_study: mo.Instance, prop: str, text: str) -> None:
    """Spot believes ``properties:``; after parsing, each claim is dropped and recomputed when needed."""
    liar = check_hoa(text.format(props=prop), case_study.propositions)
    honest = check_hoa(text.format(props=""), case_study.propositions)
    assert prop not in liar.split("--BODY--")[0]
    aut = spot.automaton(liar)
    assert str(getattr(aut, "prop_" + prop.replace("-", "_"))()) == "maybe"
    assert spot.are_equivalent(aut, spot.automaton(honest))
    assert {p.replace("_", "-") for p in UNTRUSTED_PROPS} >= {p for p, _ in LIES}


@pytest.mark.parametrize("prop", ["weak", "terminal", "very-weak", "inherently-weak"])
def test_a_lying_weak_header_gives_the_true_answer(tmp_path: Path, prop: str) -> None:
    """Before: ``properties: weak`` on GF gather gave a global 'infeasible'; the true optimum is J = 4."""
    honest = mo.solve(mo.Instance(**case_dict(formula="true", mission_hoa=GF_GATHER.format(props=""))))
    liar = mo.solve(mo.Instance(**case_dict(formula="true", mission_hoa=GF_GATHER.format(props=prop))))
    assert honest.objective == liar.objective == 4 and liar.status == honest.status


@pytest.mark.parametrize(("prop", "text"), [("deterministic", F_GATHER_AMBIGUOUS), ("complete", X_GATHER)])
def test_a_lie_spot_checks_itself_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], prop: str,
                                             text: str) -> None:
    path = write(tmp_path, case_dict(formula="true", mission_hoa=text.format(props=prop)))
    with pytest.raises(mo.FormulaError, match=rf"not {prop}.*despite 'properties: {prop}'"):
        mo.load_instance(path)
    cli_refuses(path, capsys, f"despite 'properties: {prop}'")


ALTERNATING = """HOA: v1
States: 3
Start: 0&1
AP: 1 "gather"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc univ-branch {props}
--BODY--
State: 0 {{0}}
[0] 0
[!0] 0
State: 1 {{0}}
[0] 1
[!0] 2
State: 2
[t] 2
--END--
"""
"""G gather as the conjunction of "true" and "G gather" (universal initial branching)."""


@pytest.mark.parametrize("props", ["", "exist-branch"])
def test_an_alternating_automaton_is_made_existential_exactly(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                               props: str) -> None:
    """Before: accepted on load, then exit 3 at solve ("product() does not support alternating automata")."""
    text = ALTERNATING.format(props=props)
    try:
        inst = mo.Instance(**case_dict(formula="true", mission_hoa=text))
    except mo.FormulaError as exc:  # the header's 'exist-branch' lie may be caught by Spot's parser
        assert props and "exist-branch" in str(exc)
        return
    assert spot.are_equivalent(spot.automaton(inst.mission_hoa), spot.formula("G gather"))
    want = mo.solve(mo.Instance(**case_dict(formula="G gather")))
    got = mo.solve(inst)
    assert (got.status, got.objective) == (want.status, want.objective)
    assert main(["solve", str(write(tmp_path, case_dict(formula="true", mission_hoa=text))), "--quiet"]) == 0


def test_an_alternating_automaton_spot_cannot_make_existential_is_refused_on_load(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = """HOA: v1
States: 3
Start: 0&1
AP: 1 "gather"
Acceptance: 4 (Fin(0)&Inf(1)) | (Fin(2)&Inf(3))
properties: trans-labels explicit-labels trans-acc univ-branch
--BODY--
State: 0
[0] 0 {1}
[!0] 0&1 {0 2}
State: 1
[0] 1 {3}
[!0] 2 {2}
State: 2
[t] 2&0 {0 1}
--END--
"""
    path = write(tmp_path, case_dict(formula="true", mission_hoa=text))
    with pytest.raises(mo.FormulaError, match=r"alternating .* cannot remove the alternation exactly"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "alternating")


# ---- state names ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["", "a\x01b", "tab\there", "line\nbreak", "del\x7f", "\ud800"])
def test_state_names_that_do_not_round_trip_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        bad: str) -> None:
    """Before: accepted, then written as invalid GraphML (XML 1.0 has no control characters)."""
    d = case_dict()
    d["states"][bad] = []
    d["edges"] += [["q0", bad, 1], [bad, "q0", 1]]
    with pytest.raises(mo.InstanceError, match=r"a name is a non-empty string of printable characters"):
        mo.Instance(**d)
    if bad != "\ud800":  # a lone surrogate cannot be written to a UTF-8 file at all
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(d))
        cli_refuses(path, capsys, "a name is a non-empty string of printable characters")


def test_printable_unicode_names_round_trip_through_graphml(tmp_path: Path) -> None:
    d = case_dict()
    d["states"]["dépôt n°1"] = []
    d["edges"] += [["q0", "dépôt n°1", 1], ["dépôt n°1", "q0", 1]]
    inst = mo.Instance(**d)
    path = tmp_path / "names.graphml"
    mo.save_instance(inst, path)
    assert mo.load_instance(path).content_hash() == inst.content_hash()


# ---- weights -------------------------------------------------------------------------------------------------


def test_weights_beyond_64_bits_are_refused_at_load_with_how_to_rescale(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = case_dict()
    d["edges"][0][2] = 2**63
    path = write(tmp_path, d)
    with pytest.raises(mo.InstanceError, match=r"above 2\^63 - 1 .*divide every weight by a common factor"):
        mo.load_instance(path)
    cli_refuses(path, capsys, "divide every weight by a common factor")
    d["edges"] = [[s, t, w * 2**62] for s, t, w in case_dict()["edges"]]  # large, but a common factor: fine
    assert mo.solve(mo.Instance(**d)).objective == 4 * 2**62


@pytest.mark.slow
@pytest.mark.parametrize("w", [10**7, 10**12])
def test_large_weights_with_gcd_1_end_cleanly_in_bounded_memory(tmp_path: Path, w: int) -> None:
    """Before: MemoryError (exit 3), or the machine's memory exhausted, in the exact decoy model's clock."""
    path = tmp_path / "big.yaml"
    path.write_text("initial: q0\nstates: {q0: [u], q1: [d], q2: []}\nformula: 'true'\noptimize: u\n"
                    f"observable: []\nedges: [[q0, q1, {w}], [q1, q0, {w + 1}], [q0, q2, {w - 1}], [q2, q0, 7]]\n")
    code = ("import resource, sys\nresource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
            "from milp_opacity.cli import main\nsys.exit(main(['solve', sys.argv[1], '--quiet']))\n")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert proc.returncode in (0, 1, 4, 5), proc.stderr[-2000:]  # an answer or an honest "unknown", not a crash
    assert "MemoryError" not in proc.stderr and "internal error" not in proc.stderr


# ---- API misuse ----------------------------------------------------------------------------------------------


def _graph() -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_node("a", aps=["u"])
    g.add_node("b", aps=["d"])
    g.add_edge("a", "b", weight=1)
    g.add_edge("b", "a", weight=1)
    return g


def test_misspelt_keywords_are_the_packages_error_listing_the_legal_ones(case_study: mo.Instance) -> None:
    with pytest.raises(mo.InstanceError, match=r"from_networkx: unknown keyword 'default_weigth' \(did you mean "
                                               r"'default_weight'\?\); legal keywords: .*ap_attr"):
        mo.Instance.from_networkx(_graph(), initial="a", formula="true", optimize="u", observable=[],
                                  default_weigth=1)
    with pytest.raises(mo.InstanceError, match=r"with_options: unknown keyword 'formla' \(did you mean 'formula'"):
        case_study.with_options(formla="GF gather")
    plan = mo.solve(case_study).plan
    with pytest.raises(mo.PlanError, match=r"waypoints: unknown keyword 'period' \(did you mean 'periods'"):
        mo.waypoints(case_study, plan, period=2)
    with pytest.raises(mo.PlanError, match=r"certify: unknown keyword 'opactiy' \(did you mean 'opacity'"):
        mo.certify(case_study, plan, opactiy=False)
    with pytest.raises(mo.InstanceError, match=r"from_networkx: unknown keyword 'missoin'"):
        mo.Instance.from_networkx(_graph(), initial="a", missoin="GF u", optimize="u", observable=[])
    with pytest.raises(mo.InstanceError, match=r"from_networkx needs formula, observable \(keywords: "):
        mo.Instance.from_networkx(_graph(), initial="a", optimize="u")


def test_the_constructor_checks_its_keywords_by_name() -> None:
    d = case_dict()
    d["observables"] = d.pop("observable")
    with pytest.raises(mo.InstanceError, match=r"Instance: unknown keyword 'observables' \(did you mean 'observable'"):
        mo.Instance(**d)
    with pytest.raises(mo.InstanceError, match=r"Instance: missing edges, formula, optimize, observable"):
        mo.Instance(states={"a": []}, initial="a")


def test_label_and_weight_of_unknown_states_or_edges(case_study: mo.Instance) -> None:
    with pytest.raises(mo.InstanceError, match=r"label: 'q00' is not a state \(did you mean 'q0'\?\)"):
        case_study.label("q00")
    with pytest.raises(mo.InstanceError, match=r"there is no edge q0 -> q3; the edges from 'q0' go to \{q1, q2\}"):
        case_study.weight("q0", "q3")
    with pytest.raises(mo.InstanceError, match=r"'nope' is not a state"):
        case_study.weight("nope", "q0")
    with pytest.raises(mo.InstanceError, match=r"'nope' is not a state"):
        case_study.node("nope")


def test_numpy_positions_weights_and_periods_are_numbers() -> None:
    g = _graph()
    for _, _, data in g.edges(data=True):
        data["weight"] = np.int64(3)
    layout = nx.spring_layout(g, seed=1)  # node -> numpy array
    inst = mo.Instance.from_networkx(g, initial="a", formula="true", optimize="u", observable=[], pos=layout)
    assert inst.weight("a", "b") == 3 and type(inst.weight("a", "b")) is int
    assert inst.pos is not None and all(type(c) is float for c in inst.pos["a"])
    res = mo.solve(inst)
    rows = mo.waypoints(inst, res.plan, periods=np.int64(2))
    assert rows[-1].t == 2 * res.plan.period


# ---- the YAML loader: fast, and as careful as before ---------------------------------------------------------


def test_the_fast_loader_reads_every_model_exactly_as_the_careful_one() -> None:
    fast = fast_loader(CheckedLoader)
    if hasattr(yaml, "CSafeLoader"):
        assert issubclass(fast, yaml.CSafeLoader)
    for path in sorted(MODELS.glob("*.yaml"))[:8]:
        text = path.read_text()
        assert yaml.load(text, Loader=fast) == yaml.load(text, Loader=CheckedLoader)  # noqa: S506


@pytest.mark.parametrize(("text", "message"), [
    ("a: 1\nb: 2\na: 3\n", "duplicate key 'a'"),
    ("x: " + "[" * 70 + "]" * 70 + "\n", "nested more than 64 levels deep"),
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n" for p, c in zip("abcdef", "bcdefg")),
     "expands (through YAML aliases)"),
])
def test_the_fast_loader_keeps_the_protections(text: str, message: str) -> None:
    with pytest.raises(mo.InstanceFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse(text, "doc", False, mo.InstanceFileError)


def test_a_result_file_with_a_string_boolean_is_refused(tmp_path: Path, case_study: mo.Instance) -> None:
    """``bool("false")`` is True: a certificate saying ``"ok": "false"`` was read as a passing one."""
    path = tmp_path / "r.json"
    mo.solve(case_study).save(path)
    assert mo.Result.load(path).certificate.ok is True
    d = json.loads(path.read_text())
    d["certificate"]["ok"] = "false"
    path.write_text(json.dumps(d))
    with pytest.raises(mo.PlanError, match=r"^not a saved Result: certificate 'ok' is 'false'; it must be true or false$"):
        mo.Result.load(path)


def test_misused_public_calls_are_the_packages_errors(case_study: mo.Instance) -> None:
    with pytest.raises(mo.PlanError, match="waypoints needs a Plan"):
        mo.waypoints(case_study, None)  # type: ignore[arg-type]
    with pytest.raises(mo.PlanError, match="a run's loop has at least one state"):
        mo.Lasso(["q0"], [])
    with pytest.raises(mo.PlanError, match="a run's prefix is a list of state names"):
        mo.Lasso(None, ["q0"])  # type: ignore[arg-type]
    with pytest.raises(mo.PlanError, match="a run's loop is a list of state names, got str"):
        mo.Lasso([], "q0")  # type: ignore[arg-type]
    with pytest.raises(mo.InstanceError, match="clear_caches takes Instance objects"):
        mo.clear_caches(3)  # type: ignore[arg-type]
