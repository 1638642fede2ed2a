"""One tier of labelled intervals on the shared time axis, with draggable boundaries.

The editor owns no data: `set_intervals()` gives it what to show. Dragging a boundary emits
`sigBoundaryDragged` while the button is held (the editor draws the staged position, snapped
by `snap_fn` and clamped so that no interval vanishes) and `sigBoundaryDragFinished` once on
release — the caller commits that as one undo step. Labels are edited in place with
`LabelEditor` (X-SAMPA completion, unknown labels shown in red as you type).
"""
from __future__ import annotations

from typing import Callable

import pyqtgraph as pg
from PySide6.QtCore import QEvent, QPointF, QRectF, QStringListModel, Qt, Signal
from PySide6.QtGui import QColor, QFont, QFontMetrics, QPainter, QPen
from PySide6.QtWidgets import QCompleter, QLineEdit

from core.alignment import edit as ae
from core.model import SILENCE, Interval
from widgets.time_axis import TimePlot, TimeViewBox

GRAB_PX = 6.0
"""A press within this many pixels of a boundary drags it."""
COLOURS = {"fill": QColor("#232833"), "fill_alt": QColor("#262c38"), "sil": QColor("#1b1e24"),
           "selected": QColor("#34589f"), "unknown": QColor("#6b2530"), "text": QColor("#e8eaed"),
           "text_sil": QColor("#7d838c"), "edge": QColor("#8fa3c0"), "edge_hot": QColor("#ffd166"),
           "frame": QColor(255, 255, 255, 28), "active": QColor("#3d6fd8"),
           "doubt": QColor("#b8641c"), "witness": QColor("#e0457b")}
from core.alignment.confidence import DOUBTFUL  # noqa: E402  (colour below it)


def doubt_fill(base: QColor, confidence: float) -> QColor:
    """`base` blended towards the doubt colour by how far the confidence is below DOUBTFUL."""
    k = min(max((DOUBTFUL - confidence) / DOUBTFUL, 0.0), 1.0) * 0.75 + 0.25
    d = COLOURS["doubt"]
    return QColor(int(base.red() + k * (d.red() - base.red())),
                  int(base.green() + k * (d.green() - base.green())),
                  int(base.blue() + k * (d.blue() - base.blue())))


