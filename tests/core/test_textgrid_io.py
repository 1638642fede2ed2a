"""TextGrid reading, validation and writing through the praatio facade (core.textgrid_io)."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from core.errors import BadInput
from core.model import Alignment, Interval, Tier
from core.textgrid_io import (read_alignment, read_textgrid, tier_names, validate_alignment,
                              validate_textgrid, write_alignment)

REPO = Path(__file__).resolve().parents[2]


def labels(al: Alignment) -> str:
    return " ".join(al.labels())


def long_textgrid(tiers: list[tuple[str, list[tuple[float, float, str]]]], xmin=0.0, xmax=2.0) -> str:
    """A long-format TextGrid written by hand (so that broken intervals can be made)."""
    out = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", f"xmin = {xmin} ",
           f"xmax = {xmax} ", "tiers? <exists> ", f"size = {len(tiers)} ", "item []: "]
    for i, (name, entries) in enumerate(tiers, 1):
        out += [f"    item [{i}]:", '        class = "IntervalTier" ', f'        name = "{name}" ',
                f"        xmin = {xmin} ", f"        xmax = {xmax} ",
                f"        intervals: size = {len(entries)} "]
        for j, (s, e, lab) in enumerate(entries, 1):
            out += [f"        intervals [{j}]:", f"            xmin = {s} ",
                    f"            xmax = {e} ", f'            text = "{lab}" ']
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ the project's corpora

def test_read_vtl_textgrid(vtl_dir):
    al = read_alignment(vtl_dir / "A_s1_0000.TextGrid")
    assert labels(al) == ("sil D @ b l u: w eI l I z D @ b I g I s t { n I m l O: n 3` T sil")
    assert (al.phones[0].start, al.phones[0].end) == (0.0, 0.385)
    assert (al.phones[1].start, al.phones[1].end, al.phones[1].label) == (0.385, 0.442, "D")
    assert al.xmax == 1.949 and al.phone_tier == "phones" and al.other_tiers == []
    assert [w.label for w in al.words][:3] == ["sil", "the", "blue"]


def test_vtl_corpus_reads_clean(vtl_dir):
    files = sorted(vtl_dir.glob("*.TextGrid"))
    assert len(files) == 120
    als = [read_alignment(f) for f in files]
    assert all(al.phones[0].label == "sil" for al in als)
    assert [p for f in files[:20] for p in validate_textgrid(f)] == []


def test_grid_textgrids_read(grid_dir):
    for f in sorted(grid_dir.glob("*.TextGrid"))[:20]:
        al = read_alignment(f)
        assert al.phones[0].label == "sil" and len(al.phones) > 8
        assert [p for p in validate_textgrid(f) if p.severity == "error"] == []


# ------------------------------------------------------------------ praatio's example files

def test_bobby_phones_arpabet_has_an_unknown_label(realdata):
    for name in ("bobby_phones.TextGrid", "bobby_phones_elan.TextGrid"):
        path = realdata / "praatio_examples" / "examples_files" / name
        with pytest.raises(BadInput) as e:
            read_alignment(path, phone_tier="phone", alphabet="arpabet")
        assert e.value.message == "unknown ARPAbet phone label 'PT' at 0.521-0.658 s"
        assert e.value.file == str(path) and e.value.where == "tier 'phone'"
        assert e.value.hint == "nearest known label: 'P'"
        errors = [p for p in validate_textgrid(path, "phone", "arpabet") if p.severity == "error"]
        assert [(p.kind, round(p.time, 3)) for p in errors] == [("unknown_label", 0.521)]


def test_bobby_default_tier_is_missing(realdata):
    path = realdata / "praatio_examples" / "examples_files" / "bobby_phones.TextGrid"
    with pytest.raises(BadInput) as e:
        read_alignment(path)
    assert e.value.message == "no tier named 'phones'; the tiers are 'phone'"
    assert e.value.hint == "the phone tier may be 'phone': choose it by name (--tier phone on " \
                           "the command line)"


def test_bobby_words_tiers_listed(realdata):
    path = realdata / "praatio_examples" / "examples_files" / "bobby_words.TextGrid"
    with pytest.raises(BadInput) as e:
        read_alignment(path)
    assert e.value.message == "no tier named 'phones'; the tiers are 'word', 'phrase'"
    assert tier_names(path) == ["word", "phrase"]


def test_labels_with_quotes_and_newlines(realdata):
    d = realdata / "praatio_examples" / "examples_files"
    short = read_textgrid(d / "bobby_words_with_newlines.TextGrid")
    long_ = read_textgrid(d / "bobby_words_with_newlines_longfile.TextGrid")
    elan = read_textgrid(d / "bobby_words_with_newlines_longfile_elan.TextGrid")
    assert (short.format, long_.format, elan.format) == ("short", "long", "long")
    assert short.tier_names == ['"word"', "phrase", ""]
    assert short.tiers[0].entries[1] == (0.06469123242311078, 0.41156462585, '"""BOBBY"""\nNoun')
    assert short.tiers[0].entries[2][2] == "RIPPED\nVerb"
    assert short.tiers[2].kind == "point"
    assert short.tiers[2].entries[0] == (0.23290458517889742, '133\n"""p1"""\np1')
    assert short.tiers[:2] == long_.tiers[:2] == elan.tiers[:2]
    assert long_.tiers[2].entries[0] == (0.23290458517889742, "133\np1")   # that file differs
    assert long_.tiers == elan.tiers
    with pytest.raises(BadInput) as e:
        read_alignment(d / "bobby_words_with_newlines.TextGrid", phone_tier='"word"')
    assert e.value.message.startswith("4 unknown X-SAMPA phone labels: "
                                      "'\"\"\"BOBBY\"\"\"\\nNoun' at 0.065 s")


def test_damon_xsampa(realdata):
    al = read_alignment(realdata / "praatio_examples" / "examples_files" / "damon_set_test.TextGrid",
                        phone_tier="phons")
    assert labels(al) == "sil d eI m @ n f r\\ aI d D V A m l @ t sil"
    assert [w.label for w in al.words] == ["damon", "fried", "the", "omelet"]
    assert [t.name for t in al.other_tiers] == ["syllable", "tonicVowel", "tonicSyllable",
                                                "manually_labeled_pitch_errors"]


MARY = "sil m @ r\\ i r\\ o l d T @ b 9 r\\ l sil"


@pytest.mark.parametrize("folder, name", [
    ("examples_files", "mary.TextGrid"),                                  # short, UTF-8, CRLF
    ("examples_files", "mary_misaligned.TextGrid"),
    ("tests_files", "mary_longfile.TextGrid"),                            # long, UTF-16 BE + BOM
    ("tests_files", "mary_longfile_with_negative_zero.TextGrid"),
    ("tests_files", "mary_with_negative_zero.TextGrid"),
])
def test_mary_ipa(realdata, folder, name):
    path = realdata / "praatio_examples" / folder / name
    al = read_alignment(path, phone_tier="phone", alphabet="ipa")
    assert labels(al) == MARY
    assert al.xmin == 0.0 and math.copysign(1.0, al.xmin) == 1.0            # "-0" read as +0
    assert al.phones[0].start == 0.0 and math.copysign(1.0, al.phones[0].start) == 1.0
    assert (al.phones[1].start, al.phones[1].label) == (0.3154201182247563, "m")
    assert al.other_tiers[0].name == "word"
    assert validate_textgrid(path, "phone", "ipa") == []


def test_mary_formats_agree(realdata):
    d = realdata / "praatio_examples"
    ref = read_alignment(d / "examples_files" / "mary.TextGrid", "phone", alphabet="ipa")
    for f in ("mary_longfile.TextGrid", "mary_longfile_with_negative_zero.TextGrid",
              "mary_with_negative_zero.TextGrid"):
        assert read_alignment(d / "tests_files" / f, "phone", alphabet="ipa") == ref
    assert read_textgrid(d / "tests_files" / "mary_longfile.TextGrid").encoding == "utf-16-be"
    pitch = ref.other_tiers[1]
    assert pitch.name == "pitch" and pitch.kind == "point"
    assert pitch.entries == [(0.5978689404359245, "120"), (0.8264598697308528, "85"),
                             (1.0195797927558785, "97"), (1.2008760470242699, "104")]


def test_mary_auto_alphabet(realdata):
    path = realdata / "praatio_examples" / "examples_files" / "mary.TextGrid"
    assert labels(read_alignment(path, "phone", alphabet="auto")) == MARY


def test_constrained_tier_times(realdata):
    path = realdata / "praatio_examples" / "tests_files" / "mary_with_constrained_tier_times.TextGrid"
    al = read_alignment(path, "phone", alphabet="ipa")
    assert labels(al) == MARY[4:-4]
    assert al.phones[0].start == 0.3154201182247563 and al.phones[-1].end == 1.5182538944627297
    probs = validate_textgrid(path, "phone", "ipa")
    assert [(p.kind, p.severity, round(p.time, 3)) for p in probs] == [
        ("coverage", "warning", 0.0), ("coverage", "warning", 1.518)]
    assert probs[0].message == "nothing is labelled from 0.000 to 0.315 s (the tier starts late)"


def test_duplicate_tier_names(realdata):
    path = realdata / "praatio_examples" / "tests_files" / "all_tiers_have_the_same_name.TextGrid"
    with pytest.raises(BadInput) as e:
        read_alignment(path, phone_tier="Mary")
    assert e.value.message == "3 tiers are named 'Mary', so the phone tier is ambiguous"
    with pytest.raises(BadInput) as e:
        read_alignment(path)
    assert e.value.message == "no tier named 'phones'; the tiers are 'Mary', 'Mary', 'Mary'"
    grid = read_textgrid(path)
    assert [t.entries[1][2] for t in grid.tiers] == ["Mary", "Maary", "Bob"]
    [p] = validate_textgrid(path, phone_tier="Mary")
    assert (p.kind, p.tier, p.severity) == ("tier", "Mary", "error")


def test_textgrid_to_merge_short_and_long(realdata):
    d = realdata / "praatio_examples" / "examples_files"
    a = read_textgrid(d / "textgrid_to_merge.TextGrid")
    b = read_textgrid(d / "textgrid_to_merge_longfile.TextGrid")
    assert a.tiers == b.tiers and a.tier_names == ["bob", "mary", "sarah"]
    assert a.tiers[0].entries[1] == (0.7363043110515426, 1.559821858449687, "01a")
    with pytest.raises(BadInput, match="no tier named 'phones'; the tiers are 'bob', 'mary', 'sarah'"):
        read_alignment(d / "textgrid_to_merge.TextGrid")


# ------------------------------------------------------------------ other real aligner output

def test_mfa_textgrids(realdata):
    al = read_alignment(realdata / "mfa_test_textgrid" / "mfa_michael.TextGrid", alphabet="ipa")
    assert labels(al) == "m A n t r\\ i Q l f Q r\\ s t @ l aI n @`"
    assert [w.label for w in al.words] == ["montreal", "forced", "aligner"]
    al = read_alignment(realdata / "mocha_timit_fsew0_001" / "mfa_textgrid_by_pzh97" /
                        "fsew0_001.TextGrid", alphabet="ipa")
    assert labels(al) == "sil D r\\ s w @ z i z i f Q r\\ @ s sil"


def test_emur_phonetic_tier_imports(realdata):
    files = sorted((realdata / "emuR_ae_demo").glob("*.TextGrid"))
    assert len(files) == 7
    for f in files:
        al = read_alignment(f, phone_tier="Phonetic", alphabet="sampa")
        assert al.phones[0].label == "sil" and al.phones[-1].label == "sil"
        assert len(al.other_tiers) == 10 and al.other_tiers[-2].kind == "point"   # Tone
        assert [p for p in validate_textgrid(f, "Phonetic", "sampa") if p.severity == "error"] == []
    al = read_alignment(files[0], phone_tier="Phonetic", alphabet="sampa")
    assert labels(al) == ("sil V m V N s t 3: f r\\ E n z S i: w @ z k @ n s I d @ d b j u: d @ f "
                          "@ l sil")
    t = al.phones[6]                                   # t + aspiration H merged (Phoneme tier agrees)
    assert (t.label, t.start, t.end) == ("t", 0.566994, 0.674237)
    assert al.phones == read_alignment(files[0], phone_tier="Phoneme", alphabet="sampa").phones


# ------------------------------------------------------------------ writing

def test_round_trip_keeps_other_tiers(realdata, tmp_path):
    src = realdata / "emuR_ae_demo" / "msajc003.TextGrid"
    a = read_alignment(src, phone_tier="Phonetic", alphabet="sampa")
    out = tmp_path / "rt.TextGrid"
    write_alignment(a, out)
    b = read_alignment(out, phone_tier="Phonetic")
    assert b.phones == a.phones and b.xmin == a.xmin and b.xmax == a.xmax
    assert b.other_tiers == a.other_tiers
    orig = read_textgrid(src)
    assert [t for t in orig.tiers if t.name != "Phonetic"] == b.other_tiers   # exactly as in the file
    write_alignment(b, tmp_path / "rt2.TextGrid")
    assert (tmp_path / "rt2.TextGrid").read_bytes() == out.read_bytes()        # stable


def test_round_trip_words_and_quotes(tmp_path):
    al = Alignment([Interval(0.0, 0.5, "sil"), Interval(0.5, 1.0, "p"), Interval(1.0, 1.2, "sil")],
                   [Interval(0.5, 1.0, 'say "pa"')], 0.0, 1.2,
                   other_tiers=[Tier("notes", "point", [(0.3, 'say "hi"\nnow')], 0.0, 1.2),
                                Tier('x"y', "interval", [(0.1, 0.6, 'a "b"'), (0.6, 1.0, "")], 0.1, 1.0)])
    write_alignment(al, tmp_path / "q.TextGrid")
    assert read_alignment(tmp_path / "q.TextGrid") == al


def test_write_converts_numpy_floats(tmp_path):
    t = np.array([0.0, 0.25, 0.5, 1.0])
    al = Alignment([Interval(t[0], t[1], "sil"), Interval(t[1], t[2], "m"), Interval(t[2], t[3], "sil")],
                   xmin=np.float64(0.0), xmax=np.float64(1.0),
                   other_tiers=[Tier("x", "point", [(np.float32(0.5), "mid")])])
    path = tmp_path / "np.TextGrid"
    write_alignment(al, path)
    text = path.read_text(encoding="utf-8")
    assert "np." not in text and "float" not in text
    back = read_alignment(path)
    assert labels(back) == "sil m sil" and back.phones[1].end == 0.5
    assert type(back.phones[1].end) is float and back.other_tiers[0].entries == [(0.5, "mid")]


def test_write_refuses_overlapping_phones(tmp_path):
    al = Alignment([Interval(0.0, 0.6, "p"), Interval(0.5, 1.0, "a")], xmin=0.0, xmax=1.0)
    with pytest.raises(BadInput, match="cannot write a TextGrid with broken phone intervals"):
        write_alignment(al, tmp_path / "bad.TextGrid")
    assert not (tmp_path / "bad.TextGrid").exists()


# ------------------------------------------------------------------ encodings and broken files

@pytest.mark.parametrize("encoding, bom", [
    ("utf-16-le", b"\xff\xfe"), ("utf-16-be", b"\xfe\xff"), ("utf-16-le", b""), ("utf-8", b"\xef\xbb\xbf"),
])
def test_utf16_and_bom(vtl_dir, tmp_path, encoding, bom):
    src = vtl_dir / "A_s1_0000.TextGrid"
    path = tmp_path / "enc.TextGrid"
    path.write_bytes(bom + src.read_text(encoding="utf-8").encode(encoding))
    assert read_alignment(path) == read_alignment(src)


def test_ipa_in_utf16(tmp_path):
    path = tmp_path / "ipa.TextGrid"
    text = long_textgrid([("phones", [(0, 0.5, ""), (0.5, 1.0, "tʃ"), (1.0, 2.0, "aɪ")])])
    path.write_bytes(b"\xff\xfe" + text.encode("utf-16-le"))
    assert labels(read_alignment(path, alphabet="ipa")) == "sil tS aI"


@pytest.mark.parametrize("content, message", [
    (b"", "the file is empty, not a TextGrid"),
    (b"  \n\n", "the file is empty, not a TextGrid"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x01\x00" * 4, "this is a binary file, not a TextGrid"),
    (b"hello world\n", "not a Praat TextGrid: the first line is 'hello world'"),
    (b'File type = "ooTextFile"\nObject class = "Pitch 1"\n', "a Praat text file, but not a TextGrid"),
    (b'File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0 \nxmax = 1 \ntiers? <absent> \n',
     "the TextGrid has no tiers"),
])
def test_broken_files(tmp_path, content, message):
    path = tmp_path / "broken.TextGrid"
    path.write_bytes(content)
    with pytest.raises(BadInput) as e:
        read_alignment(path)
    assert e.value.message.startswith(message) and e.value.file == str(path)
    [p] = validate_textgrid(path)
    assert p.kind == "unreadable" and p.message.startswith(message)


def test_truncated_files(vtl_dir, tmp_path):
    text = (vtl_dir / "A_s1_0000.TextGrid").read_text(encoding="utf-8")
    cut = tmp_path / "cut.TextGrid"
    cut.write_text(text[: len(text) // 3], encoding="utf-8")        # mid-interval
    with pytest.raises(BadInput) as e:
        read_alignment(cut)
    assert e.value.file == str(cut) and "truncated" in str(e.value)
    assert e.value.where == "tier 'phones', interval 13 (line 63)"
    cut.write_text(text[:120], encoding="utf-8")                     # right after "item []:"
    with pytest.raises(BadInput, match="the file declares 2 tiers but 0 were found"):
        read_alignment(cut)
    cut.write_text(text[:90], encoding="utf-8")                      # inside the header
    with pytest.raises(BadInput, match="the file ends before its first tier"):
        read_alignment(cut)
    at = text.index("        intervals [15]:")
    cut.write_text(text[:at], encoding="utf-8")                      # cleanly after interval 14
    with pytest.raises(BadInput) as e:
        read_alignment(cut)
    assert e.value.message == "tier 'phones' declares 29 intervals but 14 were found"
    with pytest.raises(BadInput, match="cannot read the file"):
        read_alignment(tmp_path / "missing.TextGrid")


def test_exponent_times(tmp_path):
    long_ = tmp_path / "e.TextGrid"
    long_.write_text(long_textgrid([("phones", [(0, "1e-05", "sil"), ("1e-05", 1.0, "p"),
                                                (1.0, 2.0, "sil")])]))
    al = read_alignment(long_)
    assert al.phones[1].start == 1e-05 and labels(al) == "sil p sil"
    short = tmp_path / "s.TextGrid"
    short.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\n0\n2\n<exists>\n1\n'
                     '"IntervalTier"\n"phones"\n0\n2\n2\n0\n2.5E-3\n""\n2.5E-3\n2\n"m"\n')
    assert [(p.start, p.label) for p in read_alignment(short).phones] == [(0.0, "sil"), (0.0025, "m")]


def test_negative_time_in_long_format(tmp_path):
    path = tmp_path / "neg.TextGrid"
    path.write_text(long_textgrid([("phones", [(-0.5, 1.0, "p"), (1.0, 2.0, "sil")])], xmin=-0.5))
    with pytest.raises(BadInput) as e:
        read_alignment(path)
    assert e.value.message == "negative time xmin = -0.5 is not supported" and e.value.where == "line 4"


# ------------------------------------------------------------------ validation

BROKEN = [(0.0, 0.10, "sil"), (0.10, 0.20, "p"), (0.25, 0.30, "a"), (0.28, 0.40, "t"),
          (0.40, 0.40, "s"), (0.40, 0.50, "xq"), (0.50, 0.505, "k"), (0.505, 1.8, "n"),
          (1.8, 2.0, "sil")]


def test_validate_textgrid_finds_every_problem(tmp_path):
    path = tmp_path / "v.TextGrid"
    path.write_text(long_textgrid([("phones", BROKEN)]))
    probs = validate_textgrid(path, track_end=1.5)
    got = [(p.kind, p.severity, round(p.time, 3)) for p in probs]
    assert got == [("gap", "error", 0.2), ("overlap", "error", 0.28), ("duration", "error", 0.4),
                   ("unknown_label", "error", 0.4), ("short", "warning", 0.5),
                   ("past_end", "error", 0.505), ("long", "warning", 0.505),
                   ("past_end", "warning", 1.8)]
    msg = {p.kind + p.severity: p.message for p in probs}
    assert msg["gaperror"] == "gap from 0.200 to 0.250 s between 'p' and 'a'"
    assert msg["overlaperror"] == "'t' starts at 0.280 s, before 'a' ends at 0.300 s"
    assert msg["durationerror"] == "'s' has zero length at 0.400 s"
    assert msg["unknown_labelerror"] == ("unknown X-SAMPA phone label 'xq' at 0.400-0.500 s "
                                         "(nearest known label: 'x')")
    assert msg["past_enderror"] == "'n' at 0.505-1.800 s runs past the end of the track (1.500 s)"
    assert msg["shortwarning"] == "'k' at 0.500 s lasts only 5.0 ms (< 10 ms)"
    assert all(p.file == str(path) and p.tier == "phones" for p in probs)
    assert str(probs[0]) == f"{path}: tier 'phones': 0.200 s: error: gap from 0.200 to 0.250 s between 'p' and 'a'"
    with pytest.raises(BadInput, match="'xq' at 0.400-0.500 s"):
        read_alignment(path)


def test_validate_alignment(tmp_path):
    ivs = [Interval(s, e, lab) for s, e, lab in BROKEN]
    al = Alignment(ivs, xmin=0.0, xmax=2.0)
    probs = validate_alignment(al, file="x.TextGrid", track_end=1.5)
    assert [(p.kind, round(p.time, 3)) for p in probs if p.severity == "error"] == [
        ("gap", 0.2), ("overlap", 0.28), ("duration", 0.4), ("unknown_label", 0.4), ("past_end", 0.505)]
    assert all(p.file == "x.TextGrid" for p in probs)
    neg = Alignment([Interval(0.0, 0.5, "sil"), Interval(0.5, 0.4, "p"), Interval(0.4, 1.0, "sil")],
                    xmin=0.0, xmax=1.0)
    kinds = [(p.kind, p.message) for p in validate_alignment(neg)]
    assert ("duration", "'p' has negative length: 0.500-0.400 s") in kinds
    assert [p.kind for p in validate_alignment(Alignment([], xmin=0, xmax=1))] == ["empty"]


def test_validate_mocha_labels_past_the_ema(realdata):
    lab = (realdata / "mocha_timit_fsew0_001" / "fsew0_001.lab").read_text().split("\n")
    from core.phonetics import convert_intervals
    raw = [(float(a), float(b), c) for a, b, c in (line.split() for line in lab if line.strip())]
    al = Alignment(convert_intervals(raw, "mocha"), xmin=0.0, xmax=2.2)
    probs = validate_alignment(al, file="fsew0_001.lab", track_end=1.93)
    assert [(p.kind, p.severity, p.time) for p in probs] == [("past_end", "warning", 1.67)]


def test_only_textgrid_io_imports_praatio():
    offenders = []
    for py in list((REPO / "core").rglob("*.py")) + list((REPO / "app").rglob("*.py")):
        if py.name == "textgrid_io.py" and py.parent.name == "core":
            continue
        if re.search(r"^\s*(import|from)\s+praatio", py.read_text(encoding="utf-8"), re.M):
            offenders.append(str(py.relative_to(REPO)))
    assert offenders == []
