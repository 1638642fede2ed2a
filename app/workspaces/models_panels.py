"""The side panels of the models workspace: viseme database, training settings, stored models.

Plain layout: the panels hold widgets and read their settings back; the workspace wires them.
"""
from __future__ import annotations

import html

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFormLayout, QGroupBox, QHBoxLayout,
                               QLabel, QLineEdit, QPushButton, QSizePolicy, QSpinBox, QVBoxLayout,
                               QWidget)

from app.workspaces.models_jobs import SUBSETS, TrainSettings
from core.evaluation import GRID_STEP
from core.synthesis import DEFAULT_BETA
from core.trees import TreeParams
from widgets.actions import make_action
from widgets.fit_plot import FitPlot
from widgets.metrics_table import MetricsTable, ModelRow, ModelTable, fmt
from widgets.palette import MUTED

def algorithm_items() -> list[tuple[str, str, str]]:
    """(name, label, tooltip) of every family the Train panel offers, `best` first."""
    from core.models import BEST, FAMILIES, label
    items = [("best", label("best"), f"the experiment suite's choice ({BEST}): "
              f"{FAMILIES[BEST].description}")]
    items += [(f.name, f.label, f.description) for f in FAMILIES.values()]
    return items


ALGORITHMS = tuple(algorithm_items())
STYLE = """
QGroupBox { border: 1px solid #30343c; border-radius: 4px; margin-top: 16px; padding: 6px 6px 6px 6px; }
QGroupBox::title { subcontrol-origin: margin; left: 8px; padding: 0 4px; color: #c8ccd4;
                   font-weight: bold; }
QPushButton { padding: 4px 12px; border-radius: 3px; background: #2a2e36; border: 1px solid #3a3f48; }
QPushButton:hover { background: #343944; }
QPushButton:disabled { color: #6b7079; }
QPushButton#primary { background: #3d6fd8; border: 1px solid #4d7fe8; color: white; font-weight: bold; }
QPushButton#primary:hover { background: #4b7be0; }
QPushButton#primary[cancel="true"] { background: #a8463c; border: 1px solid #c0564b; }
QPushButton#primary:disabled { background: #2a3a5c; color: #8a8f98; }
"""


def _muted(text: str) -> str:
    return f"<span style='color:{MUTED}'>{text}</span>"


