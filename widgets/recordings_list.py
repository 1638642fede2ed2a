"""The project's recordings with their status: tracked, % flagged / corrected, aligned, in the DB."""
from __future__ import annotations

from dataclasses import dataclass

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QAbstractItemView, QTreeWidget, QTreeWidgetItem, QWidget

COLUMNS = ("recording", "frames", "tracked", "flag %", "corr %", "aligned", "in DB")
TIPS = ("recording id", "frames in the track", "has a marker track",
        "% of frames to review (flagged, interpolated or missing points)", "% of frames with a corrected point",
        "has a phone alignment", "its trivisemes are in the viseme database")


@dataclass
class RecordingRow:
    """What the list shows for one recording."""

    id: str
    n_frames: int = 0
    tracked: bool = False
    pct_flagged: float = 0.0        # % of frames with at least one flagged point
    pct_corrected: float = 0.0      # % of frames with at least one corrected point
    aligned: bool = False
    in_db: bool = False
    media_missing: bool = False
    has_video: bool = True


def _mark(flag: bool) -> str:
    return "✓" if flag else "–"


class RecordingsList(QTreeWidget):
    """One row per recording; selecting one emits sigRecordingSelected(id). Owns no data."""

    sigRecordingSelected = Signal(str)    # recording id the user picked

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setColumnCount(len(COLUMNS))
        self.setHeaderLabels(list(COLUMNS))
        self.setRootIsDecorated(False)
        self.setUniformRowHeights(True)
        self.setAlternatingRowColors(True)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.setSortingEnabled(False)
        self.header().setStretchLastSection(False)
        self.setColumnWidth(0, 112)
        for c, w in enumerate((52, 52, 50, 50, 54, 44), start=1):
            self.setColumnWidth(c, w)
        for c, tip in enumerate(TIPS):
            self.headerItem().setToolTip(c, tip)
        self._ids: list[str] = []
        self.currentItemChanged.connect(self._changed)

    def set_rows(self, rows: list[RecordingRow], current: str | None = None) -> None:
        """Replace the rows, keeping `current` selected (no signal)."""
        self.blockSignals(True)
        self.clear()
        self._ids = [r.id for r in rows]
        for r in rows:
            it = QTreeWidgetItem([
                r.id, str(r.n_frames) if r.n_frames else "",
                _mark(r.tracked),
                f"{r.pct_flagged:.0f}" if r.tracked else "",
                f"{r.pct_corrected:.0f}" if r.tracked else "",
                _mark(r.aligned), _mark(r.in_db)])
            it.setData(0, Qt.ItemDataRole.UserRole, r.id)
            for c in range(1, len(COLUMNS)):
                it.setTextAlignment(c, Qt.AlignmentFlag.AlignCenter)
            if r.media_missing:
                it.setText(0, f"⚠ {r.id}")
                it.setForeground(0, QColor("#ff9f43"))
                it.setToolTip(0, "Media missing: the video file was not found; tracks and corrections are kept. "
                                 "Use File ▸ Relink media to point to it.")
            if r.tracked and r.pct_flagged > 0:
                it.setForeground(3, QColor("#ff7b86"))
            if r.tracked and r.pct_corrected > 0:
                it.setForeground(4, QColor("#5fd38d"))
            self.addTopLevelItem(it)
        if current in self._ids:
            self.setCurrentItem(self.topLevelItem(self._ids.index(current)))
        self.blockSignals(False)

    @property
    def ids(self) -> list[str]:
        return list(self._ids)

    def row_text(self, rec_id: str) -> list[str]:
        it = self.topLevelItem(self._ids.index(rec_id))
        return [it.text(c) for c in range(len(COLUMNS))]

    def select(self, rec_id: str | None) -> None:
        """Select `rec_id` without emitting."""
        self.blockSignals(True)
        if rec_id in self._ids:
            self.setCurrentItem(self.topLevelItem(self._ids.index(rec_id)))
        else:
            self.clearSelection()
        self.blockSignals(False)

    def _changed(self, item, _previous) -> None:
        if item is not None:
            self.sigRecordingSelected.emit(str(item.data(0, Qt.ItemDataRole.UserRole)))
