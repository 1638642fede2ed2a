"""The praatio facade: read, validate and write Praat TextGrids (the only module importing praatio)."""
from __future__ import annotations

import math
import os
import re
import tempfile
from decimal import Decimal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from praatio.utilities import errors as _perrors
from praatio.utilities import textgrid_io as _ptg

from .checks import label_problem, short, strict_float, time_problem
from .errors import BadInput
from .model import SILENCE, Alignment, Interval, Tier
from .phonetics import (ALPHABETS, Inventory, convert_intervals_report, guess_alphabet,
                        labels_error)
from .phonetics.alphabets import ALPHABET_NAMES

_EPS = 1e-6
_LONG_COUNT = re.compile(r"^[ \t]*(intervals|points): size = (\d+)\s*$", re.M)
_SHORT_TIER = re.compile(r'^"(IntervalTier|TextTier)"[ \t]*\n[ \t]*"(?:[^"]|"")*"[ \t]*\n'
                         r"\s*(\S+)\s*\n\s*(\S+)\s*\n\s*(\d+)[ \t]*$", re.M)
_EXPONENT = re.compile(r"^([ \t]*(?:(?:xmin|xmax|number) ?= ?)?)(-?\d+(?:\.\d*)?[eE][-+]?\d+)(?=[ \t]*$)",
                       re.M)                   # Praat may write 1e-05; praatio reads only decimals
MAX_LINE_BYTES = 1 << 20
_LONG_LINE = re.compile(rb"[^\n]{%d}" % MAX_LINE_BYTES)
_NEGATIVE = re.compile(r"^[ \t]*(xmin|xmax|number) ?= ?(-\S+)", re.M)


@dataclass
class Problem:
    """One thing wrong (or suspicious) in an alignment, with where it is."""

    file: str | None
    tier: str | None
    time: float | None
    kind: str          # gap, overlap, duration, unknown_label, past_end, short, long, coverage, ...
    message: str
    severity: Literal["error", "warning"] = "error"

    def __str__(self) -> str:
        parts = [p for p in (self.file, f"tier {self.tier!r}" if self.tier else None,
                             f"{self.time:.3f} s" if self.time is not None else None) if p]
        return ": ".join(parts + [f"{self.severity}: {self.message}"])


@dataclass
class Grid:
    """A TextGrid as read: its domain and every tier (entries as plain floats and str)."""

    xmin: float
    xmax: float
    tiers: list[Tier] = field(default_factory=list)
    encoding: str = "utf-8"
    format: str = "long"

    @property
    def tier_names(self) -> list[str]:
        return [t.name for t in self.tiers]


# ---------------------------------------------------------------- reading

def _decode(data: bytes, path: str) -> tuple[str, str]:
    """Text and encoding of a TextGrid file (UTF-8 or UTF-16 with or without BOM, else Latin-1)."""
    if not data.strip(b" \t\r\n\x00"):
        raise BadInput("the file is empty, not a TextGrid", file=path)
    boms = ((b"\xef\xbb\xbf", "utf-8-sig"), (b"\xff\xfe", "utf-16-le"), (b"\xfe\xff", "utf-16-be"))
    enc = next((e for bom, e in boms if data.startswith(bom)), None)
    if enc is None and b"\x00" in data[:400]:
        head = data[:400]
        if head[0::2].count(0) > len(head) // 4 and head[1::2].count(0) == 0:
            enc = "utf-16-be"
        elif head[1::2].count(0) > len(head) // 4 and head[0::2].count(0) == 0:
            enc = "utf-16-le"
        else:
            raise BadInput("this is a binary file, not a TextGrid", file=path)
    try:
        text = data.decode(enc or "utf-8")
        if enc and enc.startswith("utf-16"):
            text = text.lstrip("\ufeff")
    except UnicodeDecodeError as e:
        if enc:
            raise BadInput(f"cannot decode the file as {enc.upper()}: {e.reason} at byte {e.start}",
                           file=path) from None
        text, enc = data.decode("latin-1"), "latin-1"
    return text, enc or "utf-8"


