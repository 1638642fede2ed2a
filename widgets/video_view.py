"""A video frame with the tracked markers drawn over it: zoom (wheel), pan (drag), drag a marker.

The view owns no data: `set_image()` and `set_markers()` give it what to show. Dragging emits
`sigMarkerDragged` while the button is held (the caller stages it) and `sigMarkerDragFinished`
once on release (the caller commits one undo step).
"""
from __future__ import annotations

import math

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetrics, QImage, QPainter, QPen, QPixmap
from PySide6.QtWidgets import (QGraphicsItem, QGraphicsPixmapItem, QGraphicsScene, QGraphicsView,
                               QStyleOptionGraphicsItem, QWidget)

MARKER_COLOURS = ("#4cc9f0", "#f72585", "#ffd166", "#06d6a0", "#ff8c42", "#b388ff",
                  "#90be6d", "#f9c74f")
STATUS_COLOURS = {0: "#5b8def", 1: "#e63946", 2: "#2ec27e", 3: "#f4a261", 4: "#555a64"}
"""Colour of each PointStatus value: auto, flagged, corrected, interpolated, missing."""

HIT_RADIUS_PX = 12.0
LABEL_PLACES = ((1, 0), (-1, 0), (1, -12), (1, 12), (-1, -12), (-1, 12), (0, -18), (0, 18))
"""Where else a label may go, tried in order, when its own place covers another label."""
LABEL_PLACEMENT = {"left": (-1, 0), "top": (1, -9), "bottom": (1, 9)}
"""Where a marker's label goes so that the lip labels do not cover each other: (side, dy px)."""


def marker_colour(i: int) -> QColor:
    return QColor(MARKER_COLOURS[i % len(MARKER_COLOURS)])


def bgr_to_qimage(img: np.ndarray) -> QImage:
    """A QImage copy of a BGR (or grey) uint8 frame."""
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    if img.ndim == 2:
        return QImage(img.data, w, h, img.strides[0], QImage.Format.Format_Grayscale8).copy()
    return QImage(img.data, w, h, img.strides[0], QImage.Format.Format_BGR888).copy()


class MarkerItem(QGraphicsItem):
    """One marker: a ring in the marker's colour, its status, and its label; constant screen size."""

    def __init__(self, index: int, name: str):
        super().__init__()
        self.index, self.name = index, name
        self.side, self.dy = LABEL_PLACEMENT.get(name, (1, 0))
        self.compact = False      # number only: set by the view where labels would collide
        self.status = 0
        self.selected = False
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations, True)
        self.setZValue(10)
        self._font = QFont()
        self._font.setPointSizeF(9.0)
        self._font.setBold(True)

    def boundingRect(self) -> QRectF:
        return QRectF(-130, -40, 260, 80)

    @property
    def radius(self) -> float:
        return 7.0 if self.selected else 5.0

    def label_text(self) -> str:
        """The label: number and name, or only the number where the full one would cover another."""
        if self.compact:
            return f"{self.index + 1}" + ("!" if self.status == 1 else "")
        return f"{self.index + 1} {self.name}" + ("  !" if self.status == 1 else "")

    def label_box(self, place: tuple[int, float] | None = None, compact: bool | None = None
                  ) -> QRectF:
        """The label's backing box in screen pixels around the marker, for a (side, dy) place."""
        side, dy = place if place is not None else (self.side, self.dy)
        old = self.compact
        if compact is not None:
            self.compact = compact
        fm = QFontMetrics(self._font)
        text = self.label_text()
        self.compact = old
        tw, th = fm.horizontalAdvance(text), fm.height()
        r = self.radius
        if side == 0:                       # centred above (dy < 0) or below the marker
            return QRectF(-(tw + 8) / 2, dy - th / 2 - 1, tw + 8, th + 2)
        x0 = r + 5 if side > 0 else -(r + 5) - (tw + 8)
        return QRectF(x0, dy - th / 2 - 1, tw + 8, th + 2)

    def paint(self, painter: QPainter, option: QStyleOptionGraphicsItem, widget=None) -> None:
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        colour = marker_colour(self.index)
        r = 7.0 if self.selected else 5.0
        if self.selected:
            painter.setPen(QPen(QColor(255, 255, 255, 230), 3.0))
            painter.setBrush(Qt.BrushStyle.NoBrush)
            painter.drawEllipse(QPointF(0, 0), r + 4, r + 4)
        ring = QColor(STATUS_COLOURS.get(self.status, "#ffffff"))
        pen = QPen(ring, 2.0)
        if self.status == 3:   # interpolated: dashed
            pen.setStyle(Qt.PenStyle.DashLine)
        painter.setPen(pen)
        fill = QColor(colour)
        fill.setAlpha(200)
        painter.setBrush(QBrush(fill))
        painter.drawEllipse(QPointF(0, 0), r, r)
        painter.setPen(QPen(QColor(0, 0, 0), 1.0))
        painter.drawLine(QPointF(-1.5, 0), QPointF(1.5, 0))
        painter.drawLine(QPointF(0, -1.5), QPointF(0, 1.5))
        # label with a dark backing so it reads on any frame
        text = self.label_text()
        box = self.label_box()
        painter.setFont(self._font)
        painter.setPen(Qt.PenStyle.NoPen)
        painter.setBrush(QColor(15, 17, 21, 190 if self.selected else 150))
        painter.drawRoundedRect(box, 3, 3)
        painter.setPen(QColor("#ffffff") if self.selected else colour.lighter(125))
        painter.drawText(box.adjusted(4, 0, 0, 0), Qt.AlignmentFlag.AlignVCenter, text)