class DatabasePanel(QGroupBox):
    """Counts and coverage of the viseme database, and the Build button."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Viseme database", parent)
        self.summary = QLabel("")
        self.summary.setWordWrap(True)
        self.summary.setTextFormat(Qt.TextFormat.RichText)
        self.summary.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.build = QPushButton("Build database")
        self.build.setToolTip("Cut every aligned utterance into trivisemes (File ▸ Build, Ctrl+B)")
        lay = QVBoxLayout(self)
        lay.addWidget(self.summary)
        row = QHBoxLayout()
        row.addStretch(1)
        row.addWidget(self.build)
        lay.addLayout(row)

    def show_summary(self, s: dict | None, n_recordings: int = 0) -> None:
        """Show `models_jobs.database_summary` output (None: no database yet)."""
        if s is None:
            self.summary.setText(
                f"{_muted('No database yet.')}<br>{n_recordings} recording(s) in the project. "
                "Build it to train models.")
            return
        unseen = s["unseen_phones"]
        shown = ", ".join(html.escape(p) for p in unseen[:14]) + (" …" if len(unseen) > 14 else "")
        rare = ", ".join(f"{html.escape(p)} ({c})" for p, c in s["rarest"])
        rows = [("utterances", f"{s['n_utterances']}"
                 + (f" {_muted(str(len(s['without_data'])) + ' without data')}"
                    if s["without_data"] else "")),
                ("trivisemes", f"{s['n_trivisemes']}"
                 + (f" {_muted(str(s['skipped']) + ' segments left out')}" if s["skipped"] else "")),
                ("channels", f"{len(s['channels'])} {_muted(html.escape(', '.join(s['channels'])))}"),
                ("phones seen", f"{s['n_phones_seen']} of {s['n_inventory']}"),
                ("triphones", f"{s['n_triphones']} distinct"),
                ("contexts", f"{s['seen_contexts']} seen, {s['unseen_contexts']} unseen "
                 + _muted("(left/right phones of each seen phone)")),
                ("unseen phones", _muted(shown or "none")),
                ("rarest", _muted(rare or "—"))]
        self.summary.setText("<table cellspacing=1>" + "".join(
            f"<tr><td style='color:{MUTED}; padding-right:6px'>{k}</td><td>{v}</td></tr>"
            for k, v in rows) + "</table>")


class TrainPanel(QGroupBox):
    """Algorithm, stopping settings, SS regulariser, hold-out split, name; the Train button."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Train", parent)
        self.algorithm = QComboBox()
        for k, (key, label, tip) in enumerate(ALGORITHMS):
            self.algorithm.addItem(label, key)
            self.algorithm.setItemData(k, tip, Qt.ItemDataRole.ToolTipRole)
        self.occupancy = QSpinBox()
        self.occupancy.setRange(1, 10000)
        self.occupancy.setValue(TreeParams().min_occupancy)
        self.occupancy.setToolTip("a split must leave at least this many trivisemes on each side")
        self.improvement = QDoubleSpinBox()
        self.improvement.setDecimals(4)
        self.improvement.setRange(0.0, 1.0)
        self.improvement.setSingleStep(0.0005)
        self.improvement.setValue(TreeParams().min_improvement)
        self.improvement.setToolTip("stop when a split improves less than this fraction of the "
                                    "root's deviation")
        self.eps = QDoubleSpinBox()
        self.eps.setDecimals(3)
        self.eps.setRange(0.0, 100.0)
        self.eps.setSingleStep(0.05)
        self.eps.setValue(TreeParams().eps_rel)
        self.eps.setToolTip("SS-CART regulariser ε, relative to the root variance")
        self.test_pct = QSpinBox()
        self.test_pct.setRange(1, 50)
        self.test_pct.setValue(10)
        self.test_pct.setSuffix(" %")
        self.test_pct.setToolTip("share of the database's utterances held out for testing")
        self.seed = QSpinBox()
        self.seed.setRange(0, 2 ** 31 - 1)
        self.seed.setToolTip("seed of the random hold-out (same seed, same list)")
        self.name = QLineEdit()
        self.name.setClearButtonEnabled(True)
        self.train = QPushButton("Train")
        self.train.setObjectName("primary")
        form = QFormLayout(self)
        form.setLabelAlignment(Qt.AlignmentFlag.AlignRight)
        form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        form.addRow("algorithm", self.algorithm)
        form.addRow("min occupancy", self.occupancy)
        form.addRow("min improvement", self.improvement)
        form.addRow("ε (SS-CART)", self.eps)
        split = QHBoxLayout()
        split.addWidget(self.test_pct, 1)
        split.addWidget(QLabel("seed"))
        split.addWidget(self.seed, 1)
        form.addRow("hold out", split)
        form.addRow("name", self.name)
        form.addRow("", self.train)
        self.algorithm.currentIndexChanged.connect(self._algorithm_changed)
        self._algorithm_changed()

    def _algorithm_changed(self, *_a) -> None:
        from core.models import THESIS, family
        fam = family(str(self.algorithm.currentData()))
        self.eps.setEnabled(fam.name == "ss-cart")
        self.improvement.setEnabled(fam.name in THESIS)
        self.occupancy.setEnabled(fam.name != "static")
        occ = fam.make_params().as_dict().get("min_occupancy")
        if occ is not None:                  # each family's own default leaf size
            self.occupancy.setValue(int(occ))

    def settings(self) -> TrainSettings:
        """The settings as entered, checked now (BadInput on a bad one)."""
        from core.models import make_params
        alg = str(self.algorithm.currentData())
        params = make_params(alg, min_occupancy=int(self.occupancy.value()),
                             min_improvement=float(self.improvement.value()),
                             eps_rel=float(self.eps.value()), seed=int(self.seed.value()))
        return TrainSettings(alg, params, self.test_pct.value() / 100.0, int(self.seed.value()))

    def set_running(self, running: bool) -> None:
        self.train.setText("Cancel training" if running else "Train")
        self.train.setProperty("cancel", "true" if running else "false")
        self.train.style().unpolish(self.train)
        self.train.style().polish(self.train)


