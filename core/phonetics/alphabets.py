"""Label conversion to X-SAMPA (one JSON table per alphabet), silence normalisation and merging."""
from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Literal

from ..checks import label_problem, short
from ..errors import BadInput
from ..model import SILENCE, Interval
from .inventory import Inventory, load_json, nearest_label

Alphabet = Literal["xsampa", "arpabet", "ipa", "sampa", "mocha"]
ALPHABETS: tuple[str, ...] = ("xsampa", "arpabet", "ipa", "sampa", "mocha")
ALPHABET_NAMES = {"xsampa": "X-SAMPA", "arpabet": "ARPAbet", "ipa": "IPA", "sampa": "SAMPA",
                  "mocha": "MOCHA"}
_TIES = dict.fromkeys(map(ord, "\u0361\u035c"))
_ARPA_RE = re.compile(r"^([A-Z]+(?:-H)?)([012])?$")
_EPS = 1e-9


@lru_cache(maxsize=1)
def _silences() -> frozenset[str]:
    return frozenset(s.lower() for s in load_json("silence.json")["labels"])


def is_silence_label(label: str) -> bool:
    """True for empty and genuine pause labels (sp, _, #, <p:>, pau, SIL, h#, ...)."""
    return label.strip().lower() in _silences()


def normalise_silence(label: str) -> str:
    """`sil` for any silence/pause label, else the label unchanged (stripped)."""
    s = label.strip()
    return SILENCE if s.lower() in _silences() else s


@dataclass(frozen=True)
class _Table:
    labels: dict[str, str]
    attach_previous: frozenset[str] = frozenset()
    attach_next: dict[str, str] | None = None
    split: dict[str, list[str]] | None = None


@lru_cache(maxsize=None)
def _table(alphabet: str) -> _Table:
    if alphabet == "xsampa":
        return _Table(load_json("xsampa.json")["aliases"])
    if alphabet == "arpabet":
        t = load_json("arpabet.json")
        return _Table({**t["phones"], **t["extensions"], **t["stressed"]})
    if alphabet == "ipa":
        return _Table(load_json("ipa.json")["labels"])
    if alphabet in ("sampa", "mocha"):
        t = load_json(f"{alphabet}.json")
        return _Table(t["labels"], frozenset(t.get("attach_previous", ())),
                      t.get("attach_next", {}), t.get("split", {}))
    raise BadInput(f"unknown alphabet {alphabet!r}", hint="one of " + ", ".join(ALPHABETS))


@lru_cache(maxsize=1)
def _ipa_rules() -> tuple[dict[str, str], dict, dict[str, str], list[str]]:
    """(whole-label table, ignored-diacritic translate map, symbol table, symbols longest first)."""
    t = load_json("ipa.json")
    symbols = {**t["symbols"], **t["length"]}
    return (t["labels"], dict.fromkeys(map(ord, "".join(t["ignored"]))), symbols,
            sorted(symbols, key=len, reverse=True))


def _ipa_to_xsampa(label: str, inv: Inventory) -> str | None:
    """IPA label -> X-SAMPA inventory phone via the label table, else symbol by symbol."""
    labels, ignored, symbols, keys = _ipa_rules()
    s = unicodedata.normalize("NFC", label).translate(_TIES)
    bare = s.translate(ignored)
    for cand in (s, bare):
        if cand in labels:
            return labels[cand]
    out, i = [], 0
    while i < len(bare):
        for k in keys:
            if bare.startswith(k, i):
                out.append(symbols[k])
                i += len(k)
                break
        else:
            return None
    xs = "".join(out)
    if xs in inv:
        return xs
    return _table("xsampa").labels.get(xs)


def _lookup(label: str, alphabet: str, inv: Inventory) -> str | None:
    """X-SAMPA for one non-silence label, or None if the table has no entry."""
    table = _table(alphabet)
    if alphabet == "xsampa":
        return label if label in inv else table.labels.get(label)
    if alphabet == "arpabet":
        key = label.upper()
        if key in table.labels:
            return table.labels[key]
        m = _ARPA_RE.match(key)
        return table.labels.get(m.group(1)) if m else None
    if alphabet == "ipa":
        return _ipa_to_xsampa(label, inv)
    return table.labels.get(label)


