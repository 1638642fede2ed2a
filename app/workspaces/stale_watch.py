"""Keeps a StaleBanner true: recomputes staleness when the store says data changed, and runs the
one Rebuild action (database first if it is stale, then every stale model with its settings)."""
from __future__ import annotations

from PySide6.QtCore import QObject, QTimer, Signal

from app.commands.staleness import ReplaceModels
from core.errors import BadInput
from core.staleness import Staleness, staleness
from widgets.stale_banner import StaleBanner

DEBOUNCE_MS = 120
"""A drag emits many edits; staleness is recomputed once they pause."""


class StaleWatcher(QObject):
    """Subscribes to the context's store events and shows the project's staleness on a banner."""

    sigStalenessChanged = Signal(object)     # core.staleness.Staleness (or None: no project)

    def __init__(self, ctx, banner: StaleBanner, parent: QObject | None = None):
        super().__init__(parent)
        self.ctx, self.banner = ctx, banner
        self.state: Staleness | None = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(DEBOUNCE_MS)
        self._timer.timeout.connect(self.refresh)
        for sig in (ctx.sigMarkersChanged, ctx.sigAlignmentChanged, ctx.sigFeaturesChanged):
            sig.connect(lambda *_a: self.schedule())
        for sig in (ctx.sigRecordingsChanged, ctx.sigDatabaseChanged, ctx.sigModelsChanged,
                    ctx.sigProjectChanged):
            sig.connect(self.schedule)
        ctx.runner.sigBusyChanged.connect(lambda busy: banner.set_enabled(not busy))
        banner.sigRebuildRequested.connect(self.rebuild)
        self.refresh()

    def schedule(self, *_a) -> None:
        self._timer.start()

    def refresh(self) -> None:
        """Read the staleness from the store now and show it."""
        self._timer.stop()
        p = self.ctx.project
        self.state = staleness(p) if p is not None and not p.closed else None
        st = self.state
        if st is None or not st.any:
            self.banner.show_message("")
        else:
            button = "Rebuild database and retrain" if st.database and st.models else (
                "Rebuild database" if st.database else "Retrain stale models")
            self.banner.show_message(st.message(), button,
                                     "Rebuild the viseme database from the current data and "
                                     "retrain each stale model with its own settings "
                                     "(the retraining is undoable)")
        self.sigStalenessChanged.emit(st)

    def rebuild(self) -> None:
        """Rebuild what is stale: the database if needed, then the stale models."""
        p = self.ctx.project
        if p is None or self.ctx.runner.busy:
            if p is not None:
                self.ctx.status(f"wait for “{self.ctx.runner.label}” to finish (or cancel it)")
            return
        self.refresh()
        st = self.state
        if st is None or not st.any:
            return
        if st.database:
            from core.project_ops import build_database
            self.ctx.run_replacing("Rebuilding the viseme database",
                                   lambda project, job: build_database(project, job=job),
                                   on_done=lambda _rep: self._retrain(p), on_failed=self._failed)
        else:
            self._retrain(p)

    def _retrain(self, project) -> None:
        if self.ctx.project is not project:
            return
        self.refresh()
        names = list(self.state.models) if self.state is not None else []
        if not names:
            self.ctx.status("the viseme database is current")
            return
        from app.workspaces.stale_jobs import retrain_job

        def done(out) -> None:
            results, skipped = out
            if self.ctx.project is not project:
                return
            if results:
                self.ctx.undo_stack.push(ReplaceModels(project, [(r.name, r.model_json, r.meta)
                                                                 for r in results]))
            msg = f"retrained {len(results)} model(s)"
            if skipped:
                msg += f"; not retrained: {'; '.join(skipped)}"
            self.ctx.status(msg, 0 if skipped else 4000)
            self.refresh()
        self.ctx.runner.run(f"Retraining {len(names)} stale model(s)",
                            lambda job: retrain_job(project, names, job), on_done=done,
                            on_failed=self._failed)

    def _failed(self, outcome) -> None:
        from app.dialogs import error_text
        err = outcome.error
        text = str(err) if isinstance(err, BadInput) else error_text(err, outcome.trace)
        self.ctx.prompts.error(self.ctx.window, outcome.label, text)
        self.refresh()
