"""Alignment workspace: drags are one undo step in the store, snapping, split/merge, labels,
checks, TextGrid round trip, and bad input refused with a message and an unchanged project."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from PySide6.QtCore import QPointF, Qt

from core.alignment import edit as ae
from core.model import Recording
from core.store import Project
from core.textgrid_io import read_textgrid, write_alignment
from tests.app.conftest import make_project
from tests.conftest import shared_path

REC = "demo_0000"
REPO = Path(__file__).resolve().parents[2]


def _speechy(duration: float, sr: int = 16000, seed: int = 0) -> np.ndarray:
    """Voiced-looking audio: a 120 Hz harmonic buzz, amplitude-modulated, plus a little noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * sr)) / sr
    buzz = sum(np.sin(2 * np.pi * 120 * k * t + k) / k for k in range(1, 12))
    env = 0.5 + 0.5 * np.sin(2 * np.pi * 3.0 * t) ** 2
    return (0.3 * buzz * env / 3 + 0.01 * rng.standard_normal(len(t))).astype(np.float32)


def _add_audio(path: Path, rec_id: str, x: np.ndarray | None = None, name: str | None = None,
               raw: bytes | None = None) -> Path:
    """Give a recording an audio file in the project folder (samples, or raw bytes)."""
    with Project.open(path) as p:
        rec = p.recording(rec_id)
        wav = path.parent / (name or f"{rec_id}.wav")
        if raw is not None:
            wav.write_bytes(raw)
        else:
            if x is None:
                x = _speechy(max(rec.duration, p.load_alignment(rec_id).xmax))
            sf.write(str(wav), x, 16000, subtype="PCM_16")
        rec.audio = wav.name
        p.update_recording(rec)
    return wav


@pytest.fixture
def align_path(tmp_path, gui_corpus):
    path = make_project(tmp_path / "proj" / "align.vlab", gui_corpus, flagged={})
    _add_audio(path, REC)
    return path


@pytest.fixture
def aligning(make_window, align_path, qtbot):
    """(window, workspace) on demo_0000 in the alignment workspace, snapping off."""
    w = make_window(align_path)
    ws = w.set_workspace("alignment")
    w.open_recording(REC)
    qtbot.waitUntil(lambda: ws.alignment is not None and ws.samples is not None)
    ws.set_snap_mode("off")
    ws.view.setFocus()
    return w, ws


def _stored(path, rec_id=REC):
    with Project.open(path) as p:
        return p.load_alignment(rec_id)


def _spans(tier):
    return [(round(iv.start, 9), round(iv.end, 9), iv.label) for iv in tier]


def _drag(qtbot, editor, t0: float, t1: float, steps: int = 4):
    vp = editor.viewport()
    a, b = editor.view_pos(t0), editor.view_pos(t1)
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=a.toPoint())
    for k in range(1, steps + 1):
        p = a + (b - a) * (k / steps)
        qtbot.mouseMove(vp, QPointF(p.x(), p.y()).toPoint())
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=b.toPoint())


def _zoom_around(ws, t, width=0.4):
    ws.waveform.show_span(max(t - width / 2, 0), t + width / 2)


def _inner_boundary(ws, k=3):
    al = ws.alignment
    return ae.boundary_times(al.phones, al.xmin, al.xmax)[k]


