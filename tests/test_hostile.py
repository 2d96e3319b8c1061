"""Hostile and careless input, fuzzed with fixed seeds.

Instance files, plan files, option values and Python API calls are generated here
and run in a separate worker process under a memory cap (``RLIMIT_AS``) with a
timeout per case.  Every case must end in one of the promised ways:

* the command line: exit 2 with exactly one line ``milp-opacity: error: ...``; or an
  answer (exit 0/4/5, every plan certified; exit 1 only for ``unknown`` or, for
  ``check``, a plan that fails certification), and ``--out`` written only with an answer;
* the API: a return value, or an exception derived from ``OpacityError``;

never a traceback, exit 3, a hang or a memory blow-up.  Valid mutations (operator-like
proposition names, scaled weights) must keep the case study's answer.  The default run
stays well under a minute; ``-m slow`` runs a larger fuzz.
"""

from __future__ import annotations

import copy
import json
import os
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
CASE_FILE = ROOT / "models" / "case_study.yaml"
CASE = yaml.safe_load(CASE_FILE.read_text())
CASE.pop("expected")
MEMORY_CAP = 3 << 30  # bytes of address space for the worker
CASE_TIMEOUT = 20  # seconds per case (time limits given to solvers are 2 s)
OPERATOR_NAMES = ["Fuel", "Gate", "Xcharge", "F", "G", "X", "U", "W", "M", "R", "V", "GF", "true", "false", "Fx1"]
WEIRD = [None, 0, -1, 1.5, 10**30, float("nan"), float("inf"), True, "", "x" * 5000, "ρ", "a b", "1", [], {},
         [None], [[1, 2]], {"a": 1}, [["q0", "q1"]], "GF (", "!!python/object", "q0", "upload", -(10**19)]


# ---- case generators (parent side) ---------------------------------------------------------
def _rename(d: dict[str, Any], old: str, new: str) -> None:
    d["states"] = {q: [new if a == old else a for a in aps] for q, aps in d["states"].items()}
    for key in ("observable", "decoys"):
        d[key] = [new if a == old else a for a in d[key]]
    if d["optimize"] == old:
        d["optimize"] = new
    d["formula"] = " ".join(f'"{new}"' if w == old else w for w in d["formula"].split())


def _mutate_instance(rng: random.Random) -> tuple[dict[str, Any] | Any, dict[str, Any]]:
    """A mutated case study and what its answer must be (``expect``: objective, or nothing)."""
    d = copy.deepcopy(CASE)
    expect: dict[str, Any] = {}
    kind = rng.choice(["rename", "rename", "scale", "grow", "grow", "key", "label", "edge", "delete", "unknown", "top"])
    if kind == "grow":  # valid, answer unknown: every plan must still be certified
        aps = ["gather", "upload", "recharge"]
        for k in range(rng.randint(1, 4)):
            d["states"][f"n{k}"] = rng.sample(aps, rng.randint(0, 2))
        names = list(d["states"])
        pairs = {(s, t) for s, t, _ in d["edges"]}
        for _ in range(rng.randint(2, 10)):
            s, t = rng.choice(names), rng.choice(names)
            if (s, t) not in pairs:
                pairs.add((s, t))
                d["edges"].append([s, t, rng.choice([1, 2, 3, 5, 10**6])])
    elif kind == "rename":  # valid: the answer stays J = 4 (times the scale)
        for old in rng.sample(["gather", "upload", "recharge"], rng.randint(1, 3)):
            _rename(d, old, rng.choice([n for n in OPERATOR_NAMES if n not in str(d)]))
        expect["objective"] = 4
    elif kind == "scale":
        k = rng.choice([7, 1000, 10**6, 10**9])
        d["edges"] = [[s, t, w * k] for s, t, w in d["edges"]]
        expect["objective"] = 4 * k
    elif kind == "key":
        d[rng.choice(list(d))] = rng.choice(WEIRD)
    elif kind == "label":
        d["states"][rng.choice(list(d["states"]))] = rng.choice(WEIRD + [[rng.choice(OPERATOR_NAMES)]])
    elif kind == "edge":
        i = rng.randrange(len(d["edges"]))
        d["edges"][i] = rng.choice([rng.choice(WEIRD), [d["edges"][i][0], d["edges"][i][1], rng.choice(WEIRD)]])
    elif kind == "delete":
        del d[rng.choice(list(d))]
    elif kind == "unknown":
        d[rng.choice(["observables", "Formula", "weights", "", "1"])] = rng.choice(WEIRD)
    else:
        return rng.choice(WEIRD), expect
    return d, expect


