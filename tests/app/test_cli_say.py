"""CLI say: text → .mp4 (face + audio), .TextGrid, .csv, .py by suffix; lip-sync; bad input → 2."""
from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import run
from core import tts

needs_espeak = pytest.mark.skipif(not tts.espeak_available(),
                                  reason="needs espeak-ng (Debian package espeak-ng)")


@pytest.fixture(scope="module")
def model(demo_corpus, tmp_path_factory) -> Path:
    """An MD-CART model trained on the demo corpus."""
    from core.sources import load_utterances
    from core.trees import TreeParams, train
    from core.visemes import build_database
    db, _ = build_database(load_utterances(demo_corpus))
    out = tmp_path_factory.mktemp("say-model") / "md.json"
    train(db, "md-cart", TreeParams(min_occupancy=3)).save(out)
    return out


@needs_espeak
def test_say_mp4_has_face_and_audio_of_the_speech(model, tmp_path, capsys):
    from core.render import probe
    out = tmp_path / "s.mp4"
    assert run(["say", "Bob will place the blue pin", "--model", str(model), "-o", str(out),
                "--quiet"]) == 0
    info = probe(out)
    assert info["streams"] == ["video", "audio"] and info["fps"] == 25.0
    tg = tmp_path / "s.TextGrid"
    assert run(["say", "Bob will place the blue pin", "-o", str(tg)]) == 0   # no model needed
    from core.textgrid_io import read_alignment
    al = read_alignment(tg)
    assert abs(info["audio_duration"] - al.xmax) < 0.05
    assert info["frames"] == int(np.floor(al.xmax * 25 + 1e-6)) + 1
    assert "wrote" in capsys.readouterr().out


@needs_espeak
def test_say_csv_and_blender_script_with_audio_strip(model, tmp_path):
    csv_out, py_out = tmp_path / "s.csv", tmp_path / "s.py"
    assert run(["say", "a puppy", "--model", str(model), "-o", str(csv_out)]) == 0
    rows = csv_out.read_text().splitlines()
    assert rows[0].startswith("time,top_y,bottom_y") and len(rows) > 10
    assert run(["say", "a puppy", "--model", str(model), "-o", str(py_out)]) == 0
    tree = ast.parse(py_out.read_text())
    vals = {n.targets[0].id: ast.literal_eval(n.value) for n in tree.body
            if isinstance(n, ast.Assign) and isinstance(n.targets[0], ast.Name)}
    assert Path(vals["AUDIO_PATH"]) == (tmp_path / "s.wav").resolve() and (tmp_path / "s.wav").exists()
    keys = json.loads(vals["DATA_JSON"])["keys"]
    for name, pts in keys.items():
        v = np.array([p[1] for p in pts])
        assert 0.0 <= v.min() and v.max() <= 1.0
        assert np.mean((v <= 0.0) | (v >= 1.0)) <= 0.05, name    # the fitted map does not saturate


@needs_espeak
def test_say_lip_sync_uses_the_aligner(model, demo_corpus, tmp_path):
    wav = demo_corpus / "demo_0000.wav"
    if not wav.exists():
        pytest.skip("the demo corpus has no audio (espeak-ng missing)")
    from core.textgrid_io import read_alignment
    truth = read_alignment(demo_corpus / "demo_0000.TextGrid")
    words = " ".join(w.label for w in truth.words if w.label != "sil")
    out = tmp_path / "lip.TextGrid"
    assert run(["say", words, "--audio", str(wav), "-o", str(out)]) == 0
    al = read_alignment(out)
    assert [w.label for w in al.words if w.label != "sil"] == words.split()
    assert run(["say", words, "--audio", str(wav), "--model", str(model),
                "-o", str(tmp_path / "lip.mp4"), "--quiet"]) == 0


def test_say_bad_input_exits_2(model, tmp_path, capsys, monkeypatch):
    cases = [
        (["say", "hello", "-o", str(tmp_path / "x.mp4")], "--model"),
        (["say", "hello", "--model", str(model), "-o", str(tmp_path / "x.avi")], "format"),
        (["say", "", "--model", str(model), "-o", str(tmp_path / "x.mp4")], "empty"),
        (["say", "hello", "--model", str(tmp_path / "none.json"), "-o", str(tmp_path / "x.mp4")],
         "not found"),
        (["say", "hello", "--model", str(model), "--audio", str(tmp_path / "no.wav"),
          "-o", str(tmp_path / "x.mp4")], "audio file not found"),
        (["say", "hello", "--project", str(tmp_path / "none.vlab"), "-o", str(tmp_path / "x.mp4")],
         ""),
        (["say", "hello", "--model", str(model), "--size", "641x480", "-o",
          str(tmp_path / "x.mp4")], "even"),
    ]
    for argv, words in cases:
        capsys.readouterr()
        assert run(argv) == 2, argv
        assert words in capsys.readouterr().err, argv
    assert not list(tmp_path.glob("x.*"))


def test_say_without_espeak_says_how_to_install(model, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(tts, "_AVAILABLE", False)
    assert run(["say", "hello", "--model", str(model), "-o", str(tmp_path / "x.mp4")]) == 2
    assert "apt-get install espeak-ng" in capsys.readouterr().err


def test_say_project_uses_its_best_model(model, tmp_path, capsys):
    from core.store import Project
    from core.trees import Model
    proj = tmp_path / "p.vlab"
    with Project.create(proj) as p:
        pass
    assert run(["say", "hi", "--project", str(proj), "-o", str(tmp_path / "x.csv")]) == 2
    assert "no trained model" in capsys.readouterr().err
    text = Model.load(model).to_json()
    with Project.open(proj) as p:
        p.save_model("old", text, {})
        p.save_model("best", text, {})
        p.save_model("newest", text, {})
    from core.render.say import project_predictor
    _, label = project_predictor(proj)
    assert "best" in label


def test_side_by_side_of_a_corpus_utterance(model, demo_corpus, tmp_path, capsys):
    from core.render import probe
    from core.render.sidebyside import STRIP_H, TITLE_H
    out = tmp_path / "sbs.mp4"
    assert run(["side-by-side", str(demo_corpus), "--utterance", "demo_0001", "--model",
                str(model), "--model", str(model), "-o", str(out), "--panel", "320x240",
                "--quiet"]) == 0
    info = probe(out)
    assert (info["width"], info["height"]) == (4 * 320, TITLE_H + 240 + STRIP_H)
    has_audio = (demo_corpus / "demo_0001.wav").exists()
    assert info["streams"] == (["video", "audio"] if has_audio else ["video"])
    assert "recording | measured | md | md" in capsys.readouterr().out
    assert run(["side-by-side", str(demo_corpus), "--utterance", "nope", "--model", str(model),
                "-o", str(out)]) == 2
    assert run(["side-by-side", str(demo_corpus), "--utterance", "demo_0001", "--stored", "x",
                "-o", str(out)]) == 2