def test_drag_boundary_is_one_undo_step_in_view_and_store(aligning, qtbot, align_path):
    w, ws = aligning
    stack = w.ctx.undo_stack
    before = _spans(ws.alignment.phones)
    b = _inner_boundary(ws)
    _zoom_around(ws, b)
    ed = ws.tiers["phones"]
    k = next(i for i, iv in enumerate(ws.alignment.phones) if abs(iv.end - b) < 1e-9)
    hi = ws.alignment.phones[k + 1].end
    target = min(b + 0.02, (b + hi) / 2)
    _drag(qtbot, ed, b, target)
    assert stack.count() == 1, "one drag is one undo step"
    stored = _stored(align_path).phones
    moved = stored[k].end
    assert moved == pytest.approx(target, abs=2 * ed.vb.pixel_width())
    assert stored[k + 1].start == moved and ae.is_contiguous(stored, 0, ws.alignment.xmax)
    assert _spans(ws.alignment.phones) == _spans(stored), "the view shows the store"
    assert [x for i, x in enumerate(_spans(stored)) if i not in (k, k + 1)] == \
        [x for i, x in enumerate(before) if i not in (k, k + 1)]
    w.act_undo.trigger()
    assert _spans(_stored(align_path).phones) == before
    assert _spans(ws.tiers["phones"].intervals) == before
    w.act_redo.trigger()
    assert _stored(align_path).phones[k].end == moved
    assert ws.tiers["phones"].intervals[k].end == moved


def test_drag_snaps_to_video_frames(aligning, qtbot, align_path):
    w, ws = aligning
    ws.set_snap_mode("frames")
    b = _inner_boundary(ws, 2)
    k = next(i for i, iv in enumerate(ws.alignment.phones) if abs(iv.end - b) < 1e-9)
    target = (b + ws.alignment.phones[k + 1].end) / 2
    _zoom_around(ws, b)
    _drag(qtbot, ws.tiers["phones"], b, target)
    moved = _stored(align_path).phones[k].end
    fps = ws.fps
    assert moved * fps == pytest.approx(round(moved * fps), abs=1e-6), "lands on a frame time"
    assert abs(moved - target) <= 0.5 / fps + 1e-6


def test_drag_snaps_to_zero_crossings(aligning, qtbot, align_path):
    w, ws = aligning
    ws.set_snap_mode("zero")
    b = _inner_boundary(ws, 4)
    k = next(i for i, iv in enumerate(ws.alignment.phones) if abs(iv.end - b) < 1e-9)
    target = (b + ws.alignment.phones[k + 1].end) / 2
    _zoom_around(ws, b)
    _drag(qtbot, ws.tiers["phones"], b, target)
    moved = _stored(align_path).phones[k].end
    i = int(moved * ws.sr)
    x = ws.samples
    assert np.signbit(x[i]) != np.signbit(x[i + 1]) or x[i] == 0, "lands on a sign change"


def test_keyboard_nudges_merge_into_one_step(aligning, qtbot, align_path):
    w, ws = aligning
    ph = ws.alignment.phones
    k = next(i for i in range(1, len(ph)) if ph[i].duration > 0.1 and ph[i - 1].duration > 0.1)
    ws.set_cursor(0.0)
    for _ in range(k):
        ws.act_next_b.trigger()
    b = ws.cursor
    assert b == ph[k].start and ws.hot == b
    ws.act_nudge_r.trigger()
    ws.act_nudge_r.trigger()
    assert w.ctx.undo_stack.count() == 1, "repeated nudges are one undo step"
    expect = ae.step_frame(ae.step_frame(b, ws.fps, 1), ws.fps, 1)
    al = _stored(align_path)
    assert expect in ae.boundary_times(al.phones, al.xmin, al.xmax)
    assert b not in ae.boundary_times(al.phones, al.xmin, al.xmax)
    assert ws.cursor == pytest.approx(expect) and ws.hot == pytest.approx(expect)
    w.act_undo.trigger()
    al = _stored(align_path)
    assert b in ae.boundary_times(al.phones, al.xmin, al.xmax)


POPUP_LOGS = ("does not support raise", "does not support grabbing")
"""The offscreen platform cannot raise or grab for the completion popup; harmless there."""


