"""Any `core.plots.PlotData` drawn with pyqtgraph: lines, shaded bands, vertical and horizontal lines.

The matplotlib renderer (`core.plots.render`) draws the same PlotData into files, so a figure
written by the CLI and what this view shows come from one plot-data function. Dark colours
(the black of "measured" on paper) are drawn light on the dark GUI background.
"""
from __future__ import annotations

import html

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

from core.plots import PlotData
from widgets.palette import MUTED, TEXT, message_label

LIGHT = (232, 234, 237)
STYLES = {"solid": Qt.PenStyle.SolidLine, "dashed": Qt.PenStyle.DashLine,
          "dotted": Qt.PenStyle.DotLine}


def screen_color(rgb) -> tuple[int, int, int]:
    """A paper colour for the dark background: near-black becomes light grey."""
    r, g, b = (int(v) for v in rgb)
    return LIGHT if 0.299 * r + 0.587 * g + 0.114 * b < 60 else (r, g, b)


def y_extent(data: PlotData) -> tuple[float, float]:
    """Lowest and highest finite y of the series and bands inside the x limits (NaN-safe)."""
    vals = []
    for xs, ys in [(s.x, s.y) for s in data.series] + [(b.x, b.lo) for b in data.bands] + \
            [(b.x, b.hi) for b in data.bands]:
        x, y = np.asarray(xs, float), np.asarray(ys, float)
        keep = np.isfinite(y) & np.isfinite(x)
        if data.xlim is not None:
            keep &= (x >= data.xlim[0]) & (x <= data.xlim[1])
        vals.append(y[keep])
    vals += [np.asarray(data.hlines, float)]
    allv = np.concatenate(vals) if vals else np.zeros(0)
    return (float(allv.min()), float(allv.max())) if len(allv) else (0.0, 0.0)


class PlotDataView(QWidget):
    """Shows one PlotData (or a message); emits the x under a click."""

    sigClicked = Signal(float)               # data x where the plot was clicked

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.data: PlotData | None = None
        self.title = QLabel(" ")
        self.title.setStyleSheet(f"color: {TEXT}; font-weight: bold; padding: 2px 6px;")
        self.title.setTextFormat(Qt.TextFormat.RichText)
        self.plot = pg.PlotWidget()
        self.plot.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        pi = self.plot.getPlotItem()
        pi.showGrid(x=True, y=True, alpha=0.12)
        pi.setMenuEnabled(False)
        pi.hideButtons()
        pi.getAxis("left").setWidth(56)
        for axis in ("left", "bottom"):
            pi.getAxis(axis).enableAutoSIPrefix(False)
        self.legend = pi.addLegend(offset=(-8, 6), labelTextSize="8pt",
                                   brush=pg.mkBrush(22, 24, 29, 210))
        self.message = message_label()
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.title)
        lay.addWidget(self.plot, 1)
        lay.addWidget(self.message, 1)
        self.message.hide()
        self.plot.scene().sigMouseClicked.connect(self._clicked)

    def items(self) -> list:
        """The graphics items drawn for the current data (for tests)."""
        return [i for i in self.plot.getPlotItem().items]

    def set_data(self, data: PlotData | None, message: str = "") -> None:
        """Draw `data`; with None, show `message` instead of the plot."""
        self.data = data
        pi = self.plot.getPlotItem()
        pi.clear()
        self.legend.clear()
        if data is None:
            self.plot.hide()
            self.title.setText(" ")
            self.message.setText(message or "Nothing to show")
            self.message.show()
            return
        self.message.hide()
        self.plot.show()
        self.title.setText(html.escape(data.title) or " ")
        for b in data.bands:
            x = np.asarray(b.x, float)
            ylo, yhi = np.asarray(b.lo, float), np.asarray(b.hi, float)
            keep = np.isfinite(x) & np.isfinite(ylo) & np.isfinite(yhi)  # no band where k < 2
            if keep.sum() < 2:
                continue
            lo = pg.PlotCurveItem(x[keep], ylo[keep], pen=pg.mkPen(None))
            hi = pg.PlotCurveItem(x[keep], yhi[keep], pen=pg.mkPen(None))
            r, g, bl = screen_color(b.color)
            fill = pg.FillBetweenItem(lo, hi, brush=pg.mkBrush(r, g, bl, int(255 * b.alpha)))
            fill.setZValue(1)
            for it in (lo, hi, fill):
                pi.addItem(it)
        for y in data.hlines:
            pi.addItem(pg.InfiniteLine(y, angle=0, pen=pg.mkPen(MUTED, width=1)))
        for v in data.vlines:
            pi.addItem(pg.InfiniteLine(v.x, angle=90, pen=pg.mkPen(screen_color(v.color),
                                                                   width=v.width,
                                                                   style=STYLES[v.style])))
        for s in data.series:
            r, g, bl = screen_color(s.color)
            pen = pg.mkPen((r, g, bl, int(255 * s.alpha)), width=max(1.0, s.width * 0.7),
                           style=STYLES[s.style])
            item = pg.PlotDataItem(np.asarray(s.x, float), np.asarray(s.y, float), pen=pen,
                                   connect="finite",
                                   name=s.name if s.legend and s.name else None)
            item.setZValue(3 if s.legend else 2)
            pi.addItem(item)
        pi.setLabel("bottom", data.xlabel)
        pi.setLabel("left", data.ylabel)
        if data.xlim is not None:
            pi.setXRange(*data.xlim, padding=0.0)
        else:
            pi.enableAutoRange(x=True)
        lo, hi = y_extent(data)
        if data.ylim is not None:
            pi.setYRange(*data.ylim, padding=0.0)
        elif lo < hi:
            pi.setYRange(lo, hi, padding=0.05)
        else:
            pi.enableAutoRange(y=True)

    def _clicked(self, ev) -> None:
        if self.data is None:
            return
        pos = self.plot.getPlotItem().vb.mapSceneToView(ev.scenePos())
        self.sigClicked.emit(float(pos.x()))
