"""The Synthesis workspace's views: image panels for the faces and the recording, and the plot of
one channel's trajectories (measured and synthesised) with the phones and a cursor. Own no data."""
from __future__ import annotations

import html

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QSize, Qt, Signal
from PySide6.QtGui import QImage, QPixmap
from PySide6.QtWidgets import QLabel, QSizePolicy, QVBoxLayout, QWidget

from widgets.time_axis import TimePlot
from widgets.palette import MUTED

COLOURS = {"measured": "#e8e8e8", 0: "#ff9f43", 1: "#4cc9f0"}
"""Curve colours: the measured track, then the first and second model."""


class ImagePanel(QWidget):
    """A titled image (BGR numpy) that keeps 4:3 and tells what pixel size it wants drawn."""

    def __init__(self, title: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = QLabel(title)
        self.title.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.title.setStyleSheet("color:#c8ccd4; font-weight:bold;")
        self.image = QLabel()
        self.image.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.image.setMinimumSize(64, 48)
        self.image.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.image.setStyleSheet("background:#101216; border:1px solid #30343c;")
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 0, 2, 0)
        lay.setSpacing(2)
        lay.addWidget(self.title)
        lay.addWidget(self.image, 1)
        self.last: np.ndarray | None = None

    def draw_size(self) -> tuple[int, int]:
        """The largest even 4:3 size that fits the image area."""
        w, h = max(self.image.width() - 4, 64), max(self.image.height() - 4, 48)
        w = min(w, int(h * 4 / 3))
        h = int(w * 3 / 4)
        return max(64, w - w % 2), max(48, h - h % 2)

    def set_image(self, bgr: np.ndarray | None) -> None:
        self.last = bgr
        if bgr is None:
            self.image.clear()
            return
        rgb = np.ascontiguousarray(bgr[:, :, ::-1])
        h, w = rgb.shape[:2]
        img = QImage(rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
        self.image.setPixmap(QPixmap.fromImage(img))

    def sizeHint(self) -> QSize:
        return QSize(320, 260)


def colour_key(curves: list[tuple[str, str]]) -> str:
    """Rich text naming each curve in its colour (the plot's legend, kept out of its way)."""
    return "  ".join(f"<span style='color:{c}'>━ {html.escape(n)}</span>" for n, c in curves)


class ChannelPlot(TimePlot):
    """One channel over time: a curve per source, phone boundaries and labels, the cursor."""

    sigSeek = Signal(float)          # time (s) the user clicked

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.show_time_axis(True)
        self.vb.sigClicked.connect(lambda t, _m: self.sigSeek.emit(float(t)))
        self._items: list = []
        self._phone_items: list = []
        self.setMinimumHeight(140)

    def set_curves(self, curves: list[tuple[str, np.ndarray, np.ndarray, str]], unit: str = "px"
                   ) -> None:
        """[(name, times, values, colour)]; the y range fits them."""
        pi = self.getPlotItem()
        for it in self._items:
            pi.removeItem(it)
        self._items = []
        for name, t, y, colour in curves:
            width = 2.2 if name == "measured" else 1.8
            it = pi.plot(np.asarray(t), np.asarray(y), pen=pg.mkPen(colour, width=width))
            self._items.append(it)
        pi.getAxis("left").setLabel(unit, color=MUTED)
        ys = [np.asarray(y)[np.isfinite(y)] for _, _, y, _ in curves]
        ys = [y for y in ys if len(y)]
        if ys:
            lo, hi = min(float(y.min()) for y in ys), max(float(y.max()) for y in ys)
            pad = 0.15 * max(hi - lo, 1e-6)
            self.vb.setYRange(lo - pad, hi + 2 * pad, padding=0)
            self._label_y = hi + 1.3 * pad
        self._place_labels()

    def set_phones(self, phones) -> None:
        """Boundaries as faint lines and labels along the top."""
        for it in self._phone_items:
            self.removeItem(it)
        self._phone_items = []
        self._phones = list(phones)
        for p in self._phones[1:]:
            ln = pg.InfiniteLine(pos=p.start, angle=90, movable=False,
                                 pen=pg.mkPen("#3a3f48", width=1))
            self.addItem(ln, ignoreBounds=True)
            self._phone_items.append(ln)
        self._labels = []
        for p in self._phones:
            if p.label == "sil":
                continue
            txt = pg.TextItem(p.label, color="#c8ccd4", anchor=(0.5, 0.5))
            self.addItem(txt, ignoreBounds=True)
            self._labels.append((txt, 0.5 * (p.start + p.end)))
            self._phone_items.append(txt)
        self._place_labels()

    def _place_labels(self) -> None:
        y = getattr(self, "_label_y", 0.0)
        for txt, t in getattr(self, "_labels", []):
            txt.setPos(t, y)