@pytest.mark.qt_log_ignore(*POPUP_LOGS)
def test_split_then_label_then_merge_keep_the_tier_contiguous(aligning, qtbot, align_path):
    w, ws = aligning
    before = _spans(ws.alignment.phones)
    k = max(range(len(ws.alignment.phones)), key=lambda i: ws.alignment.phones[i].duration)
    iv = ws.alignment.phones[k]
    ws.set_cursor(iv.start + iv.duration * 0.4)
    ws.act_split.trigger()
    stored = _stored(align_path)
    assert len(stored.phones) == len(before) + 1
    assert ae.is_contiguous(stored.phones, stored.xmin, stored.xmax)
    ed = ws.tiers["phones"].editor
    assert ed.isVisible() and ed.index == k + 1, "the new interval's label is asked for"
    assert ed.warning == "empty label"
    qtbot.keyClicks(ed, "tS")
    assert ed.warning == ""
    qtbot.keyClick(ed, Qt.Key.Key_Return)
    assert _stored(align_path).phones[k + 1].label == "tS"
    ws.set_cursor(iv.start + 0.001)
    ws.act_merge.trigger()
    stored = _stored(align_path)
    assert ae.is_contiguous(stored.phones, stored.xmin, stored.xmax)
    assert stored.phones[k].label == iv.label + "tS" and len(stored.phones) == len(before)
    assert w.ctx.undo_stack.count() == 3
    for _ in range(3):
        w.act_undo.trigger()
    assert _spans(_stored(align_path).phones) == before


@pytest.mark.qt_log_ignore(*POPUP_LOGS)
def test_unknown_label_is_flagged_and_a_check_jumps_to_it(aligning, qtbot, align_path):
    w, ws = aligning
    assert "unknown_label" not in ws.validation.kinds()
    k = 3
    ws.select_interval("phones", k)
    ws.act_edit.trigger()
    ed = ws.tiers["phones"].editor
    assert ed.isVisible() and "tS" in ed.model.stringList()
    ed.selectAll()
    qtbot.keyClicks(ed, "qq")
    assert "unknown X-SAMPA label 'qq'" in ed.warning
    qtbot.keyClick(ed, Qt.Key.Key_Return)
    assert _stored(align_path).phones[k].label == "qq"
    rows = [i for i, p in enumerate(ws.validation.problems) if p.kind == "unknown_label"]
    assert len(rows) == 1 and "'qq'" in ws.validation.problems[rows[0]].message
    ws.set_cursor(0.0)
    ws.validation.activate(rows[0])
    iv = ws.alignment.phones[k]
    assert iv.start <= ws.cursor <= iv.end and ws.selection == (iv.start, iv.end)
    x0, x1 = ws.waveform.view_span()
    assert x0 <= iv.start and iv.end <= x1
    assert "unknown" in ws.info.text()


def test_textgrid_round_trip_keeps_other_tiers(aligning, qtbot, align_path, tmp_path):
    from core.model import Tier
    w, ws = aligning
    al = ae.copy_alignment(ws.alignment)
    al.other_tiers = [Tier("notes", "interval", [(0.0, 0.3, "a"), (0.3, al.xmax, "b")]),
                      Tier("events", "point", [(0.25, "click")])]
    src = tmp_path / "in.TextGrid"
    write_alignment(al, src)
    assert ws.import_textgrid(src)
    assert [t.name for t in _stored(align_path).other_tiers] == ["notes", "events"]
    b = _inner_boundary(ws, 2)
    ws.move_boundary("phones", b, b + 0.01)
    out = tmp_path / "out.TextGrid"
    assert ws.export_textgrid(out)
    a, c = read_textgrid(src), read_textgrid(out)
    for name in ("notes", "events"):
        ta = next(t for t in a.tiers if t.name == name)
        tc = next(t for t in c.tiers if t.name == name)
        assert (tc.kind, tc.entries) == (ta.kind, ta.entries)
    phones = next(t for t in c.tiers if t.name == "phones").entries
    assert any(abs(e[1] - (b + 0.01)) < 1e-9 for e in phones)
    w.act_undo.trigger()
    w.act_undo.trigger()                                   # the import is one step too
    assert _stored(align_path).other_tiers == []


