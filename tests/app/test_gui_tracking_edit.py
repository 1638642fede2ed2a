"""Tracking workspace edits: drag = one undo step, undo/redo in view and SQLite, keyboard."""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPoint, Qt

from core.model import PointStatus
from core.store import Project


def _stored(path, rec_id="demo_0000"):
    with Project.open(path) as p:
        return p.load_markers(rec_id), p.corrections(rec_id)


def _drag(qtbot, view, marker, delta):
    vp = view.viewport()
    start = view.marker_view_pos(marker)
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=start)
    for k in range(1, 5):   # several moves, still one drag
        qtbot.mouseMove(vp, start + QPoint(delta.x() * k // 4, delta.y() * k // 4))
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=start + delta)


def test_drag_marker_then_undo_redo(tracking, qtbot, project_path):
    w, ws = tracking
    s, stack = w.ctx.session, w.ctx.undo_stack
    s.set_frame(6)
    m = 3
    before = s.track.xy[6, m].copy()
    old_status = int(s.track.status[6, m])
    _drag(qtbot, ws.view, m, QPoint(24, -16))
    assert stack.count() == 1, "one drag is one undo step"
    after = s.track.xy[6, m].copy()
    scale = ws.view.zoom
    np.testing.assert_allclose(after - before, [24 / scale, -16 / scale], atol=1.0 / scale + 1e-6)
    assert s.track.status[6, m] == PointStatus.CORRECTED
    track, log = _stored(project_path)
    np.testing.assert_allclose(track.xy[6, m], after)
    assert track.status[6, m] == PointStatus.CORRECTED
    assert log[-1].frame == 6 and log[-1].marker == m
    np.testing.assert_allclose(log[-1].old_xy, before)
    np.testing.assert_allclose(log[-1].new_xy, after)
    np.testing.assert_allclose(ws.view.marker_pos(m), after)
    # other points untouched
    np.testing.assert_array_equal(np.delete(track.xy[6], m, axis=0),
                                  np.delete(s.track.xy[6], m, axis=0))

    w.act_undo.trigger()
    track, log = _stored(project_path)
    np.testing.assert_allclose(track.xy[6, m], before)
    assert track.status[6, m] == old_status
    np.testing.assert_allclose(s.track.xy[6, m], before)
    np.testing.assert_allclose(ws.view.marker_pos(m), before)
    assert log[-1].note == "undo"

    w.act_redo.trigger()
    track, _ = _stored(project_path)
    np.testing.assert_allclose(track.xy[6, m], after)
    assert track.status[6, m] == PointStatus.CORRECTED
    np.testing.assert_allclose(ws.view.marker_pos(m), after)


def test_keyboard_navigation_and_flagged_frames(tracking, qtbot):
    w, ws = tracking
    s, v = w.ctx.session, ws.view
    assert s.frame == 0
    seen = []
    for _ in range(4):
        qtbot.keyClick(v, Qt.Key.Key_N)
        seen.append(s.frame)
    assert seen == [4, 11, 17, 17]          # N lands on each flagged frame, in order
    back = []
    for _ in range(3):
        qtbot.keyClick(v, Qt.Key.Key_P)
        back.append(s.frame)
    assert back == [11, 4, 4]
    qtbot.keyClick(v, Qt.Key.Key_Right)
    assert s.frame == 5
    qtbot.keyClick(v, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    assert s.frame == 15
    qtbot.keyClick(v, Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier)
    qtbot.keyClick(v, Qt.Key.Key_Left)
    assert s.frame == 4
    qtbot.keyClick(v, Qt.Key.Key_5)
    assert s.selected == 4 and ws.marker_list.currentRow() == 4
    # the flag list shows the three frames with their reasons; clicking jumps
    assert ws.flags.frames == [4, 11, 17]
    assert "low confidence at 11" in ws.flags.topLevelItem(1).text(3)
    ws.flags.sigFrameRequested.emit(17)
    assert s.frame == 17
    # the timeline colours flagged frames and seeks on click
    x = ws.timeline._x_of(9)
    qtbot.mouseClick(ws.timeline, Qt.MouseButton.LeftButton, pos=QPoint(int(x), 5))
    assert s.frame == 9
    # the plot follows the selected marker, or shows the feature channels
    assert ws.plot.title.toPlainText().endswith("left")      # the marker, named once above x and y
    ws.plot_choice.setCurrentIndex(1)
    assert sum(len(c) for c in ws.plot.curves) == 7
    ws.plot_choice.setCurrentIndex(0)
    assert ws.plot.cursors[0].value() == s.time_of(9)
    # Space plays (the frame advances on the timer) and pauses
    qtbot.keyClick(v, Qt.Key.Key_Space)
    assert ws.playing
    qtbot.waitUntil(lambda: s.frame >= 11, timeout=3000)
    qtbot.keyClick(v, Qt.Key.Key_Space)
    assert not ws.playing and not ws.play_timer.isActive()


def test_nudges_merge_and_accept(tracking, qtbot, project_path):
    w, ws = tracking
    s, v, stack = w.ctx.session, ws.view, w.ctx.undo_stack
    s.set_frame(11)
    qtbot.keyClick(v, Qt.Key.Key_3)
    x0 = s.track.xy[11, 2].copy()
    for _ in range(3):
        qtbot.keyClick(v, Qt.Key.Key_Right, Qt.KeyboardModifier.AltModifier)
    qtbot.keyClick(v, Qt.Key.Key_Up, Qt.KeyboardModifier.AltModifier)
    np.testing.assert_allclose(s.track.xy[11, 2], x0 + [1.5, -0.5])
    assert stack.count() == 1               # consecutive nudges are one step
    stack.undo()
    np.testing.assert_allclose(s.track.xy[11, 2], x0)
    assert s.track.status[11, 2] == PointStatus.FLAGGED
    # A accepts the flagged point: it becomes corrected and leaves the flag list
    qtbot.keyClick(v, Qt.Key.Key_A)
    assert s.track.status[11, 2] == PointStatus.CORRECTED
    assert ws.flags.frames == [4, 17]
    track, log = _stored(project_path)
    assert track.status[11, 2] == PointStatus.CORRECTED and log[-1].note == "accepted"
    qtbot.keyClick(v, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert s.track.status[11, 2] == PointStatus.FLAGGED
    qtbot.keyClick(v, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier
                   | Qt.KeyboardModifier.ShiftModifier)
    assert s.track.status[11, 2] == PointStatus.CORRECTED


def test_interpolate_gap(tracking, qtbot, project_path):
    w, ws = tracking
    s = w.ctx.session
    p = w.ctx.project
    frames = np.arange(20, 24)
    nan = np.full((4, 2), np.nan)
    p.update_points("demo_0000", frames, np.full(4, 4), nan,
                    np.full(4, PointStatus.MISSING, dtype=np.int8), np.zeros(4, np.float32))
    s.set_frame(21)
    qtbot.keyClick(ws.view, Qt.Key.Key_I)
    xy = s.track.xy[19:25, 4]
    assert np.isfinite(xy).all()
    assert (s.track.status[20:24, 4] == PointStatus.INTERPOLATED).all()
    track, _ = _stored(project_path)
    assert (track.status[20:24, 4] == PointStatus.INTERPOLATED).all()
    w.ctx.undo_stack.undo()
    assert np.isnan(s.track.xy[20:24, 4]).all()
    # a missing point gets a position by Ctrl+click with its marker selected
    qtbot.keyClick(ws.view, Qt.Key.Key_5)
    target = ws.view.mapFromScene(150.0, 130.0)
    qtbot.mouseClick(ws.view.viewport(), Qt.MouseButton.LeftButton,
                     Qt.KeyboardModifier.ControlModifier, target)
    assert s.track.status[21, 4] == PointStatus.CORRECTED
    np.testing.assert_allclose(s.track.xy[21, 4], [150.0, 130.0], atol=1.0 / ws.view.zoom)
