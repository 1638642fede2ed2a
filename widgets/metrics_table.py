"""Tables of scores: per-channel evaluation metrics, and the stored models with their test scores.

Both only show what they are given (an `EvaluationResult.as_dict()`, a list of `ModelRow`) and
ask for changes through signals; the raw number of every cell is kept under VALUE_ROLE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor, QFont, QKeySequence
from PySide6.QtWidgets import (QAbstractItemView, QHeaderView, QTableWidget, QTableWidgetItem,
                               QWidget)
from widgets.palette import MUTED

VALUE_ROLE = Qt.ItemDataRole.UserRole + 1
METRIC_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("rmse", "RMSE", "root-mean-square error on the 2.4 ms grid"),
    ("rmse_offset", "RMSE₀", "RMSE with the utterance's mean offset removed"),
    ("r2", "R²", "coefficient of determination"),
    ("r", "r", "Pearson correlation"),
    ("uai", "UAI", "under-articulation index: sd synthesised / sd measured (1 = full)"),
)


def fmt(v) -> str:
    """A score for display: 3 decimals (exponent when tiny or huge), '—' for missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    v = float(v)
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.2e}"
    return f"{v:.1f}" if abs(v) >= 100 else f"{v:.3f}"


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def _item(text: str, value: float | None = None, tip: str = "") -> QTableWidgetItem:
    it = QTableWidgetItem(text)
    it.setFlags(Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable)
    if value is not None:
        it.setData(VALUE_ROLE, float(value))
        it.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
    if tip:
        it.setToolTip(tip)
    return it


