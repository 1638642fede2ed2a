"""Calibration of automatic phone boundaries to a project's own labelling convention.

Every lab places phone boundaries a little differently relative to the acoustic change (at the
burst or after it, at the first or the full frication...), so an automatic boundary that is right
for one corpus is systematically early or late for another. Once a project has alignments a
person made (imported or corrected by hand), `fit_calibration` learns that convention from pairs
(hand alignment, automatic alignment) of the same recordings: per boundary class, the median
signed difference hand − automatic, shrunk toward its parent when the class has few examples.
`apply_calibration` shifts the boundaries of other automatic alignments by it.

Classes are those of benchmarks/eval_alignment.py's `phone_class` (stop release, fricative onset,
vowel-vowel, nasal, other), taken from the *automatic* labels either side (the only labels known
where the calibration is applied). With `detail="direction"` each class is split further into
silence → speech, speech → silence and speech → speech; with `detail="manner"` by the manners of
the phones either side (vowel → stop, approximant → vowel, ...); with `detail="phone"` (the
default) by those manners and below them by the phones either side. Shrinkage is hierarchical: the
median of all boundaries is shrunk toward 0, each class toward that, each subclass toward its
class, each with weight n / (n + prior).

A calibration is JSON (`Calibration.to_json`): kept in the project (`Project.
alignment_calibration`) or in a file. No Qt here.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import BadInput
from ..model import SILENCE, Alignment, Interval, Tier
from .score import pair_phones

CLASSES = ("stop release", "fricative onset", "vowel-vowel", "nasal", "other")
DIRECTIONS = ("silence→speech", "speech→silence", "speech→speech")
DETAILS = ("class", "direction", "manner", "phone")
MANNERS = ("silence", "stop", "affricate", "fricative", "nasal", "approximant", "vowel")
MIN_PHONE_S = 0.03          # pocketsphinx's minimum: three 10 ms frames
DEFAULT_PRIOR = 1.0         # shrinkage: a class of n boundaries gets weight n / (n + prior)
DEFAULT_DETAIL = "phone"    # both measured best (docs/alignment-calibration.md)
DEFAULT_MAX_ABS_S = 0.05    # differences beyond this are errors, not a convention: not fitted
MIN_RECORDINGS = 3
MIN_BOUNDARIES = 30
FORMAT = "visemelab-alignment-calibration"
VERSION = 1


def _inventory():
    from ..phonetics.inventory import Inventory
    return Inventory.default()


def boundary_class(left: str, right: str, inv=None) -> str:
    """The class of the boundary between phones `left` and `right` (stop release, fricative
    onset, vowel-vowel, nasal or other; benchmarks/eval_alignment.py reports by these too)."""
    inv = inv or _inventory()

    def has(lab, a):
        try:
            return inv.has(lab, a)
        except Exception:
            return False
    if has(left, "stop") or has(left, "affricate"):
        return "stop release"
    if has(right, "fricative") or has(right, "affricate"):
        return "fricative onset"
    if has(left, "vowel") and has(right, "vowel"):
        return "vowel-vowel"
    if has(left, "nasal") or has(right, "nasal"):
        return "nasal"
    return "other"


def boundary_direction(left: str, right: str) -> str:
    """silence→speech, speech→silence or speech→speech."""
    if left == SILENCE:
        return "silence→speech"
    if right == SILENCE:
        return "speech→silence"
    return "speech→speech"


def manner(label: str, inv=None) -> str:
    """The manner of a phone: silence, stop, affricate, fricative, nasal, approximant, vowel or
    other."""
    if label == SILENCE:
        return "silence"
    inv = inv or _inventory()
    for m in MANNERS[1:]:
        try:
            if inv.has(label, m):
                return m
        except Exception:
            return "other"
    return "other"


def subclasses(left: str, right: str, detail: str, inv=None) -> list[str]:
    """The keys below the class of a boundary, coarse to fine, for `detail` (none for "class";
    "phone" is the manners either side, then the phones either side)."""
    if detail == "direction":
        return [boundary_direction(left, right)]
    if detail in ("manner", "phone"):
        m = f"{manner(left, inv)}→{manner(right, inv)}"
        return [m] if detail == "manner" else [m, f"{m}|{left}→{right}"]
    return []


@dataclass
class ClassShift:
    """The fitted shift of one class: from n boundaries whose median difference was median_s."""

    n: int
    median_s: float
    shift_s: float


@dataclass
class Calibration:
    """Shifts (seconds, added to the automatic boundary) by class and, optionally, direction."""

    overall: ClassShift
    classes: dict[str, ClassShift]
    sub: dict[str, ClassShift] = field(default_factory=dict)   # "class|direction", "class|m→m", ...
    detail: str = DEFAULT_DETAIL
    prior: float = DEFAULT_PRIOR
    max_abs_s: float = DEFAULT_MAX_ABS_S
    n_recordings: int = 0
    n_excluded: int = 0                  # pairs with |difference| > max_abs_s
    source: str = ""

    @property
    def n_boundaries(self) -> int:
        return self.overall.n

    def shift(self, left: str, right: str, inv=None) -> float:
        """The shift (s) of a boundary between automatic phones `left` and `right`."""
        c = boundary_class(left, right, inv)
        for key in reversed(subclasses(left, right, self.detail, inv)):
            d = self.sub.get(f"{c}|{key}")
            if d is not None:
                return d.shift_s
        cs = self.classes.get(c)
        return cs.shift_s if cs is not None else self.overall.shift_s

    def to_json(self) -> dict:
        def cs(v: ClassShift) -> dict:
            return {"n": v.n, "median_ms": round(v.median_s * 1000, 3),
                    "shift_ms": round(v.shift_s * 1000, 3)}
        return {"format": FORMAT, "version": VERSION, "prior": self.prior,
                "max_abs_ms": round(self.max_abs_s * 1000, 3), "detail": self.detail,
                "n_recordings": self.n_recordings, "n_boundaries": self.n_boundaries,
                "n_excluded": self.n_excluded, "source": self.source,
                "overall": cs(self.overall), "classes": {k: cs(v) for k, v in self.classes.items()},
                "subclasses": {k: cs(v) for k, v in self.sub.items()}}

    @classmethod
    def from_json(cls, d: dict, where: str = "calibration") -> "Calibration":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise BadInput("not an alignment calibration", file=where,
                           hint="write one with `visemelab align --project P --calibrate "
                                "--write-calibration CAL.json`")
        if int(d.get("version", 0)) > VERSION:
            raise BadInput(f"alignment calibration version {d.get('version')} is newer than "
                           f"this program's ({VERSION})", file=where)
        try:
            def cs(v) -> ClassShift:
                shift = float(v["shift_ms"]) / 1000
                if not math.isfinite(shift):
                    raise ValueError("shift is not finite")
                return ClassShift(int(v["n"]), float(v["median_ms"]) / 1000, shift)
            detail = str(d.get("detail", "class"))
            if detail not in DETAILS:
                raise ValueError(f"unknown detail {detail!r}")
            return cls(cs(d["overall"]), {str(k): cs(v) for k, v in d["classes"].items()},
                       {str(k): cs(v) for k, v in d.get("subclasses", {}).items()},
                       detail, float(d.get("prior", DEFAULT_PRIOR)),
                       float(d.get("max_abs_ms", DEFAULT_MAX_ABS_S * 1000)) / 1000,
                       int(d.get("n_recordings", 0)), int(d.get("n_excluded", 0)),
                       str(d.get("source", "")))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise BadInput(f"malformed alignment calibration ({exc})", file=where) from None

    def save(self, path: str | Path) -> None:
        from ..fileio import atomic_path
        with atomic_path(path) as tmp:
            Path(tmp).write_text(json.dumps(self.to_json(), indent=1, ensure_ascii=False) + "\n",
                                 encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise BadInput("calibration file not found", file=str(p)) from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInput(f"cannot read the calibration ({exc})", file=str(p)) from None
        return cls.from_json(d, str(p))

    def describe(self, levels: int = 1) -> list[str]:
        """One line per class and per subclass down to `levels` below it (1: direction or
        manners; the phone level is in the JSON): count, median difference and shift."""
        def line(name, v):
            return (f"{name:34s} n {v.n:5d}  median {v.median_s * 1000:+6.1f} ms  "
                    f"shift {v.shift_s * 1000:+6.1f} ms")
        out = [line("all boundaries", self.overall)]
        for c in CLASSES:
            if c in self.classes:
                out.append(line(c, self.classes[c]))
            for k, v in sorted(self.sub.items()):
                parts = k.split("|")
                if parts[0] == c and len(parts) - 1 <= levels:
                    out.append(line("  " * (len(parts) - 1) + parts[-1], v))
        return out


def paired_differences(hand: Alignment, auto: Alignment, inv=None
                       ) -> list[tuple[str, str, float]]:
    """(automatic left label, automatic right label, hand − automatic seconds) of every boundary
    of `auto` paired (by edit distance of the labels) with one of `hand`; the outer edges (the
    alignment's domain) are not boundaries."""
    pairs = pair_phones([p.label for p in hand.phones], [p.label for p in auto.phones])
    lo = max(hand.xmin, auto.xmin) + 1e-6
    hi = min(hand.xmax or math.inf, auto.xmax or math.inf) - 1e-6
    out = []
    for i, j in pairs:
        if j == 0 or i == 0:
            continue
        h, a = hand.phones[i].start, auto.phones[j].start
        if lo < h < hi and lo < a < hi:
            out.append((auto.phones[j - 1].label, auto.phones[j].label, h - a))
    return out


def _shrunk(values: list[float], parent: float, prior: float) -> ClassShift:
    n = len(values)
    if not n:
        return ClassShift(0, 0.0, parent)
    med = float(np.median(values))
    return ClassShift(n, med, (n * med + prior * parent) / (n + prior))


def fit_calibration(pairs: Iterable[tuple[Alignment, Alignment]], prior: float = DEFAULT_PRIOR,
                    detail: str = DEFAULT_DETAIL, max_abs_s: float = DEFAULT_MAX_ABS_S,
                    source: str = "") -> Calibration:
    """Fit from (hand alignment, automatic alignment) pairs of the same recordings; `detail`:
    "class", "direction", "manner" or "phone" (see the module's text)."""
    if prior < 0:
        raise BadInput(f"the shrinkage prior must be at least 0 (got {prior})")
    if detail not in DETAILS:
        raise BadInput(f"calibration detail must be one of {', '.join(DETAILS)}, not {detail!r}")
    inv = _inventory()
    rows: list[tuple[list[str], float]] = []      # (keys coarse to fine, hand − automatic)
    n_rec = excluded = 0
    for hand, auto in pairs:
        n_rec += 1
        for left, right, d in paired_differences(hand, auto, inv):
            if abs(d) > max_abs_s:
                excluded += 1
                continue
            c = boundary_class(left, right, inv)
            rows.append(([c] + [f"{c}|{k}" for k in subclasses(left, right, detail, inv)], d))
    overall = _shrunk([d for _, d in rows], 0.0, prior)
    classes = {c: _shrunk(v, overall.shift_s, prior) for c in CLASSES
               if (v := [d for k, d in rows if k[0] == c])}
    parent = {c: v.shift_s for c, v in classes.items()}
    sub: dict[str, ClassShift] = {}
    for level in range(1, max((len(k) for k, _ in rows), default=1)):
        groups: dict[str, tuple[str, list[float]]] = {}
        for keys, d in rows:
            if len(keys) > level:
                groups.setdefault(keys[level], (keys[level - 1], []))[1].append(d)
        for key in sorted(groups):
            up, v = groups[key]
            sub[key] = _shrunk(v, parent[up], prior)
            parent[key] = sub[key].shift_s
    return Calibration(overall, classes, sub, detail, prior, max_abs_s, n_rec, excluded, source)


def apply_calibration(alignment: Alignment, calibration: Calibration,
                      min_phone_s: float = MIN_PHONE_S) -> Alignment:
    """The alignment with every inner phone boundary shifted by its class's calibration.

    Boundaries stay in order and the tiers contiguous: no phone becomes shorter than
    `min_phone_s` (or than it was, if it already was shorter), the domain's edges do not move,
    and the other tiers (words, phone-confidence) follow the phone boundaries they share (every
    time is mapped through the same monotone piecewise-linear map).
    """
    ph = alignment.phones
    if len(ph) < 2:
        return alignment
    inv = _inventory()
    old = np.array([p.start for p in ph] + [ph[-1].end], dtype=float)
    dur = np.diff(old)
    new = old.copy()
    for i in range(1, len(ph)):
        target = round(old[i] + calibration.shift(ph[i - 1].label, ph[i].label, inv), 6)
        lo = new[i - 1] + min(min_phone_s, dur[i - 1])
        hi = old[i + 1] - min(min_phone_s, dur[i])
        new[i] = min(max(target, lo), hi)

    def remap(t: float) -> float:
        return float(np.interp(t, old, new)) if old[0] <= t <= old[-1] else t

    phones = [Interval(float(new[i]), float(new[i + 1]), p.label) for i, p in enumerate(ph)]
    words = [Interval(remap(w.start), remap(w.end), w.label) for w in alignment.words]
    tiers = []
    for t in alignment.other_tiers:
        if t.kind == "interval":
            entries = [(remap(float(s)), remap(float(e)), lab) for s, e, lab in t.entries]
        else:
            entries = [(remap(float(x)), lab) for x, lab in t.entries]
        tiers.append(Tier(t.name, t.kind, entries, t.xmin, t.xmax))
    return replace(alignment, phones=phones, words=words, other_tiers=tiers)


def check_enough(n_recordings: int, n_boundaries: int) -> None:
    """BadInput unless a calibration has at least MIN_RECORDINGS recordings and MIN_BOUNDARIES
    boundaries behind it."""
    if n_recordings < MIN_RECORDINGS or n_boundaries < MIN_BOUNDARIES:
        raise BadInput(f"too few hand-made alignments to calibrate: {n_recordings} recording(s), "
                       f"{n_boundaries} boundaries (at least {MIN_RECORDINGS} recordings and "
                       f"{MIN_BOUNDARIES} boundaries are needed)",
                       hint="correct or import the alignments of a few more recordings by hand "
                            "first")