class TierItem(pg.GraphicsObject):
    """Paints the intervals in screen pixels (so text never scales) inside [xmin, xmax] × [0, 1]."""

    def __init__(self, editor: "TierEditor"):
        super().__init__()
        self.editor = editor
        self._font = QFont()
        self._font.setPointSizeF(10.0)
        self.setAcceptHoverEvents(True)

    def hoverEvent(self, ev) -> None:
        """A boundary under the mouse shows the resize cursor: it can be dragged."""
        if ev.isExit():
            self.unsetCursor()
            return
        near = self.editor.near_boundary(ev.pos().x())
        if near is None:
            self.unsetCursor()
        else:
            self.setCursor(Qt.CursorShape.SizeHorCursor)

    def boundingRect(self) -> QRectF:
        e = self.editor
        return QRectF(e.xmin, 0.0, max(e.xmax - e.xmin, 1e-6), 1.0)

    def paint(self, p: QPainter, *args) -> None:
        e = self.editor
        tr = p.transform()
        p.save()
        p.resetTransform()
        p.setRenderHint(QPainter.RenderHint.Antialiasing, False)
        y0, y1 = tr.map(QPointF(0, 1)).y(), tr.map(QPointF(0, 0)).y()
        top, bottom = min(y0, y1), max(y0, y1)
        (v0, v1), _ = e.vb.viewRange()
        p.setFont(self._font)
        fm = QFontMetrics(self._font)
        ivs = e.shown_intervals()
        if not ivs and e.placeholder:
            p.setPen(COLOURS["text_sil"])
            p.drawText(QRectF(tr.map(QPointF(v0, 0)).x(), top,
                              tr.map(QPointF(v1, 0)).x() - tr.map(QPointF(v0, 0)).x(),
                              bottom - top), Qt.AlignmentFlag.AlignCenter, e.placeholder)
        for i, iv in enumerate(ivs):
            if iv.end < v0 or iv.start > v1:
                continue
            x0, x1 = tr.map(QPointF(iv.start, 0)).x(), tr.map(QPointF(iv.end, 0)).x()
            rect = QRectF(x0, top, max(x1 - x0, 0.5), bottom - top)
            known = e.is_known(iv.label)
            fill = (COLOURS["selected"] if i == e.selected else COLOURS["unknown"] if not known
                    else COLOURS["sil"] if iv.label == SILENCE
                    else COLOURS["fill"] if i % 2 == 0 else COLOURS["fill_alt"])
            conf = e.confidence_of(i)
            if conf is not None and conf < DOUBTFUL and i != e.selected and known \
                    and iv.label != SILENCE:
                fill = doubt_fill(fill, conf)
            p.fillRect(rect, fill)
            if i in e.flagged:
                p.fillRect(QRectF(x0, top, max(x1 - x0, 0.5), 3), COLOURS["witness"])
            w = x1 - x0
            if w > 8:
                text = fm.elidedText(iv.label or "?", Qt.TextElideMode.ElideRight, int(w - 4))
                p.setPen(COLOURS["text_sil"] if iv.label == SILENCE else COLOURS["text"])
                p.drawText(rect, Qt.AlignmentFlag.AlignCenter, text)
        if e.frame_rate and (v1 - v0) * e.frame_rate < e.vb.width() / 6:   # frame grid, zoomed in
            p.setPen(QPen(COLOURS["frame"], 1))
            k0, k1 = int(max(v0, 0) * e.frame_rate), int(v1 * e.frame_rate) + 1
            for k in range(k0, k1 + 1):
                x = tr.map(QPointF(k / e.frame_rate, 0)).x()
                p.drawLine(QPointF(x, top), QPointF(x, top + 5))
                p.drawLine(QPointF(x, bottom - 5), QPointF(x, bottom))
        for b in e.shown_boundaries():
            if v0 <= b <= v1:
                x = tr.map(QPointF(b, 0)).x()
                hot = e.hot_boundary is not None and abs(b - e.hot_boundary) < ae.EPS
                p.setPen(QPen(COLOURS["edge_hot"] if hot else COLOURS["edge"], 2 if hot else 1))
                p.drawLine(QPointF(x, top), QPointF(x, bottom))
        if e.active:
            p.setPen(QPen(COLOURS["active"], 3))
            p.drawLine(QPointF(tr.map(QPointF(v0, 0)).x() + 1, top),
                       QPointF(tr.map(QPointF(v0, 0)).x() + 1, bottom))
        p.restore()


class _TierViewBox(TimeViewBox):
    """A press near a boundary drags it; anywhere else selects a range as usual."""

    def __init__(self, editor_ref: Callable[[], "TierEditor"]):
        super().__init__()
        self._editor = editor_ref

    def start_drag(self, ev) -> bool:
        return self._editor().begin_drag(self.time_at(ev.buttonDownScenePos()))

    def continue_drag(self, ev) -> None:
        self._editor().drag_to(self.time_at(ev.scenePos()), ev.isFinish())