def _check_header(text: str, path: str) -> str:
    head = text.lstrip()[:200]
    if not head.startswith('File type = "ooTextFile'):
        first = head.splitlines()[0][:60] if head else ""
        if sum(ch < " " and ch not in "\t\r\n" for ch in head) > 3:
            raise BadInput("this is a binary file, not a TextGrid", file=path)
        raise BadInput(f"not a Praat TextGrid: the first line is {first!r}", file=path,
                       hint='a TextGrid starts with File type = "ooTextFile"')
    if 'Object class = "TextGrid"' not in head:
        raise BadInput("a Praat text file, but not a TextGrid (no 'Object class = \"TextGrid\"')",
                       file=path)
    if "<absent>" in head:
        raise BadInput("the TextGrid has no tiers", file=path)
    if "ooTextFile short" in text:
        return "short"
    if re.search(r"^[ \t]*item ?\[", text, re.M):
        return "long"
    if re.search(r"^[ \t]*xmin ?= ", text, re.M):       # long-format header but no tier
        raise BadInput("the file ends before its first tier", file=path,
                       hint="the file is truncated or damaged")
    return "short"


def _declared_counts(text: str, fmt: str) -> list[int]:
    if fmt == "long":
        return [int(m.group(2)) for m in _LONG_COUNT.finditer(text)]
    return [int(m.group(4)) for m in _SHORT_TIER.finditer(text)]


_HEADS = re.compile(r"^[ \t]*(item|intervals|points) ?\[(\d*)\]:?", re.M)
_FIELDS = {"intervals": (r"^\s*xmin ?= ?-?[\d.]+\s*$", r"^\s*xmax ?= ?[\d.]+\s*$", r'^\s*text ?= ?".*"\s*$'),
           "points": (r"^\s*number ?= ?-?[\d.]+\s*$", r'^\s*mark ?= ?".*"\s*$'),
           "item": (r'^\s*class ?= ?"', r'^\s*name ?= ?".*"\s*$', r"^\s*xmin ?= ?-?[\d.]+\s*$",
                    r"^\s*xmax ?= ?[\d.]+\s*$")}


def _long_failure_place(text: str) -> str | None:
    """Where a long-format TextGrid first lacks a field praatio needs (tier, entry, line)."""
    heads = list(_HEADS.finditer(text))
    tier = None
    for i, m in enumerate(heads):
        kind, num = m.group(1), m.group(2)
        if kind == "item" and not num:
            continue
        end = heads[i + 1].start() if i + 1 < len(heads) else len(text)
        body = text[m.end():end]
        if kind == "item":
            name = re.search(r'^\s*name ?= ?"(.*)"\s*$', body, re.M)
            tier = name.group(1).replace('""', '"') if name else None
            body = re.split(r"^[ \t]*(?:intervals|points):", body, maxsplit=1, flags=re.M)[0]
        if not all(re.search(f, body, re.M | re.S) for f in _FIELDS[kind]):
            line = text.count("\n", 0, m.start()) + 1
            what = f"tier {num}" if kind == "item" else f"tier {tier!r}, {kind[:-1]} {num}"
            return f"{what} (line {line})"
    return None


def _decimal(m: re.Match) -> str:
    """An exponent number as the plain decimal praatio reads (inf / 0 when out of range)."""
    v = float(m.group(2))
    if not math.isfinite(v) or (v != 0.0 and not 1e-300 < abs(v) < 1e300):
        return m.group(1) + ("inf" if abs(v) >= 1 else "0")
    return m.group(1) + format(Decimal(m.group(2)), "f")


_NUMBER_KEYS = ("xmin", "xmax", "number", "time")


def _check_numbers(text: str, fmt: str, path: str) -> None:
    """BadInput naming the line of the first number that is not plain decimal (1_0, ١٢, 0x1)."""
    inside = False
    for n, line in enumerate(text.split("\n"), 1):
        q = line.count('"')
        if inside or q:
            inside = (q % 2 == 0) if inside else (q % 2 == 1)
            continue
        s = line.strip()
        if "=" in s:
            key, value = (x.strip() for x in s.split("=", 1))
            if key not in _NUMBER_KEYS and not (fmt == "long" and key.endswith("size")):
                continue
        elif fmt == "short" and s and s not in ("<exists>", "<absent>"):
            key, value = "value", s
        else:
            continue
        try:
            v = strict_float(value)
        except ValueError:
            raise BadInput(f"{key} {short(value)} is not a plain decimal number", file=path,
                           where=_place(text, n, fmt)) from None
        why = time_problem(abs(v)) if fmt == "short" and key == "value" else time_problem(v)
        if why is not None and not (math.isfinite(v) and v < 0):   # negatives: said below
            if fmt == "short" and math.isfinite(v):
                continue                                # counts, too: checked once parsed
            raise BadInput(f"{key} = {short(value)}: {why}", file=path, where=_place(text, n, fmt),
                           hint="times must be finite seconds; was the file edited by hand?")