def _candidates(alphabet: str, inv: Inventory) -> list[str]:
    if alphabet == "xsampa":
        return list(inv.phones)
    if alphabet == "arpabet":
        return list(load_json("arpabet.json")["phones"])
    if alphabet == "ipa":
        labels, _, symbols, _ = _ipa_rules()
        return list(labels) + [k for k, v in symbols.items() if v in inv]
    return list(_table(alphabet).labels)


def _shares_a_symbol(label: str, candidate: str) -> bool:
    return bool(set(label.lower()) & set(candidate.lower()))


def _looks_ipa(label: str) -> bool:
    return any(ord(ch) > 127 for ch in label)


def suggest(label: str, alphabet: str = "xsampa", inventory: Inventory | None = None) -> str | None:
    """The known label of `alphabet` nearest to an unknown `label` (for error messages).

    An IPA label in an X-SAMPA tier (ɑ, ɹ, ɒ, ɫ) gets its X-SAMPA
    spelling; a suggestion that shares no symbol with the label (ɑ → p) is no suggestion.
    """
    inv = inventory or Inventory.default()
    s = unicodedata.normalize("NFC", label.strip())
    if alphabet == "xsampa":
        return inv.nearest(s)           # spells IPA in X-SAMPA; no unrelated suggestion
    key = s.upper() if alphabet == "arpabet" else s
    if alphabet == "arpabet":
        key = re.sub(r"[012]$", "", key)
    near = nearest_label(key, _candidates(alphabet, inv), fold_case=alphabet in ("arpabet", "mocha"))
    return near if near is not None and _shares_a_symbol(s, near) else None


def unknown_label_error(label: str, alphabet: str, inventory: Inventory | None = None,
                        where: str | None = None) -> BadInput:
    """The BadInput for an unknown label: names the label and suggests the nearest known one
    (a label too long to be a phone is said so, without a suggestion)."""
    if (why := label_problem(label)) is not None:
        return BadInput(why, where=where, hint="is this the right tier?")
    near = suggest(label, alphabet, inventory)
    if near is not None and alphabet == "xsampa" and _looks_ipa(label.strip()):
        hint = (f"{label.strip()!r} is IPA; in X-SAMPA it is {near!r} (or read the tier as IPA: "
                "--alphabet ipa)")
    else:
        hint = f"nearest known label: {near!r}" if near else "no similar known label"
    return BadInput(f"unknown {ALPHABET_NAMES.get(alphabet, alphabet)} phone label {label!r}",
                    where=where, hint=hint)


def to_xsampa(label: str, alphabet: Alphabet = "xsampa", inventory: Inventory | None = None) -> str:
    """Convert one label to an X-SAMPA inventory phone ("sil" for pauses); BadInput if unknown."""
    inv = inventory or Inventory.default()
    if alphabet not in ALPHABETS:
        raise BadInput(f"unknown alphabet {alphabet!r}", hint="one of " + ", ".join(ALPHABETS))
    s = label.strip()
    if s.lower() in _silences():
        return SILENCE
    table = _table(alphabet)
    if table.split and s in table.split:
        parts = " + ".join(table.split[s])
        raise BadInput(f"{ALPHABET_NAMES[alphabet]} label {s!r} is two phones ({parts}) in one "
                       "interval", hint="convert whole tiers with convert_intervals(), which splits it")
    xs = None if label_problem(s) else _lookup(s, alphabet, inv)
    if xs is None or xs not in inv:
        raise unknown_label_error(s, alphabet, inv)
    return xs


@dataclass
class LabelIssue:
    """An interval whose label could not be converted."""

    start: float
    end: float
    label: str
    message: str
    hint: str | None = None


