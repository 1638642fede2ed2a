"""The mouth opening (bottom − top lip, from the marker track) on the shared time axis, with the
lip closures the video witness found shaded."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtGui import QColor

from widgets.time_axis import TimePlot

OPEN_PEN = pg.mkPen("#e0a458", width=1.5)
CLOSED_BRUSH = pg.mkBrush(QColor(224, 69, 123, 55))


class MouthView(TimePlot):
    """Shows one curve over time (`set_curve`) and shaded spans (`set_spans`); owns no data."""

    def __init__(self, parent=None, height: int = 56):
        super().__init__(parent, height=height)
        pi = self.getPlotItem()
        pi.getAxis("left").setLabel("lips", color="#9aa0a6")
        pi.getAxis("left").setTicks([[]])
        self.curve = pg.PlotDataItem(pen=OPEN_PEN)
        self.addItem(self.curve)
        self.spans: list[pg.LinearRegionItem] = []
        self.message = pg.TextItem("", color="#9aa0a6", anchor=(0.5, 0.5))
        self.addItem(self.message, ignoreBounds=True)

    def set_curve(self, times: np.ndarray | None, values: np.ndarray | None,
                  message: str = "") -> None:
        """The mouth opening per frame (pixels), or None with a message (no lip tracks)."""
        if times is None or values is None or not len(times):
            self.curve.setData([], [])
            self.message.setText(message or "no lip tracks")
            self.message.setPos(max(self.duration, 1.0) / 2, 0.5)
            self.getPlotItem().setYRange(0, 1, padding=0)
            self.message.show()
            return
        self.message.hide()
        ok = np.isfinite(values)
        self.curve.setData(np.asarray(times)[ok], np.asarray(values)[ok])
        lo, hi = (float(np.min(values[ok])), float(np.max(values[ok]))) if ok.any() else (0, 1)
        self.getPlotItem().setYRange(lo, hi if hi > lo else lo + 1, padding=0.1)

    def set_spans(self, spans: list[tuple[float, float]]) -> None:
        """Shade these (start, end) spans (the lip closures)."""
        for item in self.spans:
            self.removeItem(item)
        self.spans = []
        for a, b in spans:
            item = pg.LinearRegionItem((a, b), movable=False, brush=CLOSED_BRUSH,
                                       pen=pg.mkPen(None))
            item.setZValue(-5)
            self.addItem(item, ignoreBounds=True)
            self.spans.append(item)
