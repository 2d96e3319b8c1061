"""A JSON Schema (draft 2020-12) of the instance file format (docs/instance_format.md).

Made from the loader's own key lists (:data:`milp_opacity.ts.io.REQUIRED`, ``OPTIONAL``) and
observation models, with one definition per key below; a test checks that every key the loader
knows has a definition here and no other, so the two cannot drift.  The schema checks the
*structure* (known keys, required keys, the type of each value); what needs the whole instance
(edge ends are declared states, propositions exist, ``Γ`` is non-empty, the formula parses) is the
loader's, which also gives the friendlier messages.  Editors and CI checks can use it::

    milp-opacity schema > instance.schema.json
"""

from __future__ import annotations

from typing import Any

from milp_opacity.ts.instance import OBSERVATION_MODELS
from milp_opacity.ts.io import OPTIONAL, REQUIRED

DIALECT = "https://json-schema.org/draft/2020-12/schema"

_STATE: dict[str, Any] = {"type": ["string", "integer"], "description": "a state name (an integer is read as its "
                                                                        "decimal string)"}
_NAME: dict[str, Any] = {"type": "string", "minLength": 1, "description": "an atomic proposition"}
_NAMES: dict[str, Any] = {"anyOf": [{"type": "array", "items": _NAME}, _NAME],
                          "description": "a list of atomic propositions (one name may stand alone)"}
_WEIGHT: dict[str, Any] = {"type": "integer", "minimum": 1,
                           "description": "the travel time: a positive integer (2.0 is read as 2)"}

FIELDS: dict[str, dict[str, Any]] = {
    "initial": dict(_STATE, description="the initial state q0, one of 'states'"),
    "states": {"type": "object", "minProperties": 1,
               "additionalProperties": {"anyOf": [{"type": "null"}, _NAMES["anyOf"][0], _NAME]},
               "description": "state -> the atomic propositions true there (L(q)); [] or nothing for none"},
    "edges": {"type": "array",
              "items": {"type": "array", "prefixItems": [_STATE, _STATE, _WEIGHT], "minItems": 3, "maxItems": 3,
                        "items": False},
              "description": "[source, target, weight], at most one edge per ordered pair"},
    "formula": {"type": "string", "pattern": r"\S",
                "description": "the mission φ in Spot's LTL syntax ('true' for none); the solver adds GF π"},
    "optimize": dict(_NAME, description="π, whose longest revisit time J_ρ(π) is minimised"),
    "observable": dict(_NAMES, description="Π_o, the propositions the intruder sees (may be [])"),
    "name": {"type": "string", "minLength": 1, "description": "used in output (default: the file name)"},
    "decoys": {"anyOf": [{"type": "null"}, *_NAMES["anyOf"]],
               "description": "Γ, decoy candidates: unobservable propositions other than π (default: all of them)"},
    "observation": {"enum": list(OBSERVATION_MODELS), "description": "what the intruder sees (default: set)"},
    "propositions": {"anyOf": [{"type": "null"}, *_NAMES["anyOf"]],
                     "description": "Π, when it has propositions no state carries"},
    "unobservable": {"anyOf": [{"type": "null"}, *_NAMES["anyOf"]],
                     "description": "Π_uo, a cross-check: disjoint from 'observable', together they cover Π"},
    "pos": {"anyOf": [{"type": "null"},
                      {"type": "object", "additionalProperties": {"type": "array", "items": {"type": "number"},
                                                                  "minItems": 2, "maxItems": 3}}],
            "description": "state -> [x, y] or [x, y, z]: positions for maps and waypoints (not part of the problem)"},
    "node_ids": {"anyOf": [{"type": "null"}, {"type": "object"}],
                 "description": "state -> the original (non-string) node id (not part of the problem)"},
    "mission_hoa": {"type": "string", "pattern": r"\S",
                    "description": "an automaton for φ in HOA: the text (starting 'HOA: v1') or a .hoa file's path"},
    "description": {"description": "free text, kept, not interpreted"},
    "expected": {"type": "object", "description": "known answers (J_star, J_rho, period, ...), for tests only"},
}


def instance_schema() -> dict[str, Any]:
    """The schema as plain data (JSON-serialisable); ``formula`` may be left out when ``mission_hoa`` is given."""
    unknown = [k for k in REQUIRED + OPTIONAL if k not in FIELDS]
    if unknown:  # (tests/test_schema.py checks this too; here it keeps a half-edited loader from shipping one)
        raise KeyError(f"no schema definition for the loader's key {unknown[0]!r}")
    required = [k for k in REQUIRED if k != "formula"]
    return {
        "$schema": DIALECT,
        "title": "milp_opacity instance",
        "description": "A weighted transition system, an LTL mission φ ∧ GF π and the intruder model "
                       "(docs/instance_format.md). The loader checks more than this schema (see there).",
        "type": "object",
        "properties": {k: FIELDS[k] for k in REQUIRED + OPTIONAL},
        "required": required,
        "anyOf": [{"required": ["formula"]}, {"required": ["mission_hoa"]}],
        "additionalProperties": False,
    }
