"""Analysis workspace: ensembles of a phone, context or class with 95 % bands, difference curves,
the per-phone error table (a row opens that phone's ensemble), closure hit rate and lag.

The numbers come from `core.analysis` in the worker (progress and Cancel in the status bar);
the plots draw the same `PlotData` the CLI's `plot-ensemble` writes with matplotlib. Nothing
here edits the project, so there is nothing to undo.
"""
from __future__ import annotations

import html

from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QGroupBox, QLabel, QSplitter, QVBoxLayout, QWidget

from app.workspaces import analysis_jobs as aj
from app.workspaces.analysis_panels import PickerPanel, ScoresPanel
from app.workspaces.models_panels import STYLE
from app.workspaces.stale_watch import StaleWatcher
from core.errors import BadInput
from widgets.actions import make_action
from widgets.phone_error_table import PhoneErrorTable
from widgets.plot_data_view import PlotDataView
from widgets.stale_banner import StaleBanner
from widgets.palette import MUTED

SHORTCUTS = [("Ctrl+Return", "analyse with the pickers' settings"),
             ("Enter / double-click on a phone row", "open that phone's ensemble")]


class AnalysisWorkspace(QWidget):
    """Pickers on the left, ensemble and difference plots in the middle, scores on the right."""

    title = "Analysis"

    def __init__(self, ctx, parent: QWidget | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.result: aj.AnalysisResult | None = None
        self._utts: list | None = None           # the project's utterances, while unchanged
        self._dirty = True                       # pickers to refill when next shown
        self._job = None
        self._build()
        for sig in (ctx.sigMarkersChanged, ctx.sigAlignmentChanged, ctx.sigFeaturesChanged):
            sig.connect(lambda *_a: self._data_changed())
        for sig in (ctx.sigRecordingsChanged, ctx.sigModelsChanged, ctx.sigProjectChanged):
            sig.connect(self._data_changed)
        ctx.runner.sigBusyChanged.connect(self._update_enabled)
        self._data_changed()

    # ---- layout -------------------------------------------------------------------------------
    def _build(self) -> None:
        self.setStyleSheet(STYLE)
        self.pickers = PickerPanel()
        self.scores = ScoresPanel()
        self.ensemble_view = PlotDataView()
        self.difference_view = PlotDataView()
        self.errors = PhoneErrorTable()
        self.errors_title = QLabel("<b>RMSE per phone</b>")
        self.errors_title.setTextFormat(Qt.TextFormat.RichText)
        err_box = QGroupBox("Per-phone error (worst first)")
        el = QVBoxLayout(err_box)
        el.addWidget(self.errors_title)
        el.addWidget(self.errors, 1)
        plots = QSplitter(Qt.Orientation.Vertical)
        plots.addWidget(self.ensemble_view)
        plots.addWidget(self.difference_view)
        plots.setSizes([560, 340])
        right = QSplitter(Qt.Orientation.Vertical)
        right.addWidget(err_box)
        right.addWidget(self.scores)
        right.setSizes([520, 380])
        main = QSplitter(Qt.Orientation.Horizontal)
        main.addWidget(self.pickers)
        main.addWidget(plots)
        main.addWidget(right)
        main.setStretchFactor(1, 1)
        main.setSizes([240, 840, 460])
        self.stale_banner = StaleBanner()
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 4)
        lay.addWidget(self.stale_banner)
        lay.addWidget(main, 1)
        self.stale = StaleWatcher(self.ctx, self.stale_banner, self)
        self.pickers.run.clicked.connect(lambda: self.analyse("all"))
        self.errors.sigPhoneActivated.connect(self.open_phone)
        self.act_run = make_action(self, "Analyse", lambda: self.analyse("all"),
                                   ["Ctrl+Return"])
        self._show_empty()

    def menu_actions(self) -> list[QAction | None]:
        return [self.act_run]

    def shortcut_help(self) -> list[tuple[str, str]]:
        return list(SHORTCUTS)

    def set_recording(self, rec_id: str) -> None:
        """The analysis pools every recording; the current one does not change it."""

    def set_frame(self, n: int) -> None:
        """The analysis has no time cursor."""

    # ---- project data -------------------------------------------------------------------------
    def showEvent(self, event) -> None:
        super().showEvent(event)
        if self._dirty:
            QTimer.singleShot(0, self._refill)

    def _data_changed(self, *_a) -> None:
        self._utts = None
        self._dirty = True
        if self.result is not None and self.ensemble_view.data is not None:
            self.ensemble_view.title.setText(
                f"{html.escape(self.ensemble_view.data.title)}  <span style='color:#ffd166'>· the data "
                "changed: Analyse again (Ctrl+Return)</span>")
        if self.isVisible():
            self._refill()
        self._update_enabled()

    def _refill(self) -> None:
        """Channels, phones and models of the open project into the pickers."""
        if not self._dirty:
            return
        self._dirty = False
        p = self.ctx.project
        if p is None:
            self.pickers.set_choices([], [], [], set())
            self._show_empty()
            return
        recs = p.recordings()
        channels: list[str] = []
        phones: dict[str, None] = {}
        for r in recs:
            if not channels:
                f = p.load_features(r.id)
                channels = list(f.channels) if f is not None else []
            al = p.load_alignment(r.id)
            if al is not None:
                phones.update(dict.fromkeys(ph.label for ph in al.phones if ph.label != "sil"))
        models = [m["name"] for m in p.models()]
        checked = set(self.pickers.checked_models()) & set(models) or set(models[-2:])
        self.pickers.set_choices(channels, sorted(phones), models, checked)
        self._update_enabled()

    def _update_enabled(self, *_a) -> None:
        busy = self.ctx.runner.busy
        if not busy:
            self._job = None
        ok = self.ctx.project is not None and not busy
        self.pickers.run.setEnabled(ok)
        self.act_run.setEnabled(ok)

    # ---- running ------------------------------------------------------------------------------
    def analyse(self, what: str = "all") -> None:
        """Compute the pickers' request in the worker; results are shown when it ends."""
        p = self.ctx.project
        if p is None:
            return
        if self.ctx.runner.busy:
            self.ctx.status(f"wait for “{self.ctx.runner.label}” to finish (or cancel it)")
            return
        self._refill()
        req = self.pickers.request(what)
        utts = self._utts

        def work(job):
            res = aj.analysis_job(p, req, job, utterances=utts)
            return res

        def done(res: aj.AnalysisResult) -> None:
            if self.ctx.project is p:
                self.show_result(res)

        def failed(outcome) -> None:
            if isinstance(outcome.error, BadInput):
                self.ensemble_view.set_data(None, str(outcome.error))
                self.ctx.status(str(outcome.error), 0)
            else:
                from app.dialogs import error_text
                self.ctx.prompts.error(self.window(), outcome.label,
                                       error_text(outcome.error, outcome.trace))
        self._job = self.ctx.runner.run(f"Analysing {req.channel}", work, on_done=done,
                                        on_failed=failed)
        self._update_enabled()

    def open_phone(self, phone: str) -> None:
        """Show the ensemble of one phone (from the error table), keeping the other scores."""
        self.pickers.phone.setCurrentText(phone)
        self.pickers.context.clear()
        self.pickers.attribute.setCurrentIndex(0)
        self.analyse("ensemble")

    # ---- showing ------------------------------------------------------------------------------
    def _show_empty(self) -> None:
        msg = ("Open a project (File ▸ Open, Ctrl+O)" if self.ctx.project is None else
               "Pick a channel and a phone, class or context, tick models, then Analyse "
               "(Ctrl+Return)")
        self.ensemble_view.set_data(None, msg)
        self.difference_view.set_data(None, "")
        self.scores.show_closure(None, "")

    def show_result(self, res: aj.AnalysisResult) -> None:
        """Draw a finished analysis (an ensemble-only one keeps the shown scores)."""
        self.result = res
        self._utts = res.utterances if res.utterances is not None else self._utts
        self.ensemble_view.set_data(res.ensemble_plot)
        self.difference_view.set_data(res.difference_plot, res.messages.get("difference", ""))
        if res.request.what == "all":
            labels = list(res.request.models)
            self.errors.set_rows(res.errors or [], labels)
            self.errors_title.setText(
                f"<b>RMSE per phone</b> on {res.request.channel}"
                + (f" <span style='color:{MUTED}'>{res.messages['errors']}</span>"
                   if "errors" in res.messages else ""))
            self.scores.show_closure(res.closure, res.messages.get("closure", ""))
            self.scores.show_lags(res.lags, res.messages.get("lag", ""))
        n = len(res.ensemble.tokens) if res.ensemble is not None else 0
        self.ctx.status(f"{res.ensemble.selection.label}: {n} tokens" if n else "analysed")
