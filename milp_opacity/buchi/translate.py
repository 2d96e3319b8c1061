"""LTL → Büchi automata and lasso-word acceptance, both by Spot.

No hand-written translator: Spot's ``translate`` gives a state-based Büchi
automaton (SBA), and acceptance of an ultimately periodic word is decided by
Spot's emptiness check of the automaton intersected with the word.

A mission may also be given as an automaton in HOA (``Instance.mission_hoa``, CLI
``--mission-hoa``): it stands for φ (or the part of φ the user has as an automaton; it
is conjoined with ``formula``).  The package adds ``GF π`` (and ``GF γ``) itself, as for a
formula: mission texts then read ``[hoa:<key>] & (φ) & GF π``, and :func:`buchi` builds
Spot's product of the user's automaton with the translated rest, post-processed by Spot
into a state-based Büchi automaton.  Any acceptance condition Spot reads is accepted;
the automaton reads the label ``L(q)`` of every state the run enters, the initial state
included (the same words as a formula's).
"""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import threading
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import spot
from spot import buddy

from milp_opacity import limits
from milp_opacity.errors import FormulaError


@lru_cache(maxsize=512)
def parse_formula(text: str) -> spot.formula:
    """Parse Spot LTL syntax; a syntax error becomes a :class:`FormulaError` quoting Spot."""
    try:
        return spot.formula(text)
    except SyntaxError as exc:  # Spot reports parse errors as SyntaxError
        msg = " ".join(str(exc).split())
        raise FormulaError(f"formula {text!r} is not valid LTL in Spot syntax: {msg}") from None


def formula_aps(text: str) -> list[str]:
    """The atomic propositions a formula mentions (their names, unquoted), in order of appearance."""
    return [a.ap_name() for a in spot.atomic_prop_collect(parse_formula(text))]


# ---- proposition names in formula text (docs/semantics.md, "Proposition names in formulas") ----
# Words Spot reads as operators or constants however they are followed: a proposition with such a
# name must be written in double quotes, and the bare word is refused when it is also a name.
_OPERATOR_WORD = re.compile(r"[FGX]+|[URWMV]|true|false")
_WORD = re.compile(r"(?<!\w)[^\W\d]\w*")
_QUOTED = re.compile(r'"(?:[^"\\]|\\.)*"')
_ALTERNATIVE = {"true": "1", "false": "0", "F": "<>", "G": "[]", "X": "()", "R": "V"}


@lru_cache(maxsize=4096)
def ap_text(name: str) -> str:
    """How to write the proposition ``name`` for Spot: bare when Spot reads it back as itself, else ``"name"``.

    Spot's own printer is not enough: it prints the proposition ``V`` bare, which it then
    reads as the release operator.
    """
    text = str(spot.formula.ap(name))
    try:
        back = spot.formula(text)
        if back.kind() == spot.op_ap and back.ap_name() == name:
            return text
    except SyntaxError:
        pass
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def is_operator_word(word: str) -> bool:
    """Spot reads the bare word as operators or a constant (``true``, ``F``, ``GF``, ``U``, ...)."""
    return _OPERATOR_WORD.fullmatch(word) is not None


def quote_names(text: str, names: Iterable[str]) -> str:
    """``text`` with every bare word that is exactly one of ``names`` written as Spot's quoted proposition.

    So ``GF Fuel`` means the proposition ``Fuel`` (Spot alone reads ``F uel``) when
    ``Fuel`` is a name; words that name nothing keep Spot's meaning.  A bare word that
    is both a name and a Spot operator or constant (``F``, ``true``, ``GF``, ...) is
    ambiguous and refused with a :class:`FormulaError`; ``"F"`` names the proposition.
    """
    known = frozenset(names)
    pieces: list[str] = []
    at = 0
    for quoted in [*_QUOTED.finditer(text), None]:
        end = len(text) if quoted is None else quoted.start()
        pieces.append(_WORD.sub(lambda m: _quote_word(m.group(0), known, text), text[at:end]))
        if quoted is not None:
            pieces.append(quoted.group(0))
            at = quoted.end()
    return "".join(pieces)


def _quote_word(word: str, known: frozenset[str], text: str) -> str:
    if word not in known:
        return word
    if is_operator_word(word):
        what = "constant" if word in ("true", "false") else "operator"
        alt = _ALTERNATIVE.get(word)
        other = (f", or {alt} for the {what}" if alt else
                 ", or separate the operators (G F ...)" if len(word) > 1 else ", or rename the proposition")
        raise FormulaError(
            f"formula {text!r}: the bare word {word!r} is both Spot's {what} {word} and a proposition of this "
            f'instance; write "{word}" (in double quotes) for the proposition{other}')
    return ap_text(word)


