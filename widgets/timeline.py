"""A strip under the video colouring every frame by status; click or drag on it to seek.

The top band shows each frame's most urgent status over all markers (missing > flagged >
corrected > interpolated > auto); one lane per marker sits below it, named in the left margin.
Frame k is drawn centred on its time; the strip spans half a frame before the first and after
the last (`frame_span`), like the trajectory plot, and `set_margins` lines its time axis up
with the plot's pixel for pixel.
"""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, QSize, Qt, Signal
from PySide6.QtGui import QColor, QFont, QImage, QPainter, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

from .video_view import STATUS_COLOURS, marker_colour

URGENCY = np.array([0, 3, 2, 1, 4])
"""Rank of each PointStatus (auto, flagged, corrected, interpolated, missing): higher wins."""
STATUS_NAMES = ("auto", "flagged", "corrected", "interpolated", "missing")


def frame_span(times: np.ndarray, fps: float) -> tuple[float, float]:
    """The time span a strip of frames covers: half a frame before the first and after the last."""
    half = 0.5 / (float(fps) or 25.0)
    if len(times) == 0:
        return (-half, half)
    return (float(times[0]) - half, float(times[-1]) + half)


def frame_status(status: np.ndarray) -> np.ndarray:
    """Per frame, the most urgent PointStatus over the markers of an (F, M) status array."""
    status = np.asarray(status, dtype=np.int64)
    if status.size == 0:
        return np.zeros(status.shape[0], dtype=np.int64)
    ranks = URGENCY[np.clip(status, 0, 4)]
    order = np.argsort(URGENCY)          # rank → status
    return order[ranks.max(axis=1)]