def _place(text: str, line: int, fmt: str) -> str:
    """'tier NAME, interval I (line N)' for a line of a long-format TextGrid ('line N' else)."""
    if fmt != "long":
        return f"line {line}"
    pos = sum(len(x) + 1 for x in text.split("\n", line - 1)[:line - 1])
    tier, entry = None, None
    for m in _HEADS.finditer(text, 0, pos):
        if m.group(1) == "item" and m.group(2):
            name = re.search(r'^\s*name ?= ?"(.*)"\s*$', text[m.end():pos], re.M)
            tier, entry = (name.group(1) if name else f"#{m.group(2)}"), None
        elif m.group(1) != "item":
            entry = f"{m.group(1)[:-1]} {m.group(2)}"
    parts = [f"tier {tier!r}" if tier else None, entry, f"line {line}"]
    return ", ".join(p for p in parts if p)


def _check_times(grid: "Grid", path: str) -> None:
    """BadInput naming tier and interval of the first non-finite, negative or absurd time."""
    for what, v in (("xmin", grid.xmin), ("xmax", grid.xmax)):
        if (why := time_problem(v)) is not None:
            raise BadInput(f"the TextGrid {what}: {why}", file=path)
    for t in grid.tiers:
        for what, v in (("xmin", t.xmin), ("xmax", t.xmax)):
            if (why := time_problem(v)) is not None:
                raise BadInput(f"{why} (the tier's {what})", file=path, where=f"tier {t.name!r}")
        kind = "interval" if t.kind == "interval" else "point"
        for i, entry in enumerate(t.entries, 1):
            for v in entry[:-1]:
                if (why := time_problem(v)) is not None:
                    raise BadInput(why, file=path, where=f"tier {t.name!r}, {kind} {i}",
                                   hint="times must be finite seconds; was the file edited by hand?")


def _to_float(value, what: str, path: str) -> float:
    try:
        return float(value) + 0.0          # + 0.0 turns "-0" into 0.0
    except (TypeError, ValueError):
        raise BadInput(f"{what} is not a number: {value!r}", file=path) from None


def read_textgrid(path) -> Grid:
    """Read any TextGrid (long/short, UTF-8/UTF-16, BOM) into a Grid; BadInput saying what is wrong."""
    path = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise BadInput(f"cannot read the file: {e.strerror or e}", file=path) from None
    if (m := _LONG_LINE.search(data)) is not None:
        line = data.count(b"\n", 0, m.start()) + 1
        raise BadInput(f"a line over {MAX_LINE_BYTES >> 20} MB long, too long for a "
                       "TextGrid (a label of that size is not a phone)", file=path,
                       where=f"line {line}", hint="is this file a TextGrid?")
    text, enc = _decode(data, path)
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    fmt = _check_header(text, path)
    _check_numbers(text, fmt, path)
    text = _EXPONENT.sub(_decimal, text)
    if fmt == "long":
        for m in _NEGATIVE.finditer(text):
            if _to_float(m.group(2), m.group(1), path) != 0.0:
                line = text.count("\n", 0, m.start()) + 1
                raise BadInput(f"negative time {m.group(1)} = {m.group(2)} is not supported",
                               file=path, where=f"line {line}")
    try:
        d = _ptg.parseTextgridStr(text, includeEmptyIntervals=True)
    except Exception as e:  # praatio raises assorted errors (ParsingError, IndexError, ValueError, ...)
        reason = str(e).rstrip(".") or type(e).__name__
        if fmt == "short" and not isinstance(e, _perrors.ParsingError):
            reason = f"a value is missing or malformed (praatio: {reason})"
        raise BadInput(f"cannot parse the TextGrid ({fmt} format): {reason}", file=path,
                       where=_long_failure_place(text) if fmt == "long" else None,
                       hint="the file may be truncated or edited by hand") from None
    grid = Grid(_to_float(d["xmin"], "xmin", path), _to_float(d["xmax"], "xmax", path),
                encoding=enc, format=fmt)
    declared = _declared_counts(text, fmt)
    for i, t in enumerate(d["tiers"]):
        kind = "interval" if t["class"] == "IntervalTier" else "point"
        name = t["name"]
        try:
            if kind == "interval":
                entries = [(float(s) + 0.0, float(e) + 0.0, str(lab)) for s, e, lab in t["entries"]]
            elif fmt == "long":   # praatio unescapes "" in long-format interval texts, not marks
                entries = [(float(s) + 0.0, str(lab).replace('""', '"')) for s, lab in t["entries"]]
            else:
                entries = [(float(s) + 0.0, str(lab)) for s, lab in t["entries"]]
        except (TypeError, ValueError) as e:
            raise BadInput(f"a time in tier {name!r} is not a number ({e})", file=path) from None
        if i < len(declared) and declared[i] != len(entries):
            raise BadInput(f"tier {name!r} declares {declared[i]} {kind}s but {len(entries)} were "
                           "found", file=path, hint="the file is truncated or damaged")
        grid.tiers.append(Tier(name, kind, entries, _to_float(t["xmin"], "tier xmin", path),
                               _to_float(t["xmax"], "tier xmax", path)))
    m = (re.search(r"^[ \t]*size ?= ?(\d+)", text, re.M) if fmt == "long"
         else re.search(r"<exists>\s*\n\s*(\d+)", text))
    n_declared = int(m.group(1)) if m else len(declared)
    if n_declared != len(grid.tiers) or len(declared) != len(grid.tiers):
        raise BadInput(f"the file declares {n_declared} tiers but {len(grid.tiers)} were found",
                       file=path, hint="the file is truncated or damaged")
    if not grid.tiers:
        raise BadInput("the TextGrid has no tiers", file=path)
    _check_times(grid, path)
    return grid


