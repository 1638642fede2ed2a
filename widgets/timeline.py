"""A strip under the video colouring every frame by status; click or drag on it to seek.

The top band shows each frame's most urgent status over all markers (missing > flagged >
corrected > interpolated > auto); one thin lane per marker sits below it.
"""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, QSize, Qt, Signal
from PySide6.QtGui import QColor, QFont, QImage, QPainter, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

from .video_view import STATUS_COLOURS

URGENCY = np.array([0, 3, 2, 1, 4])
"""Rank of each PointStatus (auto, flagged, corrected, interpolated, missing): higher wins."""
STATUS_NAMES = ("auto", "flagged", "corrected", "interpolated", "missing")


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

    BAND = 14
    LANE = 4
    AXIS = 16

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._status = np.zeros((0, 0), dtype=np.int8)
        self._image: QImage | None = None
        self._frame = 0
        self._fps = 25.0
        self._names: tuple[str, ...] = ()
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
                   names: tuple[str, ...] = ()) -> None:
        """The (F, M) PointStatus array to draw (None: nothing tracked)."""
        old_h = self._height()
        self._status = (np.zeros((0, 0), dtype=np.int8) if status is None
                        else np.asarray(status, dtype=np.int8))
        self._fps = float(fps) or 25.0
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
        rows = [frame_status(self._status)] + [self._status[:, j] for j in range(m)]
        arr = np.ascontiguousarray(lut[np.clip(np.stack(rows), 0, 4)].astype(np.uint32))
        img = QImage(arr.data, f, len(rows), arr.strides[0], QImage.Format.Format_RGB32)
        return img.copy()

    def _x_of(self, frame: float) -> float:
        f = max(self.n_frames, 1)
        return 4 + (self.width() - 8) * (frame + 0.5) / f

    def frame_at(self, x: float) -> int:
        f = max(self.n_frames, 1)
        i = int((x - 4) / max(self.width() - 8, 1) * f)
        return int(min(max(i, 0), f - 1))

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.fillRect(self.rect(), QColor("#16181d"))
        f = self.n_frames
        if self._image is None or f == 0:
            p.setPen(QColor("#8a8f98"))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "not tracked")
            return
        w = self.width() - 8
        m = self._status.shape[1]
        p.drawImage(QRectF(4, 2, w, self.BAND), self._image, QRectF(0, 0, f, 1))
        for j in range(m):
            y = 2 + self.BAND + 2 + j * (self.LANE + 1)
            p.drawImage(QRectF(4, y, w, self.LANE), self._image, QRectF(0, j + 1, f, 1))
        # time axis: a tick each second
        axis_y = 2 + self.BAND + 2 + m * (self.LANE + 1) + 2
        font = QFont()
        font.setPointSizeF(7.5)
        p.setFont(font)
        p.setPen(QColor("#8a8f98"))
        dur = f / self._fps
        step = 1.0 if dur <= 20 else 5.0 if dur <= 100 else 30.0
        t = 0.0
        while t <= dur + 1e-9:
            x = self._x_of(t * self._fps - 0.5)
            p.drawLine(QPointF(x, axis_y), QPointF(x, axis_y + 3))
            p.drawText(QPointF(x + 2, axis_y + 12), f"{t:g}s")
            t += step
        # cursor
        x = self._x_of(self._frame)
        p.setPen(QPen(QColor("#ffffff"), 2.0))
        p.drawLine(QPointF(x, 0), QPointF(x, axis_y))
        p.end()

    def mousePressEvent(self, event) -> None:
        if event.button() == Qt.MouseButton.LeftButton and self.n_frames:
            self.sigFrameRequested.emit(self.frame_at(event.position().x()))
            event.accept()

    def mouseMoveEvent(self, event) -> None:
        if event.buttons() & Qt.MouseButton.LeftButton and self.n_frames:
            self.sigFrameRequested.emit(self.frame_at(event.position().x()))
            event.accept()
