"""TextGrid import/export for the alignment editor: overlaps refused, other tiers kept."""
from __future__ import annotations

import pytest

from core.alignment import edit as ae
from core.alignment.textgrids import export_textgrid, import_textgrid
from core.errors import BadInput
from core.model import Alignment, Interval, Tier
from core.textgrid_io import read_textgrid, write_alignment
from tests.conftest import shared_path

OTHER = [Tier("notes", "interval", [(0.0, 0.5, "first half"), (0.5, 1.0, 'say "hi"')]),
         Tier("events", "point", [(0.25, "click"), (0.8, "")]),
         Tier("syllables", "interval", [(0.0, 0.2, ""), (0.2, 0.9, "hel-lo"), (0.9, 1.0, "")])]


def _grid(path, phones, words=()):
    al = Alignment(phones=[Interval(*p) for p in phones], words=[Interval(*w) for w in words],
                   xmin=0.0, xmax=1.0, other_tiers=[Tier(t.name, t.kind, list(t.entries))
                                                    for t in OTHER])
    write_alignment(al, path)
    return path


PHONES = [(0, .2, "sil"), (.2, .3, "h"), (.3, .45, "@"), (.45, .6, "l"), (.6, .9, "oU"),
          (.9, 1.0, "sil")]


def test_round_trip_keeps_the_other_tiers(tmp_path):
    src = _grid(tmp_path / "in.TextGrid", PHONES, [(.2, .9, "hello")])
    al, problems = import_textgrid(src)
    assert problems == []
    assert [t.name for t in al.other_tiers] == ["notes", "events", "syllables"]
    new, _ = ae.move_linked(al, "phones", 0.45, 0.5)
    new = ae.with_tier(new, "phones", ae.relabel(new.phones, 2, "V"))
    out = export_textgrid(new, tmp_path / "out.TextGrid")
    a, b = read_textgrid(src), read_textgrid(out)
    assert b.tier_names == a.tier_names
    for name in ("notes", "events", "syllables"):
        ta = next(t for t in a.tiers if t.name == name)
        tb = next(t for t in b.tiers if t.name == name)
        assert (tb.kind, tb.entries, tb.xmin, tb.xmax) == (ta.kind, ta.entries, ta.xmin, ta.xmax)
    phones = next(t for t in b.tiers if t.name == "phones").entries
    assert phones[2] == (0.3, 0.5, "V") and phones[3][0] == 0.5


def test_overlapping_phones_are_refused_with_the_time(tmp_path):
    p = tmp_path / "overlap.TextGrid"
    p.write_text('''File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 1
tiers? <exists>
size = 1
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 1
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.5
            text = "a"
        intervals [2]:
            xmin = 0.42
            xmax = 0.8
            text = "b"
        intervals [3]:
            xmin = 0.8
            xmax = 1
            text = "sil"
''')
    with pytest.raises(BadInput) as e:
        import_textgrid(p)
    msg = str(e.value)
    assert "cannot import" in msg and "at 0.420 s" in msg and "before 'a' ends at 0.500 s" in msg
    assert str(p) in msg and "overlap" in msg


def test_unknown_labels_are_kept_and_flagged(tmp_path):
    src = _grid(tmp_path / "u.TextGrid", [(0, .5, "a"), (.5, 1.0, "qq")])
    al, problems = import_textgrid(src, alphabet="xsampa")
    assert [p.label for p in al.phones] == ["a", "qq"]
    assert [(p.kind, p.time) for p in problems] == [("unknown_label", 0.5)]


def test_missing_phone_tier_lists_the_tiers(tmp_path):
    src = _grid(tmp_path / "x.TextGrid", PHONES)
    with pytest.raises(BadInput, match="'notes'"):
        import_textgrid(src, phone_tier="segs")


def test_emur_tiers_are_guessed():
    folder = shared_path("realdata", "emuR_ae_demo")
    al, problems = import_textgrid(folder / "msajc003.TextGrid", alphabet="sampa")
    assert al.phone_tier == "Phonetic" and len(al.other_tiers) == 9
    assert not [p for p in problems if p.kind == "unknown_label"]