def split_word_hint(text: str, ap: str) -> str:
    """Why a formula mentions ``ap``: Spot read a word such as ``Fuel`` as ``F uel`` (empty if not that)."""
    for m in _WORD.finditer(_QUOTED.sub(" ", text)):
        word = m.group(0)
        head = word[: len(word) - len(ap)]
        if word.endswith(ap) and head and re.fullmatch(r"[FGX]+", head):
            return (f" (Spot reads the word {word!r} as {' '.join(head)} {ap}; to mean a proposition named "
                    f'{word!r}, declare it or write "{word}")')
    return ""


@dataclass(frozen=True)
class Buchi:
    """A state-based Büchi automaton from Spot, with the data the product needs.

    ``edges[b]`` lists ``(b', cond)`` with ``cond`` a BDD over ``aps``.
    """

    formula: str
    aut: spot.twa_graph
    aps: tuple[str, ...]
    initial: int
    num_states: int
    accepting: frozenset[int]
    edges: tuple[tuple[tuple[int, object], ...], ...]
    _memo: dict[Any, Any] = field(default_factory=dict, compare=False, hash=False, repr=False)
    """Letters and successor lists already computed: a map's labels repeat, so its 100,000 states need a few."""

    @property
    def num_edges(self) -> int:
        return sum(len(e) for e in self.edges)

    def letter(self, aps_true: Iterable[str]) -> object:
        """The BDD of the full letter that sets exactly ``aps_true`` (restricted to ``aps``)."""
        key = aps_true if isinstance(aps_true, frozenset) else frozenset(aps_true)
        got = self._memo.get(key)
        if got is None:
            got = self._memo[key] = letter_bdd(self.aut, self.aps, key)
        return got

    def successors(self, b: int, aps_true: Iterable[str]) -> list[int]:
        """States reached from ``b`` reading the letter ``aps_true``."""
        return list(self.moves(b, aps_true if isinstance(aps_true, frozenset) else frozenset(aps_true)))

    def moves(self, b: int, aps_true: frozenset[str]) -> tuple[int, ...]:
        """:meth:`successors` as the memo's own tuple (no copy: products call it once per arc)."""
        key = (b, aps_true)
        got = self._memo.get(key)
        if got is None:
            let = self.letter(aps_true)
            got = self._memo[key] = tuple(d for d, cond in self.edges[b]
                                          if (cond & let) != buddy.bddfalse)  # type: ignore[operator]
        return got  # type: ignore[return-value]

    def to_dot(self) -> str:
        """Spot's own DOT rendering of the automaton."""
        return self.aut.to_str("dot")

    def to_hoa(self) -> str:
        """The automaton in the Hanoi Omega-Automata format, written by Spot."""
        return self.aut.to_str("hoa") + "\n"


def letter_bdd(aut: spot.twa_graph, aps: Sequence[str], aps_true: frozenset[str]) -> object:
    d = aut.get_dict()
    b = buddy.bddtrue
    for ap in aps:
        v = d.varnum(spot.formula.ap(ap))
        b &= buddy.bdd_ithvar(v) if ap in aps_true else buddy.bdd_nithvar(v)
    return b


_HOA_TOKEN = re.compile(r"^\[hoa:([0-9a-f]{16})\] & (.*)$", re.S)
HOA_KEEP = 256
"""HOA automata remembered for mission texts, least recently named dropped first (a service loads many instances)."""
_HOA: OrderedDict[str, str] = OrderedDict()  # key -> HOA text of the automata named in mission texts
_HOA_LOCK = threading.Lock()


def hoa_token(text: str) -> str:
    """The conjunct that names an HOA automaton inside a mission text (registers it on the way).

    ``Instance.mission`` calls this each time it is read, so an instance in use keeps its
    automaton registered however many others came and went since."""
    key = hashlib.sha256(text.encode()).hexdigest()[:16]
    with _HOA_LOCK:
        _HOA[key] = text
        _HOA.move_to_end(key)
        while len(_HOA) > HOA_KEEP:
            _HOA.popitem(last=False)
    return f"[hoa:{key}]"


def _hoa_text(key: str) -> str | None:
    with _HOA_LOCK:
        return _HOA.get(key)