class ModelsPanel(QGroupBox):
    """The stored models with their test scores; rename and delete (undoable)."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Stored models", parent)
        self.table = ModelTable()
        self.rename = QPushButton("Rename")
        self.rename.setToolTip("Rename the selected model (F2 in the list)")
        self.delete = QPushButton("Delete")
        self.delete.setToolTip("Delete the selected model (Del in the list; Ctrl+Z restores it)")
        lay = QVBoxLayout(self)
        lay.addWidget(self.table, 1)
        row = QHBoxLayout()
        self.count = QLabel("")
        self.count.setStyleSheet(f"color: {MUTED};")
        row.addWidget(self.count, 1)
        row.addWidget(self.rename)
        row.addWidget(self.delete)
        lay.addLayout(row)
        self.rename.clicked.connect(self.edit_name)

    def edit_name(self) -> None:
        r = self.table.currentRow()
        if r >= 0:
            self.table.setFocus()
            self.table.editItem(self.table.item(r, 0))


class EvaluationPanel(QGroupBox):
    """Which list to score on, the Evaluate button, the per-channel table and a note."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("Evaluation", parent)
        self.subset = QComboBox()
        for key, label in SUBSETS:
            self.subset.addItem(label, key)
        self.subset.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.evaluate = QPushButton("Evaluate")
        self.evaluate.setToolTip("Score the model on the chosen list, beside the static viseme "
                                 "and DecisionTreeRegressor baselines (Ctrl+E)")
        self.metrics = MetricsTable()
        self.note = QLabel("")
        self.note.setWordWrap(True)
        self.note.setTextFormat(Qt.TextFormat.RichText)
        lay = QVBoxLayout(self)
        row = QHBoxLayout()
        row.addWidget(QLabel("on"))
        row.addWidget(self.subset, 1)
        row.addWidget(self.evaluate)
        lay.addLayout(row)
        lay.addWidget(self.metrics, 1)
        lay.addWidget(self.note)

    @property
    def subset_key(self) -> str:
        return str(self.subset.currentData())

    def show_result(self, res: dict | None, has_model: bool) -> None:
        """Show an evaluation dict (`models_jobs.evaluate_job` / the model's test scores)."""
        self.metrics.set_result(res)
        if not has_model:
            self.note.setText("")
            return
        if res is None:
            self.note.setText(_muted("not evaluated on this list yet: press Evaluate (Ctrl+E)"))
            return
        note = (f"{res.get('protocol', 'thesis')} protocol · "
                f"{res.get('n_utterances', 0)} utterance(s) · β {res.get('beta', DEFAULT_BETA):g} · "
                f"{1000 * float(res.get('grid_step', GRID_STEP)):.1f} ms grid")
        if res.get("skipped"):
            note += f" · {len(res['skipped'])} skipped (no data)"
        bases = res.get("baselines") or ([res["baseline"]] if res.get("baseline") else [])
        m = (res.get("summary") or {}).get("rmse")
        for base in bases:
            b = base["summary"].get("rmse")
            gain = f" — model {100 * (m - b) / b:+.1f} % RMSE" if b and m is not None else ""
            note += (f"<br>{html.escape(base['label'])} baseline: RMSE {fmt(b)}, "
                     f"R² {fmt(base['summary'].get('r2'))}{gain}")
        seen = res.get("seen_in_training") or []
        if seen:
            note += (f"<br><b style='color:#e0a040'>seen in training: {len(seen)} of "
                     f"{res.get('n_utterances', 0)} utterances were training data; these "
                     "figures flatter the model</b>")
        self.note.setText(_muted(note))


