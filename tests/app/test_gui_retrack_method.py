"""Re-tracking with a method that does not fit the video is refused; the method is undoable."""
from __future__ import annotations

import cv2
import numpy as np

from core.model import PointStatus


def _markerless_video(path, n, size=(320, 240)):
    """A video of a smooth face-coloured blob with no white markers."""
    w, h = size
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    yy, xx = np.mgrid[0:h, 0:w]
    for f in range(n):
        g = np.exp(-(((xx - w / 2 - f % 5) / 70.0) ** 2 + ((yy - h / 2) / 90.0) ** 2))
        img = np.stack([60 + 80 * g, 80 + 100 * g, 110 + 120 * g], axis=2).astype(np.uint8)
        out.write(img)
    out.release()


def test_marker_retrack_of_a_markerless_video_is_refused(tracking, qtbot, prompts, tmp_path):
    w, ws = tracking
    s, p = w.ctx.session, w.ctx.project
    before = s.track.copy()
    video = tmp_path / "plain.avi"
    _markerless_video(video, s.track.n_frames)
    p.relink_media("demo_0000", "video", video)
    ws._guesses.clear()
    ws.set_recording("demo_0000")
    assert ws.method() == ("markerless", False)           # guessed from the video
    assert "guess" in ws.method_note.text() and "guessed" in ws.method_choice.toolTip()
    # the user insists on markers: the re-track is refused, nothing runs, nothing changes
    ws.method_choice.setCurrentText("markers")
    ws._method_chosen(ws.method_choice.currentIndex())
    assert p.tracking_method("demo_0000") == "markers" and ws.method() == ("markers", True)
    depth = w.ctx.undo_stack.count()
    ws.act_retrack_all.trigger()
    assert not w.ctx.runner.busy
    assert prompts.errors and "no face markers found" in prompts.errors[-1][1]
    assert w.ctx.undo_stack.count() == depth
    t = p.load_markers("demo_0000")
    np.testing.assert_array_equal(t.xy, before.xy)
    np.testing.assert_array_equal(t.status, before.status)
    # choosing the method is one undo step, stored in the project
    w.ctx.undo_stack.undo()
    assert p.tracking_method("demo_0000") is None
    assert ws.method_choice.currentText() == "markerless"


def test_marker_video_keeps_marker_retrack(tracking, qtbot):
    w, ws = tracking
    assert ws.method() == ("markers", False)
    assert ws.method_choice.currentText() == "markers"
    w.ctx.session.set_frame(5)
    ws.act_retrack.trigger()
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=20000)
    assert w.ctx.undo_stack.count() == 1
    assert w.ctx.undo_stack.text(0).endswith("(markers)")
    assert (w.ctx.session.track.status[6:] != PointStatus.MISSING).any()


def test_track_untracked_in_parallel_reports_failures(tracking, qtbot, prompts, tmp_path,
                                                      monkeypatch):
    from app.workspaces import tracking_jobs as tj
    from core.model import Recording
    w, ws = tracking
    ctx = w.ctx
    monkeypatch.setattr(tj, "default_jobs", lambda n: 2)
    ctx.project.save_markers("demo_0001", None)
    video = tmp_path / "wall.avi"
    _markerless_video(video, 12)
    ctx.project.add_recording(Recording("wall", video=str(video), n_frames=12, duration=0.48))
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=90000) as b:
        ws.act_track_untracked.trigger()
    assert b.args[0].kind == "done", b.args[0].trace
    t = ctx.project.load_markers("demo_0001")
    assert t is not None and np.isfinite(t.xy).mean() > 0.9
    assert ctx.project.tracking_method("demo_0001") == "markers"
    assert ctx.project.load_markers("wall") is None          # nothing invented for it
    assert prompts.errors and "wall" in prompts.errors[-1][1]
    ctx.undo_stack.undo()                                     # one step: track and method
    assert ctx.project.load_markers("demo_0001") is None
    assert ctx.project.tracking_method("demo_0001") is None
