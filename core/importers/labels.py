"""Phone labels of EMA corpora: `.lab` files, conversion to X-SAMPA, and past-the-end reports."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..checks import short, strict_float, time_problem
from ..errors import BadInput
from ..model import SILENCE, Alignment, FeatureTrack, Interval
from ..phonetics import (Inventory, LabelIssue, convert_intervals_report, labels_error,
                         merge_silences, suggest, to_xsampa)
from .channelmap import ChannelMap
from .csvio import read_text


def read_lab(path: str | Path) -> list[tuple[float, float, str]]:
    """A `.lab` file → (start, end, label) rows.

    Two layouts are accepted: `start end label` per line (MOCHAtools, XRMBtools), and the
    ESPS/xlabel layout (header up to a line `#`, then `end_time colour label`).
    """
    path = Path(path)
    lines = read_text(path, "label file").splitlines()
    if any(ln.strip() == "#" for ln in lines[:40]):
        return _read_xlabel(path, lines)
    out: list[tuple[float, float, str]] = []
    for k, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 3:
            raise BadInput(f"expected 'start end label', got {line.strip()[:60]!r}", file=path,
                           where=f"line {k}")
        try:
            s, e = strict_float(parts[0]), strict_float(parts[1])
        except ValueError:
            raise BadInput(f"non-numeric time in {line.strip()[:60]!r}", file=path,
                           where=f"line {k}") from None
        out.append((s, e, " ".join(parts[2:])))
    if not out:
        raise BadInput("label file has no labels", file=path)
    return out


def _read_xlabel(path: Path, lines: list[str]) -> list[tuple[float, float, str]]:
    start = next(i for i, ln in enumerate(lines) if ln.strip() == "#") + 1
    out: list[tuple[float, float, str]] = []
    prev = 0.0
    for k, line in enumerate(lines[start:], start=start + 1):
        parts = line.split()
        if not parts:
            continue
        try:
            t = strict_float(parts[0])
        except ValueError:
            raise BadInput(f"non-numeric time in {line.strip()[:60]!r}", file=path,
                           where=f"line {k}") from None
        label = " ".join(parts[2:]) if len(parts) > 2 else ""
        out.append((prev, t, label))
        prev = t
    if not out:
        raise BadInput("label file has no labels", file=path)
    return out


def _table_label(label: str, cmap: ChannelMap, alphabet: str, inv) -> tuple[str, str | None]:
    """(X-SAMPA or the raw label, error message or None) via the map's table, else the alphabet."""
    raw = label.strip()
    cands = cmap.label_candidates(raw)
    if cands is not None:
        for c in cands:
            if c == SILENCE or inv.is_known(c):
                return c, None
        return raw, f"maps to {cands}, none of which is in the phone inventory"
    try:
        return to_xsampa(raw, alphabet, inv), None
    except BadInput as exc:
        return raw, exc.message


def make_alignment(rows: Sequence[tuple[float, float, str]], cmap: ChannelMap | None, alphabet: str,
                   file: str, words: Sequence[tuple[float, float, str]] = ()) -> Alignment:
    """Rows of (start, end, label) → an X-SAMPA Alignment with silences normalised and merged.

    Labels go through the channel map's `labels` table when it has one (first candidate the
    inventory knows), else through core.phonetics' table for `alphabet`. Every unknown label is
    named with its time and the nearest known label in one BadInput.
    """
    for k, (s, e, lab) in enumerate(rows):
        if (why := time_problem(s) or time_problem(e)) is not None:
            raise BadInput(why, file=file, where=f"label {k + 1} ({short(str(lab))})")
        if e <= s:
            raise BadInput(f"label {lab!r} has a zero or negative duration ({s:.3f}-{e:.3f} s)",
                           file=file, where=f"label {k + 1}")
        if k and s < rows[k - 1][1] - 1e-6:
            raise BadInput(f"label {lab!r} at {s:.3f} s overlaps the previous one "
                           f"(ends {rows[k - 1][1]:.3f} s)", file=file, where=f"label {k + 1}")
    inv = Inventory.default()
    if cmap is not None and cmap.labels:
        phones, issues = [], []
        for s, e, lab in rows:
            xs, err = _table_label(lab, cmap, alphabet, inv)
            if err:
                near = suggest(lab.strip(), alphabet, inv) or inv.nearest(lab.strip())
                issues.append(LabelIssue(s, e, lab.strip(), err,
                                         f"nearest known label: {near!r}" if near else None))
            phones.append(Interval(float(s), float(e), xs))
        phones = merge_silences(phones)
    else:
        phones, issues = convert_intervals_report(rows, alphabet, inv)
    if issues:
        raise labels_error(issues, alphabet, file=file, where="labels")
    wlist = [Interval(float(s), float(e), w) for s, e, w in words]
    return Alignment(phones=phones, words=wlist, xmin=float(rows[0][0]) if rows else 0.0,
                     xmax=float(rows[-1][1]) if rows else 0.0)


def past_end_problems(rows: Sequence[tuple[float, float, str]], track: FeatureTrack, file: str,
                      what: str = "data") -> list[str]:
    """One warning per label that ends after the track (beyond 1.5 samples), naming label and times."""
    if len(track.times) > 1:
        step = float(track.times[1] - track.times[0])
    else:
        step = 0.0
    end = track.end
    out = []
    for s, e, lab in rows:
        if e > end + 1.5 * step:
            out.append(f"{file}: label {lab!r} at {s:.3f}-{e:.3f} s runs past the end of the "
                       f"{what} ({end:.3f} s) by {e - end:.3f} s; segments past the end are left "
                       "out of the database")
    return out