def _pick_tier(grid: Grid, name: str, path: str) -> Tier:
    found = [t for t in grid.tiers if t.name == name]
    names = ", ".join(repr(n) for n in grid.tier_names)
    if not found:
        close = [n for n in grid.tier_names if n.lower().rstrip("s") == name.lower().rstrip("s")]
        raise BadInput(f"no tier named {name!r}; the tiers are {names}", file=path,
                       hint=f"the phone tier may be {close[0]!r}: choose it by name (--tier "
                            f"{close[0]} on the command line)" if close
                       else "choose the phone tier by name")
    if len(found) > 1:
        raise BadInput(f"{len(found)} tiers are named {name!r}, so the phone tier is ambiguous",
                       file=path, hint="rename the tiers in Praat so that each name is unique")
    if found[0].kind != "interval":
        raise BadInput(f"tier {name!r} is a point tier; phones need an interval tier", file=path)
    return found[0]


def _alphabet(alphabet: str, tier: Tier) -> str:
    if alphabet == "auto":
        return guess_alphabet(e[2] for e in tier.entries)
    if alphabet not in ALPHABETS:
        raise BadInput(f"unknown alphabet {alphabet!r}", hint="one of " + ", ".join(ALPHABETS + ("auto",)))
    return alphabet


def read_alignment(path, phone_tier: str = "phones", word_tier: str = "words",
                   alphabet: str = "xsampa", inventory: Inventory | None = None) -> Alignment:
    """Read a TextGrid into an Alignment: phones in X-SAMPA, silences as one merged `sil`.

    Every other tier is kept unchanged in `other_tiers` (file order). BadInput if the file is
    unreadable, the phone tier is missing/ambiguous, or any phone label is unknown.
    """
    path = str(path)
    grid = read_textgrid(path)
    tier = _pick_tier(grid, phone_tier, path)
    alpha = _alphabet(alphabet, tier)
    phones, issues = convert_intervals_report(tier.entries, alpha, inventory)
    if issues:
        raise labels_error(issues, alpha, file=path, where=f"tier {tier.name!r}")
    words_t = next((t for t in grid.tiers if t.name == word_tier and t.kind == "interval"
                    and t is not tier), None)
    words = [Interval(s, e, lab.strip()) for s, e, lab in words_t.entries if lab.strip()] \
        if words_t else []
    others = [Tier(t.name, t.kind, list(t.entries), t.xmin, t.xmax) for t in grid.tiers
              if t is not tier and t is not words_t]
    return Alignment(phones=phones, words=words, xmin=grid.xmin, xmax=grid.xmax,
                     phone_tier=tier.name, word_tier=word_tier, other_tiers=others)


def tier_names(path) -> list[str]:
    """Names of the tiers of a TextGrid, in file order (for choosing the phone tier)."""
    return read_textgrid(path).tier_names


# ---------------------------------------------------------------- validation

