"""What the tracking workspace shows: one time axis for the timeline and the plot, named lanes,
1-based frame numbers, imported points called imported, a recording panel that keeps up."""
from __future__ import annotations

import numpy as np
from PySide6.QtGui import QColor, QImage

from app.commands.tracking import MoveMarker
from app.workspaces.tracking import frame_text, is_imported
from core.model import PointStatus


def _settle(qtbot, w):
    for _ in range(5):
        qtbot.wait(10)


def test_timeline_and_trajectory_share_one_time_axis(tracking, qtbot):
    w, ws = tracking
    _settle(qtbot, w)
    for size in ((1280, 800), (1024, 640), (1600, 1000)):
        w.resize(*size)
        _settle(qtbot, w)
        for t in (0.0, 0.5, 1.20, float(ws.session.track.times[-1])):
            a = ws.timeline.x_of_time(t)
            b = ws.plot.x_of_time(t, ws.timeline)
            assert abs(a - b) <= 1.0, (size, t, a, b)
    ws.set_frame(30)
    _settle(qtbot, w)
    cursor = ws.plot.cursors[1].value()
    assert abs(ws.timeline._x_of(30) - ws.plot.x_of_time(cursor, ws.timeline)) <= 1.0


def test_timeline_rows_are_named_in_the_markers_colours(tracking, qtbot):
    w, ws = tracking
    _settle(qtbot, w)
    t = ws.session.track
    labels = ws.timeline.lane_labels()
    assert [n for n, _ in labels] == ["all", *t.markers]
    img: QImage = ws.timeline.grab().toImage()
    bg = QColor("#16181d").rgb()
    left = int(ws.timeline._left)
    for name, y in labels:                       # text pixels in the margin beside each row
        row = [img.pixel(x, int(round(y))) for x in range(max(left - 40, 0), left - 2)]
        assert any(px != bg for px in row), name
    ys = [y for _, y in labels]
    assert min(np.diff(ys)) >= ws.timeline.LANE      # rows far enough apart for their labels


def test_trajectory_axes_are_short_and_the_marker_is_named_once(tracking, qtbot):
    w, ws = tracking
    ws.session.select_marker(3)
    top, bottom = ws.plot.plots
    assert top.getAxis("left").labelText == "x" and bottom.getAxis("left").labelText == "y"
    assert top.getAxis("left").labelUnits == "px"
    assert ws.plot.title.toPlainText() == f"4 {ws.session.track.markers[3]}"


def test_frames_are_counted_from_one(tracking, qtbot):
    w, ws = tracking
    n = ws.session.n_frames
    ws.set_frame(14)
    assert f"frame 15 / {n}" in ws.frame_label.text()
    assert ws.view._hud[0].split("   ")[1] == f"frame 15 / {n}"
    ws.set_frame(n - 1)
    assert f"frame {n} / {n}" in ws.frame_label.text()
    assert frame_text(0, 59) == "frame 1 / 59"
    f = ws.flags.topLevelItem(0)
    assert int(f.text(0)) == ws.flags.frames[0] + 1


def test_imported_points_say_imported_and_tracked_ones_their_confidence(tracking, qtbot):
    w, ws = tracking
    t = ws.session.track
    assert is_imported(t)                          # the corpus CSV has no confidences
    ws.session.select_marker(0)
    ws.set_frame(1)
    assert "imported" in ws.view._hud[1] and "conf 1.00" not in ws.view._hud[1]
    ws.session.select_marker(2)
    ws.set_frame(4)                                # a flagged point of the fixture: its own status
    assert "flagged  conf 0.20" in ws.view._hud[1]
    tracked = t.copy()
    tracked.conf[tracked.status == PointStatus.AUTO] = 0.87
    tracked.conf[0, 0] = 1.0
    assert not is_imported(tracked)


def test_the_recording_panel_counts_corrections_as_they_are_made(tracking, qtbot):
    w, ws = tracking
    assert "0 logged" in w.rec_info.text()
    s = ws.session
    w.ctx.undo_stack.push(MoveMarker(w.ctx.project, s.rec_id, s.track, 3, 0, (50.0, 60.0)))
    qtbot.waitUntil(lambda: "1 logged" in w.rec_info.text(), timeout=2000)
    w.ctx.undo_stack.undo()                         # the undo is logged too: a history
    qtbot.waitUntil(lambda: "2 logged" in w.rec_info.text(), timeout=2000)
