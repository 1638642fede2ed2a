"""The list of an alignment's problems (gaps, overlaps, unknown labels, implausible durations);
clicking one asks to jump there."""
from __future__ import annotations

import textwrap

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (QHeaderView, QLabel, QTreeWidget, QTreeWidgetItem,
                               QVBoxLayout, QWidget)

WRAP_CHARS = 36
"""Messages are wrapped to lines of about this many characters (the panel is narrow)."""
SEVERITY_COLOURS = {"error": QColor("#ff6b6b"), "warning": QColor("#f4a261")}
KIND_NAMES = {"gap": "gap", "overlap": "overlap", "unknown_label": "unknown",
              "short": "too short", "long": "too long", "duration": "length", "coverage": "coverage",
              "past_end": "past the end", "empty": "empty"}


class ValidationPanel(QWidget):
    """Problems sorted by time; `set_problems()` fills it, `sigProblemActivated` reports a click."""

    sigProblemActivated = Signal(float, str)     # time (s), tier name

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = QLabel("<b>Checks</b>")
        self.tree = QTreeWidget()
        self.tree.setColumnCount(2)
        self.tree.setHeaderLabels(["time", "problem"])
        self.tree.setRootIsDecorated(False)
        self.tree.setUniformRowHeights(False)
        self.tree.setAlternatingRowColors(True)
        self.tree.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.tree.setTextElideMode(Qt.TextElideMode.ElideNone)
        self.tree.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        head = self.tree.header()
        head.setStretchLastSection(True)
        head.setSectionResizeMode(0, QHeaderView.ResizeMode.ResizeToContents)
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
            text = textwrap.fill(str(p.message), WRAP_CHARS)
            item = QTreeWidgetItem([when, text])
            colour = SEVERITY_COLOURS.get(p.severity, QColor("#e8eaed"))
            item.setForeground(1, colour)
            item.setToolTip(1, f"{KIND_NAMES.get(p.kind, p.kind)} ({p.severity}): {p.message}")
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