class MetricsTable(QTableWidget):
    """Per-channel means (± sd over utterances in the tooltip), then the mean and sd rows."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(0, 1 + len(METRIC_COLUMNS), parent)
        self.setHorizontalHeaderLabels(["channel"] + [c[1] for c in METRIC_COLUMNS])
        for k, (_m, _label, tip) in enumerate(METRIC_COLUMNS, start=1):
            self.horizontalHeaderItem(k).setToolTip(tip)
        self.verticalHeader().hide()
        self.verticalHeader().setDefaultSectionSize(20)
        self.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setAlternatingRowColors(True)
        hdr = self.horizontalHeader()
        hdr.setSectionResizeMode(QHeaderView.ResizeMode.Stretch)
        hdr.setSectionResizeMode(0, QHeaderView.ResizeMode.ResizeToContents)
        self.result: dict | None = None
        self._rows: list[str] = []

    def set_result(self, result: dict | None) -> None:
        """Show an `EvaluationResult.as_dict()` (None: empty)."""
        self.result = result
        self.setUpdatesEnabled(False)
        try:
            self._fill(result)
        finally:
            self.setUpdatesEnabled(True)

    def _fill(self, result: dict | None) -> None:
        self.setRowCount(0)
        self._rows = []
        if not result:
            return
        chans = list(result.get("channels", []))
        per = result.get("per_channel", {})
        summ = result.get("summary", {})
        rows = [(ch, per.get(ch, {}), False) for ch in chans]
        rows.append(("mean", summ, True))
        sd = {m: summ.get(m + "_std") for m, _l, _t in METRIC_COLUMNS}
        rows.append(("sd", sd, True))
        self.setRowCount(len(rows))
        bold = QFont(self.font())
        bold.setBold(True)
        for r, (name, vals, summary) in enumerate(rows):
            head = _item(name, tip="standard deviation over utterances of the per-utterance "
                                   "channel mean" if name == "sd" else "")
            if summary:
                head.setFont(bold)
            self.setItem(r, 0, head)
            for c, (m, _label, _tip) in enumerate(METRIC_COLUMNS, start=1):
                v = _num(vals.get(m))
                sdv = vals.get(m + "_std")
                tip = f"{m} = {v:.6g}" + (f" ± {sdv:.4g} (sd over utterances)"
                                          if sdv is not None and not summary else "")
                it = _item(fmt(v), v, tip)
                if summary:
                    it.setFont(bold) if name == "mean" else it.setForeground(QColor(MUTED))
                self.setItem(r, c, it)
            self._rows.append(name)

    def value(self, row: str, metric: str) -> float:
        """The number shown for `row` (a channel, "mean" or "sd") and `metric`."""
        r = self._rows.index(row)
        c = 1 + [m for m, _l, _t in METRIC_COLUMNS].index(metric)
        return float(self.item(r, c).data(VALUE_ROLE))

    @property
    def row_names(self) -> list[str]:
        return list(self._rows)


@dataclass
class ModelRow:
    """One stored model as the list shows it."""

    name: str
    algorithm: str
    settings: str = ""                   # e.g. "occ 5 · imp 0.005"
    leaves: float = float("nan")         # mean leaves per channel tree
    rmse: float | None = None            # on the held-out list
    r2: float | None = None
    n_test: int = 0


MODEL_COLUMNS = ("name", "algorithm", "leaves", "test RMSE", "test R²")


class ModelTable(QTableWidget):
    """The stored models; select one, rename in place (F2), delete with Del. Owns no data."""

    sigModelSelected = Signal(str)           # name of the model now selected ("" for none)
    sigRenameRequested = Signal(str, str)    # old name, new name typed by the user
    sigDeleteRequested = Signal(str)         # name of the model to delete

    def __init__(self, parent: QWidget | None = None):
        super().__init__(0, len(MODEL_COLUMNS), parent)
        self.setHorizontalHeaderLabels(list(MODEL_COLUMNS))
        self.verticalHeader().hide()
        self.verticalHeader().setDefaultSectionSize(20)
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.setEditTriggers(QAbstractItemView.EditTrigger.EditKeyPressed
                             | QAbstractItemView.EditTrigger.DoubleClicked)
        self.setAlternatingRowColors(True)
        hdr = self.horizontalHeader()
        hdr.setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        hdr.setSectionResizeMode(0, QHeaderView.ResizeMode.Stretch)
        self.setToolTip("Stored models. F2 or double-click renames, Del deletes (both undoable)")
        self._names: list[str] = []
        self._filling = False
        self.currentCellChanged.connect(self._current_changed)
        self.itemChanged.connect(self._item_changed)

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def current_name(self) -> str:
        r = self.currentRow()
        return self._names[r] if 0 <= r < len(self._names) else ""

    def set_rows(self, rows: list[ModelRow], current: str = "") -> None:
        """Replace the rows, keeping `current` selected (no signal)."""
        self._filling = True
        self.blockSignals(True)
        try:
            self.setRowCount(len(rows))
            self._names = [r.name for r in rows]
            for k, m in enumerate(rows):
                name = QTableWidgetItem(m.name)
                name.setFlags(Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable
                              | Qt.ItemFlag.ItemIsEditable)
                name.setToolTip(f"{m.name}\n{m.settings}\nF2: rename · Del: delete")
                self.setItem(k, 0, name)
                self.setItem(k, 1, _item(m.algorithm.upper(), tip=m.settings))
                self.setItem(k, 2, _item(f"{m.leaves:.0f}" if math.isfinite(m.leaves) else "—",
                                         m.leaves, "mean leaves per channel tree"))
                self.setItem(k, 3, _item(fmt(m.rmse), _num(m.rmse),
                                         f"RMSE on {m.n_test} held-out utterance(s)"))
                self.setItem(k, 4, _item(fmt(m.r2), _num(m.r2)))
            if current in self._names:
                self.setCurrentCell(self._names.index(current), 0)
            else:
                self.setCurrentCell(-1, -1)
        finally:
            self.blockSignals(False)
            self._filling = False

    def select(self, name: str) -> None:
        """Select model `name` (emits sigModelSelected when it changes)."""
        if name in self._names:
            self.setCurrentCell(self._names.index(name), 0)

    def _current_changed(self, row: int, _col: int, prev_row: int, _pc: int) -> None:
        if row != prev_row:
            self.sigModelSelected.emit(self._names[row] if 0 <= row < len(self._names) else "")

    def _item_changed(self, item: QTableWidgetItem) -> None:
        if self._filling or item.column() != 0:
            return
        r = item.row()
        if not 0 <= r < len(self._names):
            return
        old, new = self._names[r], item.text().strip()
        self.blockSignals(True)
        item.setText(old)                # the store decides; models_changed refreshes the list
        self.blockSignals(False)
        if new and new != old:
            self.sigRenameRequested.emit(old, new)

    def keyPressEvent(self, event) -> None:
        if event.matches(QKeySequence.StandardKey.Delete) or event.key() == Qt.Key.Key_Backspace:
            name = self.current_name()
            if name and self.state() != QAbstractItemView.State.EditingState:
                self.sigDeleteRequested.emit(name)
                return
        super().keyPressEvent(event)