class TierEditor(TimePlot):
    """A phone or word tier: intervals, boundaries (draggable), selection and label editing."""

    sigBoundaryDragged = Signal(float, float)        # boundary time at press, staged time
    sigBoundaryDragFinished = Signal(float, float)   # boundary time at press, final time
    sigIntervalClicked = Signal(int, float)          # index, time clicked
    sigIntervalDoubleClicked = Signal(int)           # index
    sigLabelEdited = Signal(int, str)                # index, new label (committed)

    def __init__(self, name: str, parent=None, height: int = 42):
        self.name = name
        self.intervals: list[Interval] = []
        self.xmin, self.xmax = 0.0, 1.0
        self.selected: int | None = None
        self.active = False
        self.frame_rate: float | None = None
        self.snap_fn: Callable[[float], float] | None = None
        self.known_labels: frozenset[str] | None = None   # None: every label is fine
        self.hot_boundary: float | None = None
        self.placeholder = ""                              # shown when there are no intervals
        self.confidence: list[float] | None = None        # per interval, or None
        self.flagged: frozenset[int] = frozenset()          # intervals marked (video witness)
        self._drag: float | None = None       # boundary time at press
        self._staged: tuple[float, float] | None = None
        super().__init__(parent, view_box=_TierViewBox(lambda: self), height=height)
        pi = self.getPlotItem()
        pi.setYRange(0, 1, padding=0)
        ax = pi.getAxis("left")
        ax.setTicks([[(0.5, name)]])
        ax.setStyle(tickLength=0)
        ax.setTextPen(pg.mkPen("#c9ced6"))
        self.item = TierItem(self)
        self.addItem(self.item)
        self.vb.sigClicked.connect(self._clicked)
        self.vb.sigDoubleClicked.connect(self._double_clicked)
        self.editor = LabelEditor(self)
        self.editor.sigCommitted.connect(lambda i, text: self.sigLabelEdited.emit(i, text))

    # ---- what to show -------------------------------------------------------------------------
    def set_intervals(self, intervals: list[Interval], xmin: float, xmax: float) -> None:
        self.item.prepareGeometryChange()
        self.intervals = ae.copy_tier(intervals)
        self.xmin, self.xmax = float(xmin), float(xmax)
        self._staged = None
        if self.selected is not None and self.selected >= len(self.intervals):
            self.selected = None
        self.item.update()

    def set_confidence(self, confidence: list[float] | None,
                       flagged: frozenset[int] = frozenset()) -> None:
        """Colour doubtful intervals by confidence (one per interval; None: no colouring) and
        mark the `flagged` ones with a bar along the top."""
        self.confidence = None if confidence is None else [float(c) for c in confidence]
        self.flagged = frozenset(flagged)
        self.item.update()

    def confidence_of(self, index: int) -> float | None:
        """The confidence shown for interval `index`, or None."""
        c = self.confidence
        return c[index] if c is not None and len(c) == len(self.intervals) and \
            0 <= index < len(c) else None

    def set_selected(self, index: int | None) -> None:
        self.selected = index
        self.item.update()

    def set_active(self, active: bool) -> None:
        self.active = bool(active)
        self.item.update()

    def set_hot_boundary(self, t: float | None) -> None:
        """Highlight the boundary at t (the one the keyboard nudges)."""
        self.hot_boundary = t
        self.item.update()

    def set_staged(self, staged: tuple[float, float] | None) -> None:
        """Draw boundary staged[0] at staged[1] (a drag in progress on a linked tier)."""
        self._staged = staged
        self.item.update()

    def is_known(self, label: str) -> bool:
        return self.known_labels is None or label in self.known_labels

    def shown_intervals(self) -> list[Interval]:
        if self._staged is None:
            return self.intervals
        b, t = self._staged
        out = ae.copy_tier(self.intervals)
        for iv in out:
            if abs(iv.end - b) < ae.EPS:
                iv.end = t
            if abs(iv.start - b) < ae.EPS:
                iv.start = t
        return out

    def shown_boundaries(self) -> list[float]:
        return ae.boundary_times(self.shown_intervals(), self.xmin, self.xmax)

    def boundary_view_x(self, t: float) -> float:
        """Where time t is in viewport pixels (for tests and tooltips)."""
        return self.mapFromScene(self.vb.mapViewToScene(QPointF(t, 0.5))).x()

    def view_pos(self, t: float) -> QPointF:
        """Viewport position of time t at the middle of the tier."""
        p = self.mapFromScene(self.vb.mapViewToScene(QPointF(t, 0.5)))
        return QPointF(p.x(), p.y())

    # ---- dragging -----------------------------------------------------------------------------
    def near_boundary(self, t: float) -> float | None:
        return ae.nearest_boundary(self.intervals, t, self.xmin, self.xmax,
                                   max_dist=GRAB_PX * self.vb.pixel_width())

    def begin_drag(self, t: float) -> bool:
        b = self.near_boundary(t)
        if b is None:
            return False
        self._drag = b
        self._lims = ae.boundary_limits(self.intervals, b, self.xmin, self.xmax)
        return True

    def drag_to(self, t: float, finished: bool) -> None:
        if self._drag is None:
            return
        b = self._drag
        if self.snap_fn is not None:
            t = self.snap_fn(t)
        lo, hi = self._lims
        t = float(min(max(t, lo), hi))
        if finished:
            self._drag = None
            self._staged = None
            self.item.update()
            if abs(t - b) > ae.EPS:
                self.sigBoundaryDragFinished.emit(b, t)
            return
        self.set_staged((b, t))
        self.sigBoundaryDragged.emit(b, t)

    @property
    def dragging(self) -> bool:
        return self._drag is not None

    # ---- clicks and labels --------------------------------------------------------------------
    def _clicked(self, t: float, modifiers) -> None:
        i = ae.interval_at(self.intervals, t)
        if i is not None:
            self.sigIntervalClicked.emit(i, t)

    def _double_clicked(self, t: float) -> None:
        i = ae.interval_at(self.intervals, t)
        if i is not None:
            self.sigIntervalDoubleClicked.emit(i)

    def edit_label(self, index: int, completions: list[str] | None = None,
                   check: Callable[[str], str] | None = None) -> None:
        """Open the in-place editor over interval `index`; check(text) returns a warning or ""."""
        iv = self.intervals[index]
        vx0 = max(self.boundary_view_x(max(iv.start, self.view_span()[0])), 0)
        vx1 = min(self.boundary_view_x(min(iv.end, self.view_span()[1])), self.width())
        self.editor.open(index, iv.label, QRectF(vx0, 0, max(vx1 - vx0, 90), self.height()),
                         completions, check)


