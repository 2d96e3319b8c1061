"""Instance files: YAML (or JSON, which YAML reads too), documented in models/README.md."""

from __future__ import annotations

import difflib
import json
from pathlib import Path
from typing import Any

import yaml

from milp_opacity.errors import InstanceError, InstanceFileError
from milp_opacity.ts.instance import Instance

REQUIRED = ("initial", "states", "edges", "formula", "optimize", "observable")
OPTIONAL = ("name", "decoys", "observation", "propositions", "unobservable", "description", "expected")
KNOWN = REQUIRED + OPTIONAL


def instance_from_dict(data: Any, source: str = "instance") -> Instance:
    """Validate the file layout, then the instance itself."""
    if not isinstance(data, dict):
        raise InstanceFileError(f"{source}: not an instance file (expected a mapping with keys {', '.join(REQUIRED)})")
    unknown = [k for k in data if k not in KNOWN]
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), KNOWN, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InstanceFileError(f"{source}: unknown key {unknown[0]!r}{hint}; allowed keys: {', '.join(KNOWN)}")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise InstanceFileError(f"{source}: missing required key {missing[0]!r} (required: {', '.join(REQUIRED)})")
    if not isinstance(data["states"], dict):
        raise InstanceFileError(f"{source}: 'states' must map each state to a list of propositions")
    if not isinstance(data["edges"], list):
        raise InstanceFileError(f"{source}: 'edges' must be a list of [source, target, weight]")
    kwargs = {k: data[k] for k in KNOWN if k in data and k not in ("description", "expected")}
    kwargs.setdefault("name", Path(source).stem if source != "instance" else "instance")
    try:
        inst = Instance(**kwargs)
    except InstanceError as exc:
        raise type(exc)(f"{source}: {exc}") from None
    if "expected" in data:
        inst._cache["expected"] = data["expected"]
    if "description" in data:
        inst._cache["description"] = data["description"]
    return inst


def load_instance(path: str | Path) -> Instance:
    """Read and validate an instance file (YAML or JSON)."""
    p = Path(path)
    if not p.exists():
        raise InstanceFileError(f"instance file {str(p)!r} does not exist")
    if p.is_dir():
        raise InstanceFileError(f"{str(p)!r} is a directory, not an instance file")
    try:
        text = p.read_text()
    except UnicodeDecodeError:
        raise InstanceFileError(f"{str(p)!r} is not a text file (instance files are YAML or JSON)") from None
    except OSError as exc:
        raise InstanceFileError(f"cannot read {str(p)!r}: {exc.strerror or exc}") from None
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        mark = getattr(exc, "problem_mark", None)
        if isinstance(exc, yaml.MarkedYAMLError) and mark is not None:  # say where, not only what
            first = f"{exc.problem or first} (line {mark.line + 1}, column {mark.column + 1})"
        raise InstanceFileError(f"{str(p)!r} is not valid {'JSON' if p.suffix == '.json' else 'YAML'}: {first}") from None
    return instance_from_dict(data, str(p))


def save_instance(instance: Instance, path: str | Path) -> None:
    """Write YAML (``.yaml``/``.yml``) or JSON (``.json``); all or nothing."""
    p = Path(path)
    d = instance.to_dict()
    for key in ("description", "expected"):
        if key in instance._cache:
            d[key] = instance._cache[key]
    if p.suffix == ".json":
        text = json.dumps(d, indent=2) + "\n"
    else:
        text = yaml.safe_dump(d, sort_keys=False, default_flow_style=None)
    from milp_opacity.solvers.result import _atomic_write

    _atomic_write(p, text)
