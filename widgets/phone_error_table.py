"""The per-phone error table (RMSE per phone and model, worst first); a row opens that phone."""
from __future__ import annotations

import math

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QAbstractItemView, QHeaderView, QTableWidget, QTableWidgetItem, QWidget

VALUE_ROLE = Qt.ItemDataRole.UserRole + 1


def _item(text: str, value: float | None = None) -> QTableWidgetItem:
    it = QTableWidgetItem(text)
    it.setFlags(Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable)
    if value is not None:
        it.setData(VALUE_ROLE, float(value))
        it.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
    return it


class PhoneErrorTable(QTableWidget):
    """Rows of `core.analysis.PhoneError`; Enter or a double-click asks for that phone."""

    sigPhoneActivated = Signal(str)          # the phone label of the row activated

    def __init__(self, parent: QWidget | None = None):
        super().__init__(0, 3, parent)
        self.setHorizontalHeaderLabels(["phone", "tokens", "samples"])
        self.verticalHeader().hide()
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        self.setAlternatingRowColors(True)
        self.phones: list[str] = []
        self.cellDoubleClicked.connect(lambda r, _c: self._activate(r))

    def set_rows(self, rows, models: list[str]) -> None:
        """Show the rows (already sorted) with one RMSE column per model."""
        self.setColumnCount(3 + len(models))
        self.setHorizontalHeaderLabels(["phone", "tokens", "samples"]
                                       + [f"RMSE {m}" for m in models])
        self.setRowCount(len(rows))
        self.phones = [r.phone for r in rows]
        for i, r in enumerate(rows):
            self.setItem(i, 0, _item(r.phone))
            self.setItem(i, 1, _item(str(r.n_tokens), r.n_tokens))
            self.setItem(i, 2, _item(str(r.n_samples), r.n_samples))
            for k, m in enumerate(models):
                v = r.rmse.get(m, math.nan)
                self.setItem(i, 3 + k, _item("—" if not math.isfinite(v) else f"{v:.3f}", v))

    def _activate(self, row: int) -> None:
        if 0 <= row < len(self.phones):
            self.sigPhoneActivated.emit(self.phones[row])

    def keyPressEvent(self, event) -> None:
        if event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            self._activate(self.currentRow())
            return
        super().keyPressEvent(event)
