"""Reading instance, plan and result files without trusting them.

A file given by a user may be a FIFO (reading blocks forever), ``/dev/zero`` (reading
never ends), gigabytes long, nested thousands of levels deep, or a YAML "billion
laughs" whose aliases expand to more data than memory holds.  Each is refused here
with one clear :class:`~milp_opacity.errors.OpacityError` before it can hang or
exhaust the process; duplicate keys are refused too (YAML and JSON would silently
keep the last value).
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from milp_opacity.errors import OpacityError

MAX_FILE_BYTES = 64 << 20  # 64 MiB: far above any instance the solvers can handle
MAX_DEPTH = 64  # nesting levels of a document (an instance file needs 4)
MAX_NODES = 2_000_000  # values of a document once aliases are expanded


def as_path(path: Any, what: str, error: type[OpacityError]) -> Path:
    """``path`` as a Path, or ``error`` when it is not a file name at all (a number, None, bytes, ...)."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise error(f"{what}: {_short(path)} is not a file name (give a path as a string)")
    return Path(path)


def read_text(path: Any, what: str, error: type[OpacityError]) -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES`."""
    p = as_path(path, what, error)
    shown = repr(str(p))
    try:
        info = p.stat()
    except FileNotFoundError:
        raise error(f"{what} {shown} does not exist") from None
    except OSError as exc:
        raise error(f"cannot read {what} {shown}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{shown} is a directory, not {_a(what)}")
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{shown} is not a regular file (a pipe, device or socket); give {_a(what)} on disk")
    if info.st_size > MAX_FILE_BYTES:
        raise error(f"{what} {shown} has {info.st_size} bytes; at most {MAX_FILE_BYTES} are read")
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {shown}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(f"{what} {shown} is longer than {MAX_FILE_BYTES} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{shown} is not a text file ({_a(what)} is UTF-8 YAML or JSON)") from None


def writable_file(value: Any) -> str | None:
    """Why ``value`` cannot be written as a file (None: it can); see :func:`milp_opacity.outputs.output_problem`."""
    from milp_opacity.outputs import output_problem

    return output_problem(value)


def check_writable(path: Any, what: str, error: type[OpacityError]) -> Path:
    """``path`` as a Path when a file can be written there, else ``error`` saying why."""
    why = writable_file(path)
    if why:
        raise error(f"cannot write {what}: {why}")
    return Path(path)


class _Checks:
    """What both loaders check while constructing: duplicate keys refused; scalar tags resolved once per text."""

    _resolved: dict[Any, Any] | None = None

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # "<<: *base" merges may be overridden on purpose
            key = self.construct_object(key_node, deep=deep)  # type: ignore[attr-defined]
            try:
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {_short(key)} (first at line {seen[key].line + 1}); "
                        "each key may appear once", key_node.start_mark)
                seen[key] = key_node.start_mark
            except TypeError:  # an unhashable key: SafeLoader reports it below
                break
        return super().construct_mapping(node, deep=deep)  # type: ignore[misc]

    def resolve(self, kind: Any, value: Any, implicit: Any) -> Any:
        """PyYAML's regex resolution, memoised: it was most of the time of a large file (names repeat in edges)."""
        if self.yaml_path_resolvers:  # type: ignore[attr-defined]
            return super().resolve(kind, value, implicit)  # type: ignore[misc]
        memo = self._resolved
        if memo is None:
            memo = self._resolved = {}
        key = (kind, value, implicit)
        tag = memo.get(key)
        if tag is None:
            tag = memo[key] = super().resolve(kind, value, implicit)  # type: ignore[misc]
        return tag


class CheckedLoader(_Checks, yaml.SafeLoader):
    """PyYAML's safe loader with a nesting limit and duplicate keys refused (subclass it to add tags)."""

    depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            mark = self.peek_event().start_mark
            raise yaml.constructor.ConstructorError(None, None, f"nested more than {MAX_DEPTH} levels deep", mark)
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


_FAST: dict[type, type] = {}


def fast_loader(loader: type[CheckedLoader]) -> type:
    """``loader`` with libyaml's C parser and composer (3x faster on large files; same tags and checks).

    The C composer does not call :meth:`CheckedLoader.compose_node`, so the nesting limit is checked
    on the composed node tree instead.  Without libyaml, ``loader`` itself.
    """
    base = getattr(yaml, "CSafeLoader", None)
    if base is None:
        return loader
    fast = _FAST.get(loader)
    if fast is None:

        def get_single_node(self: Any) -> Any:
            node = base.get_single_node(self)
            if node is not None:
                _check_depth(node)
            return node

        fast = _FAST[loader] = type(f"Fast{loader.__name__}", (_Checks, base), {
            "yaml_constructors": dict(loader.yaml_constructors),
            "yaml_multi_constructors": dict(loader.yaml_multi_constructors),
            "get_single_node": get_single_node})
    return fast


def _check_depth(root: yaml.Node) -> None:
    """The composed tree is at most :data:`MAX_DEPTH` deep (a node shared through aliases is visited per depth)."""
    deepest: dict[int, int] = {}
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise yaml.constructor.ConstructorError(None, None, f"nested more than {MAX_DEPTH} levels deep",
                                                    node.start_mark)
        if isinstance(node, yaml.ScalarNode) or deepest.get(id(node), 0) >= depth:
            continue
        deepest[id(node)] = depth
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, depth + 1) for child in node.value)
        else:
            stack.extend((child, depth + 1) for pair in node.value for child in pair)


@contextlib.contextmanager
def no_gc() -> Iterator[None]:
    """Python's cycle collector paused while millions of objects are made and none is garbage.

    Each collection walks every live object, so building a large document or instance paid it over
    and over: a quarter of a 7 MB YAML file took 7.1 s with the collector, 2.5 s without.  Process-wide
    and harmless for other threads (collection is only postponed); restored as it was found.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def parse(text: str, source: str, json_syntax: bool, error: type[OpacityError],
          loader: type[CheckedLoader] = CheckedLoader) -> Any:
    """The document in ``text`` (JSON, or YAML), checked for depth, duplicate keys and alias expansion."""
    with no_gc():
        return _parse(text, source, json_syntax, error, loader)


def _parse(text: str, source: str, json_syntax: bool, error: type[OpacityError], loader: type[CheckedLoader]) -> Any:
    kind = "JSON" if json_syntax else "YAML"
    try:
        data = (json.loads(text, object_pairs_hook=_unique_pairs) if json_syntax
                else yaml.load(text, Loader=fast_loader(loader)))  # noqa: S506 - SafeLoader subclasses
    except (yaml.YAMLError, json.JSONDecodeError, ValueError) as exc:
        raise error(f"{source} is not valid {kind}: {_first_line(exc)}") from None
    except RecursionError:
        raise error(f"{source} is not valid {kind}: nested more than {MAX_DEPTH} levels deep") from None
    if not json_syntax and "*" in text and _expanded_size(data) > MAX_NODES:  # no '*': no alias, nothing shared
        raise error(f"{source}: the document expands (through YAML aliases) to more than {MAX_NODES} values; "
                    "write the data out or use fewer aliases")
    return data


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {_short(key)}; each key may appear once")
        out[key] = value
    return out


def _expanded_size(data: Any) -> int:
    """Values in the document with every shared (aliased) part counted each time it is used; capped."""
    sizes: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(data, False)]
    while stack:
        node, done = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        if done:
            children = list(node.keys()) + list(node.values()) if isinstance(node, dict) else node
            sizes[id(node)] = min(MAX_NODES + 1, 1 + sum(sizes.get(id(c), 1) for c in children))
        elif id(node) not in sizes:
            sizes[id(node)] = 1  # cycle guard (a YAML alias to an ancestor)
            stack.append((node, True))
            stack.extend((c, False) for c in (node.values() if isinstance(node, dict) else node))
    return sizes.get(id(data), 1)


def _first_line(exc: BaseException) -> str:
    mark = getattr(exc, "problem_mark", None)
    if isinstance(exc, yaml.MarkedYAMLError) and mark is not None:  # say where, not only what
        return f"{exc.problem or exc} (line {mark.line + 1}, column {mark.column + 1})"
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:300]


def _a(what: str) -> str:
    return ("an " if what[0] in "aeiou" else "a ") + what


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