def test_textgrid_with_overlaps_is_refused(aligning, qtbot, align_path, tmp_path, prompts):
    w, ws = aligning
    before = _spans(_stored(align_path).phones)
    bad = tmp_path / "bad.TextGrid"
    bad.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\n'
                   'tiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n'
                   '        class = "IntervalTier"\n        name = "phones"\n        xmin = 0\n'
                   '        xmax = 1\n        intervals: size = 2\n        intervals [1]:\n'
                   '            xmin = 0\n            xmax = 0.6\n            text = "a"\n'
                   '        intervals [2]:\n            xmin = 0.55\n            xmax = 1\n'
                   '            text = "b"\n')
    assert not ws.import_textgrid(bad)
    assert prompts.errors and "0.550 s" in prompts.errors[-1][1]
    assert "overlap" in prompts.errors[-1][1]
    assert w.ctx.undo_stack.count() == 0
    assert _spans(_stored(align_path).phones) == before


def _auto_align_error(w, ws, qtbot, prompts):
    n = len(prompts.errors)
    ws.auto_align()
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=20000)
    assert len(prompts.errors) == n + 1, "a clear message"
    return prompts.errors[-1][1]


@pytest.mark.parametrize("case", ["unreadable", "empty", "oov", "short"])
def test_auto_align_bad_input_leaves_the_project_unchanged(make_window, align_path, qtbot,
                                                           prompts, case):
    if case == "unreadable":
        _add_audio(align_path, REC, raw=b"RIFF\x24\x00\x00\x00WAVEjunkjunkjunk", name="bad.wav")
    elif case == "empty":
        _add_audio(align_path, REC, x=np.zeros(0, np.float32), name="empty.wav")
    elif case == "short":
        _add_audio(align_path, REC, x=_speechy(0.3), name="short.wav")
    with Project.open(align_path) as p:
        rec = p.recording(REC)
        rec.transcript = "the zorblaxian spoke" if case == "oov" else "hello world"
        p.update_recording(rec)
        before = p.load_alignment(REC)
    w = make_window(align_path)
    ws = w.set_workspace("alignment")
    w.open_recording(REC)
    msg = _auto_align_error(w, ws, qtbot, prompts)
    expect = {"unreadable": "cannot read audio", "empty": "audio is empty",
              "oov": "zorblaxian", "short": "audio is 0.30 s but the video is"}[case]
    assert expect in msg
    if case == "oov":
        assert "spoke" not in msg.split("dictionary:")[1].split("(")[0]
    assert w.ctx.undo_stack.count() == 0
    assert _spans(_stored(align_path).phones) == _spans(before.phones)


def test_auto_align_real_speech_is_one_undo_step(make_window, qtbot, tmp_path, prompts):
    folder = shared_path("corpus", "vtl-speaker-a")
    uid = "A_s1_0000"
    text = next(u["text"] for u in json.loads((folder / "corpus.json").read_text())["utterances"]
                if u["id"] == uid)
    path = tmp_path / "vtl.vlab"
    with Project.create(path) as p:
        p.add_recording(Recording(uid, audio=str(folder / f"{uid}.wav"), fps=25.0, n_frames=49,
                                  duration=1.96, transcript=text))
    w = make_window(path)
    ws = w.set_workspace("alignment")
    w.open_recording(uid)
    assert ws.alignment is None
    ws.auto_align()
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=30000)
    assert prompts.errors == []
    al = _stored(path, uid)
    assert al is not None and [x.label for x in al.words if x.label != "sil"][:2] == ["The", "blue"]
    assert ws.alignment is not None and len(ws.tiers["phones"].intervals) == len(al.phones)
    w.act_undo.trigger()
    assert _stored(path, uid) is None and ws.alignment is None


