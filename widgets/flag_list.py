"""The flagged frames with their reasons; clicking one asks to jump there."""
from __future__ import annotations

from dataclasses import dataclass

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QAbstractItemView, QTreeWidget, QTreeWidgetItem, QWidget


@dataclass
class FlagRow:
    """One flagged frame as the list shows it."""

    frame: int
    time: float
    markers: tuple[str, ...]
    reasons: tuple[str, ...]


def reason_text(reasons) -> str:
    """The reasons as the list shows them, one a line, words spaced ("extra detection"); a
    marker's reasons ("top: jump, occlusion") follow its name, indented, one a line."""
    lines = []
    for r in reasons:
        who, sep, what = r.replace("_", " ").rpartition(": ")
        items = what.split(", ")
        lines += ([f"{who}:"] + [f"  {m}" for m in items]) if sep else items
    return "\n".join(lines) or "flagged"


class FlagList(QTreeWidget):
    """Rows of flagged frames (frame, time, markers, reasons); owns no data (set_rows)."""

    sigFrameRequested = Signal(int)     # frame of the row the user activated

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setColumnCount(4)
        self.setHeaderLabels(["frame", "time", "markers", "reason"])
        self.setRootIsDecorated(False)
        self.setUniformRowHeights(False)     # one line per reason: a row grows, nothing is cut
        self.setWordWrap(True)
        self.setAlternatingRowColors(True)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.header().setStretchLastSection(True)
        fm = self.header().fontMetrics()
        for c, text in enumerate(("frame", "0.00", "markers")):   # as narrow as they can read
            self.setColumnWidth(c, fm.horizontalAdvance(text) + 14)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self._frames: list[int] = []
        self.itemClicked.connect(self._activated)
        self.itemActivated.connect(self._activated)

    def set_rows(self, rows: list[FlagRow]) -> None:
        self.blockSignals(True)
        self.clear()
        self._frames = [r.frame for r in rows]
        for r in rows:
            it = QTreeWidgetItem([str(r.frame + 1), f"{r.time:.2f}", ", ".join(r.markers),
                                  reason_text(r.reasons)])
            it.setData(0, Qt.ItemDataRole.UserRole, r.frame)
            it.setForeground(0, QColor("#ff7b86"))
            it.setToolTip(3, "\n".join(r.reasons))
            it.setToolTip(2, ", ".join(r.markers))
            self.addTopLevelItem(it)
        self.blockSignals(False)

    @property
    def frames(self) -> list[int]:
        return list(self._frames)

    def set_frame(self, frame: int) -> None:
        """Select the row of `frame` if it is flagged (no signal)."""
        self.blockSignals(True)
        self.clearSelection()
        if frame in self._frames:
            it = self.topLevelItem(self._frames.index(frame))
            it.setSelected(True)
            self.scrollToItem(it)
        self.blockSignals(False)

    def _activated(self, item: QTreeWidgetItem, column: int = 0) -> None:
        self.sigFrameRequested.emit(int(item.data(0, Qt.ItemDataRole.UserRole)))