def model_rows(models: list[dict]) -> list[ModelRow]:
    """What the models table shows for each stored model (name, meta, created)."""
    rows = []
    for m in models:
        meta = m["meta"]
        prm = meta.get("params", {})
        test = meta.get("test") or {}
        leaves = meta.get("n_leaves") or []
        settings = ", ".join(f"{k} {v}" for k, v in prm.items())
        rows.append(ModelRow(m["name"], str(meta.get("algorithm", "?")), settings,
                             sum(leaves) / len(leaves) if leaves else float("nan"),
                             (test.get("summary") or {}).get("rmse"),
                             (test.get("summary") or {}).get("r2"),
                             int(test.get("n_utterances", 0))))
    return rows


class FitPanel(QWidget):
    """Utterance and channel pickers above the fit plot; ↑/↓ and ←/→ step through them."""

    sigUtteranceChanged = Signal(str)    # utterance id picked (box, ↑/↓)
    sigChannelChanged = Signal(str)      # channel picked (box, ←/→)

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.fit = FitPlot()
        self.title = QLabel("<b>Fit</b>")
        self.title.setMinimumWidth(40)
        self.title.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.utterances = QComboBox()
        self.utterances.setToolTip("utterance shown (↑ / ↓); held-out ones first")
        self.utterances.setMinimumWidth(90)
        self.channels = QComboBox()
        self.channels.setToolTip("channel shown (← / →)")
        self.channels.setMinimumWidth(60)
        for c in (self.utterances, self.channels):
            c.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
            c.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToContents)
        head = QHBoxLayout()
        head.setContentsMargins(4, 0, 4, 0)
        head.addWidget(self.title, 1)
        head.addWidget(self.utterances)
        head.addWidget(self.channels)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 4, 0, 0)
        lay.setSpacing(2)
        lay.addLayout(head)
        lay.addWidget(self.fit, 1)
        self.utterances.currentIndexChanged.connect(self._utt_picked)
        self.channels.currentIndexChanged.connect(self._chan_picked)
        self.actions_ = [
            self._action("Previous utterance", lambda: self.step_utterance(-1), "Up"),
            self._action("Next utterance", lambda: self.step_utterance(1), "Down"),
            self._action("Previous channel", lambda: self.step_channel(-1), "Left"),
            self._action("Next channel", lambda: self.step_channel(1), "Right"),
            self._action("Cursor to previous phone", lambda: self.fit.step_phone(-1),
                         "Shift+Left"),
            self._action("Cursor to next phone", lambda: self.fit.step_phone(1), "Shift+Right"),
            self._action("Show whole utterance", self.fit.fit, "F")]

    def _action(self, text: str, slot, key: str) -> QAction:
        return make_action(self, text, slot, key)

    @staticmethod
    def _fill(box: QComboBox, items: list[tuple[str, str]], current: str) -> None:
        box.blockSignals(True)
        box.clear()
        for key, label in items:
            box.addItem(label, key)
        keys = [k for k, _l in items]
        box.setCurrentIndex(keys.index(current) if current in keys else -1)
        box.blockSignals(False)

    def set_utterances(self, items: list[tuple[str, str]], current: str) -> None:
        """(id, label) of each utterance, in order; `current` selected (no signal)."""
        self._fill(self.utterances, items, current)

    def set_channels(self, channels: list[str], current: str) -> None:
        self._fill(self.channels, [(c, c) for c in channels], current)

    def select(self, box: QComboBox, key: str) -> None:
        """Select `key` in `box` (no signal)."""
        i = box.findData(key)
        if i >= 0:
            box.blockSignals(True)
            box.setCurrentIndex(i)
            box.blockSignals(False)

    def step_utterance(self, delta: int) -> None:
        self._step(self.utterances, delta)

    def step_channel(self, delta: int) -> None:
        self._step(self.channels, delta)

    @staticmethod
    def _step(box: QComboBox, delta: int) -> None:
        if box.count():
            box.setCurrentIndex(max(0, min(box.count() - 1, box.currentIndex() + delta)))

    def _utt_picked(self, i: int) -> None:
        if i >= 0:
            self.sigUtteranceChanged.emit(str(self.utterances.itemData(i)))

    def _chan_picked(self, i: int) -> None:
        if i >= 0:
            self.sigChannelChanged.emit(str(self.channels.itemData(i)))