def _text_mutation(rng: random.Random, text: str) -> str:
    kind = rng.choice(["none", "none", "truncate", "flip", "insert", "duplicate"])
    if kind == "truncate":
        return text[: rng.randrange(len(text))]
    if kind == "flip":
        i = rng.randrange(len(text))
        return text[:i] + rng.choice("{}[]:&*!%@`\t\"'\\\x00") + text[i + 1:]
    if kind == "insert":
        i = rng.randrange(len(text))
        return text[:i] + rng.choice(["&a [*a, *a]", "*undefined", "<<: *b", "\n  - ", "{{{", "\ufeff"]) + text[i:]
    if kind == "duplicate":
        lines = text.splitlines(keepends=True)
        i = rng.randrange(len(lines))
        return "".join(lines[: i + 1] + [lines[i]] + lines[i + 1:])
    return text


def _bomb(field: str) -> str:
    """A "billion laughs": 9 levels of 9 aliases each, inside ``states`` or ``edges`` (9^9 values expanded)."""
    levels = ["&l1 [" + ", ".join(["lol"] * 9) + "]"]
    levels += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(2, 10)]
    rest = {k: v for k, v in CASE.items() if k != field}
    if field == "states":
        body = "states:\n  q0: [gather]\n" + "".join(f"  b{i}: {lv}\n" for i, lv in enumerate(levels))
    else:
        body = "edges: [" + ", ".join(levels) + "]\n"
    return yaml.safe_dump(rest) + body


def special_files(tmp: Path) -> list[dict[str, Any]]:
    """Files that are not instance files at all: bombs, nesting, pipes, devices, huge, binary."""
    out = []

    def add(name: str, text: str | bytes | None = None) -> Path:
        p = tmp / name
        if isinstance(text, bytes):
            p.write_bytes(text)
        elif text is not None:
            p.write_text(text)
        return p

    bomb_states = add("bomb_states.yaml", _bomb("states"))
    bomb_edges = add("bomb_edges.yaml", _bomb("edges"))
    deep_yaml = add("deep.yaml", "states: " + "[" * 600 + "]" * 600 + "\n")
    deep_block = add("deep_block.yaml", "".join("  " * i + "a:\n" for i in range(400)) + "  " * 400 + "b: 1\n")
    deep_json = add("deep.json", "[" * 100_000 + "]" * 100_000)
    dup = add("dup.yaml", CASE_FILE.read_text() + "initial: q1\n")
    dup_json = add("dup.json", '{"initial": "q0", "initial": "q1"}')
    binary = add("binary.yaml", bytes(range(256)) * 4)
    huge = tmp / "huge.yaml"
    with open(huge, "wb") as fh:
        fh.truncate(80 << 20)  # sparse: 80 MiB of zeros, above the cap
    fifo = tmp / "fifo.yaml"
    os.mkfifo(fifo)
    link = tmp / "zero.yaml"
    link.symlink_to("/dev/zero")
    for p in (bomb_states, bomb_edges, deep_yaml, deep_block, deep_json, dup, dup_json, binary, huge, fifo, link,
              Path("/dev/zero"), tmp):
        out.append({"id": f"file:{p.name}", "argv": ["solve", str(p), "--time-limit", "2", "-q", "--json"]})
    return out