class Timeline(QWidget):
    """Frame-status strip with a cursor; owns no data (set_status / set_frame)."""

    sigFrameRequested = Signal(int)     # frame index the user clicked or dragged to
    sigResized = Signal()               # the widget's size changed (re-align the margins)

    BAND = 12
    LANE = 7
    AXIS = 16
    LABEL_FONT = 6.0                    # points: the lane names in the left margin

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._status = np.zeros((0, 0), dtype=np.int8)
        self._review: np.ndarray | None = None
        self._image: QImage | None = None
        self._frame = 0
        self._fps = 25.0
        self._times = np.zeros(0)
        self._names: tuple[str, ...] = ()
        self._left, self._right = 48.0, 4.0   # pixels of the margins around the time axis
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setMouseTracking(False)
        self.setToolTip("Frame status: blue auto, red flagged, green corrected, orange "
                        "interpolated, grey missing. Click to seek.")

    def sizeHint(self) -> QSize:
        return QSize(600, self._height())

    def minimumSizeHint(self) -> QSize:
        return QSize(100, self._height())

    def _height(self) -> int:
        m = self._status.shape[1] if self._status.ndim == 2 else 0
        return self.BAND + 2 + m * (self.LANE + 1) + self.AXIS + 6

    @property
    def n_frames(self) -> int:
        return int(self._status.shape[0])

    def set_status(self, status: np.ndarray | None, fps: float = 25.0,
                   names: tuple[str, ...] = (), times: np.ndarray | None = None,
                   review: np.ndarray | None = None) -> None:
        """The (F, M) PointStatus array to draw (None: nothing tracked), frame times (F,) s.

        `review` (F,) marks the frames of the review queue: the top band shows them as flagged
        at least, so that it agrees with the flag list and N/P (frame-level flags included).
        """
        self._review = None if review is None else np.asarray(review, bool)
        old_h = self._height()
        self._status = (np.zeros((0, 0), dtype=np.int8) if status is None
                        else np.asarray(status, dtype=np.int8))
        self._fps = float(fps) or 25.0
        f = self._status.shape[0]
        self._times = (np.arange(f) / self._fps if times is None or len(times) != f
                       else np.asarray(times, dtype=float))
        self._names = tuple(names)
        self._image = self._render_image()
        if self._height() != old_h:
            self.setFixedHeight(self._height())
            self.updateGeometry()
        self.update()

    def set_frame(self, frame: int) -> None:
        if int(frame) != self._frame:
            self._frame = int(frame)
            self.update()

    def _render_image(self) -> QImage | None:
        f = self.n_frames
        if f == 0:
            return None
        m = self._status.shape[1]
        lut = np.array([[int(QColor(STATUS_COLOURS[k]).rgb()) & 0xFFFFFFFF for k in range(5)]],
                       dtype=np.uint32)[0]
        top = frame_status(self._status)
        rv = self._review
        if rv is not None and len(rv) == f:
            top = np.where(rv & ~np.isin(top, (1, 3, 4)), 1, top)
        rows = [top] + [self._status[:, j] for j in range(m)]
        arr = np.ascontiguousarray(lut[np.clip(np.stack(rows), 0, 4)].astype(np.uint32))
        img = QImage(arr.data, f, len(rows), arr.strides[0], QImage.Format.Format_RGB32)
        return img.copy()

    def set_margins(self, left: float, right: float) -> None:
        """Pixels left and right of the time axis (to line it up with a plot's)."""
        left, right = max(float(left), 0.0), max(float(right), 0.0)
        if (left, right) != (self._left, self._right):
            self._left, self._right = left, right
            self.update()

    def span(self) -> tuple[float, float]:
        """The time span (s) the strip covers."""
        return frame_span(self._times, self._fps)

    def x_of_time(self, t: float) -> float:
        """The x pixel of time `t` (s)."""
        t0, t1 = self.span()
        w = max(self.width() - self._left - self._right, 1.0)
        return self._left + w * (float(t) - t0) / max(t1 - t0, 1e-9)

    def _x_of(self, frame: int) -> float:
        f = self.n_frames
        t = self._times[frame] if 0 <= frame < f else frame / self._fps
        return self.x_of_time(t)

    def frame_at(self, x: float) -> int:
        f = max(self.n_frames, 1)
        if self.n_frames == 0:
            return 0
        t0, t1 = self.span()
        w = max(self.width() - self._left - self._right, 1.0)
        t = t0 + (float(x) - self._left) / w * (t1 - t0)
        i = int(np.searchsorted(self._times, t - 0.5 / self._fps))
        return int(min(max(i, 0), f - 1))

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        self.sigResized.emit()

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), QColor("#16181d"))
        f = self.n_frames
        if self._image is None or f == 0:
            p.setPen(QColor("#8a8f98"))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "not tracked")
            return
        left = self.x_of_time(self.span()[0])
        w = self.x_of_time(self.span()[1]) - left
        m = self._status.shape[1]
        p.drawImage(QRectF(left, 2, w, self.BAND), self._image, QRectF(0, 0, f, 1))
        for j in range(m):
            y = 2 + self.BAND + 2 + j * (self.LANE + 1)
            p.drawImage(QRectF(left, y, w, self.LANE), self._image, QRectF(0, j + 1, f, 1))
        self._draw_labels(p, m)
        # time axis: a tick each second
        axis_y = 2 + self.BAND + 2 + m * (self.LANE + 1) + 2
        font = QFont()
        font.setPointSizeF(7.5)
        p.setFont(font)
        p.setPen(QColor("#8a8f98"))
        t0, t1 = self.span()
        dur = t1 - t0
        step = 1.0 if dur <= 20 else 5.0 if dur <= 100 else 30.0
        t = np.ceil(max(t0, 0.0) / step) * step
        while t <= t1 + 1e-9:
            x = self.x_of_time(t)
            p.drawLine(QPointF(x, axis_y), QPointF(x, axis_y + 3))
            p.drawText(QPointF(x + 2, axis_y + 12), f"{t:g}s")
            t += step
        # cursor
        x = self._x_of(self._frame)
        p.setPen(QPen(QColor("#ffffff"), 2.0))
        p.drawLine(QPointF(x, 0), QPointF(x, axis_y))
        p.end()

    def lane_labels(self) -> list[tuple[str, float]]:
        """(name, y centre) of each row's label: "all", then each marker."""
        out = [("all", 2 + self.BAND / 2)]
        for j, name in enumerate(self._names[:self._status.shape[1]]):
            out.append((name, 2 + self.BAND + 2 + j * (self.LANE + 1) + self.LANE / 2))
        return out

    def _draw_labels(self, p: QPainter, m: int) -> None:
        """Name each row in the left margin, in the marker's colour."""
        if self._left < 24:
            return
        font = QFont()
        font.setPointSizeF(self.LABEL_FONT)
        p.setFont(font)
        h = max(self.LANE + 3, 10)
        for k, (name, yc) in enumerate(self.lane_labels()):
            p.setPen(QColor("#c8ccd4") if k == 0 else marker_colour(k - 1))
            p.drawText(QRectF(0, yc - h / 2, self._left - 4, h),
                       int(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter), name)

    def mousePressEvent(self, event) -> None:
        if event.button() == Qt.MouseButton.LeftButton and self.n_frames:
            self.sigFrameRequested.emit(self.frame_at(event.position().x()))
            event.accept()

    def mouseMoveEvent(self, event) -> None:
        if event.buttons() & Qt.MouseButton.LeftButton and self.n_frames:
            self.sigFrameRequested.emit(self.frame_at(event.position().x()))
            event.accept()
