"""Instance files: YAML (or JSON, which YAML reads too), documented in models/README.md."""

from __future__ import annotations

import difflib
import json
from pathlib import Path
from typing import Any

import yaml

from milp_opacity.errors import InstanceError, InstanceFileError
from milp_opacity.files import as_path, check_writable, no_gc, parse, read_text
from milp_opacity.ts.instance import Instance

REQUIRED = ("initial", "states", "edges", "formula", "optimize", "observable")
OPTIONAL = ("name", "decoys", "observation", "propositions", "unobservable", "pos", "node_ids", "mission_hoa",
            "description", "expected")
KNOWN = REQUIRED + OPTIONAL


MISSION_KEYS = ("formula", "optimize", "observable", "decoys", "mission_hoa", "initial")
"""Fields a caller may give or override on load (the CLI's --formula, --optimize, ...)."""


def _hoa_text(value: Any, source: str, base: Path | None) -> str:
    """``mission_hoa``: the HOA text itself, or a path to a .hoa file (relative to the instance file)."""
    if not isinstance(value, str) or not value.strip():
        raise InstanceFileError(f"{source}: mission_hoa must be HOA text or the path of an HOA file")
    if value.lstrip().startswith("HOA:"):
        return value
    p = Path(value)
    if not p.is_absolute() and base is not None:
        p = base / p
    try:
        return read_text(p, "mission automaton file", InstanceFileError)  # not a FIFO, not gigabytes
    except InstanceFileError as exc:
        raise InstanceFileError(f"{source}: cannot read the mission automaton {value!r}: {exc}") from None


def instance_from_dict(data: Any, source: str = "instance", base_dir: str | Path | None = None) -> Instance:
    """Validate the file layout, then the instance itself (``base_dir``: where relative paths start)."""
    if not isinstance(data, dict):
        raise InstanceFileError(f"{source}: not an instance file (expected a mapping with keys {', '.join(REQUIRED)})")
    unknown = [k for k in data if k not in KNOWN]
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), KNOWN, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InstanceFileError(f"{source}: unknown key {unknown[0]!r}{hint}; allowed keys: {', '.join(KNOWN)}")
    data = dict(data)
    if data.get("mission_hoa") is not None:
        data["mission_hoa"] = _hoa_text(data["mission_hoa"], source, Path(base_dir) if base_dir else None)
        data.setdefault("formula", "true")  # the automaton is the mission; a formula may add to it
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


def read_layout(path: str | Path) -> tuple[dict[str, Any], str]:
    """The instance-file layout of any supported file, and its format name.

    Formats: ``native`` (this package's YAML/JSON), ``lomap`` (LOMAP's ``!Ts`` YAML, no
    mission), ``graphml`` and ``node-link`` (written by :mod:`milp_opacity.export.graphfiles`).
    """
    from milp_opacity.export import graphfiles
    from milp_opacity.ts import lomap

    text = read_text(path, "instance file", InstanceFileError)  # regular files of bounded size only
    p = Path(path)
    if p.suffix.lower() == ".graphml":
        return graphfiles.layout_from_graphml(text, str(p)), "graphml"
    data = parse(text, repr(str(p)), p.suffix == ".json", InstanceFileError, loader=lomap.Loader)
    if lomap.is_lomap(data):
        return lomap.lomap_layout(data, str(p)), "lomap"
    if graphfiles.is_node_link(data):
        return graphfiles.layout_from_node_link(data, str(p)), "node-link"
    return data, "native"


def load_instance(path: str | Path, **mission: Any) -> Instance:
    """Read and validate an instance file (ours in YAML/JSON, LOMAP ``!Ts`` YAML, GraphML, node-link JSON).

    Keyword arguments (``formula``, ``optimize``, ``observable``, ``decoys``, ``mission_hoa``,
    ``initial``) replace the file's fields; a LOMAP file has no mission, so there they are
    required (and ``initial`` for a graph file that names none).
    ``mission_hoa`` is HOA text or a path (relative paths in a file start at the file).
    """
    bad = [k for k in mission if k not in MISSION_KEYS]
    if bad:
        raise InstanceFileError(f"load_instance: {bad[0]!r} is not a mission field; give any of {', '.join(MISSION_KEYS)}")
    p = as_path(path, "instance file", InstanceFileError)
    data, fmt = read_layout(p)
    if isinstance(data, dict):
        data = dict(data)
        for key, value in mission.items():
            if value is not None:
                data[key] = value
        if fmt != "native":
            absent = [k for k in ("optimize", "observable", "initial") if k not in data]
            if "formula" not in data and "mission_hoa" not in data:
                absent.insert(0, "formula")
            if absent:
                what = "a LOMAP transition system" if fmt == "lomap" else f"this {fmt} graph"
                raise InstanceFileError(
                    f"{str(p)}: {what} carries no mission: give {', '.join(absent)} "
                    "(CLI: --formula F --optimize PI --observable A,B [--decoys G] [--mission-hoa FILE] "
                    "[--initial Q])")
    base = Path.cwd() if "mission_hoa" in mission else p.parent  # a CLI path is relative to the caller
    with no_gc():  # validation builds a frozenset per state and a tuple per edge: none is garbage
        return instance_from_dict(data, str(p), base)


class InstanceDumper(yaml.SafeDumper):
    """Multi-line strings (an HOA automaton, a description) as readable ``|`` blocks."""


def _str(dumper: yaml.SafeDumper, value: str) -> yaml.Node:
    style = "|" if "\n" in value and all(ln == ln.rstrip() for ln in value.splitlines()) else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style=style)


InstanceDumper.add_representer(str, _str)


def save_instance(instance: Instance, path: str | Path) -> None:
    """Write YAML (``.yaml``/``.yml``), JSON (``.json``) or GraphML (``.graphml``); all or nothing."""
    from milp_opacity.outputs import atomic_write

    if not isinstance(instance, Instance):
        raise InstanceError(f"save_instance needs an Instance, got {type(instance).__name__}")
    p = check_writable(path, "the instance file", InstanceFileError)
    from milp_opacity.ts.annotations import unwritable_id

    why = unwritable_id(instance.node_ids)
    if why:
        raise InstanceFileError(f"cannot write {str(p)!r}: {why}")
    if p.suffix.lower() == ".graphml":
        from milp_opacity.export.graphfiles import write_graphml

        write_graphml(instance, p)
        return
    d = instance.to_dict()
    for key in ("description", "expected"):
        if key in instance._cache:
            d[key] = instance._cache[key]
    if p.suffix == ".json":
        text = json.dumps(d, indent=2) + "\n"
    else:
        text = yaml.dump(d, Dumper=InstanceDumper, sort_keys=False, default_flow_style=None, allow_unicode=True)
    atomic_write(p, text, what="the instance file", error=InstanceFileError)