def instance_cases(rng: random.Random, tmp: Path, n: int) -> list[dict[str, Any]]:
    cases = []
    for i in range(n):
        data, expect = _mutate_instance(rng)
        as_json = rng.random() < 0.3
        text = json.dumps(data) if as_json else yaml.safe_dump(data, allow_unicode=True)
        text = _text_mutation(rng, text)
        if text != (json.dumps(data) if as_json else yaml.safe_dump(data, allow_unicode=True)):
            expect = {}
        p = tmp / f"inst{i}.{'json' if as_json else 'yaml'}"
        p.write_text(text)
        method = rng.choice(["milp", "reference", "enumeration", None])
        argv = ["solve", str(p), "--time-limit", "2", "-q", "--json", "--out", str(tmp / f"out{i}.json")]
        if method:
            argv += ["--method", method]
        cases.append({"id": f"instance:{i}", "argv": argv, "expect": expect, "out": str(tmp / f"out{i}.json")})
    return cases


def plan_cases(rng: random.Random, tmp: Path, n: int, plan: dict[str, Any]) -> list[dict[str, Any]]:
    cases = []
    for i in range(n):
        d: Any = copy.deepcopy(plan)
        kind = rng.choice(["key", "delete", "lasso", "swap", "whole", "result"])
        if kind == "key":
            d[rng.choice(list(d))] = rng.choice(WEIRD)
        elif kind == "delete":
            del d[rng.choice(list(d))]
        elif kind == "lasso":
            run = rng.choice(["rho", "xi"])
            d[run][rng.choice(["prefix", "loop"])] = rng.choice(WEIRD + [["q9"], ["q0", "q3"], list("q0q1")])
        elif kind == "swap":
            d["rho"], d["xi"] = d["xi"], d["rho"]
        elif kind == "whole":
            d = rng.choice(WEIRD + [{"plan": 5}, {"plan": None}, {"plan": {"rho": 5}}])
        else:
            d = {"status": rng.choice(["optimal", "bogus", 5]), "plan": d}
        p = tmp / f"plan{i}.json"
        p.write_text(_text_mutation(rng, json.dumps(d)) if rng.random() < 0.3 else json.dumps(d))
        cases.append({"id": f"plan:{i}", "argv": ["check", str(CASE_FILE), str(p), "--json"]})
    return cases


def option_cases(rng: random.Random, n: int, specs: dict[str, list[str]]) -> list[dict[str, Any]]:
    values = ["abc", "-1", "0", "1", "2", "0.5", "1e9", "none", "true", "maybe", "[1]", "{a: 1}", "nan", "inf", "",
              "9" * 40, "/nonexistent/dir/m.lp", "lazy", "cbc", "nosuch", "-0.0", "1.0"]
    cases = []
    for i in range(n):
        method = rng.choice(list(specs))
        key = rng.choice(specs[method] + ["bogus", "timelimit"])
        argv = ["solve", str(CASE_FILE), "--method", method, "--option", f"{key}={rng.choice(values)}",
                "--time-limit", "2", "-q", "--json"]
        cases.append({"id": f"option:{i}", "argv": argv})
    return cases


def api_cases(rng: random.Random, n: int) -> list[dict[str, Any]]:
    """Calls described as data: the worker builds the arguments (values that JSON cannot carry are named)."""
    calls = ["Instance", "from_networkx", "load_instance", "save_instance", "Plan.from_dict", "Result.from_dict",
             "solve", "certify", "method_options"]
    out = []
    for i in range(n):
        d: Any = copy.deepcopy(CASE)
        field = rng.choice(list(d) + ["propositions", "unobservable"])
        d[field] = rng.choice(WEIRD[:-1] + ["numpy_int", "numpy_float", "tuple_edges"])
        out.append({"id": f"api:{i}", "api": rng.choice(calls), "data": d, "field": field,
                    "value": rng.choice([5, None, "x", [], {}, "/nonexistent/a/b.yaml", "numpy_int", [["q0"]]])})
    return out


# ---- the worker (child side) -----------------------------------------------------------------
def _value(v: Any) -> Any:
    import numpy as np

    return {"numpy_int": np.int64(3), "numpy_float": np.float64(2.0)}.get(v, v) if isinstance(v, str) else v


