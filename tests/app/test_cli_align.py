"""`visemelab align`: one file to a TextGrid (+ JSON summary), a whole project, and bad input."""
from __future__ import annotations

import json

import numpy as np
import soundfile as sf

from app.cli import run
from core.model import Recording
from core.store import Project
from core.textgrid_io import read_alignment, read_textgrid
from tests.conftest import shared_path

UID = "A_s1_0000"


def _vtl():
    folder = shared_path("corpus", "vtl-speaker-a")
    text = next(u["text"] for u in json.loads((folder / "corpus.json").read_text())["utterances"]
                if u["id"] == UID)
    return folder / f"{UID}.wav", text


def test_align_one_file_writes_phones_and_words(tmp_path, capsys):
    wav, text = _vtl()
    out = tmp_path / "out.TextGrid"
    assert run(["align", str(wav), "--text", text, "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["words"] == 9 and summary["phones"] > 20
    grid = read_textgrid(out)
    assert grid.tier_names == ["phones", "words", "phone-confidence"]
    al = read_alignment(out)
    conf = next(t for t in grid.tiers if t.name == "phone-confidence").entries
    assert [(s, e) for s, e, _ in conf] == [(p.start, p.end) for p in al.phones]
    assert all(0.0 <= float(c) <= 1.0 for _, _, c in conf)
    assert summary["confidence"] == [float(c) for _, _, c in conf]
    assert al.phones[0].label == "sil" and al.phones[-1].label == "sil"
    assert [p[2] for p in summary["intervals"]] == al.labels()
    assert [w.label for w in al.words if w.label != "sil"][:3] == ["The", "blue", "whale"]


def test_align_refuses_unknown_words_and_leaves_no_file(tmp_path, capsys):
    x = (np.random.default_rng(0).standard_normal(16000) * 0.1).astype(np.float32)
    sf.write(str(tmp_path / "a.wav"), x, 16000)
    out = tmp_path / "out.TextGrid"
    code = run(["align", str(tmp_path / "a.wav"), "--text", "the zorblaxian", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "zorblaxian" in err and "--dict" in err
    assert not out.exists()
    assert run(["align", str(tmp_path / "a.wav"), "-o", str(out)]) == 2
    assert "--text" in capsys.readouterr().err


def test_align_with_a_pronunciation_list(tmp_path, capsys):
    wav, text = _vtl()
    d = tmp_path / "extra.dict"
    d.write_text("whale W EY1 L\n")
    out = tmp_path / "o.TextGrid"
    assert run(["align", str(wav), "--text", text, "-o", str(out), "--dict", str(d)]) == 0
    assert "wrote" in capsys.readouterr().out
    d.write_text("whale W EY1 QQ\n")
    assert run(["align", str(wav), "--text", text, "-o", str(out), "--dict", str(d)]) == 2
    assert "line 1" in capsys.readouterr().err


def test_align_project_stores_pending_alignments(tmp_path, capsys):
    wav, text = _vtl()
    path = tmp_path / "p.vlab"
    with Project.create(path) as p:
        p.add_recording(Recording(UID, audio=str(wav), transcript=text, duration=1.96))
        p.add_recording(Recording("bad", audio=str(wav), transcript="zorblaxian"))
    assert run(["align", "--project", str(path), "--json"]) == 2
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["aligned"] == [UID] and "zorblaxian" in summary["failed"]["bad"]
    assert "error: bad:" in captured.err
    with Project.open(path) as p:
        assert len(p.load_alignment(UID).phones) > 20 and p.load_alignment("bad") is None
    assert run(["align", "--project", str(path)]) == 2      # "bad" is still pending


def _vtl_project(tmp_path, n=3):
    folder = shared_path("corpus", "vtl-speaker-a")
    utts = json.loads((folder / "corpus.json").read_text())["utterances"][:n]
    path = tmp_path / "batch.vlab"
    with Project.create(path) as p:
        for u in utts:
            p.add_recording(Recording(u["id"], audio=str(folder / f"{u['id']}.wav"),
                                      transcript=u["text"], duration=u["duration_s"]))
    return path, [u["id"] for u in utts]


def test_batch_alignment_in_parallel_never_replaces_a_hand_edited_alignment(tmp_path, capsys):
    from core.alignment.confidence import is_automatic
    from core.alignment.edit import move_linked
    path, ids = _vtl_project(tmp_path)
    assert run(["align", "--project", str(path), "--jobs", "2", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(summary["aligned"]) == sorted(ids) and not summary["failed"]
    with Project.open(path) as p:
        assert all(is_automatic(p.load_alignment(r)) for r in ids)
        al = p.load_alignment(ids[0])            # a person moves one boundary
        b = al.phones[3].start
        edited, _ = move_linked(al, "phones", b, b + 0.01)
        p.save_alignment(ids[0], edited)
        auto_before = p.load_alignment(ids[1])
    assert run(["align", "--project", str(path), "--jobs", "2"]) == 0
    err = capsys.readouterr().err
    assert f"skipped: {ids[0]}: has an alignment imported or edited by hand" in err
    assert "--replace" in err
    with Project.open(path) as p:
        assert p.load_alignment(ids[0]).phones == edited.phones      # kept
        assert p.load_alignment(ids[1]).phones == auto_before.phones
    assert run(["align", "--project", str(path), "--replace", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(summary["aligned"]) == sorted(ids) and not summary["skipped"]
    with Project.open(path) as p:
        assert is_automatic(p.load_alignment(ids[0]))                 # asked for: replaced
    assert run(["align", "--project", str(path), "--jobs", "0"]) == 2


def _hand_made(path, ids):
    """Give `ids` the corpus's reference TextGrid as an imported (hand-made) alignment."""
    folder = shared_path("corpus", "vtl-speaker-a")
    with Project.open(path) as p:
        for r in ids:
            p.save_alignment(r, read_alignment(folder / f"{r}.TextGrid"))


def test_calibrate_refuses_with_too_few_hand_made_alignments(tmp_path, capsys):
    path, ids = _vtl_project(tmp_path, 3)
    _hand_made(path, ids[:2])
    assert run(["align", "--project", str(path), "--calibrate"]) == 2
    err = capsys.readouterr().err
    assert "too few hand-made alignments" in err and "2 recording(s)" in err
    with Project.open(path) as p:                      # nothing aligned, nothing stored
        assert p.load_alignment(ids[2]) is None and p.alignment_calibration() is None
    assert run(["align", "--project", str(path), "--write-calibration",
                str(tmp_path / "c.json")]) == 2        # goes with --calibrate only
    assert "--calibrate" in capsys.readouterr().err


def test_calibrate_fits_stores_and_applies_the_project_convention(tmp_path, capsys):
    from core.alignment.calibrate import CLASSES, Calibration
    from core.alignment.confidence import is_automatic
    path, ids = _vtl_project(tmp_path, 5)
    _hand_made(path, ids[:3])
    cal_file = tmp_path / "cal.json"
    assert run(["align", "--project", str(path), "--calibrate", "--write-calibration",
                str(cal_file), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(summary["aligned"]) == sorted(ids[3:])
    cal = Calibration.load(cal_file)
    assert cal.n_recordings == 3 and cal.n_boundaries >= 30
    assert set(cal.classes) <= set(CLASSES)
    assert sum(c.n for c in cal.classes.values()) == cal.n_boundaries
    assert summary["calibration"] == cal.to_json()
    # vtl-speaker-a's reference sits before the acoustic change: the fitted overall shift is
    # negative (docs/alignment.md measures -7 ms on the whole corpus)
    assert cal.overall.shift_s < 0
    with Project.open(path) as p:
        assert p.alignment_calibration() == cal.to_json()
        calibrated = p.load_alignment(ids[3])
        assert is_automatic(calibrated)                # still the aligner's, not a person's
        for r in ids[:3]:                              # the hand-made ones are kept
            assert not is_automatic(p.load_alignment(r))
    # the same recording aligned without calibration, then with the file: the file's shifts
    wav = shared_path("corpus", "vtl-speaker-a") / f"{ids[3]}.wav"
    with Project.open(path) as p:
        text = p.recording(ids[3]).transcript
    out = tmp_path / "plain.TextGrid"
    assert run(["align", str(wav), "--text", text, "-o", str(out)]) == 0
    out2 = tmp_path / "cal.TextGrid"
    assert run(["align", str(wav), "--text", text, "-o", str(out2), "--calibration",
                str(cal_file)]) == 0
    capsys.readouterr()
    plain, cal2 = read_alignment(out), read_alignment(out2)
    assert [p.start for p in cal2.phones] == [p.start for p in calibrated.phones]
    assert [p.start for p in cal2.phones] != [p.start for p in plain.phones]
    assert run(["align", "--project", str(path), "--calibrate", "--calibration",
                str(cal_file)]) == 2
    capsys.readouterr()
