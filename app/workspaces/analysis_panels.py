"""The analysis workspace's panels: the pickers (channel, phone, class, context, models) and the
scores (closure hit rate, lag). Plain layout; the workspace wires them."""
from __future__ import annotations

import html
import math

from PySide6.QtCore import Qt
from PySide6.QtWidgets import (QAbstractItemView, QCheckBox, QComboBox, QDoubleSpinBox,
                               QFormLayout, QGroupBox, QHBoxLayout, QHeaderView, QLabel,
                               QLineEdit, QListWidget, QListWidgetItem, QPushButton,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from app.workspaces.analysis_jobs import AnalysisRequest
from core.phonetics import ATTRIBUTES
from widgets.palette import MUTED



class PickerPanel(QGroupBox):
    """What to collect and compare; `request()` reads it back."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Ensemble", parent)
        self.channel = QComboBox()
        self.phone = QComboBox()
        self.phone.setEditable(True)
        self.phone.setToolTip("centre phone (X-SAMPA); empty: every phone of the class/context")
        self.attribute = QComboBox()
        self.attribute.addItem("(any)", "")
        for a in ATTRIBUTES:
            self.attribute.addItem(a, a)
        self.attribute.setToolTip("attribute class of the centre phone, e.g. bilabial")
        self.context = QLineEdit()
        self.context.setPlaceholderText("L-P+R, * = any (e.g. *-p+a)")
        self.context.setClearButtonEnabled(True)
        self.margin = QDoubleSpinBox()
        self.margin.setRange(0.0, 1.0)
        self.margin.setSingleStep(0.05)
        self.margin.setValue(0.25)
        self.margin.setToolTip("context either side, as a fraction of each token's phone")
        self.velocity = QCheckBox("velocity (units/s)")
        self.models = QListWidget()
        self.models.setSelectionMode(QAbstractItemView.SelectionMode.NoSelection)
        self.models.setMinimumHeight(80)
        self.models.setMaximumHeight(160)
        self.models.setToolTip("stored models to synthesise with (tick to compare)")
        self.run = QPushButton("Analyse")
        self.run.setObjectName("primary")
        self.run.setToolTip("Compute the ensemble, differences, errors, closure and lag "
                            "(Ctrl+Return)")
        form = QFormLayout()
        form.addRow("Channel", self.channel)
        form.addRow("Phone", self.phone)
        form.addRow("Class", self.attribute)
        form.addRow("Context", self.context)
        form.addRow("Margin", self.margin)
        form.addRow("", self.velocity)
        lay = QVBoxLayout(self)
        lay.addLayout(form)
        lay.addWidget(QLabel("Models"))
        lay.addWidget(self.models)
        row = QHBoxLayout()
        row.addStretch(1)
        row.addWidget(self.run)
        lay.addLayout(row)
        lay.addStretch(1)

    def set_choices(self, channels: list[str], phones: list[str], models: list[str],
                    checked: set[str]) -> None:
        """Fill the pickers, keeping what was chosen where it still exists."""
        ch, ph = self.channel.currentText(), self.phone.currentText()
        self.channel.blockSignals(True)
        self.channel.clear()
        self.channel.addItems(channels)
        want = ch if ch in channels else ("bottom_y" if "bottom_y" in channels else "")
        if want:
            self.channel.setCurrentText(want)
        self.channel.blockSignals(False)
        self.phone.clear()
        self.phone.addItems([""] + phones)
        self.phone.setCurrentText(ph if ph else ("p" if "p" in phones else ""))
        self.models.clear()
        for m in models:
            it = QListWidgetItem(m)
            it.setFlags(Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsUserCheckable)
            it.setCheckState(Qt.CheckState.Checked if m in checked else Qt.CheckState.Unchecked)
            self.models.addItem(it)

    def checked_models(self) -> list[str]:
        return [self.models.item(i).text() for i in range(self.models.count())
                if self.models.item(i).checkState() == Qt.CheckState.Checked]

    def request(self, what: str = "all") -> AnalysisRequest:
        return AnalysisRequest(channel=self.channel.currentText(),
                               phone=self.phone.currentText().strip(),
                               context=self.context.text().strip(),
                               attribute=str(self.attribute.currentData() or ""),
                               margin=float(self.margin.value()),
                               velocity=self.velocity.isChecked(),
                               models=tuple(self.checked_models()), what=what)


def _cell(text: str, right: bool = False) -> QTableWidgetItem:
    it = QTableWidgetItem(text)
    it.setFlags(Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable)
    if right:
        it.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
    return it


class ScoresPanel(QGroupBox):
    """Bilabial closure hit rate per model and the lag table."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Closure and lag", parent)
        self.closure = QLabel("")
        self.closure.setWordWrap(True)
        self.closure.setTextFormat(Qt.TextFormat.RichText)
        self.lag = QTableWidget(0, 5)
        self.lag.setHorizontalHeaderLabels(["model", "channel", "lag ms", "r peak", "r at 0"])
        self.lag.verticalHeader().hide()
        self.lag.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        self.lag.setToolTip("cross-correlation lag; > 0: the synthesised track is late")
        lay = QVBoxLayout(self)
        lay.addWidget(self.closure)
        lay.addWidget(self.lag, 1)

    def show_closure(self, report, message: str = "") -> None:
        if report is None:
            self.closure.setText(f"<span style='color:{MUTED}'>{html.escape(message)}</span>")
            return
        lines = [f"<b>Bilabial closure</b> <span style='color:{MUTED}'>"
                 f"({html.escape(report.opening[0])} − {html.escape(report.opening[1])}, "
                 f"closed ≤ lo + {report.fraction:g}·range)</span>"]
        for r in report.rates:
            rate = "—" if not math.isfinite(r.hit_rate) else f"{100 * r.hit_rate:.0f} %"
            lines.append(f"{html.escape(r.model)}: <b>{rate}</b> "
                         f"({r.n_hits}/{r.n_measured_closed} closures reached, "
                         f"{r.n_false} false)")
        self.closure.setText("<br>".join(lines))

    def show_lags(self, rows, message: str = "") -> None:
        rows = rows or []
        self.lag.setRowCount(len(rows))
        for i, r in enumerate(rows):
            vals = [r.model, r.channel, f"{r.lag_ms:.1f}", f"{r.r_peak:.3f}", f"{r.r_zero:.3f}"]
            for k, v in enumerate(vals):
                self.lag.setItem(i, k, _cell(v, right=k >= 2))
        self.lag.setToolTip(message or "cross-correlation lag; > 0: the synthesised track is late")