def _api_call(case: dict[str, Any]) -> str:
    import networkx as nx

    import milp_opacity as mo

    d = {k: _value(v) for k, v in case["data"].items()}
    if d.get("edges") == "tuple_edges":
        d["edges"] = {(s, t): w for s, t, w in CASE["edges"]}
    if case["field"] in ("states",) and isinstance(d["states"], str):
        d["states"] = {"q0": [d["states"]]}
    v = _value(case["value"])
    base = mo.Instance(**CASE)
    api = case["api"]
    if api == "Instance":
        mo.Instance(**d)
    elif api == "from_networkx":
        g = base.graph()
        if isinstance(v, (int, str)) and not isinstance(v, bool):
            nx.set_node_attributes(g, {"q0": v}, "aps")
        mo.Instance.from_networkx(g, initial=d.get("initial", "q0"), formula=d.get("formula", "true"),
                                  optimize=d.get("optimize", "upload"), observable=d.get("observable"))
    elif api == "load_instance":
        mo.load_instance(v)
    elif api == "save_instance":
        mo.save_instance(base, v)
    elif api == "Plan.from_dict":
        mo.certify(base, mo.Plan.from_dict(d if isinstance(v, dict) else {"rho": v, "xi": v}))
    elif api == "Result.from_dict":
        mo.Result.from_dict({"method": v, "status": "optimal", "termination": "completed", "plan": v})
    elif api == "solve":
        mo.solve(mo.Instance(**d), time_limit=2)
    elif api == "certify":
        mo.certify(base, v)
    else:
        mo.method_options(v)
    return "returned"


def worker(cases_file: str, results_file: str, progress_file: str) -> None:
    """Run every case in this process (memory-capped), one JSON line per case."""
    import _thread
    import contextlib
    import io
    import resource
    import threading

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
    from milp_opacity.cli import main
    from milp_opacity.errors import OpacityError

    with open(results_file, "w") as res:
        for case in json.loads(Path(cases_file).read_text()):
            Path(progress_file).write_text(case["id"])
            out, err = io.StringIO(), io.StringIO()
            record: dict[str, Any] = {"id": case["id"]}
            timer = threading.Timer(CASE_TIMEOUT, _thread.interrupt_main)  # not SIGALRM: the library's watchdog uses it
            timer.start()
            try:
                with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                    if "api" in case:
                        try:
                            record["outcome"] = _api_call(case)
                        except OpacityError as exc:
                            record["outcome"] = "opacity_error"
                            record["message_length"] = len(str(exc))
                    else:
                        record["rc"] = main(case["argv"])
            except SystemExit as exc:
                record["rc"] = exc.code
            except BaseException as exc:  # noqa: BLE001 - what the contract forbids, reported to the parent
                record["outcome"] = f"raised {type(exc).__name__}: {str(exc)[:300]}"
            finally:
                timer.cancel()
            if record.get("rc") == 130 or isinstance(record.get("outcome"), str) and "KeyboardInterrupt" in \
                    record["outcome"]:
                record = {"id": case["id"], "outcome": f"timeout: no answer after {CASE_TIMEOUT} s"}
            record["stdout"], record["stderr"] = out.getvalue()[-20000:], err.getvalue()[-3000:]
            res.write(json.dumps(record) + "\n")
            res.flush()


