"""A translucent panel over a window listing the keyboard shortcuts (F1 or ? toggles it)."""
from __future__ import annotations

from PySide6.QtCore import QEvent, QObject, QRectF, Qt
from PySide6.QtGui import QColor, QFont, QPainter
from PySide6.QtWidgets import QWidget


class HelpOverlay(QWidget):
    """Covers its parent; shows (key, action) rows grouped under titles. Click or Esc hides it."""

    def __init__(self, parent: QWidget):
        super().__init__(parent)
        self.setAttribute(Qt.WidgetAttribute.WA_StyledBackground, False)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self._sections: list[tuple[str, list[tuple[str, str]]]] = []
        parent.installEventFilter(self)
        self.hide()

    def set_sections(self, sections: list[tuple[str, list[tuple[str, str]]]]) -> None:
        """[(title, [(key, action), ...]), ...]"""
        self._sections = list(sections)
        self.update()

    @property
    def rows(self) -> list[tuple[str, str]]:
        return [r for _, rows in self._sections for r in rows]

    def toggle(self) -> None:
        if self.isVisible():
            self.hide()
        else:
            self.resize(self.parentWidget().size())
            self.raise_()
            self.show()
            self.setFocus()

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is self.parentWidget() and event.type() == QEvent.Type.Resize:
            self.resize(self.parentWidget().size())
        return False

    def keyPressEvent(self, event) -> None:
        if event.key() in (Qt.Key.Key_Escape, Qt.Key.Key_F1, Qt.Key.Key_Question):
            self.hide()
            event.accept()
            return
        super().keyPressEvent(event)

    def mousePressEvent(self, event) -> None:
        self.hide()
        event.accept()

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), QColor(8, 9, 12, 200))
        title_font, key_font, text_font = QFont(), QFont(), QFont()
        title_font.setPointSizeF(13)
        title_font.setBold(True)
        key_font.setPointSizeF(10.5)
        key_font.setBold(True)
        text_font.setPointSizeF(10.5)
        lh, col_w = 24, 520
        heights = [(len(r) + 1.6) * lh for _, r in self._sections]
        one_col = sum(heights) + 70
        cols = 2 if one_col > self.height() - 20 and len(self._sections) > 1 else 1
        # sections go into the first column until it holds about half of them
        split = len(self._sections)
        if cols == 2:
            acc, half = 0.0, sum(heights) / 2
            for k, h in enumerate(heights):
                if acc + h / 2 > half and k > 0:
                    split = k
                    break
                acc += h
        groups = [self._sections[:split], self._sections[split:]] if cols == 2 else [self._sections]
        h = max(sum((len(r) + 1.6) * lh for _, r in g) for g in groups) + 70
        w = col_w * cols
        box = QRectF((self.width() - w) / 2, max(10, (self.height() - h) / 2), w, h)
        p.setPen(QColor("#3a3f4b"))
        p.setBrush(QColor("#1d2026"))
        p.drawRoundedRect(box, 8, 8)
        p.setFont(title_font)
        p.setPen(QColor("#ffffff"))
        p.drawText(QRectF(box.left(), box.top() + 8, w, 28), Qt.AlignmentFlag.AlignCenter,
                   "Keyboard shortcuts")
        for c, group in enumerate(groups):
            left = box.left() + c * col_w
            y = box.top() + 34
            for title, rows in group:
                y += lh * 0.6
                p.setFont(key_font)
                p.setPen(QColor("#8ab4f8"))
                p.drawText(QRectF(left + 24, y, col_w - 48, lh), Qt.AlignmentFlag.AlignVCenter,
                           title)
                y += lh
                for key, action in rows:
                    kr = QRectF(left + 24, y + 2, 170, lh - 4)
                    p.setPen(Qt.PenStyle.NoPen)
                    p.setBrush(QColor("#2c313a"))
                    p.drawRoundedRect(kr, 4, 4)
                    p.setFont(key_font)
                    p.setPen(QColor("#ffd166"))
                    p.drawText(kr, Qt.AlignmentFlag.AlignCenter, key)
                    p.setFont(text_font)
                    p.setPen(QColor("#e8eaed"))
                    p.drawText(QRectF(left + 210, y, col_w - 230, lh),
                               Qt.AlignmentFlag.AlignVCenter, action)
                    y += lh
        p.setFont(text_font)
        p.setPen(QColor("#8a8f98"))
        p.drawText(QRectF(box.left(), box.bottom() - 26, w, 20), Qt.AlignmentFlag.AlignCenter,
                   "F1, ? or Esc closes this")
        p.end()