UNTRUSTED_PROPS = ("weak", "terminal", "very_weak", "inherently_weak", "stutter_invariant", "unambiguous",
                   "semi_deterministic")
"""Properties an HOA header may claim that Spot would trust unchecked (``trust_hoa``); a lying header once gave a
wrong global answer.  They are parsed with ``trust_hoa=False`` and reset to "maybe" here, so Spot recomputes what it
needs; ``deterministic`` and ``complete`` are checked by Spot's parser itself (a lie is a parse error)."""


def _parse_hoa(text: str) -> spot.twa_graph:
    """The automaton in ``text`` with no declared property trusted, existential (alternation removed exactly)."""
    if not isinstance(text, str) or not text.lstrip().startswith("HOA:"):
        raise FormulaError("mission_hoa: not an automaton in HOA format (the text must start with 'HOA: v1')")
    try:
        aut = spot.automaton(text if text.endswith("\n") else text + "\n", trust_hoa=False)
    except (RuntimeError, SyntaxError, OSError) as exc:
        msg = " ".join(str(exc).split())
        raise FormulaError(f"mission_hoa: Spot cannot read the HOA automaton: {msg}") from None
    for prop in UNTRUSTED_PROPS:
        getattr(aut, f"prop_{prop}")(spot.trival.maybe())
    if not aut.is_existential():
        try:
            aut = spot.remove_alternation(aut)
        except RuntimeError as exc:
            msg = " ".join(str(exc).split())
            raise FormulaError(
                "mission_hoa: the automaton is alternating (universal branching) and Spot cannot remove the "
                f"alternation exactly ({msg}); give a nondeterministic automaton (e.g. 'autfilt --gba') or one "
                "with weak, Büchi or co-Büchi acceptance") from None
    return aut


def check_hoa(text: str, propositions: Iterable[str]) -> str:
    """Validate an HOA mission automaton; return it as Spot writes it (one canonical text per automaton)."""
    aut = _parse_hoa(text)
    known = frozenset(propositions)
    unknown = sorted(a.ap_name() for a in aut.ap() if a.ap_name() not in known)
    if unknown:
        raise FormulaError(f"mission_hoa: the automaton reads {unknown[0]!r}, which is not an atomic proposition "
                           f"of the instance; known propositions: {{{', '.join(sorted(known))}}}")
    try:  # any acceptance must become Büchi now, not when a solver builds the product
        spot.postprocess(aut, "Buchi", "state-based", "low")
    except RuntimeError as exc:
        msg = " ".join(str(exc).split())
        raise FormulaError(f"mission_hoa: Spot cannot turn the automaton into a Büchi automaton: {msg}") from None
    return aut.to_str("hoa") + "\n"


TRANSLATION = ("Buchi", "state-based", "small", "high")
SMALL_FORMULA = 40  # Spot length up to which translation runs in-process (measured: < 0.2 s for random LTL)


def _mission_automaton(formula_text: str) -> spot.twa_graph:
    m = _HOA_TOKEN.match(formula_text)
    ltl = m.group(2) if m else formula_text
    aut = _translate(parse_formula(ltl), ltl)
    if m:
        text = _hoa_text(m.group(1))
        if text is None:
            raise FormulaError(f"mission {formula_text!r} names an HOA automaton this process has not loaded "
                               "(or has dropped since: read the instance's mission again)")
        aut = _hoa_product(_parse_hoa(text), aut)
        limits.current().check("automaton translation")
    return aut


SMALL_PRODUCT = 400
"""Product size (HOA states × formula automaton states) up to which the HOA mission's product is simplified
in-process; a larger one under a deadline goes to a subprocess killed at the deadline (Spot's simplification of a
few thousand states takes seconds to minutes and cannot be interrupted)."""

_CHILD_PRODUCT = ("import sys, json, spot; d = json.loads(sys.stdin.buffer.read().decode('utf-8')); "
                  "a, b = (spot.automaton(d[k], trust_hoa=False) for k in ('hoa', 'ltl')); "
                  "sys.stdout.buffer.write(spot.postprocess(spot.product(a, b), *sys.argv[1:]).to_str('hoa')"
                  ".encode('utf-8'))")
"""The product subprocess: both automata in HOA (JSON on stdin), the simplified product in HOA on stdout."""


