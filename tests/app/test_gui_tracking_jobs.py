"""Long tracking jobs from the workspace: re-track keeps corrections, track untracked, cancel."""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt

from core.model import PointStatus
from core.store import Project


def test_retrack_forward_keeps_the_correction(tracking, qtbot, project_path):
    w, ws = tracking
    ctx, s = w.ctx, w.ctx.session
    p = ctx.project
    truth = p.load_markers("demo_0000").copy()
    n = truth.n_frames
    m, f0 = 3, 10
    # later frames of "bottom" went wrong (as a tracker drifting off would leave them)
    later = np.arange(f0 + 3, n)
    p.update_points("demo_0000", later, np.full(len(later), m), truth.xy[later, m] + [12.0, 9.0],
                    np.zeros(len(later), np.int8), np.full(len(later), 0.9, np.float32))
    s.set_frame(f0)
    fix = tuple(truth.xy[f0, m] + [1.0, -1.0])
    ws._drag_finished(m, *fix)                     # the user's correction at frame 10
    assert s.track.status[f0, m] == PointStatus.CORRECTED
    assert ws.act_retrack.isEnabled(), s.media_error
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000) as b:
        qtbot.keyClick(ws.view, Qt.Key.Key_R)
    assert b.args[0].kind == "done", b.args[0].trace
    with Project.open(project_path) as q:
        t = q.load_markers("demo_0000")
    np.testing.assert_allclose(t.xy[f0, m], fix)   # the correction is kept...
    assert t.status[f0, m] == PointStatus.CORRECTED
    err_before = np.nanmedian(np.abs(truth.xy[later, m] + [12.0, 9.0] - truth.xy[later, m]))
    err_after = np.nanmedian(np.abs(t.xy[later, m] - truth.xy[later, m]))
    assert err_after < 3.0 < err_before            # ...and the later frames were re-tracked
    np.testing.assert_array_equal(t.xy[:f0, m], truth.xy[:f0, m])   # earlier frames untouched
    assert ctx.undo_stack.count() == 2 and "Re-track" in ctx.undo_stack.text(1)
    ctx.undo_stack.undo()                          # the re-track is one undo step
    np.testing.assert_allclose(s.track.xy[later, m], truth.xy[later, m] + [12.0, 9.0])
    np.testing.assert_allclose(s.track.xy[f0, m], fix)


def test_track_untracked_then_cancel(tracking, qtbot):
    w, ws = tracking
    ctx = w.ctx
    ctx.project.save_markers("demo_0001", None)
    qtbot.waitUntil(lambda: w.recordings.row_text("demo_0001")[2] == "–")
    # a cancelled run changes nothing
    def cancel_now(*_a):
        ctx.runner.cancel()
    ctx.runner.sigProgress.connect(cancel_now)
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000) as b:
        ws.act_track_untracked.trigger()
    assert b.args[0].kind == "cancelled"
    assert ctx.project.load_markers("demo_0001") is None and ctx.undo_stack.count() == 0
    ctx.runner.sigProgress.disconnect(cancel_now)
    # a full run tracks it, as one undoable step
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000) as b:
        ws.act_track_untracked.trigger()
    assert b.args[0].kind == "done", b.args[0].trace
    t = ctx.project.load_markers("demo_0001")
    assert t is not None and np.isfinite(t.xy).mean() > 0.9
    qtbot.waitUntil(lambda: w.recordings.row_text("demo_0001")[2] == "✓")
    ctx.undo_stack.undo()
    assert ctx.project.load_markers("demo_0001") is None
