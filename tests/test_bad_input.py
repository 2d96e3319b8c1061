"""docs/semantics.md, "Bad input": every kind of bad input gives a specific error naming the bad thing and the legal choices.

Each case is checked twice: through the Python API (exact exception class,
message content) and through the command line (exit 2, one line on stderr,
no traceback, no --out file, no temporary file left behind).  The CLI runs
in-process (``milp_opacity.cli.main``) for every case, and as a real
subprocess for a few representative ones.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

import milp_opacity as mo
from milp_opacity.cli import main

ROOT = Path(__file__).resolve().parent.parent
CASE = yaml.safe_load((ROOT / "models" / "case_study.yaml").read_text())
STATES = "{q0, q1, q2, q3}"
APS = "{gather, recharge, upload}"


def mutate(**changes: Any) -> Callable[[dict[str, Any]], None]:
    """Set keys of the case study (value ``DELETE`` removes the key)."""

    def apply(d: dict[str, Any]) -> None:
        for k, v in changes.items():
            if v is DELETE:
                del d[k]
            else:
                d[k] = v

    return apply


DELETE = object()


def with_weight(w: Any) -> Callable[[dict[str, Any]], None]:
    def apply(d: dict[str, Any]) -> None:
        d["edges"][0] = ["q0", "q1", w]

    return apply


def with_edge(edge: list[Any]) -> Callable[[dict[str, Any]], None]:
    def apply(d: dict[str, Any]) -> None:
        d["edges"].append(edge)

    return apply


@dataclass
class Case:
    id: str
    error: type[mo.OpacityError]
    fragments: tuple[str, ...]
    change: Callable[[dict[str, Any]], None] | None = None  # applied to the case study
    text: str | bytes | None = None  # or: the raw file content
    suffix: str = ".yaml"
    kind: str = "file"  # "missing" / "directory": no file content at all


CASES = [
    # unknown or misspelt atomic propositions
    Case("formula_misspelt_ap", mo.FormulaError, ("'uplod'", "did you mean 'upload'", APS),
         mutate(formula="GF gather & GF uplod")),
    Case("observable_misspelt_ap", mo.InstanceError, ("observable", "'uplaod'", "did you mean 'upload'", APS),
         mutate(observable=["gather", "uplaod"])),
    Case("decoys_misspelt_ap", mo.InstanceError, ("decoys", "'recharg'", "did you mean 'recharge'", "{recharge}"),
         mutate(decoys=["recharg"])),
    Case("decoys_observable_ap", mo.InstanceError, ("decoys", "'gather'", "observable", "{recharge}"),
         mutate(decoys=["gather"])),
    Case("optimize_not_in_pi", mo.InstanceError, ("optimize", "'uploads'", "did you mean 'upload'", APS),
         mutate(optimize="uploads")),
    # states and edges
    Case("edge_to_undeclared_state", mo.InstanceError, ("q3 -> q4", "target 'q4'", STATES), with_edge(["q3", "q4", 1])),
    Case("edge_from_undeclared_state", mo.InstanceError, ("q5 -> q0", "source 'q5'", STATES),
         with_edge(["q5", "q0", 1])),
    Case("initial_missing", mo.InstanceFileError, ("missing required key 'initial'", "required:"),
         mutate(initial=DELETE)),
    Case("initial_not_declared", mo.InstanceError, ("initial state 'q9'", STATES), mutate(initial="q9")),
    Case("initial_misspelt", mo.InstanceError, ("initial state 'qo'", STATES), mutate(initial="qo")),
    # weights
    Case("weight_zero", mo.InstanceError, ("q0 -> q1", "0", "not positive", "positive integers"), with_weight(0)),
    Case("weight_negative", mo.InstanceError, ("q0 -> q1", "-3", "not positive", "positive integers"),
         with_weight(-3)),
    Case("weight_inf", mo.InstanceError, ("q0 -> q1", "inf", "not finite", "positive integers"),
         text="CASE_WITH_WEIGHT .inf"),
    Case("weight_nan", mo.InstanceError, ("q0 -> q1", "nan", "not finite", "positive integers"),
         text="CASE_WITH_WEIGHT .nan"),
    Case("weight_not_integer", mo.InstanceError, ("q0 -> q1", "1.5", "not an integer", "scale", "x2", "3"),
         with_weight(1.5)),
    Case("weight_not_a_number", mo.InstanceError, ("q0 -> q1", "'fast'", "not a number", "positive integers"),
         with_weight("fast")),
    # the formula
    Case("ltl_unparsable", mo.FormulaError, ("GF (gather & upload", "not valid LTL", "operators", APS),
         mutate(formula="GF (gather & upload")),
    Case("ltl_empty", mo.FormulaError, ("formula", "Spot syntax", "'true'"), mutate(formula="")),
    # decoys and observability
    Case("gamma_empty_only_pi_unobservable", mo.InstanceError,
         ("no decoy candidate", "optimize='upload'", "{} (none)"),
         mutate(observable=["gather", "recharge"], decoys=DELETE)),
    Case("gamma_empty_nothing_unobservable", mo.InstanceError, ("no decoy candidate", "{} (none)"),
         mutate(observable=["gather", "recharge", "upload"], decoys=DELETE)),
    Case("gamma_empty_explicit", mo.InstanceError, ("no decoy candidate", "{recharge}"), mutate(decoys=[])),
    Case("observable_unobservable_overlap", mo.InstanceError, ("{upload}", "both observable and unobservable"),
         mutate(unobservable=["recharge", "upload"])),
    # files that are not instance files
    Case("not_yaml", mo.InstanceFileError, ("not valid YAML", "line 3"), text="name: x\nstates: [q0\nedges: {\n"),
    Case("not_json", mo.InstanceFileError, ("not valid JSON", "line 1"), text='{"initial": }', suffix=".json"),
    Case("binary_file", mo.InstanceFileError, ("not a text file", "YAML or JSON"), text=b"\x00\xff\xfe\x01"),
    Case("list_not_mapping", mo.InstanceFileError, ("not an instance file", "expected a mapping", "initial, states"),
         text="- q0\n- q1\n"),
    Case("empty_file", mo.InstanceFileError, ("not an instance file", "expected a mapping"), text=""),
    Case("missing_key", mo.InstanceFileError, ("missing required key 'formula'", "required:"),
         mutate(formula=DELETE)),
    Case("unknown_key", mo.InstanceFileError, ("unknown key 'observables'", "did you mean 'observable'",
                                                "allowed keys:"),
         mutate(observables=["gather"])),
    Case("states_not_mapping", mo.InstanceFileError, ("'states'", "map each state"), mutate(states=["q0", "q1"])),
    Case("label_not_a_list", mo.InstanceError, ("state 'q0'", "5", "list of proposition names"),
         mutate(states={"q0": 5, "q1": ["upload"], "q2": ["gather"], "q3": ["recharge"]})),
    Case("missing_file", mo.InstanceFileError, ("does not exist",), kind="missing"),
    Case("directory", mo.InstanceFileError, ("is a directory", "not an instance file"), kind="directory"),
]
IDS = [c.id for c in CASES]
SUBPROCESS_IDS = ["formula_misspelt_ap", "weight_inf", "not_yaml", "missing_file", "gamma_empty_explicit"]


def materialize(case: Case, tmp: Path) -> Path:
    """Write the bad instance file of ``case`` into ``tmp``; return its path."""
    if case.kind == "missing":
        return tmp / "no_such_instance.yaml"
    if case.kind == "directory":
        d = tmp / "a_directory.yaml"
        d.mkdir()
        return d
    path = tmp / f"{case.id}{case.suffix}"
    if case.text is not None and isinstance(case.text, str) and case.text.startswith("CASE_WITH_WEIGHT "):
        # YAML's own .inf / .nan: write the case study by hand so the literal reaches the loader
        data = copy.deepcopy(CASE)
        data["edges"][0] = ["q0", "q1", "WEIGHT"]
        text = yaml.safe_dump(data, sort_keys=False).replace("WEIGHT", case.text.split()[1])
        path.write_text(text)
    elif isinstance(case.text, bytes):
        path.write_bytes(case.text)
    elif case.text is not None:
        path.write_text(case.text)
    else:
        data = copy.deepcopy(CASE)
        assert case.change is not None
        case.change(data)
        path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def assert_message(message: str, case: Case) -> None:
    for frag in case.fragments:
        assert frag in message, f"{case.id}: {frag!r} not in {message!r}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_api(case: Case, tmp_path: Path) -> None:
    path = materialize(case, tmp_path)
    with pytest.raises(mo.OpacityError) as info:
        mo.load_instance(path)
    assert type(info.value) is case.error, f"{case.id}: got {type(info.value).__name__}: {info.value}"
    assert_message(str(info.value), case)


def assert_clean_cli_failure(rc: int, out: str, err: str, case: Case, out_file: Path, tmp: Path) -> None:
    assert rc == 2, f"{case.id}: exit {rc}, stderr {err!r}"
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"{case.id}: not one line: {err!r}"
    assert lines[0].startswith("milp-opacity: error: ")
    assert_message(lines[0], case)
    assert not out_file.exists(), "the --out file was written although the command failed"
    assert not list(tmp.glob("*.tmp")) and not list(tmp.glob(".*.tmp")), "a temporary file was left behind"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_cli(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = materialize(case, tmp_path)
    out_file = tmp_path / "plan.json"
    rc = main(["solve", str(path), "--method", "reference", "--out", str(out_file)])
    cap = capsys.readouterr()
    assert_clean_cli_failure(rc, cap.out, cap.err, case, out_file, tmp_path)


@pytest.mark.parametrize("case", [CASES[IDS.index(i)] for i in SUBPROCESS_IDS], ids=SUBPROCESS_IDS)
def test_cli_subprocess(case: Case, tmp_path: Path) -> None:
    path = materialize(case, tmp_path)
    out_file = tmp_path / "plan.json"
    proc = subprocess.run(
        [sys.executable, "-m", "milp_opacity.cli", "solve", str(path), "--out", str(out_file)],
        capture_output=True, text=True, timeout=120,
    )
    assert_clean_cli_failure(proc.returncode, proc.stdout, proc.stderr, case, out_file, tmp_path)


@pytest.mark.parametrize("command", [["info"], ["check"]])
def test_other_commands_report_bad_instances(command: list[str], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    case = CASES[IDS.index("edge_to_undeclared_state")]
    path = materialize(case, tmp_path)
    argv = command + [str(path)] + ([str(tmp_path / "plan.json")] if command == ["check"] else [])
    rc = main(argv)
    cap = capsys.readouterr()
    assert_clean_cli_failure(rc, cap.out, cap.err, case, tmp_path / "never.json", tmp_path)


def test_api_instance_constructor_rejects_bad_values() -> None:
    """The same validation guards in-code instances (not only files)."""
    base = mo.load_instance(ROOT / "models" / "case_study.yaml").to_dict()
    with pytest.raises(mo.InstanceError, match="weight 0.25 is not an integer.*x4 makes this one 1"):
        mo.Instance(**{**base, "edges": [["q0", "q1", 0.25]] + base["edges"][1:]})
    with pytest.raises(mo.InstanceError, match="observable: 5 is not a list of proposition names"):
        mo.Instance(**{**base, "observable": 5})
    with pytest.raises(mo.InstanceError, match="decoys: \\['recharge'\\] is not a proposition name"):
        mo.Instance(**{**base, "decoys": [["recharge"]]})


# ---------------------------------------------------------------------------
# data errors at the API boundary, hostile files, plan files, option values


def _base() -> dict[str, Any]:
    return mo.load_instance(ROOT / "models" / "case_study.yaml").to_dict()


API_ERRORS: list[tuple[str, Callable[[], Any], type[mo.OpacityError], str]] = [
    ("edges_none", lambda: mo.Instance(**{**_base(), "edges": None}), mo.InstanceError, "edges must be a list"),
    ("edges_mapping_bad_key", lambda: mo.Instance(**{**_base(), "edges": {"a": 1}}), mo.InstanceError,
     "is not a pair"),
    ("edge_end_not_a_name", lambda: mo.Instance(**{**_base(), "edges": [[["q0"], "q1", 1]]}), mo.InstanceError,
     "is not a state name"),
    ("from_networkx_aps_5", lambda: mo.Instance.from_networkx(
        _graph_with(aps=5), initial="q0", formula="true", optimize="upload", observable=[]), mo.InstanceError,
     "is not a list of proposition names"),
    ("from_networkx_observable_5", lambda: mo.Instance.from_networkx(
        mo.Instance(**_base()).graph(), initial="q0", formula="true", optimize="upload", observable=5),
     mo.InstanceError, "observable"),
    ("load_instance_5", lambda: mo.load_instance(5), mo.InstanceFileError, "not a file name"),
    ("load_instance_none", lambda: mo.load_instance(None), mo.InstanceFileError, "not a file name"),
    ("save_instance_missing_folder", lambda: mo.save_instance(mo.Instance(**_base()), "/nonexistent/dir/x.yaml"),
     mo.InstanceFileError, "does not exist"),
    ("save_instance_not_instance", lambda: mo.save_instance(5, "/tmp/x.yaml"), mo.InstanceError, "needs an Instance"),
    ("plan_from_dict_5", lambda: mo.Plan.from_dict(5), mo.PlanError, "JSON object"),
    ("plan_from_result_plan_5", lambda: mo.Plan.from_dict({"plan": 5}), mo.PlanError, "not a plan object"),
    ("plan_prefix_not_list", lambda: mo.Plan.from_dict({"rho": {"prefix": 5, "loop": ["q0"]}}), mo.PlanError,
     "lists of state names"),
    ("plan_observation_letters", lambda: mo.Plan.from_dict({"rho": {"loop": ["q0"]}, "observation": {"loop": [5]}}),
     mo.PlanError, "observation"),
    ("plan_period_text", lambda: mo.Plan.from_dict({"rho": {"loop": ["q0"]}, "period": "eight"}), mo.PlanError,
     "'period'"),
    ("result_incomplete", lambda: mo.Result.from_dict({"status": "optimal"}), mo.PlanError, "no 'method'"),
    ("result_bad_status", lambda: mo.Result.from_dict({"method": "m", "status": "great", "termination": "completed"}),
     mo.PlanError, "not among"),
    ("certify_not_a_plan", lambda: mo.certify(mo.Instance(**_base()), {"rho": 1}), mo.PlanError, "needs a Plan"),
    ("solve_not_an_instance", lambda: mo.solve("case_study.yaml"), mo.InstanceError, "needs an Instance"),
    ("method_options_not_a_name", lambda: mo.method_options({"a": 1}), mo.UnknownMethodError, "unknown method"),
]


def _graph_with(**node_attrs: Any) -> Any:
    g = mo.Instance(**_base()).graph()
    for key, value in node_attrs.items():
        g.nodes["q0"][key] = value
    return g


@pytest.mark.parametrize("name, call, error, fragment", API_ERRORS, ids=[c[0] for c in API_ERRORS])
def test_api_data_errors_raise_package_exceptions(name: str, call: Callable[[], Any], error: type, fragment: str
                                                  ) -> None:
    with pytest.raises(mo.OpacityError) as info:
        call()
    assert isinstance(info.value, error), f"{name}: {type(info.value).__name__}: {info.value}"
    assert fragment in str(info.value)


def test_result_load_incomplete_file(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    path.write_text('{"status": "optimal", "plan": null}')
    with pytest.raises(mo.PlanError, match="no 'method'"):
        mo.Result.load(path)


def test_numpy_weights_are_numbers() -> None:
    import numpy as np

    base = _base()
    edges = [[s, t, np.int64(w) if i % 2 else np.float64(w)] for i, (s, t, w) in enumerate(base["edges"])]
    inst = mo.Instance(**{**base, "edges": edges})
    assert all(type(w) is int for w in inst.edges.values())
    assert mo.solve(inst, "reference").objective == 4
    with pytest.raises(mo.InstanceError, match="not an integer"):
        mo.Instance(**{**base, "edges": [["q0", "q1", np.float64(1.5)]] + base["edges"][1:]})


def _one_error_line(rc: int, err: str, fragment: str) -> None:
    assert rc == 2, (rc, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("milp-opacity: error: ") and "Traceback" not in err, err
    assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("plan, fragment", [
    ({"plan": 5}, "not a plan object"), ({"rho": {"prefix": 5, "loop": ["q0"]}}, "lists of state names"),
    ({"rho": {"loop": "q0 q1"}}, "lists of state names"), ([1, 2], "JSON object"), ({"rho": None}, "a run is"),
])
def test_check_bad_plan_files(plan: Any, fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    rc = main(["check", str(ROOT / "models" / "case_study.yaml"), str(path)])
    _one_error_line(rc, capsys.readouterr().err, fragment)


def _bomb_text() -> str:
    levels = ["&l1 [" + ", ".join(["lol"] * 9) + "]"]
    levels += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(2, 10)]
    rest = {k: v for k, v in CASE.items() if k not in ("states", "expected")}
    return yaml.safe_dump(rest) + "states:\n  q0: [gather]\n" + "".join(f"  b{i}: {v}\n" for i, v in enumerate(levels))


HOSTILE_FILES: list[tuple[str, Callable[[Path], Path], str]] = [
    ("billion_laughs", lambda d: _write(d / "bomb.yaml", _bomb_text()), "expands (through YAML aliases)"),
    ("deep_nesting", lambda d: _write(d / "deep.yaml", "states: " + "[" * 600 + "]" * 600 + "\n"),
     "nested more than 64 levels"),
    ("deep_json", lambda d: _write(d / "deep.json", "[" * 100_000 + "]" * 100_000), "nested more than 64 levels"),
    ("duplicate_key", lambda d: _write(d / "dup.yaml", (ROOT / "models" / "case_study.yaml").read_text()
                                       + "initial: q1\n"), "duplicate key 'initial'"),
    ("duplicate_json_key", lambda d: _write(d / "dup.json", '{"initial": "q0", "initial": "q1"}'),
     "duplicate key 'initial'"),
    ("fifo", lambda d: _fifo(d / "pipe.yaml"), "not a regular file"),
    ("dev_zero", lambda d: Path("/dev/zero"), "not a regular file"),
    ("huge", lambda d: _sparse(d / "huge.yaml", 80 << 20), "at most 67108864 are read"),
]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _sparse(path: Path, size: int) -> Path:
    with open(path, "wb") as fh:
        fh.truncate(size)
    return path


@pytest.mark.parametrize("name, make, fragment", HOSTILE_FILES, ids=[h[0] for h in HOSTILE_FILES])
def test_hostile_files_exit_2_quickly(name: str, make: Callable[[Path], Path], fragment: str, tmp_path: Path) -> None:
    """Before: 312 MB of stderr (bomb), RecursionError (nesting), blocked forever (FIFO), memory (/dev/zero)."""
    path = make(tmp_path)
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); "
            "from milp_opacity.cli import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, "solve", str(path)], capture_output=True, text=True, timeout=60)
    _one_error_line(proc.returncode, proc.stderr, fragment)
    assert len(proc.stderr) < 2500


@pytest.mark.parametrize("option", [
    "max_iterations=abc", "decode_budget=abc", "mip_gap=abc", "time_limit=abc", "time_limit=-1",
    "write_model=/nonexistent/dir/m.lp", "threads=x", "threads=-3", "verbose=maybe", "split_multiplicity=abc",
    "decoy_clocks=[1]", "formulation=lazyy", "max_period=0",
])
def test_option_values_are_checked_before_solving(option: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Before: exit 3 (internal error) for the first five, silently accepted for the others."""
    rc = main(["solve", str(ROOT / "models" / "case_study.yaml"), "--option", option, "-q"])
    _one_error_line(rc, capsys.readouterr().err, option.split("=")[0])
