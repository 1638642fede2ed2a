"""A translucent panel over a window listing the keyboard shortcuts (F1 or ? toggles it)."""
from __future__ import annotations

import itertools
from dataclasses import dataclass

from PySide6.QtCore import QEvent, QObject, QRectF, Qt
from PySide6.QtGui import QColor, QFont, QFontMetrics, QPainter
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

    # ---- layout: measured, so every key and description fits ------------------------------------
    def layout(self) -> "HelpLayout":
        """Where everything goes at the current size: the largest font whose columns fit (long
        descriptions wrap onto a second line); else the layout that overflows least."""
        avail_w, avail_h = max(self.width() - 20, 100), max(self.height() - 20, 100)
        best, best_over = None, float("inf")
        for size, wrap in itertools.product(FONT_SIZES, WRAP_CHARS):
            key_font, text_font = _fonts(size)
            kfm, tfm = QFontMetrics(key_font), QFontMetrics(text_font)
            rows = [(k, a) for _, rs in self._sections for k, a in rs]
            key_w = min(max((kfm.horizontalAdvance(k) for k, _ in rows), default=40) + 18,
                        kfm.averageCharWidth() * KEY_WRAP_CHARS)
            widest = max((tfm.horizontalAdvance(a) for _, a in rows), default=80) + 8
            text_w = min(widest, tfm.averageCharWidth() * wrap)
            title_w = max((kfm.horizontalAdvance(t) for t, _ in self._sections), default=0) + 70
            col_w = PAD + max(key_w + GAP + text_w, title_w) + PAD
            ls = max(_wrap_step(kfm), _wrap_step(tfm))      # what each wrapped line adds
            items: list[tuple[str, str, str, int]] = []
            for title, rs in self._sections:
                items.append(("title", title, "", 1))
                for k, a in rs:
                    text_h = tfm.boundingRect(0, 0, int(text_w), 10000,
                                              int(Qt.TextFlag.TextWordWrap), a).height()
                    key_h = kfm.boundingRect(0, 0, int(key_w) - 8, 10000,
                                             int(Qt.TextFlag.TextWordWrap), k).height()
                    lines = max(round(text_h / tfm.lineSpacing()), round(key_h / kfm.lineSpacing()))
                    items.append(("row", k, a, max(1, lines)))
            for lh, cols in itertools.product(
                    (max(kfm.height(), tfm.height()) + pad for pad in ROW_PADDING),
                    range(1, MAX_COLUMNS + 1)):
                columns = _split(items, cols)
                h = max(_height(c, lh, ls) for c in columns) + HEAD + FOOT
                w = col_w * len(columns)
                lay = HelpLayout(size, columns, key_w, text_w, col_w, lh, w, h, ls)
                if w <= avail_w and h <= avail_h:
                    return lay
                over = max(w / avail_w, h / avail_h)
                if over < best_over:
                    best, best_over = lay, over
        return best

    def paintEvent(self, event) -> None:
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), QColor(8, 9, 12, 200))
        lay = self.layout()
        key_font, text_font = _fonts(lay.font_size)
        title_font = QFont(key_font)
        title_font.setPointSizeF(lay.font_size + 2.5)
        w, h = min(lay.width, self.width() - 4), min(lay.height, self.height() - 4)
        box = QRectF((self.width() - w) / 2, max(2, (self.height() - h) / 2), w, h)
        p.setPen(QColor("#3a3f4b"))
        p.setBrush(QColor("#1d2026"))
        p.drawRoundedRect(box, 8, 8)
        p.setFont(title_font)
        p.setPen(QColor("#ffffff"))
        p.drawText(QRectF(box.left(), box.top() + 8, w, 28), Qt.AlignmentFlag.AlignCenter,
                   "Keyboard shortcuts")
        kfm, tfm = QFontMetrics(key_font), QFontMetrics(text_font)
        lh = lay.line_height
        for c, column in enumerate(lay.columns):
            left = box.left() + c * lay.column_width + PAD
            y = box.top() + HEAD
            for kind, key, action, lines in column:
                if kind == "title":
                    y += lh * 0.6
                    p.setFont(key_font)
                    p.setPen(QColor("#8ab4f8"))
                    p.drawText(QRectF(left, y, lay.column_width - 2 * PAD, lh),
                               Qt.AlignmentFlag.AlignVCenter, key)
                    y += lh
                    continue
                row_h = lay.row_height(lines)
                kr = QRectF(left, y + 2, lay.key_width, row_h - 4)   # a long key wraps
                p.setPen(Qt.PenStyle.NoPen)
                p.setBrush(QColor("#2c313a"))
                p.drawRoundedRect(kr, 4, 4)
                p.setFont(key_font)
                p.setPen(QColor("#ffd166"))
                p.drawText(kr.adjusted(4, 0, -4, 0),
                           int(Qt.AlignmentFlag.AlignCenter | Qt.TextFlag.TextWordWrap), key)
                p.setFont(text_font)
                p.setPen(QColor("#e8eaed"))
                tr = QRectF(left + lay.key_width + GAP, y + 2, lay.text_width, row_h - 4)
                p.drawText(tr, int(Qt.AlignmentFlag.AlignVCenter | Qt.TextFlag.TextWordWrap),
                           action)
                y += row_h
        p.setFont(text_font)
        p.setPen(QColor("#8a8f98"))
        p.drawText(QRectF(box.left(), box.bottom() - 26, w, 20), Qt.AlignmentFlag.AlignCenter,
                   "F1, ? or Esc closes this")
        p.end()


