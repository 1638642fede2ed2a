"""Synthesis workspace: sentence or utterance → faces (and the recording), playback, scrub and
step, the channel plot, and mp4 / csv / Blender exports in the worker (with Cancel)."""
from __future__ import annotations

import ast
import json

import numpy as np
import pytest

from core import tts

needs_espeak = pytest.mark.skipif(not tts.espeak_available(),
                                  reason="needs espeak-ng (Debian package espeak-ng)")


@pytest.fixture
def synth_project(project_path):
    """The GUI test project with two stored models."""
    from core.store import Project
    from core.trees import TreeParams, train
    from core.visemes import build_database
    with Project.open(project_path) as p:
        db, _ = build_database(list(p.utterances()))
        p.save_model("md", train(db, "md-cart", TreeParams(min_occupancy=2)).to_json(), {})
        p.save_model("km", train(db, "km-cart", TreeParams(min_occupancy=2)).to_json(), {})
    return project_path


def _run(qtbot, ctx, trigger, kind="done"):
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000) as blocker:
        trigger()
    outcome = blocker.args[0]
    assert outcome.kind == kind, outcome.trace or outcome.error
    return outcome


def _utterance(ws, qtbot, w, models=("md", "km")):
    ws.use_utt.setChecked(True)
    ws.utterance.setCurrentText("demo_0000")
    ws.model_a.setCurrentText(models[0])
    ws.model_b.setCurrentText(models[1] if len(models) > 1 else "(none)")
    _run(qtbot, w.ctx, ws.go.click)


def test_utterance_shows_recording_measured_and_both_models(make_window, synth_project, qtbot):
    w = make_window(synth_project)
    ws = w.set_workspace("synthesis")
    assert ws.model_a.count() == 2 and ws.utterance.count() == 2
    _utterance(ws, qtbot, w)
    assert [p.title.text() for p in ws.panels] == ["recording", "measured", "md", "km"]
    shown = ws.shown
    assert ws.n_frames == int(np.floor(shown.duration * 25 + 1e-6)) + 1
    # scrubbing shows other frames: the recording and the faces change with time
    first = [p.last.astype(float) for p in ws.panels]
    ch = shown.measured.channel("bottom_y")
    k = int(np.nanargmax(np.abs(ch - np.nanmedian(ch))))
    ws.slider.setValue(k)
    assert ws.frame == k and f"frame {k + 1}/" in ws.time_label.text()
    later = [p.last.astype(float) for p in ws.panels]
    assert all(np.abs(a - b).mean() > 0.05 for a, b in zip(first, later))
    ws.step(1)
    assert ws.frame == k + 1
    ws.set_frame(10 ** 6)
    assert ws.frame == ws.n_frames - 1
    # the plot shows the chosen channel, measured and both models
    ws.channel.setCurrentText("chin_y")
    assert len(ws.plot._items) == 3 and "measured" in ws.key.text() and "km" in ws.key.text()
    y = ws.plot._items[0].getData()[1]
    np.testing.assert_allclose(y, shown.measured.channel("chin_y"))


def test_playback_runs_without_an_audio_device(make_window, synth_project, qtbot, monkeypatch):
    monkeypatch.setenv("VISEMELAB_NO_AUDIO", "1")
    w = make_window(synth_project)
    ws = w.set_workspace("synthesis")
    _utterance(ws, qtbot, w, models=("md",))
    ws.set_frame(0)
    ws.toggle_play()
    assert ws._timer.isActive() and ws.player.last_message   # says why there is no sound
    qtbot.waitUntil(lambda: ws.frame >= 5, timeout=5000)
    ws.toggle_play()
    assert not ws._timer.isActive()
    stopped = ws.frame
    qtbot.wait(150)
    assert ws.frame == stopped


@needs_espeak
def test_sentence_with_one_model_then_exports(make_window, synth_project, qtbot, prompts, tmp_path):
    from core.render import probe
    w = make_window(synth_project)
    ws = w.set_workspace("synthesis")
    ws.use_text.setChecked(True)
    ws.text.setText("a puppy ate a bun")
    ws.model_a.setCurrentText("md")
    ws.model_b.setCurrentText("(none)")
    _run(qtbot, w.ctx, ws.go.click)
    assert [p.title.text() for p in ws.panels] == ["md"]
    assert [p.label for p in ws.shown.phones if p.label != "sil"][:2] == ["@", "p"]
    outs = {}
    for kind, button in (("mp4", ws.export_mp4), ("csv", ws.export_csv), ("py", ws.export_py)):
        target = tmp_path / f"out.{kind}"
        prompts.export_path = lambda *a, _t=target: _t
        _run(qtbot, w.ctx, button.click)
        outs[kind] = target
    info = probe(outs["mp4"])
    assert info["streams"] == ["video", "audio"] and info["frames"] == ws.n_frames
    header = outs["csv"].read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "md.bottom_y" in header
    tree = ast.parse(outs["py"].read_text())
    vals = {n.targets[0].id: ast.literal_eval(n.value) for n in tree.body
            if isinstance(n, ast.Assign) and isinstance(n.targets[0], ast.Name)}
    assert vals["AUDIO_PATH"].endswith("out.wav") and (tmp_path / "out.wav").exists()
    assert len(json.loads(vals["DATA_JSON"])["keys"]) == 7


def test_cancelled_export_leaves_no_file(make_window, synth_project, qtbot, prompts, tmp_path,
                                         monkeypatch):
    import app.workspaces.synthesis_jobs as sj
    real = sj.export_mp4

    def slow(shown, path, job=None):
        assert job.cancel_event.wait(20), "the test never cancelled"
        return real(shown, path, job)
    monkeypatch.setattr(sj, "export_mp4", slow)
    w = make_window(synth_project)
    ws = w.set_workspace("synthesis")
    _utterance(ws, qtbot, w)
    target = tmp_path / "cancelled.mp4"
    prompts.export_path = lambda *a: target

    def start_then_cancel():
        ws.export_mp4.click()
        assert not ws.export_mp4.isEnabled() and not ws.go.isEnabled()
        w.cancel_button.click()
    _run(qtbot, w.ctx, start_then_cancel, kind="cancelled")
    assert not target.exists() and not list(tmp_path.glob(".cancelled*"))
    assert ws.export_mp4.isEnabled()


def test_no_model_says_what_to_do(make_window, project_path):
    w = make_window(project_path)
    ws = w.set_workspace("synthesis")
    assert not ws.go.isEnabled() and "train one" in ws.info.text()
