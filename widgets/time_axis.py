"""The shared base of the alignment views: a pyqtgraph plot over time (x, seconds) with a cursor,
a selection and a playback line. X is zoomed by the wheel and scrolled by middle/Shift-drag;
a left click sets the cursor and a left drag selects a time range.

Views own no data; the workspace links their x axes (`link_to`) and tells each one where the
cursor, selection and playback are.
"""
from __future__ import annotations

import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor

LEFT_AXIS_WIDTH = 58
"""Every view's left axis has this width, so that their time axes line up."""
BACKGROUND = "#16181d"
CURSOR_PEN = pg.mkPen("#ffd166", width=1.2)
PLAY_PEN = pg.mkPen("#06d6a0", width=1.5)
SELECTION_BRUSH = QColor(61, 111, 216, 60)


class TimeViewBox(pg.ViewBox):
    """A ViewBox that zooms and scrolls in x only; left click/drag report times."""

    sigClicked = Signal(float, object)        # time (s), Qt.KeyboardModifiers
    sigDoubleClicked = Signal(float)          # time (s)
    sigRangeSelecting = Signal(float, float)  # start, end (s) while the button is held
    sigRangeSelected = Signal(float, float)   # start, end (s) on release

    def __init__(self):
        super().__init__(enableMenu=False)
        self.setMouseEnabled(x=True, y=False)
        self._selecting = False

    def time_at(self, scene_pos) -> float:
        return float(self.mapSceneToView(scene_pos).x())

    def pixel_width(self) -> float:
        """Seconds per screen pixel at the current zoom."""
        (x0, x1), _ = self.viewRange()
        return (x1 - x0) / max(self.width(), 1.0)

    def mouseClickEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        t = self.time_at(ev.scenePos())
        if ev.double():
            self.sigDoubleClicked.emit(t)
        else:
            self.sigClicked.emit(t, ev.modifiers())

    def start_drag(self, ev) -> bool:
        """Hook for subclasses: take over a left drag starting at ev (True) or not."""
        return False

    def continue_drag(self, ev) -> None:
        """Hook for subclasses: a drag they took over moved or finished."""

    def mouseDragEvent(self, ev, axis=None) -> None:
        left = ev.button() == Qt.MouseButton.LeftButton
        shift = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        if not left or shift:
            if left:   # Shift+left drag scrolls like the middle button
                ev.accept()
                tr = self.mapToView(ev.lastPos()) - self.mapToView(ev.pos())
                self.translateBy(x=tr.x(), y=0)
                return
            super().mouseDragEvent(ev, axis)
            return
        ev.accept()
        if ev.isStart():
            self._selecting = not self.start_drag(ev)
        if not self._selecting:
            self.continue_drag(ev)
            return
        t0, t1 = sorted((self.time_at(ev.buttonDownScenePos()), self.time_at(ev.scenePos())))
        if ev.isFinish():
            self._selecting = False
            self.sigRangeSelected.emit(t0, t1)
        else:
            self.sigRangeSelecting.emit(t0, t1)


class TimePlot(pg.PlotWidget):
    """A plot over time with a cursor line, a selection band and a playback line."""

    def __init__(self, parent=None, view_box: TimeViewBox | None = None, height: int | None = None):
        self.vb: TimeViewBox = view_box or TimeViewBox()
        super().__init__(parent, viewBox=self.vb, background=BACKGROUND)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        pi = self.getPlotItem()
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.layout.setContentsMargins(0, 2, 8, 0)
        left = pi.getAxis("left")
        left.setWidth(LEFT_AXIS_WIDTH)
        left.setTextPen(pg.mkPen("#9aa0a6"))
        left.setPen(pg.mkPen("#3a3f48"))
        self.show_time_axis(False)
        if height is not None:
            self.setFixedHeight(height)
        self.cursor = pg.InfiniteLine(angle=90, movable=False, pen=CURSOR_PEN)
        self.cursor.setZValue(50)
        self.play_line = pg.InfiniteLine(angle=90, movable=False, pen=PLAY_PEN)
        self.play_line.setZValue(51)
        self.play_line.hide()
        self.selection = pg.LinearRegionItem(movable=False, brush=SELECTION_BRUSH,
                                             pen=pg.mkPen(QColor(110, 150, 235, 140)))
        self.selection.setZValue(40)
        self.selection.hide()
        for item in (self.cursor, self.play_line, self.selection):
            self.addItem(item, ignoreBounds=True)
        self.duration = 0.0

    def show_time_axis(self, show: bool) -> None:
        """Show the bottom axis (in seconds) — only the last view of a stack shows it."""
        pi = self.getPlotItem()
        pi.showAxis("bottom", show)
        if show:
            ax = pi.getAxis("bottom")
            ax.setTextPen(pg.mkPen("#9aa0a6"))
            ax.setPen(pg.mkPen("#3a3f48"))
            ax.setLabel("time", units="s", color="#9aa0a6")

    def link_to(self, other: "TimePlot") -> None:
        self.setXLink(other)

    def set_duration(self, duration: float) -> None:
        """Limit scrolling and zooming to [0, duration]."""
        self.duration = float(max(duration, 0.0))
        if self.duration > 0:
            self.vb.setLimits(xMin=0.0, xMax=self.duration, minXRange=min(0.005, self.duration))

    def set_cursor(self, t: float | None) -> None:
        self.cursor.setVisible(t is not None)
        if t is not None:
            self.cursor.setValue(float(t))

    def set_selection(self, span: tuple[float, float] | None) -> None:
        self.selection.setVisible(span is not None)
        if span is not None:
            self.selection.setRegion((float(span[0]), float(span[1])))

    def set_play_position(self, t: float | None) -> None:
        self.play_line.setVisible(t is not None)
        if t is not None:
            self.play_line.setValue(float(t))

    def view_span(self) -> tuple[float, float]:
        (x0, x1), _ = self.vb.viewRange()
        return float(x0), float(x1)

    def show_span(self, t0: float, t1: float) -> None:
        self.vb.setXRange(float(t0), float(t1), padding=0)