def _structure(entries, xmin: float, xmax: float, file, tier) -> list[Problem]:
    """Gaps, overlaps, zero/negative lengths and entries outside the grid, in file order."""
    out: list[Problem] = []

    def add(time, kind, msg, sev="error"):
        out.append(Problem(file, tier, time, kind, msg, sev))

    if not entries:
        add(None, "empty", "the phone tier has no intervals")
        return out
    for i, (s, e, lab) in enumerate(entries, 1):
        why = time_problem(s) or time_problem(e)
        if why is not None:
            add(None, "time", f"interval {i} ({short(lab.strip())}): {why}")
    for what, v in (("start", xmin), ("end", xmax)):
        if (why := time_problem(v)) is not None:
            add(None, "time", f"the TextGrid {what}: {why}")
    if out:
        return out           # order and coverage mean nothing with such times
    for i, (s, e, lab) in enumerate(entries):
        lab = lab.strip()
        if e - s < -_EPS:
            add(s, "duration", f"{lab!r} has negative length: {s:.3f}-{e:.3f} s")
        elif e - s < _EPS:
            add(s, "duration", f"{lab!r} has zero length at {s:.3f} s")
        if i:
            ps, pe, plab = entries[i - 1]
            if s > pe + _EPS:
                add(pe, "gap", f"gap from {pe:.3f} to {s:.3f} s between {plab.strip()!r} and {lab!r}")
            elif s < pe - _EPS:
                add(s, "overlap", f"{lab!r} starts at {s:.3f} s, before {plab.strip()!r} ends at "
                                  f"{pe:.3f} s")
    first, last = entries[0][0], max(e for _, e, _ in entries)
    if first < xmin - _EPS:
        add(first, "coverage", f"the tier starts at {first:.3f} s, before the TextGrid start {xmin:.3f} s")
    elif first > xmin + _EPS:
        add(xmin, "coverage", f"nothing is labelled from {xmin:.3f} to {first:.3f} s (the tier "
                              "starts late)", "warning")
    if last > xmax + _EPS:
        add(last, "coverage", f"the tier ends at {last:.3f} s, after the TextGrid end {xmax:.3f} s")
    elif last < xmax - _EPS:
        add(last, "coverage", f"nothing is labelled from {last:.3f} to {xmax:.3f} s (the tier "
                              "ends early)", "warning")
    return out


def _timing(phones: list[Interval], file, tier, track_end, min_duration, max_duration,
            end_tolerance) -> list[Problem]:
    """Past-the-track labels (errors; silence only a warning) and implausible lengths (warnings)."""
    out: list[Problem] = []
    for p in phones:
        d = p.end - p.start
        is_sil = p.label == SILENCE
        if track_end is not None and p.end > track_end + end_tolerance:
            out.append(Problem(file, tier, p.start, "past_end",
                               f"{p.label!r} at {p.start:.3f}-{p.end:.3f} s runs past the end of "
                               f"the track ({track_end:.3f} s)", "warning" if is_sil else "error"))
        if _EPS <= d < min_duration:
            out.append(Problem(file, tier, p.start, "short",
                               f"{p.label!r} at {p.start:.3f} s lasts only {d * 1000:.1f} ms "
                               f"(< {min_duration * 1000:.0f} ms)", "warning"))
        if not is_sil and d > max_duration:
            out.append(Problem(file, tier, p.start, "long",
                               f"{p.label!r} at {p.start:.3f} s lasts {d:.2f} s (> "
                               f"{max_duration:g} s for a non-silence phone)", "warning"))
    return out


def _sorted(problems: list[Problem]) -> list[Problem]:
    return sorted(problems, key=lambda p: (p.time is not None, p.time or 0.0))


def validate_alignment(alignment: Alignment, file=None, track_end: float | None = None,
                       inventory: Inventory | None = None, min_duration: float = 0.010,
                       max_duration: float = 1.0, end_tolerance: float = 1e-3) -> list[Problem]:
    """Every problem of an alignment's phone tier, each with file, tier and time, sorted by time."""
    inv = inventory or Inventory.default()
    file = None if file is None else str(file)
    tier = alignment.phone_tier
    entries = [(p.start, p.end, p.label) for p in alignment.phones]
    out = _structure(entries, alignment.xmin, alignment.xmax, file, tier)
    for p in alignment.phones:
        if p.label not in inv:
            if (why := label_problem(p.label)) is not None:
                out.append(Problem(file, tier, p.start, "unknown_label", why))
                continue
            near = inv.nearest(p.label)
            hint = f" (nearest known label: {near!r})" if near else ""
            out.append(Problem(file, tier, p.start, "unknown_label",
                               f"unknown X-SAMPA phone label {p.label!r} at {p.start:.3f}-"
                               f"{p.end:.3f} s{hint}"))
    out += _timing(alignment.phones, file, tier, track_end, min_duration, max_duration, end_tolerance)
    return _sorted(out)


