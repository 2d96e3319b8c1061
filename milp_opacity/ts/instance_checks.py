"""The checks an :class:`~milp_opacity.ts.instance.Instance` runs when it is built: states, edges, propositions,
the roles of the propositions (observed, optimized, decoys) and the mission formula.

A mixin (no import of ``ts.instance``, which imports it): :class:`Instance` inherits the checks, so a bad
instance fails at construction with an :class:`InstanceError` naming what is wrong and what is allowed.
"""

from __future__ import annotations

import difflib
import reprlib
from collections.abc import Iterable, Mapping
from typing import Any

from milp_opacity.errors import FormulaError, InstanceError
from milp_opacity.ts.values import as_weight, check_name, check_weight_range

OBSERVATION_MODELS = ("set", "sequence")


def short_repr(value: Any) -> str:
    """A repr that stays short whatever the value (a message must not print a whole file)."""
    return reprlib.repr(value)


def _edge_items(edges: Any) -> list[Any]:
    """The edges as a list of items ``[source, target, weight]``, from a list or a mapping (s, t) -> w."""
    if isinstance(edges, Mapping):
        items = []
        for key, w in edges.items():
            if not isinstance(key, tuple) or len(key) != 2:
                raise InstanceError(f"edges: key {short_repr(key)} is not a pair (source, target); a mapping of edges "
                                    "maps (source, target) to a weight")
            items.append((key[0], key[1], w))
        return items
    if isinstance(edges, (str, bytes)) or not isinstance(edges, Iterable):
        raise InstanceError(f"edges must be a list of [source, target, weight], got {short_repr(edges)}")
    return list(edges)


def suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def listing(items: Iterable[str]) -> str:
    items = sorted(items)
    return "{" + ", ".join(items) + "}" if items else "{} (none)"


