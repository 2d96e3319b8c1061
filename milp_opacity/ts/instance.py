"""The problem instance: a weighted transition system plus the mission.

Validation happens at construction, once (the checks: :mod:`milp_opacity.ts.instance_checks`):
every later stage may assume a well-formed instance.  Messages name the offending state/edge/AP
and list the legal choices.
"""

from __future__ import annotations

import copy
import hashlib
import json
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import networkx as nx

from milp_opacity.errors import InstanceError
from milp_opacity.ts.instance_checks import OBSERVATION_MODELS as OBSERVATION_MODELS
from milp_opacity.ts.instance_checks import InstanceChecks, listing, short_repr, suggest
from milp_opacity.ts.values import check_name

_MISSION_FIELDS = frozenset({"observation", "formula", "optimize", "decoys"})
"""Fields :meth:`Instance.with_options` may change without validating the states and edges again."""
FIELDS = ("states", "initial", "edges", "formula", "optimize", "observable", "decoys", "observation", "name",
          "propositions", "unobservable", "pos", "node_ids", "mission_hoa")
"""The fields of an instance (its constructor's and :meth:`Instance.with_options`'s keywords)."""
REQUIRED_FIELDS = FIELDS[:6]
_MAP_CACHES = frozenset({"succ", "observed"})
"""Cache entries that depend on the map and ``observable`` only: :meth:`Instance.with_options` keeps them."""
_PLAIN = (str, int, float, bool, dict, list, tuple, frozenset, type(None))
"""Cache values a pickle or a deep copy keeps (metadata, hashes, adjacency); built objects (products, synthesizers:
Spot automata inside) are dropped and rebuilt on first use."""