def validate_textgrid(path, phone_tier: str = "phones", alphabet: str = "xsampa",
                      track_end: float | None = None, inventory: Inventory | None = None,
                      min_duration: float = 0.010, max_duration: float = 1.0,
                      end_tolerance: float = 1e-3) -> list[Problem]:
    """Every problem of a TextGrid file's phone tier (an unreadable file is one problem)."""
    file = str(path)
    kind = "unreadable"
    try:
        grid = read_textgrid(file)
        kind = "tier"
        tier = _pick_tier(grid, phone_tier, file)
        kind = "alphabet"
        alpha = _alphabet(alphabet, tier)
    except BadInput as e:
        msg = (f"{e.where}: " if e.where else "") + e.message + (f" (hint: {e.hint})" if e.hint else "")
        return [Problem(file, phone_tier if kind != "unreadable" else None, None, kind, msg)]
    out = _structure(tier.entries, grid.xmin, grid.xmax, file, tier.name)
    phones, issues = convert_intervals_report(tier.entries, alpha, inventory)
    name = ALPHABET_NAMES[alpha]
    looks_ipa = alpha != "ipa" and any(not i.label.isascii() for i in issues)
    for n, i in enumerate(issues):
        hint = f" ({i.hint})" if i.hint else ""
        if looks_ipa and n == 0:
            hint += " (the labels look like IPA: choose the alphabet ipa, --alphabet ipa)"
        what = i.message if label_problem(i.label) else \
            f"unknown {name} phone label {short(i.label)}"
        out.append(Problem(file, tier.name, i.start, "unknown_label",
                           f"{what} at {i.start:.3f}-{i.end:.3f} s{hint}"))
    out += _timing(phones, file, tier.name, track_end, min_duration, max_duration, end_tolerance)
    return _sorted(out)


# ---------------------------------------------------------------- writing

def _filled(intervals: list[tuple[float, float, str]], xmin: float, xmax: float) -> list[tuple]:
    """Intervals with every unlabelled stretch of [xmin, xmax] filled by "" (Praat needs no gaps)."""
    out: list[tuple] = []
    t = xmin
    for s, e, lab in intervals:
        if s > t + 1e-12:
            out.append((t, s, ""))
        out.append((s, e, lab))
        t = max(t, e)
    if xmax > t + 1e-12:
        out.append((t, xmax, ""))
    return out


def write_alignment(alignment: Alignment, path) -> None:
    """Write an Alignment as a long-format UTF-8 TextGrid: phones, words, then other tiers as read."""
    path = Path(path)
    xmin, xmax = float(alignment.xmin), float(alignment.xmax)
    phones = [(float(p.start), float(p.end), str(p.label)) for p in alignment.phones]
    bad = [p for p in _structure(phones, xmin, xmax, str(path), alignment.phone_tier)
           if p.severity == "error" and (p.kind in ("overlap", "coverage") or
                                         (p.kind == "duration" and "negative" in p.message))]
    if bad:
        raise BadInput(f"cannot write a TextGrid with broken phone intervals: {bad[0].message}",
                       file=str(path), hint="fix the alignment first (validate_alignment lists all)")
    tiers = [{"class": "IntervalTier", "name": alignment.phone_tier, "xmin": xmin, "xmax": xmax,
              "entries": _filled(phones, xmin, xmax)}]
    if alignment.words:
        words = [(float(w.start), float(w.end), str(w.label)) for w in alignment.words]
        tiers.append({"class": "IntervalTier", "name": alignment.word_tier, "xmin": xmin,
                      "xmax": xmax, "entries": _filled(words, xmin, xmax)})
    for t in alignment.other_tiers:
        if t.kind == "interval":
            entries = [(float(s), float(e), str(lab)) for s, e, lab in t.entries]
        else:
            entries = [(float(s), str(lab)) for s, lab in t.entries]
        tiers.append({"class": "IntervalTier" if t.kind == "interval" else "TextTier",
                      "name": t.name, "entries": entries,
                      "xmin": float(xmin if t.xmin is None else t.xmin),
                      "xmax": float(xmax if t.xmax is None else t.xmax)})
    text = _ptg.getTextgridAsStr({"xmin": xmin, "xmax": xmax, "tiers": tiers}, "long_textgrid",
                                 includeBlankSpaces=False, minimumIntervalLength=None)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
