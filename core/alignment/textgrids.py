"""Import a TextGrid as a recording's alignment (refusing broken phone tiers) and export one.

Unlike `textgrid_io.read_alignment`, unknown labels do not refuse the file: they are kept and
listed, so the validation panel can flag them for fixing in the editor. Overlapping or
negative-length phone intervals do refuse it, naming the time. Every other tier is kept
unchanged and written back on export.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import BadInput
from ..model import Alignment, Interval, Tier
from ..phonetics import convert_intervals_report, guess_alphabet
from ..phonetics.alphabets import ALPHABETS
from ..textgrid_io import Grid, Problem, read_textgrid, validate_alignment, write_alignment

PHONE_TIER_NAMES = ("phones", "phone", "phonetic", "phoneme", "phonemes", "segments", "segment",
                    "mau", "phon", "sampa", "xsampa")
WORD_TIER_NAMES = ("words", "word", "ort", "orthography", "text", "transcript")


def _find(grid: Grid, wanted: str | None, names: tuple[str, ...], what: str,
          path: str, exclude: Tier | None = None) -> Tier | None:
    tiers = [t for t in grid.tiers if t.kind == "interval" and t is not exclude]
    if wanted is not None:
        found = [t for t in tiers if t.name == wanted]
        if not found:
            raise BadInput(f"no interval tier named {wanted!r}; the tiers are "
                           + ", ".join(repr(n) for n in grid.tier_names), file=path)
        return found[0]
    for n in names:
        for t in tiers:
            if t.name.strip().lower() == n:
                return t
    if what == "phone" and len(tiers) == 1:
        return tiers[0]
    if what == "phone":
        raise BadInput("cannot tell which tier holds the phones; the tiers are "
                       + ", ".join(repr(n) for n in grid.tier_names), file=path,
                       hint="choose the phone tier by name")
    return None


def guess_tiers(path) -> tuple[list[str], str | None, str | None]:
    """The tier names of a TextGrid and the guessed phone and word tiers (None: no guess)."""
    path = str(path)
    grid = read_textgrid(path)
    try:
        ptier = _find(grid, None, PHONE_TIER_NAMES, "phone", path)
    except BadInput:
        return grid.tier_names, None, None
    wtier = _find(grid, None, WORD_TIER_NAMES, "word", path, exclude=ptier)
    return grid.tier_names, ptier.name, wtier.name if wtier is not None else None


def import_textgrid(path, phone_tier: str | None = None, word_tier: str | None = None,
                    alphabet: str = "auto", track_end: float | None = None
                    ) -> tuple[Alignment, list[Problem]]:
    """Read a TextGrid into an Alignment plus the problems to show (unknown labels, gaps, ...).

    BadInput if the file is unreadable, the phone tier cannot be found, or its intervals overlap
    or run backwards (the message names the time).
    """
    path = str(path)
    grid = read_textgrid(path)
    ptier = _find(grid, phone_tier, PHONE_TIER_NAMES, "phone", path)
    wtier = _find(grid, word_tier, WORD_TIER_NAMES, "word", path, exclude=ptier)
    raw = Alignment(phones=[Interval(s, e, lab.strip()) for s, e, lab in ptier.entries],
                    xmin=grid.xmin, xmax=grid.xmax, phone_tier=ptier.name)
    for p in validate_alignment(raw, file=path):
        if p.severity == "error" and (p.kind == "overlap" or
                                      (p.kind == "duration" and "negative" in p.message)):
            raise BadInput(f"cannot import: {p.message}", file=path,
                           where=f"tier {ptier.name!r} at {p.time:.3f} s",
                           hint="fix the phone tier in Praat (intervals must not overlap)")
    alpha = guess_alphabet(e[2] for e in ptier.entries) if alphabet == "auto" else alphabet
    if alpha not in ALPHABETS:
        raise BadInput(f"unknown alphabet {alphabet!r}", hint="one of auto, " + ", ".join(ALPHABETS))
    entries = [e for e in ptier.entries if e[1] - e[0] > 1e-9]    # zero-length: nothing to keep
    phones, _issues = convert_intervals_report(entries, alpha)
    words = [Interval(s, e, lab.strip()) for s, e, lab in wtier.entries if lab.strip()] \
        if wtier is not None else []
    others = [Tier(t.name, t.kind, list(t.entries), t.xmin, t.xmax) for t in grid.tiers
              if t is not ptier and t is not wtier]
    al = Alignment(phones=phones, words=words, xmin=grid.xmin, xmax=grid.xmax,
                   phone_tier=ptier.name, word_tier=wtier.name if wtier is not None else "words",
                   other_tiers=others)
    return al, validate_alignment(al, file=path, track_end=track_end)


def export_textgrid(alignment: Alignment, path) -> Path:
    """Write the alignment as a TextGrid (phones, words, then the other tiers as imported); a
    `phone-confidence` tier that no longer matches the phones (hand-edited since) is left out."""
    from dataclasses import replace

    from .confidence import TIER_NAME, confidences_of
    path = Path(path)
    if confidences_of(alignment) is None:
        alignment = replace(alignment, other_tiers=[t for t in alignment.other_tiers
                                                    if t.name != TIER_NAME])
    write_alignment(alignment, path)
    return path