def _hoa_product(hoa: spot.twa_graph, aut: spot.twa_graph) -> spot.twa_graph:
    """The HOA mission's automaton times the formula's, simplified to state-based Büchi, within the deadline."""
    deadline = limits.current()
    if deadline.at is None or hoa.num_states() * aut.num_states() <= SMALL_PRODUCT:
        return spot.postprocess(spot.product(hoa, aut), *TRANSLATION)
    payload = json.dumps({"hoa": hoa.to_str("hoa"), "ltl": aut.to_str("hoa")})
    out = _run_child(_CHILD_PRODUCT, payload, "the HOA mission's product with the formula")
    return spot.automaton(out, trust_hoa=False)


_CHILD = ("import sys, spot; f = spot.formula(sys.stdin.buffer.read().decode('utf-8')); "
          "sys.stdout.buffer.write(spot.translate(f, *sys.argv[1:]).to_str('hoa').encode('utf-8'))")
"""The translating subprocess: the formula on stdin, Spot's options as arguments, the automaton in HOA on stdout."""


def _translate(f: spot.formula, text: str) -> spot.twa_graph:
    """Spot's translation, within the current deadline (:mod:`milp_opacity.limits`).

    Spot cannot be interrupted (and holds the GIL while it works), so a large formula under
    a deadline is translated by a fresh Python subprocess (not forked: safe with threads, and the
    same on Windows and macOS) that is killed when the deadline passes; the automaton comes
    back as HOA text.  Small formulas, or no deadline, translate in-process.
    """
    deadline = limits.current()
    deadline.check("automaton translation")
    if deadline.at is None or spot.length(f) <= SMALL_FORMULA:
        return spot.translate(f, *TRANSLATION)
    return spot.automaton(_run_child(_CHILD, text, f"Spot's translation of {str(f)[:200]!r}"))  # str(f) prints V bare


def _run_child(script: str, stdin: str, what: str) -> str:
    """``script`` in a fresh Python subprocess fed ``stdin``, killed when the current deadline passes: its HOA."""
    deadline = limits.current()
    proc = subprocess.Popen([sys.executable, "-c", script, *TRANSLATION], stdin=subprocess.PIPE,  # noqa: S603
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, encoding="utf-8", errors="replace")
    try:
        out, err = proc.communicate(stdin, timeout=deadline.left())
    except subprocess.TimeoutExpired:
        raise limits.TimeLimitReached("automaton translation") from None
    finally:
        if proc.poll() is None:  # out of time, or interrupted: the work goes with us
            proc.kill()
            proc.communicate()
    if proc.returncode != 0 or not out.startswith("HOA:"):
        why = (err.strip().splitlines() or [f"exit code {proc.returncode}"])[-1]
        raise FormulaError(f"{what} failed in its subprocess: {why[:300]}")
    return out


@lru_cache(maxsize=256)
def buchi(formula_text: str) -> Buchi:
    """State-based Büchi automaton of ``formula_text`` (cached: the MILP, enumeration and checker share it)."""
    aut = _mission_automaton(formula_text)
    aps = tuple(a.ap_name() for a in aut.ap())
    n = aut.num_states()
    acc = frozenset(s for s in range(n) if aut.state_is_accepting(s))
    edges = tuple(tuple((e.dst, e.cond) for e in aut.out(s)) for s in range(n))
    return Buchi(formula_text, aut, aps, aut.get_init_state_number(), n, acc, edges)


def accepts_lasso(formula_text: str, prefix: Sequence[frozenset[str]], loop: Sequence[frozenset[str]]) -> bool:
    """Does the ω-word ``prefix · loop^ω`` (letters = sets of true APs) satisfy the formula?  Decided by Spot."""
    if not loop:
        raise ValueError("a lasso word needs a non-empty loop")
    return _accepts(formula_text, tuple(prefix), tuple(loop))


@lru_cache(maxsize=16_384)
def _accepts(formula_text: str, prefix: tuple[frozenset[str], ...], loop: tuple[frozenset[str], ...]) -> bool:
    b = buchi(formula_text)
    word = spot.twa_word(b.aut.get_dict())
    bdds: dict[frozenset[str], object] = {}  # a long loop repeats a few letters
    for part, letters in ((word.prefix, prefix), (word.cycle, loop)):
        for letter in letters:
            bdd = bdds.get(letter)
            if bdd is None:
                bdd = bdds[letter] = letter_bdd(b.aut, b.aps, letter)
            part.append(bdd)
    return bool(b.aut.intersects(word.as_automaton()))


def clear_caches() -> None:
    """Forget every parsed formula, translated automaton, lasso verdict and registered HOA automaton."""
    for cached in (parse_formula, ap_text, buchi, _accepts):
        cached.cache_clear()
    with _HOA_LOCK:
        _HOA.clear()
