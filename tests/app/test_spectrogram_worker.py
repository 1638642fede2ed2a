"""Opening a recording computes its spectrogram off the GUI thread, then shows it."""
from __future__ import annotations

import threading

import numpy as np

import app.workspaces.alignment as alignment_ws
from core.spectrogram import compute_spectrogram
from tests.app.conftest import make_project
from tests.app.test_alignment_workspace import REC, _add_audio


def test_the_spectrogram_is_computed_in_the_background_and_shown(
        make_window, gui_corpus, tmp_path, qtbot, monkeypatch):
    path = make_project(tmp_path / "proj" / "a.vlab", gui_corpus, flagged={})
    _add_audio(path, REC)
    threads = []

    def spy(samples, sr):
        threads.append(threading.current_thread())
        return compute_spectrogram(samples, sr)
    monkeypatch.setattr(alignment_ws, "compute_spectrogram", spy)
    w = make_window(path)
    ws = w.set_workspace("alignment")
    w.open_recording(REC)
    qtbot.waitUntil(lambda: ws.spectrogram.spec is not None, timeout=10000)
    assert threads and all(t is not threading.main_thread() for t in threads)
    spec = ws.spectrogram.spec
    assert spec.db.shape == (len(spec.times), len(spec.freqs)) and spec.freqs[-1] <= 8000
    assert abs(spec.duration - len(ws.samples) / ws.sr) < 1e-9
    assert np.isfinite(spec.db).all()
    ws.ctx.background.submit("x", lambda: 1 / 0)           # a failure is delivered, not raised
    got = []
    ws.ctx.background.sigDone.connect(lambda k, r: got.append((k, r)))
    ws.ctx.background.settle()
    assert got and got[-1][0] == "x" and isinstance(got[-1][1], ZeroDivisionError)