class LabelEditor(QLineEdit):
    """A line edit over an interval: Enter commits, Esc cancels, unknown labels turn it red."""

    sigCommitted = Signal(int, str)      # index, text

    STYLE = ("QLineEdit {{ background: #0f1115; color: #ffffff; border: 2px solid {c}; "
             "border-radius: 3px; padding: 0 4px; font-size: 11pt; }}")

    def __init__(self, parent):
        super().__init__(parent)
        self.hide()
        self.index = -1
        self.check: Callable[[str], str] | None = None
        self.model = QStringListModel(self)
        self.completer = QCompleter(self.model, self)
        self.completer.setCaseSensitivity(Qt.CaseSensitivity.CaseSensitive)
        self.completer.setCompletionMode(QCompleter.CompletionMode.PopupCompletion)
        self.completer.activated.connect(self._completed)
        self.completer.popup().installEventFilter(self)
        self.textChanged.connect(self._validate)
        self.returnPressed.connect(self.commit)
        self.warning = ""

    def _completed(self, text: str) -> None:
        self.setText(text)
        self.commit()

    def eventFilter(self, obj, event) -> bool:
        """Enter in the completion popup with nothing chosen commits what was typed."""
        if (obj is self.completer.popup() and event.type() == QEvent.Type.KeyPress
                and event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter)
                and not obj.currentIndex().isValid()):
            obj.hide()
            self.commit()
            return True
        return super().eventFilter(obj, event)

    def open(self, index: int, text: str, rect: QRectF, completions: list[str] | None,
             check: Callable[[str], str] | None) -> None:
        self.index, self.check = index, check
        self.model.setStringList(list(completions or []))
        self.setCompleter(self.completer if completions else None)
        w = int(max(rect.width(), 90))
        self.setGeometry(int(rect.x()), 1, w, int(rect.height()) - 2)
        self.setText(text)
        self.selectAll()
        self._validate(text)
        self.show()
        self.raise_()
        self.setFocus()

    def _validate(self, text: str) -> None:
        self.warning = self.check(text) if self.check is not None else ""
        self.setStyleSheet(self.STYLE.format(c="#e63946" if self.warning else "#3d6fd8"))
        self.setToolTip(self.warning)

    def commit(self) -> None:
        if not self.isVisible():
            return
        self.hide()
        self.parentWidget().setFocus()
        self.sigCommitted.emit(self.index, self.text().strip())

    def cancel(self) -> None:
        self.hide()
        self.parentWidget().setFocus()

    def event(self, event) -> bool:
        """While typing, plain keys (Enter, Esc, Space, letters, arrows) are the editor's, not
        the workspace's single-key shortcuts."""
        if event.type() == QEvent.Type.ShortcutOverride and not (
                event.modifiers() & (Qt.KeyboardModifier.ControlModifier
                                     | Qt.KeyboardModifier.AltModifier)):
            event.accept()
            return True
        return super().event(event)

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_Escape:
            self.cancel()
            event.accept()
            return
        if event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            popup = self.completer.popup()
            if popup.isVisible():         # QLineEdit leaves Enter to a visible popup
                index = popup.currentIndex()
                popup.hide()
                if index.isValid():
                    self.setText(str(index.data()))
            event.accept()
            self.commit()
            return
        super().keyPressEvent(event)

    def focusOutEvent(self, event) -> None:
        super().focusOutEvent(event)
        popup = self.completer.popup()
        if self.isVisible() and not (popup is not None and popup.isVisible()):
            self.cancel()