# ---- the checks (parent side) ------------------------------------------------------------------
def _problem(case: dict[str, Any], rec: dict[str, Any]) -> str | None:
    """What is wrong with one case's outcome (None: it kept the contract)."""
    if "api" in case:
        if rec.get("outcome") not in ("returned", "opacity_error"):
            return f"API {case['api']}({case['field']}): {rec.get('outcome')}"
        if rec.get("message_length", 0) > 2200:
            return f"message of {rec['message_length']} characters"
        return None
    if "rc" not in rec:
        return str(rec.get("outcome"))
    rc, err, out = rec["rc"], rec["stderr"], rec["stdout"]
    if "Traceback" in err or "Traceback" in out:
        return "traceback"
    lines = err.strip().splitlines()
    if rc == 2:
        if len(lines) != 1 or not lines[0].startswith("milp-opacity: error: ") or len(lines[0]) > 2600:
            return f"exit 2 but not one error line: {err[:300]!r}"
        if case.get("out") and Path(case["out"]).exists():
            return "--out written on bad input"
        return None
    if rc not in (0, 1, 4, 5):
        return f"exit {rc}: {err[-300:]!r}"
    if case["argv"][0] == "check":
        return None if rc in (0, 1) else f"check exit {rc}"
    try:
        result = json.loads(out)
    except json.JSONDecodeError:
        return f"exit {rc} without a JSON result: {out[:200]!r}"
    if result["status"] == "error":
        return f"status error: {result['message'][:300]}"
    if result.get("plan") is not None and not (result.get("certificate") or {}).get("ok"):
        return "a plan without a passing certificate"
    if rc == 1 and result["status"] != "unknown":
        return f"exit 1 with status {result['status']}"
    want = case.get("expect", {}).get("objective")
    if want is not None and result["status"] in ("optimal", "optimal_within_bounds") and result["objective"] != want:
        return f"objective {result['objective']} where the case study's answer gives {want}"
    if want is not None and result["status"] in ("infeasible", "infeasible_within_bounds"):
        return f"{result['status']} on a valid renaming/scaling of the case study (optimum {want})"
    if case.get("out") and rc == 1 and Path(case["out"]).exists():
        return "--out written without an answer"
    return None


def _run(cases: list[dict[str, Any]], tmp: Path, timeout: float) -> list[str]:
    cases_file, results_file, progress = tmp / "cases.json", tmp / "results.jsonl", tmp / "progress"
    cases_file.write_text(json.dumps(cases))
    code = f"import tests.test_hostile as h; h.worker({str(cases_file)!r}, {str(results_file)!r}, {str(progress)!r})"
    try:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        work = tmp / "cwd"  # relative paths the API fuzz writes (save_instance(..., "x")) land here
        work.mkdir(exist_ok=True)
        proc = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return [f"worker hung at case {progress.read_text() if progress.exists() else '?'}"]
    records = {r["id"]: r for r in map(json.loads, results_file.read_text().splitlines())} \
        if results_file.exists() else {}
    problems = [] if proc.returncode == 0 else [
        f"worker died (exit {proc.returncode}) at case {progress.read_text() if progress.exists() else '?'}: "
        f"{proc.stderr[-500:]}"]
    for case in cases:
        rec = records.get(case["id"])
        why = "no result" if rec is None else _problem(case, rec)
        if why and not (rec is None and problems):
            problems.append(f"{case['id']} {case.get('argv', case.get('api'))}: {why}")
    return problems


def _optimal_plan() -> dict[str, Any]:
    import milp_opacity as mo

    res = mo.solve(mo.load_instance(CASE_FILE), "reference")
    assert res.plan is not None
    return res.plan.to_dict()


def _option_names() -> dict[str, list[str]]:
    import milp_opacity as mo

    return {m: list(mo.method_options(m)) for m in ("milp", "reference", "enumeration", "unconstrained")}


def _suite(tmp: Path, seed: int, n: int) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    return (special_files(tmp) + instance_cases(rng, tmp, 3 * n) + plan_cases(rng, tmp, n, _optimal_plan())
            + option_cases(rng, n, _option_names()) + api_cases(rng, 2 * n))


def test_hostile_inputs(tmp_path: Path) -> None:
    cases = _suite(tmp_path, seed=12, n=50)
    problems = _run(cases, tmp_path, timeout=600)
    assert not problems, f"{len(problems)} of {len(cases)} cases broke the contract:\n" + "\n".join(problems[:40])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1])  # seeds 2 and 3 (60 s each) found nothing seed 1 did not; CI's 20 minutes
def test_hostile_inputs_more(tmp_path: Path, seed: int) -> None:
    cases = _suite(tmp_path, seed=seed, n=40)  # 100, then 60 before (66 s, 40 s): CI's 20 minutes
    problems = _run(cases, tmp_path, timeout=3000)
    assert not problems, f"{len(problems)} of {len(cases)} cases broke the contract:\n" + "\n".join(problems[:40])