@pytest.mark.qt_log_ignore("pipewire", "PulseAudio", "pa_context", "qt.multimedia", "ALSA")
def test_playback_without_a_device_says_so(aligning, qtbot, monkeypatch):
    w, ws = aligning
    monkeypatch.setenv("VISEMELAB_NO_AUDIO", "1")
    ws.act_play_interval.trigger()
    assert not ws.player.playing and "turned off" in ws.player.last_message
    monkeypatch.delenv("VISEMELAB_NO_AUDIO")
    from PySide6.QtMultimedia import QMediaDevices
    if not QMediaDevices.defaultAudioOutput().isNull():
        ws.player.stop()
        pytest.skip("this machine has an audio device")
    messages = []
    w.ctx.sigStatusMessage.connect(lambda text, _t: messages.append(text))
    ws.act_play.trigger()
    assert not ws.player.playing
    assert any("No audio output device" in m for m in messages)


def test_screenshot_of_the_alignment_workspace(align_path, tmp_path):
    out = tmp_path / "shot.png"
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen",
               VISEMELAB_SETTINGS=str(tmp_path / "s.ini"))
    r = subprocess.run([sys.executable, "-m", "app", "gui", str(align_path), "--workspace",
                        "alignment", "--recording", REC, "--frame", "10", "--screenshot",
                        str(out), "--size", "1280x800"], cwd=REPO, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from PySide6.QtGui import QImage
    img = QImage(str(out))
    assert (img.width(), img.height()) == (1280, 800)


def test_keys_navigate_nudge_zoom_and_play(aligning, qtbot, align_path, monkeypatch):
    w, ws = aligning
    monkeypatch.setenv("VISEMELAB_NO_AUDIO", "1")
    v = ws.view
    al = ws.alignment
    bounds = ae.boundary_times(al.phones, al.xmin, al.xmax)
    ws.set_cursor(0.0)
    qtbot.keyClick(v, Qt.Key.Key_Right)
    qtbot.keyClick(v, Qt.Key.Key_Right)
    assert ws.cursor == bounds[1]
    qtbot.keyClick(v, Qt.Key.Key_Left)
    assert ws.cursor == bounds[0] and ws.hot == bounds[0]
    room = al.phones[1].duration
    qtbot.keyClick(v, Qt.Key.Key_Right, Qt.KeyboardModifier.AltModifier)
    moved = _stored(align_path).phones[0].end
    assert moved == pytest.approx(min(ae.step_frame(bounds[0], ws.fps, 1),
                                      bounds[0] + room - ae.MIN_DURATION))
    ws.select_interval("phones", 4)
    qtbot.keyClick(v, Qt.Key.Key_Z)
    iv = ws.alignment.phones[4]
    x0, x1 = ws.waveform.view_span()
    assert x0 <= iv.start and iv.end <= x1 and (x1 - x0) < 1.5 * iv.duration
    qtbot.keyClick(v, Qt.Key.Key_F)
    assert ws.waveform.view_span()[1] - ws.waveform.view_span()[0] == pytest.approx(ws.duration)
    qtbot.keyClick(v, Qt.Key.Key_Space)          # playback is off: a message, no crash
    assert "turned off" in ws.player.last_message and not ws.player.playing
    qtbot.keyClick(v, Qt.Key.Key_Down)
    assert ws.active_tier == "words"
    qtbot.keyClick(v, Qt.Key.Key_G)
    assert ws.snap_mode == "frames"


def test_transcript_edit_is_stored_and_undoable(aligning, qtbot, align_path):
    w, ws = aligning
    old = ws.transcript.text()
    ws.transcript.setText("  a   new transcript ")
    ws.transcript.editingFinished.emit()
    with Project.open(align_path) as p:
        assert p.recording(REC).transcript == "a new transcript"
    w.act_undo.trigger()
    with Project.open(align_path) as p:
        assert p.recording(REC).transcript == old
    qtbot.waitUntil(lambda: ws.transcript.text() == old)
