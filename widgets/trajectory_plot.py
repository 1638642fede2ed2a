"""The selected marker's x and y (or feature channels) over time, with a cursor at the frame.

Two stacked pyqtgraph plots share the time axis. Points that are flagged or corrected are marked
so the user sees where the trajectory came from. Dragging the cursor asks to seek.
"""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPoint, Qt, Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget

from .timeline import frame_span
from .video_view import STATUS_COLOURS, marker_colour
from .palette import BACKGROUND, TEXT

MIN_LABEL_HEIGHT = 60
"""Pixels a plot needs to show its vertical axis label ("x (px)") without touching the next."""

pg.setConfigOptions(antialias=True, background=BACKGROUND, foreground=TEXT)


class TrajectoryPlot(QWidget):
    """x(t) above y(t) of one marker, or up to two groups of feature channels; owns no data."""

    sigFrameRequested = Signal(int)     # frame the cursor was dragged or clicked to
    sigViewResized = Signal()           # the plots' data area moved or changed size

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._fps = 25.0
        self._n = 0
        self._times = np.zeros(0)
        self.layout_ = pg.GraphicsLayoutWidget()
        self.layout_.setMinimumHeight(112)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.layout_)
        self.plots: list[pg.PlotItem] = []
        self.curves: list[list[pg.PlotDataItem]] = [[], []]
        self.marks: list[pg.ScatterPlotItem] = []
        self.cursors: list[pg.InfiniteLine] = []
        for row in range(2):
            p = self.layout_.addPlot(row=row, col=0)
            p.showGrid(x=True, y=True, alpha=0.15)
            p.setMenuEnabled(False)
            p.hideButtons()
            p.getAxis("left").setWidth(62)      # tick values and the "x (px)" label side by side
            p.invertY(False)
            if row == 0:
                p.getAxis("bottom").setStyle(showValues=False)
            else:
                p.setLabel("bottom", "time", units="s")
                p.setXLink(self.plots[0])
            scatter = pg.ScatterPlotItem(size=7, pxMode=True)
            scatter.setZValue(5)
            p.addItem(scatter)
            cur = pg.InfiniteLine(pos=0.0, angle=90, movable=True,
                                  pen=pg.mkPen("#ffffff", width=1.5),
                                  hoverPen=pg.mkPen("#ffd166", width=2))
            cur.setZValue(10)
            cur.sigDragged.connect(self._cursor_dragged)
            p.addItem(cur)
            self.plots.append(p)
            self.marks.append(scatter)
            self.cursors.append(cur)
        self.layout_.scene().sigMouseClicked.connect(self._clicked)
        self._span_auto = True     # x shows the recording's frame span until the user zooms
        for p in self.plots:
            p.vb.sigRangeChangedManually.connect(self._zoomed_by_user)
            p.vb.sigResized.connect(self._view_resized)
        self.title = pg.TextItem("", anchor=(0, 0), color=TEXT)
        self.title.setParentItem(self.plots[0].vb)     # the marker's name, once for both plots
        self.title.setPos(4, 0)

    def _clear_curves(self) -> None:
        for row in range(2):
            for c in self.curves[row]:
                self.plots[row].removeItem(c)
            self.curves[row] = []
            self.marks[row].clear()
            if self.plots[row].legend is not None:
                self.plots[row].legend.clear()

    def set_marker(self, name: str, index: int, times: np.ndarray, xy: np.ndarray,
                   status: np.ndarray) -> None:
        """Show one marker: xy (F, 2) pixels and status (F,) over times (F,) seconds."""
        self._clear_curves()
        self._times = np.asarray(times, dtype=float)
        self._n = len(self._times)
        colour = marker_colour(index)
        for row, (axis, label) in enumerate(((0, "x"), (1, "y"))):
            v = np.asarray(xy[:, axis], dtype=float)
            c = self.plots[row].plot(self._times, v, pen=pg.mkPen(colour, width=1.8),
                                     connect="finite")
            self.curves[row].append(c)
            self.plots[row].setLabel("left", label, units="px")
            st = np.asarray(status)
            keep = np.isin(st, (1, 2)) & np.isfinite(v)
            brushes = [pg.mkBrush(STATUS_COLOURS[int(s)]) for s in st[keep]]
            self.marks[row].setData(self._times[keep], v[keep], brush=brushes,
                                    pen=pg.mkPen("#101216", width=0.8))
        self.plots[1].invertY(True)     # image y points down: up on the plot is up on the face
        self.title.setText(f"{index + 1} {name}")
        self.title.setColor(colour)
        self._fit()

    def set_channels(self, times: np.ndarray, names: tuple[str, ...], values: np.ndarray,
                     groups: tuple[tuple[str, ...], tuple[str, ...]] | None = None) -> None:
        """Show feature channels (T, C); `groups` says which go in the top and bottom plot."""
        self._clear_curves()
        self._times = np.asarray(times, dtype=float)
        self._n = len(self._times)
        if groups is None:
            groups = (tuple(n for n in names if n.endswith("_y")),
                      tuple(n for n in names if not n.endswith("_y")))
        self.plots[1].invertY(False)
        for row, group in enumerate(groups):
            if self.plots[row].legend is None:
                self.plots[row].addLegend(offset=(-10, 5), labelTextSize="8pt")
            for k, n in enumerate(group):
                if n not in names:
                    continue
                v = values[:, names.index(n)]
                c = self.plots[row].plot(self._times, v, name=n, connect="finite",
                                         pen=pg.mkPen(marker_colour(names.index(n)), width=1.5))
                self.curves[row].append(c)
            self.plots[row].setLabel("left", "features", units="px")
        self.title.setText("")
        self._fit()

    def clear(self) -> None:
        self._clear_curves()
        self.title.setText("")
        self._n = 0

    def _fit(self) -> None:
        self._span_auto = True
        for p in self.plots:
            p.enableAutoRange()
            if self._n:            # the same span as the status timeline above
                p.setXRange(*frame_span(self._times, self._fps), padding=0)

    def _zoomed_by_user(self, *_a) -> None:
        self._span_auto = False

    def _view_resized(self, *_a) -> None:
        for p in self.plots:     # a label taller than its plot would run into the other one's
            p.getAxis("left").showLabel(p.vb.height() >= MIN_LABEL_HEIGHT)
        # linked views re-align by pixel while the layout settles: keep the frame span exact
        if self._span_auto and self._n:
            for p in self.plots:
                p.setXRange(*frame_span(self._times, self._fps), padding=0)
        self.sigViewResized.emit()

    def set_frame(self, frame: int, time: float | None = None) -> None:
        """Move the cursor to `frame` (at `time` seconds if given)."""
        if time is None:
            time = (self._times[frame] if 0 <= frame < self._n else frame / self._fps)
        for cur in self.cursors:
            cur.blockSignals(True)
            cur.setValue(float(time))
            cur.blockSignals(False)

    def _scene_x_to(self, widget: QWidget, x: float) -> float:
        # the plots' scene is the view's viewport, unscrolled and unscaled: scene x = viewport x
        origin = widget.mapFromGlobal(self.layout_.viewport().mapToGlobal(QPoint(0, 0)))
        return float(origin.x()) + float(x)

    def x_margins_in(self, widget: QWidget) -> tuple[float, float]:
        """Pixels from `widget`'s left and right edges to the plots' data area (its time axis)."""
        vb = self.plots[1].vb
        rect = vb.mapRectToScene(vb.boundingRect())
        return (self._scene_x_to(widget, rect.left()),
                float(widget.width()) - self._scene_x_to(widget, rect.right()))

    def x_of_time(self, t: float, widget: QWidget) -> float:
        """The x pixel, in `widget`'s coordinates, of time `t` on the plots' axis."""
        sp = self.plots[1].vb.mapViewToScene(pg.Point(float(t), 0.0))
        return self._scene_x_to(widget, sp.x())

    def set_fps(self, fps: float) -> None:
        self._fps = float(fps) or 25.0

    def _frame_of(self, t: float) -> int:
        if self._n == 0:
            return 0
        return int(np.clip(np.searchsorted(self._times, t - 0.5 / self._fps), 0, self._n - 1))

    def _cursor_dragged(self, line) -> None:
        self.sigFrameRequested.emit(self._frame_of(float(line.value())))

    def _clicked(self, event) -> None:
        if event.button() != Qt.MouseButton.LeftButton:
            return
        for p in self.plots:
            if p.sceneBoundingRect().contains(event.scenePos()):
                t = p.vb.mapSceneToView(event.scenePos()).x()
                self.sigFrameRequested.emit(self._frame_of(t))
                return