def convert_intervals_report(intervals: Iterable, alphabet: Alphabet = "xsampa",
                             inventory: Inventory | None = None) -> tuple[list[Interval], list[LabelIssue]]:
    """Convert a tier's (start, end, label) entries to X-SAMPA, merging silences; never raises.

    Unknown labels are kept as they were (stripped) and reported as LabelIssues. Table rules of
    SAMPA-style alphabets apply: split labels, and marks merged into their neighbour.
    """
    inv = inventory or Inventory.default()
    table = _table(alphabet)
    toks: list[list] = []          # [start, end, label, rule]; rule: None | "prev" | ("next", want)
    issues: list[LabelIssue] = []
    for entry in intervals:
        start, end, raw = float(entry[0]), float(entry[1]), str(entry[2])
        s = raw.strip()
        if s.lower() in _silences():
            toks.append([start, end, SILENCE, None])
        elif table.split and s in table.split:
            a, b = table.split[s]
            mid = start + (end - start) / 2.0
            toks += [[start, mid, a, None], [mid, end, b, None]]
        else:
            xs = None if label_problem(s) else _lookup(s, alphabet, inv)
            if xs is None or xs not in inv:
                err = unknown_label_error(s, alphabet, inv)
                issues.append(LabelIssue(start, end, s, err.message, err.hint))
                xs = s
            rule = None
            if s in table.attach_previous:
                rule = "prev"
            elif table.attach_next and s in table.attach_next:
                rule = ("next", table.attach_next[s])
            toks.append([start, end, xs, rule])
    # marks that belong to the following phone (backwards, so chains resolve)
    for i in range(len(toks) - 2, -1, -1):
        t, nxt = toks[i], toks[i + 1]
        if isinstance(t[3], tuple) and nxt[2] == t[3][1] and abs(nxt[0] - t[1]) < _EPS:
            nxt[0] = t[0]
            t[3] = "drop"
    toks = [t for t in toks if t[3] != "drop"]
    out: list[Interval] = []
    for start, end, lab, rule in toks:
        if rule == "prev" and out and out[-1].label != SILENCE and abs(out[-1].end - start) < _EPS:
            out[-1].end = end
            continue
        out.append(Interval(start, end, lab))
    return merge_silences(out), issues


def convert_intervals(intervals: Iterable, alphabet: Alphabet = "xsampa",
                      inventory: Inventory | None = None) -> list[Interval]:
    """Like convert_intervals_report, but BadInput naming every unknown label and its time."""
    out, issues = convert_intervals_report(intervals, alphabet, inventory)
    if issues:
        raise labels_error(issues, alphabet)
    return out


def labels_error(issues: list[LabelIssue], alphabet: str, file=None, where: str | None = None) -> BadInput:
    """One BadInput listing unknown labels with their times (at most 10 spelled out)."""
    name = ALPHABET_NAMES.get(alphabet, alphabet)
    if len(issues) == 1:
        i = issues[0]
        if label_problem(i.label):
            return BadInput(f"{i.message} at {i.start:.3f}-{i.end:.3f} s", file=file, where=where,
                            hint=i.hint)
        return BadInput(f"unknown {name} phone label {i.label!r} at {i.start:.3f}-{i.end:.3f} s",
                        file=file, where=where, hint=i.hint)
    parts = [f"{short(i.label)} at {i.start:.3f} s" + (f" ({i.hint})" if i.hint else "")
             for i in issues[:10]]
    more = f"; and {len(issues) - 10} more" if len(issues) > 10 else ""
    return BadInput(f"{len(issues)} unknown {name} phone labels: " + "; ".join(parts) + more,
                    file=file, where=where, hint=f"check the alphabet (now {alphabet!r}) or fix the labels")


def merge_silences(intervals: list[Interval]) -> list[Interval]:
    """Normalise silence labels to `sil` and merge runs of adjacent silences into one interval."""
    out: list[Interval] = []
    for iv in intervals:
        lab = normalise_silence(iv.label)
        if lab == SILENCE and out and out[-1].label == SILENCE and abs(out[-1].end - iv.start) < _EPS:
            out[-1] = Interval(out[-1].start, max(out[-1].end, iv.end), SILENCE)
        else:
            out.append(Interval(iv.start, iv.end, lab))
    return out


def guess_alphabet(labels: Iterable[str]) -> str:
    """Guess a tier's alphabet: ARPAbet if it looks like CMU phones with stress digits, IPA if any
    label is non-ASCII, else X-SAMPA."""
    labs = [s.strip() for s in labels if not is_silence_label(s)]
    if any(not s.isascii() for s in labs):
        return "ipa"
    if not labs:
        return "xsampa"
    arpa = _table("arpabet").labels
    looks = [bool(_ARPA_RE.match(s)) and (_ARPA_RE.match(s).group(1) in arpa) for s in labs]
    if all(looks) and (any(s[-1] in "012" for s in labs) or any(len(s) >= 2 for s in labs)):
        return "arpabet"
    return "xsampa"
