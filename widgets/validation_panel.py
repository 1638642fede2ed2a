"""The list of an alignment's problems (gaps, overlaps, unknown labels, implausible durations);
clicking one asks to jump there."""
from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QLabel, QTreeWidget, QTreeWidgetItem, QVBoxLayout, QWidget

SEVERITY_COLOURS = {"error": QColor("#ff6b6b"), "warning": QColor("#f4a261")}
KIND_NAMES = {"gap": "gap", "overlap": "overlap", "unknown_label": "unknown label",
              "short": "too short", "long": "too long", "duration": "length", "coverage": "coverage",
              "past_end": "past the end", "empty": "empty"}


class ValidationPanel(QWidget):
    """Problems sorted by time; `set_problems()` fills it, `sigProblemActivated` reports a click."""

    sigProblemActivated = Signal(float, str)     # time (s), tier name

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = QLabel("<b>Checks</b>")
        self.tree = QTreeWidget()
        self.tree.setColumnCount(3)
        self.tree.setHeaderLabels(["time", "problem", "details"])
        self.tree.setRootIsDecorated(False)
        self.tree.setUniformRowHeights(True)
        self.tree.setAlternatingRowColors(True)
        self.tree.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.tree.setColumnWidth(0, 62)
        self.tree.setColumnWidth(1, 96)
        self.tree.itemClicked.connect(self._activated)
        self.tree.itemActivated.connect(self._activated)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(3)
        lay.addWidget(self.title)
        lay.addWidget(self.tree, 1)
        self.problems: list = []

    def set_problems(self, problems: list) -> None:
        """Show `core.textgrid_io.Problem`s (already sorted by time)."""
        self.problems = list(problems)
        self.tree.clear()
        for k, p in enumerate(self.problems):
            when = "" if p.time is None else f"{p.time:.3f}"
            item = QTreeWidgetItem([when, KIND_NAMES.get(p.kind, p.kind), p.message])
            colour = SEVERITY_COLOURS.get(p.severity, QColor("#e8eaed"))
            item.setForeground(1, colour)
            item.setToolTip(2, str(p.message))
            item.setData(0, Qt.ItemDataRole.UserRole, k)
            self.tree.addTopLevelItem(item)
        n_err = sum(1 for p in self.problems if p.severity == "error")
        n_warn = len(self.problems) - n_err
        if not self.problems:
            self.title.setText("<b>Checks</b>  <span style='color:#2ec27e'>✓ no problems</span>")
        else:
            self.title.setText(f"<b>Checks</b>  <span style='color:#ff6b6b'>{n_err} error(s)</span>"
                               f"  <span style='color:#f4a261'>{n_warn} warning(s)</span>")

    def kinds(self) -> list[str]:
        return [p.kind for p in self.problems]

    def activate(self, row: int) -> None:
        """Jump to problem `row` (as a click does)."""
        self._activated(self.tree.topLevelItem(row), 0)

    def _activated(self, item: QTreeWidgetItem, _col: int = 0) -> None:
        if item is None:
            return
        p = self.problems[int(item.data(0, Qt.ItemDataRole.UserRole))]
        if p.time is not None:
            self.sigProblemActivated.emit(float(p.time), str(p.tier or ""))