class VideoView(QGraphicsView):
    """Frame + marker overlay. Wheel zooms at the cursor, dragging the background pans."""

    sigMarkerClicked = Signal(int)                    # marker index pressed
    sigMarkerDragged = Signal(int, float, float)      # marker index, x, y (image px) while held
    sigMarkerDragFinished = Signal(int, float, float) # marker index, x, y on release (moved)
    sigPlaceRequested = Signal(float, float)          # x, y (image px) Ctrl+clicked on the frame
    sigZoomChanged = Signal(float)                    # view scale (screen px per image px)

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setScene(QGraphicsScene(self))
        self.setRenderHints(QPainter.RenderHint.Antialiasing
                            | QPainter.RenderHint.SmoothPixmapTransform)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setViewportUpdateMode(QGraphicsView.ViewportUpdateMode.SmartViewportUpdate)
        self.setBackgroundBrush(QColor("#101216"))
        self.setFrameShape(QGraphicsView.Shape.NoFrame)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setMinimumSize(200, 150)
        self._pixmap = QGraphicsPixmapItem()
        self._pixmap.setOffset(-0.5, -0.5)   # pixel centres at integer coordinates (OpenCV)
        self._pixmap.setTransformationMode(Qt.TransformationMode.FastTransformation)
        self.scene().addItem(self._pixmap)
        self._size: tuple[int, int] = (640, 480)
        self._markers: list[MarkerItem] = []
        self._xy = np.zeros((0, 2))
        self._selected = -1
        self._placeholder = ""
        self._hud: list[str] = []
        self._user_zoomed = False
        self._fit_rect: QRectF | None = None   # what fit_markers showed; kept in view on resize
        self._drag: int | None = None
        self._drag_moved = False
        self._pan_from: QPointF | None = None
        self._set_scene_rect()

    # ---- what to show -------------------------------------------------------------------------
    def set_image(self, img: np.ndarray | None, size: tuple[int, int] | None = None,
                  placeholder: str = "") -> None:
        """Show a BGR frame; None shows an empty canvas of `size` with a placeholder text."""
        if img is not None:
            h, w = img.shape[:2]
            self._pixmap.setPixmap(QPixmap.fromImage(bgr_to_qimage(img)))
            self._placeholder = ""
        else:
            w, h = size or self._size
            pm = QPixmap(max(1, int(w)), max(1, int(h)))
            pm.fill(QColor("#1b1e24"))
            self._pixmap.setPixmap(pm)
            self._placeholder = placeholder
        if (int(w), int(h)) != self._size:
            self._size = (int(w), int(h))
            self._set_scene_rect()
            if not self._user_zoomed:
                self.fit()
        self.viewport().update()

    def set_markers(self, names: tuple[str, ...], xy: np.ndarray, status: np.ndarray) -> None:
        """Marker positions (M, 2) in image pixels (NaN hides one) and their PointStatus values."""
        if [m.name for m in self._markers] != list(names):
            for m in self._markers:
                self.scene().removeItem(m)
            self._markers = [MarkerItem(i, n) for i, n in enumerate(names)]
            for m in self._markers:
                self.scene().addItem(m)
        self._xy = np.asarray(xy, dtype=float).reshape(len(names), 2).copy()
        for i, m in enumerate(self._markers):
            if self._drag == i:
                continue      # the item follows the mouse until release
            x, y = self._xy[i]
            visible = bool(np.isfinite(x) and np.isfinite(y))
            m.setVisible(visible)
            if visible:
                m.setPos(float(x), float(y))
            m.status = int(status[i])
            m.selected = i == self._selected
            m.update()
        self._layout_labels()

    def _layout_labels(self) -> None:
        """Give each visible marker's label a place where it covers no other label or marker:
        its own place first, then the others of LABEL_PLACES; else only its number."""
        shown = [m for m in self._markers if m.isVisible()]
        centres = {m.index: self.mapFromScene(m.pos()) for m in shown}
        rings = [QRectF(c.x() - 9, c.y() - 9, 18, 18) for c in centres.values()]
        placed: list[QRectF] = []
        order = sorted(shown, key=lambda m: (not m.selected, m.index))
        for m in order:
            c = centres[m.index]
            own = LABEL_PLACEMENT.get(m.name, (1, 0))
            choice = None
            for compact in (False, True):
                for place in (own,) + LABEL_PLACES:
                    box = m.label_box(place, compact).translated(c.x(), c.y())
                    if not any(box.intersects(b) for b in placed + rings):
                        choice = (place, compact, box)
                        break
                if choice is not None:
                    break
            if choice is None:
                choice = (own, True, m.label_box(own, True).translated(c.x(), c.y()))
            (m.side, m.dy), m.compact, box = choice[0], choice[1], choice[2]
            placed.append(box)
            m.update()

    def label_boxes(self) -> dict[int, QRectF]:
        """Each visible marker's label box in viewport pixels (tests: they must not overlap)."""
        out = {}
        for m in self._markers:
            if m.isVisible():
                c = self.mapFromScene(m.pos())
                out[m.index] = m.label_box().translated(c.x(), c.y())
        return out

    def set_selected(self, index: int) -> None:
        """Highlight marker `index` (-1: none)."""
        self._selected = int(index)
        for m in self._markers:
            sel = m.index == self._selected
            if m.selected != sel:
                m.selected = sel
                m.setZValue(11 if sel else 10)
                m.update()
        self._layout_labels()

    def set_hud(self, lines: list[str]) -> None:
        """A few lines of text shown in the top-left corner (frame, time, status)."""
        self._hud = list(lines)
        self.viewport().update()

    def marker_pos(self, index: int) -> tuple[float, float]:
        """Where marker `index` is drawn now (image pixels)."""
        p = self._markers[index].pos()
        return (p.x(), p.y())

    def marker_view_pos(self, index: int):
        """Where marker `index` is drawn in viewport coordinates (for tests and tooltips)."""
        return self.mapFromScene(self._markers[index].pos())

    # ---- zoom and pan -------------------------------------------------------------------------
    def _set_scene_rect(self) -> None:
        w, h = self._size
        self.setSceneRect(QRectF(-w, -h, 3 * w, 3 * h))

    def image_rect(self) -> QRectF:
        w, h = self._size
        return QRectF(-0.5, -0.5, w, h)

    def fit(self) -> None:
        """Show the whole frame."""
        self.fitInView(self.image_rect(), Qt.AspectRatioMode.KeepAspectRatio)
        self._user_zoomed = False
        self._fit_rect = None
        self._layout_labels()
        self.sigZoomChanged.emit(self.zoom)

    def fit_markers(self, margin: float = 1.4) -> None:
        """Zoom to the markers shown (with `margin` × their extent around them), else the frame."""
        xy = self._xy[np.isfinite(self._xy).all(axis=1)] if len(self._xy) else self._xy
        if len(xy) < 2:
            self.fit()
            return
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        c = (lo + hi) / 2
        w, h = self._size
        half = max((hi - lo).max() * margin, min(w, h) * 0.18)
        rect = QRectF(c[0] - half, c[1] - half, 2 * half, 2 * half).intersected(self.image_rect())
        self.fitInView(rect, Qt.AspectRatioMode.KeepAspectRatio)
        self._user_zoomed = True
        self._fit_rect = rect
        self._layout_labels()
        self.sigZoomChanged.emit(self.zoom)

    @property
    def zoom(self) -> float:
        return float(self.transform().m11())

    def zoom_by(self, factor: float) -> None:
        new = min(max(self.zoom * factor, 0.05), 40.0)
        f = new / self.zoom if self.zoom else 1.0
        self.scale(f, f)
        self._user_zoomed = True
        self._fit_rect = None
        self._layout_labels()
        self.sigZoomChanged.emit(self.zoom)

    def centre_on(self, x: float, y: float) -> None:
        self.centerOn(QPointF(x, y))

    def wheelEvent(self, event) -> None:
        steps = event.angleDelta().y() / 120.0
        if steps:
            self.zoom_by(1.25 ** steps)
        event.accept()

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if not self._user_zoomed:
            self.fit()
        elif self._fit_rect is not None:      # zoomed to the markers, not by hand: keep them
            self.fitInView(self._fit_rect, Qt.AspectRatioMode.KeepAspectRatio)
            self._layout_labels()
        else:
            self._layout_labels()

    def mouseDoubleClickEvent(self, event) -> None:
        if self._hit(event.position()) is None:
            self.fit()
        event.accept()

    # ---- dragging -----------------------------------------------------------------------------
    def _hit(self, pos: QPointF) -> int | None:
        best, best_d = None, HIT_RADIUS_PX
        for m in self._markers:
            if not m.isVisible():
                continue
            p = self.mapFromScene(m.pos())
            d = math.hypot(p.x() - pos.x(), p.y() - pos.y())
            if d <= best_d or (d == best_d and m.index == self._selected):
                best, best_d = m.index, d
        return best

    def mousePressEvent(self, event) -> None:
        pos = event.position()
        if (event.button() == Qt.MouseButton.LeftButton
                and event.modifiers() & Qt.KeyboardModifier.ControlModifier):
            p = self.mapToScene(pos.toPoint())
            self.sigPlaceRequested.emit(p.x(), p.y())
            event.accept()
            return
        if event.button() == Qt.MouseButton.LeftButton:
            hit = self._hit(pos)
            if hit is not None:
                self._drag, self._drag_moved = hit, False
                self._drag_offset = self.mapToScene(pos.toPoint()) - self._markers[hit].pos()
                self.sigMarkerClicked.emit(hit)
                event.accept()
                return
        if event.button() in (Qt.MouseButton.LeftButton, Qt.MouseButton.MiddleButton):
            self._pan_from = pos
            self.viewport().setCursor(Qt.CursorShape.ClosedHandCursor)
            event.accept()
            return
        super().mousePressEvent(event)

    def mouseMoveEvent(self, event) -> None:
        pos = event.position()
        if self._drag is not None:
            p = self.mapToScene(pos.toPoint()) - self._drag_offset
            self._markers[self._drag].setPos(p)
            self._drag_moved = True
            self.sigMarkerDragged.emit(self._drag, p.x(), p.y())
            event.accept()
            return
        if self._pan_from is not None:
            d = pos - self._pan_from
            self._pan_from = pos
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - int(d.x()))
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - int(d.y()))
            self._user_zoomed = True
            self._fit_rect = None            # panned by hand: stays where the user put it
            event.accept()
            return
        super().mouseMoveEvent(event)

    def mouseReleaseEvent(self, event) -> None:
        if self._drag is not None:
            idx, moved = self._drag, self._drag_moved
            p = self._markers[idx].pos()
            self._drag = None
            if moved:
                self.sigMarkerDragFinished.emit(idx, p.x(), p.y())
            event.accept()
            return
        if self._pan_from is not None:
            self._pan_from = None
            self.viewport().unsetCursor()
            event.accept()
            return
        super().mouseReleaseEvent(event)

    @property
    def dragging(self) -> bool:
        return self._drag is not None

    # ---- overlay text -------------------------------------------------------------------------
    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:
        super().drawForeground(painter, rect)
        if not self._hud and not self._placeholder:
            return
        painter.save()
        painter.resetTransform()
        font = QFont()
        font.setPointSizeF(10.0)
        painter.setFont(font)
        fm = painter.fontMetrics()
        if self._placeholder:
            vr = QRectF(self.viewport().rect())
            big = QFont(font)
            big.setPointSizeF(14.0)
            painter.setFont(big)
            painter.setPen(QColor("#c8ccd4"))
            painter.drawText(vr, Qt.AlignmentFlag.AlignCenter, self._placeholder)
            painter.setFont(font)
        if self._hud:
            lh = fm.height() + 2
            w = max(fm.horizontalAdvance(t) for t in self._hud) + 16
            box = QRectF(8, 8, w, lh * len(self._hud) + 8)
            painter.setPen(Qt.PenStyle.NoPen)
            painter.setBrush(QColor(10, 12, 16, 185))
            painter.drawRoundedRect(box, 4, 4)
            painter.setPen(QColor("#e8eaed"))
            for k, t in enumerate(self._hud):
                painter.drawText(QPointF(16, 12 + fm.ascent() + k * lh), t)
        painter.restore()