FONT_SIZES = (10.5, 9.5, 8.5, 7.5)
"""Point sizes tried, largest first, until the shortcuts fit the window."""
MAX_COLUMNS = 4
ROW_PADDING = (7, 5)
"""Pixels added to a row's text height, roomy first, tighter when the window is small."""
WRAP_CHARS, KEY_WRAP_CHARS = (44, 30), 22
"""Descriptions (keys) longer than about this many characters wrap onto another line."""
PAD, GAP, HEAD, FOOT = 16, 12, 36, 30
"""Pixels: column padding, between key and description, above the rows and below them."""


@dataclass
class HelpLayout:
    """The overlay's measured layout: font size, columns of items, widths, line height, box."""

    font_size: float
    columns: list[list[tuple[str, str, str, int]]]   # (kind, key or title, action, lines)
    key_width: float
    text_width: float
    column_width: float
    line_height: float
    width: float
    height: float
    line_spacing: float = 0.0       # what each wrapped line adds to a row

    def row_height(self, lines: int) -> float:
        """Pixels of a row whose key or description takes `lines` lines."""
        return self.line_height + (max(lines, 1) - 1) * self.line_spacing

    def fits(self, width: int, height: int) -> bool:
        """True when the whole box fits a widget of that size."""
        return self.width <= width and self.height <= height


def _wrap_step(fm: QFontMetrics) -> int:
    """Pixels a second line adds to wrapped text, as drawText lays it out."""
    one = fm.boundingRect(0, 0, 1000, 1000, int(Qt.TextFlag.TextWordWrap), "Xg").height()
    two = fm.boundingRect(0, 0, 1000, 1000, int(Qt.TextFlag.TextWordWrap), "Xg\nXg").height()
    return two - one


def _fonts(size: float) -> tuple[QFont, QFont]:
    key_font, text_font = QFont(), QFont()
    key_font.setPointSizeF(size)
    key_font.setBold(True)
    text_font.setPointSizeF(size)
    return key_font, text_font


def _height(column: list[tuple[str, str, str, int]], lh: float, ls: float = 0.0) -> float:
    return sum(lh * 1.6 if kind == "title" else lh + (lines - 1) * (ls or lh)
               for kind, _, _, lines in column)


def _split(items: list[tuple[str, str, str, int]], cols: int
           ) -> list[list[tuple[str, str, str, int]]]:
    """Items into at most `cols` columns of about equal height; a title never ends a column,
    and a section continued in the next column repeats its title there."""
    if cols <= 1:
        return [list(items)]
    target = _height(items, 1.0) / cols
    columns: list[list[tuple[str, str, str, int]]] = [[]]
    title = None
    for item in items:
        if item[0] == "title":
            title = item
        col = columns[-1]
        if len(columns) < cols and col and _height(col + [item], 1.0) > target * 1.02:
            if col[-1][0] == "title":          # never end a column with a title
                columns.append([col.pop()])
            elif item[0] == "title" or title is None:
                columns.append([])
            else:
                columns.append([("title", title[1] + " (cont.)", "", 1)])
        columns[-1].append(item)
    return [c for c in columns if c]
