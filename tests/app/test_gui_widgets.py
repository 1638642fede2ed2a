"""Widgets and helpers on their own: timeline colours, frame cache, worker runner, video view."""
from __future__ import annotations

import threading

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt

from core.errors import Cancelled
from core.model import PointStatus
from core.frame_cache import FrameCache
from widgets.timeline import Timeline, frame_status
from widgets.video_view import STATUS_COLOURS, VideoView


def test_frame_status_takes_the_most_urgent():
    st = np.array([[0, 0], [0, 2], [3, 2], [1, 2], [4, 1], [3, 3]])
    assert frame_status(st).tolist() == [0, 2, 2, 1, 4, 3]


def test_timeline_colours_and_seeks(qtbot):
    tl = Timeline()
    qtbot.addWidget(tl)
    tl.resize(404, 60)
    st = np.zeros((100, 6), np.int8)
    st[10, 2] = PointStatus.FLAGGED
    st[50:60, 0] = PointStatus.MISSING
    tl.set_status(st, 25.0)
    img = tl._image
    assert img.width() == 100 and img.height() == 7
    assert img.pixelColor(10, 0).name() == STATUS_COLOURS[1]
    assert img.pixelColor(55, 0).name() == STATUS_COLOURS[4]
    assert img.pixelColor(0, 0).name() == STATUS_COLOURS[0]
    tl.show()
    with qtbot.waitSignal(tl.sigFrameRequested) as b:
        qtbot.mouseClick(tl, Qt.MouseButton.LeftButton, pos=QPoint(int(tl._x_of(42)), 4))
    assert b.args == [42]


class _Reader:
    def __init__(self, n=50):
        self.n_frames = n
        self.reads: list[int] = []

    def frame(self, i):
        self.reads.append(i)
        return np.full((8, 8, 3), i % 256, np.uint8)


def test_frame_cache_lru_and_read_ahead():
    r = _Reader()
    cache = FrameCache(r, max_bytes=8 * 8 * 3 * 10, read_ahead=4)
    try:
        assert cache.get(3)[0, 0, 0] == 3 and cache.get(3)[0, 0, 0] == 3
        assert r.reads == [3] and cache.hits == 1
        cache.get(4)                      # sequential: frames 5..8 are read ahead
        deadline = threading.Event()
        for _ in range(200):
            if all(cache.contains(f) for f in range(5, 9)):
                break
            deadline.wait(0.01)
        assert all(cache.contains(f) for f in range(5, 9))
        for f in range(20, 35):           # the LRU keeps at most 10 frames
            cache.get(f * 1 if f % 2 else f)
        assert len(cache._frames) <= 10 and not cache.contains(3)
    finally:
        cache.close()


def test_worker_runs_reports_and_cancels(qtbot):
    from app.workers import WorkerRunner
    runner = WorkerRunner()
    progress = []
    runner.sigProgress.connect(lambda d, t, m: progress.append(d))
    done = []
    with qtbot.waitSignal(runner.sigFinished, timeout=5000) as b:
        runner.run("sum", lambda job: [job.step(k, 3) for k in range(4)] and 42,
                   on_done=done.append)
    assert b.args[0].kind == "done" and done == [42] and progress[-1] == 3
    gate = threading.Event()

    def forever(job):
        while True:
            gate.set()
            job.step(0, 1)
            job.cancel_event.wait(0.005)
    runner.run("forever", forever)
    qtbot.waitUntil(gate.is_set)
    with qtbot.waitSignal(runner.sigFinished, timeout=5000) as b:
        runner.cancel()
    assert b.args[0].kind == "cancelled" and isinstance(b.args[0].error, Cancelled)
    with qtbot.waitSignal(runner.sigFinished, timeout=5000) as b:
        runner.run("boom", lambda job: 1 / 0)
    assert b.args[0].kind == "failed" and "ZeroDivisionError" in b.args[0].trace
    assert not runner.busy
    runner.shutdown()


def test_video_view_draws_markers_and_emits_drag(qtbot):
    v = VideoView()
    qtbot.addWidget(v)
    v.resize(640, 480)
    v.show()
    qtbot.waitExposed(v)
    v.set_image(np.zeros((240, 320, 3), np.uint8))
    xy = np.array([[100.0, 100.0], [200.0, 120.0], [np.nan, np.nan]])
    v.set_markers(("a", "b", "c"), xy, np.array([0, 1, 4]))
    assert [m.isVisible() for m in v._markers] == [True, True, False]
    assert v.zoom == pytest.approx(2.0, rel=0.01)          # fitted 320 px into 640
    v.zoom_by(2.0)
    assert v.zoom == pytest.approx(4.0, rel=0.01)
    v.centre_on(200, 120)
    moved, finished = [], []
    v.sigMarkerDragged.connect(lambda i, x, y: moved.append((i, x, y)))
    v.sigMarkerDragFinished.connect(lambda i, x, y: finished.append((i, x, y)))
    p = v.marker_view_pos(1)
    qtbot.mousePress(v.viewport(), Qt.MouseButton.LeftButton, pos=p)
    qtbot.mouseMove(v.viewport(), p + QPoint(8, 4))
    qtbot.mouseMove(v.viewport(), p + QPoint(16, 8))
    qtbot.mouseRelease(v.viewport(), Qt.MouseButton.LeftButton, pos=p + QPoint(16, 8))
    assert len(moved) == 2 and len(finished) == 1
    i, x, y = finished[0]
    assert i == 1 and x == pytest.approx(204.0, abs=0.3) and y == pytest.approx(122.0, abs=0.3)