def _name_list(value: Any, what: str) -> list[Any]:
    """A list of names from a string, list, tuple or set; anything else is a clear error, not a TypeError."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    if isinstance(value, Iterable) and not isinstance(value, (Mapping, bytes)):
        items = list(value)
        for item in items:
            if not isinstance(item, str):
                raise InstanceError(f"{what}: {short_repr(item)} is not a proposition name; give a list of names")
        return items
    raise InstanceError(f"{what}: {short_repr(value)} is not a list of proposition names")


class InstanceChecks:
    """The constructor's checks, one per concern (``Instance.__post_init__`` calls them in order)."""

    states: Any
    initial: Any
    edges: Any
    formula: Any
    optimize: Any
    observable: Any
    decoys: Any
    observation: Any
    propositions: Any
    unobservable: Any
    pos: Any
    node_ids: Any
    mission_hoa: Any
    _cache: dict[str, Any]

    def _check_mission(self) -> None:
        """What is optimized and observed, the observation model and the formula (after the propositions)."""
        self._check_roles()
        if self.observation not in OBSERVATION_MODELS:
            raise InstanceError(
                f"observation: {short_repr(self.observation)} is not an observation model; choose one of "
                + ", ".join(OBSERVATION_MODELS)
            )
        if not isinstance(self.formula, str) or not self.formula.strip():
            raise FormulaError("formula: give an LTL formula in Spot syntax (use 'true' for no extra mission)")
        self._check_formula()

    def _check_states(self) -> None:
        """States, their labels and the initial state (names become strings)."""
        if not isinstance(self.states, Mapping) or not self.states:
            raise InstanceError("states must be a non-empty mapping state -> list of atomic propositions")
        labels: dict[str, frozenset[str]] = {}
        for raw, aps in self.states.items():
            if not isinstance(raw, (str, int)) or isinstance(raw, bool):
                raise InstanceError(f"state name {short_repr(raw)} must be a string")
            s = str(raw)
            if s in labels:
                raise InstanceError(f"state {s!r} is declared twice")
            check_name(s, "state name")
            aps = _name_list(aps, f"state {s!r}")
            for ap in aps:
                if not ap.isidentifier():
                    raise InstanceError(
                        f"state {s!r}: proposition {ap!r} is not a valid name (letters, digits, underscore; "
                        "not starting with a digit)"
                    )
            labels[s] = frozenset(aps)
        self.states = labels
        if isinstance(self.initial, (str, int)) and not isinstance(self.initial, bool):
            self.initial = str(self.initial)
        if not isinstance(self.initial, str) or self.initial not in labels:
            raise InstanceError(
                f"initial state {short_repr(self.initial)} is not a declared state; declared states: {listing(labels)}"
                + (suggest(self.initial, labels) if isinstance(self.initial, str) else "")
            )

    def _check_edges(self) -> None:
        """Edges ``[source, target, weight]`` between declared states, each once, positive integer weights."""
        labels = self.states
        items = _edge_items(self.edges)
        edges: dict[tuple[str, str], int] = {}
        for i, item in enumerate(items):
            if not isinstance(item, (list, tuple)) or len(item) != 3:
                raise InstanceError(f"edge #{i} is {short_repr(item)}; each edge is [source, target, weight]")
            for end in item[:2]:
                if not isinstance(end, (str, int)) or isinstance(end, bool):
                    raise InstanceError(f"edge #{i}: {short_repr(end)} is not a state name; each edge is "
                                        "[source, target, weight]")
            s, t, w = str(item[0]), str(item[1]), item[2]
            for end, role in ((s, "source"), (t, "target")):
                if end not in labels:
                    raise InstanceError(
                        f"edge {s} -> {t}: {role} {end!r} is not a declared state{suggest(end, labels)}; "
                        f"declared states: {listing(labels)}"
                    )
            if (s, t) in edges:
                raise InstanceError(f"edge {s} -> {t} is declared twice; keep one (the TS is a simple digraph)")
            edges[(s, t)] = as_weight(w, f"edge {s} -> {t}")
        check_weight_range(edges)
        self.edges = edges

    def _check_propositions(self) -> None:
        """The propositions: those the labels use, or the declared list (which must contain them)."""
        used = frozenset().union(*self.states.values())
        if self.propositions is None:
            props = used
        else:
            props = frozenset(_name_list(self.propositions, "propositions"))
            for p in props:
                if not p.isidentifier():
                    raise InstanceError(f"proposition {p!r} is not a valid name")
            extra = used - props
            if extra:
                raise InstanceError(
                    f"labels use propositions {listing(extra)} that are not in 'propositions' {listing(props)}"
                )
        self.propositions = props

    def _check_roles(self) -> None:
        """What is optimized, what the intruder sees, and the decoy candidates Γ."""
        props = self.propositions

        def check_aps(names: Iterable[str], what: str) -> frozenset[str]:
            out = set()
            for n in _name_list(names, what):
                if n not in props:
                    raise InstanceError(
                        f"{what}: {n!r} is not an atomic proposition of the instance{suggest(str(n), props)}; "
                        f"known propositions: {listing(props)}"
                    )
                out.add(n)
            return frozenset(out)

        if not isinstance(self.optimize, str) or self.optimize not in props:
            raise InstanceError(
                f"optimize: {short_repr(self.optimize)} is not an atomic proposition of the instance"
                f"{suggest(str(self.optimize), props)}; known propositions: {listing(props)}"
            )
        if self.observable is None:
            raise InstanceError("observable: list the propositions the intruder sees (may be empty: [])")
        obs = check_aps(self.observable, "observable")
        if self.unobservable is not None:
            unobs = check_aps(self.unobservable, "unobservable")
            both = obs & unobs
            if both:
                raise InstanceError(
                    f"propositions {listing(both)} are listed as both observable and unobservable; "
                    "each proposition is one or the other"
                )
            missing = props - obs - unobs
            if missing:
                raise InstanceError(
                    f"propositions {listing(missing)} are neither observable nor unobservable; "
                    "list each proposition in exactly one of the two"
                )
        self.observable = obs
        self.unobservable = props - obs
        allowed_decoys = frozenset(self.unobservable - {self.optimize})
        if self.decoys is None:
            decoys = sorted(allowed_decoys)
        else:
            decoys_list = _name_list(self.decoys, "decoys")
            decoys = []
            for d in decoys_list:
                if d not in allowed_decoys:
                    why = (
                        "it is observable" if d in obs else
                        "it is the optimized proposition" if d == self.optimize else
                        "it is not a proposition of the instance" + suggest(str(d), props)
                    )
                    raise InstanceError(
                        f"decoys: {d!r} cannot be a decoy ({why}); decoys are unobservable propositions "
                        f"other than {self.optimize!r}: {listing(allowed_decoys)}"
                    )
                if d not in decoys:
                    decoys.append(d)
        if not decoys:
            raise InstanceError(
                "no decoy candidate: the decoy set Γ must be a non-empty subset of the unobservable "
                f"propositions other than optimize={self.optimize!r}, which here are {listing(allowed_decoys)}"
            )
        self.decoys = tuple(decoys)

    def _check_extras(self) -> None:
        """The HOA mission automaton, positions and node ids (after the states and propositions)."""
        if self.mission_hoa is not None:
            from milp_opacity.buchi.translate import check_hoa

            self.mission_hoa = check_hoa(self.mission_hoa, self.propositions)  # type: ignore[arg-type]
        from milp_opacity.ts.annotations import check_node_ids, check_positions

        self.pos = check_positions(self.pos, self.states)
        self.node_ids = check_node_ids(self.node_ids, self.states)

    def _check_formula(self) -> None:
        from milp_opacity.buchi.translate import formula_aps, quote_names, split_word_hint

        spot_text = quote_names(self.formula, self.propositions)  # type: ignore[arg-type]
        try:
            aps = formula_aps(spot_text)
        except FormulaError as exc:  # Spot says what is wrong; add what is allowed
            raise FormulaError(
                f"{exc}; LTL operators: ! & | -> <-> X F G U R W M, constants true false; "
                f"propositions: {listing(self.propositions)}"
            ) from None
        unknown = [a for a in aps if a not in self.propositions]
        if unknown:
            a = unknown[0]
            raise FormulaError(
                f"formula {self.formula!r} mentions {a!r}, which is not an atomic proposition of the instance"
                f"{suggest(a, self.propositions)}{split_word_hint(self.formula, a)}; "
                f"known propositions: {listing(self.propositions)}"
            )
        self._cache["spot_formula"] = spot_text