@dataclass(eq=False)
class Instance(InstanceChecks):
    """A transition system ``T = (Q, q0, δ, Π, L, w)`` with the mission ``φ ∧ GF π`` and the intruder model.

    Build it from a file (:func:`milp_opacity.load_instance`), from a networkx
    graph (:meth:`from_networkx`) or directly; the constructor validates.
    """

    states: Mapping[str, Iterable[str]]
    initial: str
    edges: Mapping[tuple[str, str], int] | Iterable[tuple[str, str, int]]
    formula: str
    optimize: str
    observable: Iterable[str]
    decoys: Iterable[str] | None = None
    observation: str = "set"
    name: str = "instance"
    propositions: Iterable[str] | None = None
    unobservable: Iterable[str] | None = None
    pos: Mapping[Any, Any] | None = None  # state -> (x, y) or (x, y, z): where the robot is (waypoints, maps)
    node_ids: Mapping[Any, Any] | None = None  # state -> the original (non-string) node id, e.g. a grid (i, j)
    mission_hoa: str | None = None  # an automaton for φ in HOA (conjoined with `formula`); see buchi.translate
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)
    _lock: threading.RLock = field(default_factory=threading.RLock, init=False, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """Pickles and deep copies (worker pools, services) carry the problem, never its built products."""
        state = dict(self.__dict__)
        state.pop("_lock", None)
        # snapshots (dict() is atomic): other threads may be adding entries, to the memo of `observed` too
        state["_cache"] = {k: dict(v) if isinstance(v, dict) else v for k, v in dict(self._cache).items()
                           if isinstance(v, _PLAIN)}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()

    def cached(self, key: str, build: Callable[[], Any]) -> Any:
        """The cache entry ``key``, built by ``build()`` once even when several threads solve this instance."""
        got = self._cache.get(key)
        if got is None:
            with self._lock:
                got = self._cache.get(key)
                if got is None:
                    got = self._cache[key] = build()
        return got

    def clear_cache(self) -> None:
        """Drop what solves built on this instance (products, synthesizers); the file's metadata stays."""
        with self._lock:
            self._cache = {k: v for k, v in dict(self._cache).items() if isinstance(v, _PLAIN)}

    def __new__(cls, *args: Any, **kwargs: Any) -> Instance:
        """Keywords checked by name first: a typo (``observables=``) is an :class:`InstanceError` listing them."""
        from milp_opacity.keywords import check_keywords

        check_keywords("Instance", kwargs, FIELDS, InstanceError)
        given = set(FIELDS[: len(args)]) | set(kwargs)
        missing = [f for f in REQUIRED_FIELDS if f not in given]
        if missing and given:  # nothing given: copy and pickle make the object, then fill it
            raise InstanceError(f"Instance: missing {', '.join(missing)} (required: {', '.join(REQUIRED_FIELDS)})")
        return super().__new__(cls)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InstanceError(f"name must be a non-empty string, got {short_repr(self.name)}")
        check_name(self.name, "name")
        self._check_states()
        self._check_edges()
        self._check_propositions()
        self._check_mission()
        self._check_extras()

    # ---- convenient views -------------------------------------------------
    @property
    def labels(self) -> Mapping[str, frozenset[str]]:
        return self.states  # type: ignore[return-value]

    def label(self, q: str) -> frozenset[str]:
        try:
            return self.states[q]  # type: ignore[index]
        except (KeyError, TypeError):
            raise InstanceError(f"label: {short_repr(q)} is not a state{suggest(str(q), self.states)}; states: "
                                f"{listing(list(self.states)[:20])}") from None

    def weight(self, s: str, t: str) -> int:
        try:
            return self.edges[(s, t)]  # type: ignore[index]
        except (KeyError, TypeError):
            for q in (s, t):
                self.label(q)  # names a state that does not exist
            succ = sorted(self.successors[s])[:20]
            raise InstanceError(f"weight: there is no edge {s} -> {t}; the edges from {s!r} go to "
                                f"{listing(succ)}") from None

    @property
    def successors(self) -> Mapping[str, list[str]]:
        def build() -> dict[str, list[str]]:
            succ: dict[str, list[str]] = {q: [] for q in self.states}
            for s, t in self.edges:  # type: ignore[union-attr]
                succ[s].append(t)
            return succ

        return self.cached("succ", build)  # type: ignore[no-any-return]

    def observed(self, q: str) -> frozenset[str]:
        """``L(q) ∩ Π_o``: what the intruder sees at q."""
        lab = self.states[q]  # type: ignore[index]
        memo = self._cache.get("observed")
        if memo is None:  # per label: a map's labels repeat, and products ask once per node
            memo = self.cached("observed", dict)
        got = memo.get(lab)
        if got is None:
            got = memo[lab] = lab & self.observable  # type: ignore[operator]
        return got  # type: ignore[no-any-return]

    def _hoa_part(self) -> str:
        if self.mission_hoa is None:
            return ""
        from milp_opacity.buchi.translate import hoa_token

        return hoa_token(self.mission_hoa) + " & "

    @property
    def spot_formula(self) -> str:
        """φ as Spot reads it: every proposition named in it written so that Spot sees that proposition.

        ``formula`` is kept as the user wrote it (``GF Fuel``); this is ``GF "Fuel"``
        (docs/semantics.md, "Proposition names in formulas").
        """
        text = self._cache.get("spot_formula")
        if text is None:
            self._check_formula()
            text = self._cache["spot_formula"]
        return text  # type: ignore[no-any-return]

    @property
    def mission(self) -> str:
        """The full mission ``φ ∧ GF π`` in Spot syntax (propositions quoted where Spot needs it; with a
        ``[hoa:…]`` conjunct for an HOA φ)."""
        from milp_opacity.buchi.translate import ap_text

        return f"{self._hoa_part()}({self.spot_formula}) & GF {ap_text(self.optimize)}"  # type: ignore[arg-type]

    def decoy_mission(self, gamma: str) -> str:
        from milp_opacity.buchi.translate import ap_text

        return f"{self.mission} & GF {ap_text(gamma)}"

    def node(self, q: str) -> Any:
        """The original node id of state ``q`` (from :meth:`from_networkx`; the name itself otherwise)."""
        if self.node_ids and q in self.node_ids:
            return self.node_ids[q]  # type: ignore[index]
        self.label(q)  # an unknown state is an error naming it, not its own "id"
        return q

    def graph(self) -> nx.DiGraph:
        """The TS as a networkx DiGraph (node attr ``aps``, edge attr ``weight``)."""
        g = nx.DiGraph(name=self.name)
        for q, aps in self.states.items():
            g.add_node(q, aps=sorted(aps))
        for (s, t), w in self.edges.items():  # type: ignore[union-attr]
            g.add_edge(s, t, weight=w)
        return g

    @classmethod
    def from_networkx(cls, graph: nx.Graph, *, initial: Any = None, formula: str | None = None,
                      optimize: str | None = None, observable: Iterable[str] | None = None,
                      **options: Any) -> Instance:
        """Build an instance from a networkx graph (see :func:`milp_opacity.ts.graphs.networkx_fields`).

        Nodes carry a list of APs (``aps``) and optionally a position (``pos``); edges carry a
        ``weight``.  An undirected graph gives both directions; non-string node ids
        (e.g. ``grid_2d_graph``'s tuples) are kept in :attr:`node_ids` (:meth:`node`).
        """
        from milp_opacity.keywords import check_keywords
        from milp_opacity.ts.graphs import LEGAL_OPTIONS, networkx_fields

        required = ("initial", "formula", "optimize", "observable")
        check_keywords("from_networkx", options, required + LEGAL_OPTIONS, InstanceError)
        missing = [k for k, v in zip(required, (initial, formula, optimize, observable), strict=True) if v is None]
        if missing:
            raise InstanceError(f"from_networkx needs {', '.join(missing)} (keywords: initial=the start node, "
                                "formula=the LTL mission, optimize=the proposition pi, observable=the observed APs)")
        return Instance(**networkx_fields(graph, initial=initial, formula=formula, optimize=optimize,
                                          observable=observable, **options))

    def to_networkx(self) -> nx.DiGraph:
        """The TS with its original node ids (``node_ids``), ``aps``, ``pos`` and ``weight`` attributes."""
        g = nx.DiGraph(name=self.name)
        for q, aps in self.labels.items():
            attrs: dict[str, Any] = {"aps": sorted(aps)}
            if self.pos and q in self.pos:
                attrs["pos"] = tuple(self.pos[q])
            g.add_node(self.node(q), **attrs)
        for (s, t), w in self.edges.items():  # type: ignore[union-attr]
            g.add_edge(self.node(s), self.node(t), weight=w)
        return g

    def to_dict(self) -> dict[str, Any]:
        """Plain data in the instance-file layout (round-trips through :func:`load_instance`)."""
        d: dict[str, Any] = {
            "name": self.name,
            "initial": self.initial,
            "states": {q: sorted(aps) for q, aps in self.states.items()},
            "edges": [[s, t, w] for (s, t), w in self.edges.items()],  # type: ignore[union-attr]
            "formula": self.formula,
            "optimize": self.optimize,
            "observable": sorted(self.observable),
            "decoys": list(self.decoys),  # type: ignore[arg-type]
            "observation": self.observation,
        }
        used = frozenset().union(*self.states.values())
        if self.propositions != used:
            d["propositions"] = sorted(self.propositions)  # type: ignore[arg-type]
        from milp_opacity.ts.annotations import plain

        if self.pos:
            d["pos"] = {q: list(xy) for q, xy in self.pos.items()}
        if self.node_ids:
            d["node_ids"] = {q: plain(n) for q, n in self.node_ids.items()}
        if self.mission_hoa is not None:
            d["mission_hoa"] = self.mission_hoa
        return d

    def content_hash(self) -> str:
        """SHA-256 of the problem's canonical content: the TS, the mission and the intruder model.

        Independent of the name, the order states/edges/lists are written in, positions and
        other annotations, so a result can be matched to "the same problem" across files.
        """
        key = self._cache.get("content_hash")
        if key is None:
            content = {
                "states": {q: sorted(aps) for q, aps in sorted(self.states.items())},
                "initial": self.initial,
                "edges": sorted([s, t, w] for (s, t), w in self.edges.items()),  # type: ignore[union-attr]
                "formula": self.formula, "optimize": self.optimize,
                "observable": sorted(self.observable), "decoys": sorted(self.decoys),  # type: ignore[arg-type]
                "observation": self.observation, "propositions": sorted(self.propositions),  # type: ignore[arg-type]
            }
            if self.mission_hoa is not None:
                content["mission_hoa"] = self.mission_hoa
            text = json.dumps(content, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
            key = self._cache["content_hash"] = hashlib.sha256(text.encode()).hexdigest()
        return key

    def with_options(self, **changes: Any) -> Instance:
        """A copy with some mission fields changed (validated again).

        Changing only :data:`_MISSION_FIELDS` keeps the validated states and edges (shared, read-only) and checks
        the mission again: solvers switch a map's observation model or formula, and re-validating 400,000 states
        and their edges took seconds each time."""
        from milp_opacity.keywords import check_keywords

        check_keywords("with_options", changes, FIELDS, InstanceError)
        if changes and changes.keys() <= _MISSION_FIELDS:
            new = copy.copy(self)
            new._cache = {k: v for k, v in dict(self._cache).items() if k in _MAP_CACHES}  # the map's, not the mission's
            for key, value in changes.items():
                setattr(new, key, value)
            new._check_mission()
            return new
        d = self.to_dict()
        d.update(changes)
        return Instance(**d)

    @property
    def num_states(self) -> int:
        return len(self.states)

    @property
    def num_edges(self) -> int:
        return len(self.edges)  # type: ignore[arg-type]
