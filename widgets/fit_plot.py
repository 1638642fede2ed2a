"""Measured vs synthesised trajectory of one channel (Fig. 7.6) drawn from `core.plots.FitPlotData`.

Measured solid, synthesised dashed, each triviseme's stretched leaf mean as a short red line,
phone boundaries with their labels in a strip above, and a movable time cursor. The same
`FitPlotData` feeds the headless PNG (`core.plots.render_png`), so the GUI and the figure agree.
"""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

from core.plots import FitPlotData
from widgets.palette import MUTED, message_label

MEASURED = "#e8eaed"
SYNTH = "#4da3ff"
PIECE = "#ff6b6b"
PIECE_HI = "#ffd166"
CURSOR = "#3ddc97"
"""The time cursor: its own colour, apart from the measured (light grey) and synthesised curves."""
BOUNDARY = "#3f9c5f"
PHONE_TEXT = "#7fd39a"


class FitPlot(QWidget):
    """Draws one FitPlotData (or a message when there is none); owns no data beyond the display."""

    sigTimeChanged = Signal(float)      # seconds: the cursor was dragged or the plot clicked
    sigPieceClicked = Signal(int)       # index into the data's pieces of the viseme clicked

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.data: FitPlotData | None = None
        self.layout_ = pg.GraphicsLayoutWidget()
        self.layout_.ci.setSpacing(0)
        self.layout_.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.readout = QLabel(" ")
        self.readout.setTextFormat(Qt.TextFormat.RichText)
        self.readout.setStyleSheet(f"color: {MUTED}; padding: 2px 6px;")
        self.message = message_label()
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.readout)
        lay.addWidget(self.layout_, 1)
        lay.addWidget(self.message, 1)
        self.message.hide()

        self.strip = self.layout_.addPlot(row=0, col=0)
        self.plot = self.layout_.addPlot(row=1, col=0)
        self.layout_.ci.layout.setRowFixedHeight(0, 30)
        s = self.strip
        s.hideAxis("bottom")
        s.getAxis("left").setWidth(56)
        s.getAxis("left").setStyle(showValues=False)
        s.getAxis("left").setPen(pg.mkPen(None))
        s.setMenuEnabled(False)
        s.hideButtons()
        s.setMouseEnabled(False, False)
        s.setYRange(0, 1, padding=0)
        s.setXLink(self.plot)
        p = self.plot
        p.showGrid(x=True, y=True, alpha=0.12)
        p.setMenuEnabled(False)
        p.hideButtons()
        p.getAxis("left").setWidth(56)
        p.setLabel("bottom", "time", units="s")
        self.legend = p.addLegend(offset=(-8, 6), labelTextSize="8pt", brush=pg.mkBrush(22, 24, 29, 210))
        self.measured_curve = pg.PlotDataItem(pen=pg.mkPen(MEASURED, width=2), connect="finite",
                                              name="measured")
        self.synth_curve = pg.PlotDataItem(pen=pg.mkPen(SYNTH, width=2,
                                                        style=Qt.PenStyle.DashLine),
                                           connect="finite", name="synthesised")
        self.measured_curve.setZValue(3)
        self.synth_curve.setZValue(4)
        p.addItem(self.measured_curve)
        p.addItem(self.synth_curve)
        # a legend entry for the visemes (the pieces themselves are many items)
        self._piece_key = pg.PlotDataItem(pen=pg.mkPen(PIECE, width=1.4), name="leaf means")
        self.legend.addItem(self._piece_key, "leaf means (visemes)")
        self.piece_curves: list[pg.PlotDataItem] = []
        self.boundary_lines: list[pg.InfiniteLine] = []
        self.phone_labels: list[pg.TextItem] = []
        self._strip_lines: list[pg.InfiniteLine] = []
        self._highlight = -1
        self.cursor = pg.InfiniteLine(pos=0.0, angle=90, movable=True,
                                      pen=pg.mkPen(CURSOR, width=1.4),
                                      hoverPen=pg.mkPen(PIECE_HI, width=2))
        self.cursor.setZValue(10)
        self.strip_cursor = pg.InfiniteLine(pos=0.0, angle=90, pen=pg.mkPen(CURSOR, width=1.4))
        p.addItem(self.cursor)
        s.addItem(self.strip_cursor)
        self.cursor.sigDragged.connect(self._cursor_dragged)
        self.layout_.scene().sigMouseClicked.connect(self._clicked)

    # ---- data ---------------------------------------------------------------------------------
    def set_data(self, data: FitPlotData | None, message: str = "") -> None:
        """Show `data` (None: clear and show `message` instead)."""
        self.data = data
        self._clear_items()
        if data is None:
            self.measured_curve.setData([], [])
            self.synth_curve.setData([], [])
            self.layout_.hide()
            self.message.setText(message or "Nothing to show")
            self.message.show()
            self.readout.setText(" ")
            return
        self.message.hide()
        self.layout_.show()
        self.measured_curve.setData(np.asarray(data.measured_times, float),
                                    np.asarray(data.measured, float))
        self.synth_curve.setData(np.asarray(data.synth_times, float),
                                 np.asarray(data.synth, float))
        for k, piece in enumerate(data.pieces):
            c = pg.PlotDataItem(np.asarray(piece.times, float), np.asarray(piece.values, float),
                                pen=pg.mkPen(PIECE, width=1.4))
            c.setZValue(2)
            c.setCurveClickable(True, width=8)
            c.sigClicked.connect(lambda _item, _ev=None, k=k: self._piece_clicked(k))
            l, m, r = piece.triphone
            c.setToolTip(f"{l}-{m}+{r}  (click: show its leaf)")
            self.plot.addItem(c)
            self.piece_curves.append(c)
        bounds = sorted({round(ph.start, 6) for ph in data.phones}
                        | {round(ph.end, 6) for ph in data.phones})
        pen = pg.mkPen(QColor(BOUNDARY), width=1, style=Qt.PenStyle.DashLine)
        for b in bounds:
            for host in (self.plot, self.strip):
                line = pg.InfiniteLine(pos=b, angle=90, pen=pen, movable=False)
                line.setZValue(1)
                host.addItem(line)
                if host is self.plot:
                    self.boundary_lines.append(line)
                else:
                    self._strip_lines.append(line)
        for k, ph in enumerate(data.phones):
            t = pg.TextItem(ph.label, color=PHONE_TEXT, anchor=(0.5, 0.5))
            t.setPos(0.5 * (ph.start + ph.end), 0.68 if k % 2 == 0 else 0.3)
            self.strip.addItem(t)
            self.phone_labels.append(t)
        self.plot.setLabel("left", data.channel, units=data.units)
        self.fit()
        x0 = data.phones[0].start if data.phones else 0.0
        self.set_time(self.time if self._in_range(self.time) else float(x0))

    def _clear_items(self) -> None:
        for c in self.piece_curves:
            self.plot.removeItem(c)
        for line in self.boundary_lines:
            self.plot.removeItem(line)
        for line in self._strip_lines:
            self.strip.removeItem(line)
        for t in self.phone_labels:
            self.strip.removeItem(t)
        self.piece_curves, self.boundary_lines, self.phone_labels = [], [], []
        self._strip_lines = []
        self._highlight = -1

    def fit(self) -> None:
        """Show the whole utterance (first phone start → last phone end)."""
        d = self.data
        if d is None:
            return
        if d.phones:
            self.plot.setXRange(d.phones[0].start, d.phones[-1].end, padding=0.01)
        ys = [np.asarray(a, float) for a in (d.measured, d.synth)]
        ys += [np.asarray(p.values, float) for p in d.pieces]
        if d.phones:
            inside = (d.measured_times >= d.phones[0].start) & (d.measured_times <= d.phones[-1].end)
            ys[0] = np.asarray(d.measured, float)[inside]
        y = np.concatenate(ys) if ys else np.zeros(0)
        y = y[np.isfinite(y)]
        if len(y):
            lo, hi = float(y.min()), float(y.max())
            pad = 0.08 * (hi - lo) if hi > lo else 1.0
            self.plot.setYRange(lo - pad, hi + pad, padding=0)

    def highlight_piece(self, index: int) -> None:
        """Draw viseme `index` thicker (-1: none)."""
        if 0 <= self._highlight < len(self.piece_curves):
            self.piece_curves[self._highlight].setPen(pg.mkPen(PIECE, width=1.4))
        self._highlight = index
        if 0 <= index < len(self.piece_curves):
            self.piece_curves[index].setPen(pg.mkPen(PIECE_HI, width=3))

    # ---- cursor -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.cursor.value())

    def _in_range(self, t: float) -> bool:
        d = self.data
        return bool(d is not None and d.phones and d.phones[0].start <= t <= d.phones[-1].end)

    def set_time(self, t: float) -> None:
        """Put the cursor at `t` seconds (no signal) and update the read-out."""
        for cur in (self.cursor, self.strip_cursor):
            cur.blockSignals(True)
            cur.setValue(float(t))
            cur.blockSignals(False)
        self._update_readout()

    def values_at(self, t: float) -> tuple[float, float]:
        """(measured, synthesised) at `t`, linearly interpolated (NaN outside or in a gap)."""
        d = self.data
        if d is None:
            return float("nan"), float("nan")

        def at(x, y):
            x, y = np.asarray(x, float), np.asarray(y, float)
            if len(x) == 0 or t < x[0] or t > x[-1]:
                return float("nan")
            i = int(np.clip(np.searchsorted(x, t) - 1, 0, max(len(x) - 2, 0)))
            if len(x) == 1:
                return float(y[0])
            w = (t - x[i]) / (x[i + 1] - x[i]) if x[i + 1] > x[i] else 0.0
            return float(y[i] * (1 - w) + y[i + 1] * w)
        return at(d.measured_times, d.measured), at(d.synth_times, d.synth)

    def phone_at(self, t: float) -> int:
        """Index of the phone under `t` (-1 outside)."""
        d = self.data
        if d is None:
            return -1
        for k, ph in enumerate(d.phones):
            if ph.start <= t < ph.end or (k == len(d.phones) - 1 and t == ph.end):
                return k
        return -1

    def step_phone(self, delta: int) -> None:
        """Move the cursor to the middle of the previous (-1) or next (+1) phone (emits)."""
        d = self.data
        if d is None or not d.phones:
            return
        k = self.phone_at(self.time)
        mids = [0.5 * (p.start + p.end) for p in d.phones]
        if k < 0:
            k = 0 if self.time < d.phones[0].start else len(d.phones) - 1
        elif delta > 0 and self.time < mids[k]:
            delta = 0                                   # first go to this phone's middle
        elif delta < 0 and self.time > mids[k]:
            delta = 0
        k = max(0, min(len(d.phones) - 1, k + delta))
        self.set_time(mids[k])
        self.sigTimeChanged.emit(mids[k])

    def _update_readout(self) -> None:
        d = self.data
        if d is None:
            self.readout.setText(" ")
            return
        t = self.time
        m, s = self.values_at(t)
        k = self.phone_at(t)
        ph = ""
        if k >= 0:
            p = d.pieces[k] if k < len(d.pieces) else None
            tri = f"  ({p.triphone[0]}-{p.triphone[1]}+{p.triphone[2]})" if p is not None else ""
            ph = f"phone <b style='color:{PHONE_TEXT}'>{d.phones[k].label}</b>{tri}   "

        def fmt(v):
            return "—" if not np.isfinite(v) else f"{v:.3f}"
        self.readout.setText(
            f"t = {t:.3f} s   {ph}<span style='color:{MEASURED}'>measured {fmt(m)}</span>   "
            f"<span style='color:{SYNTH}'>synthesised {fmt(s)}</span>   "
            f"error {fmt(s - m) if np.isfinite(m) and np.isfinite(s) else '—'} {d.units}")

    def _cursor_dragged(self, line) -> None:
        self.strip_cursor.setValue(line.value())
        self._update_readout()
        self.sigTimeChanged.emit(float(line.value()))

    def _clicked(self, event) -> None:
        if event.button() != Qt.MouseButton.LeftButton or self.data is None or event.isAccepted():
            return
        for p in (self.plot, self.strip):
            if p.sceneBoundingRect().contains(event.scenePos()):
                t = float(p.vb.mapSceneToView(event.scenePos()).x())
                self.set_time(t)
                self.sigTimeChanged.emit(t)
                return

    def _piece_clicked(self, k: int) -> None:
        self.highlight_piece(k)
        self.sigPieceClicked.emit(k)
