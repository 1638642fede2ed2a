"""The tracking workspace's review queue: interpolated and frame-flagged frames are in it."""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt

from core.model import PointStatus


def test_queue_includes_interpolated_points_until_accepted(tracking, qtbot):
    w, ws = tracking
    s, p, v = w.ctx.session, w.ctx.project, ws.view
    frames = np.arange(20, 23)
    t = s.track
    p.update_points("demo_0000", frames, np.full(3, 4), t.xy[frames, 4],
                    np.full(3, PointStatus.INTERPOLATED, dtype=np.int8),
                    np.full(3, 0.3, np.float32), flags=[["occlusion"]] * 3)
    p.update_points("demo_0000", [30], [0], t.xy[[30], 0], [int(t.status[30, 0])],
                    t.conf[[30], 0], flags={(30, -1): ["bilabial_open"]})
    queue = [4, 11, 17, 20, 21, 22, 30]
    assert ws.flags.frames == queue                       # the list
    assert "(7 frames)" in ws.flag_title.text()
    seen = []
    for _ in range(len(queue)):                           # N / P
        qtbot.keyClick(v, Qt.Key.Key_N)
        seen.append(s.frame)
    assert seen == queue
    qtbot.keyClick(v, Qt.Key.Key_P)
    assert s.frame == 22
    top = ws.timeline._image.pixelColor(30, 0)            # the timeline's top band
    assert top == ws.timeline._image.pixelColor(4, 0)     # frame flag drawn as flagged
    assert ws.timeline._image.pixelColor(5, 0) != top
    # every reason is shown on the frame
    assert any("left: occlusion, interpolated" in line for line in v._hud)
    s.set_frame(30)
    assert any("frame: bilabial_open" in line for line in v._hud)
    # A accepts: the interpolated point becomes corrected and leaves the queue; undo puts it back
    s.set_frame(21)
    qtbot.keyClick(v, Qt.Key.Key_A)
    assert s.track.status[21, 4] == PointStatus.CORRECTED
    assert 21 not in ws.flags.frames and 20 in ws.flags.frames
    w.ctx.undo_stack.undo()
    assert s.track.status[21, 4] == PointStatus.INTERPOLATED and 21 in ws.flags.frames
    s.set_frame(30)
    qtbot.keyClick(v, Qt.Key.Key_A)                       # accepting a frame-flagged frame
    assert (s.track.status[30] == PointStatus.CORRECTED).all()
    assert 30 not in ws.flags.frames
