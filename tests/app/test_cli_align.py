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
    assert read_textgrid(out).tier_names == ["phones", "words"]
    al = read_alignment(out)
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
