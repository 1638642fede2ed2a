"""AppContext: the open project, its undo stack, the worker runner, settings and user prompts.

Core's `ProjectEvents` (plain callbacks) are bridged here into Qt signals, so widgets and
workspaces subscribe with Qt and are disconnected automatically when they are destroyed.
"""
from __future__ import annotations

import os
from pathlib import Path

from PySide6.QtCore import QObject, QSettings, Qt, QThread, QTimer, Signal, Slot
from PySide6.QtGui import QUndoStack

from app.dialogs import Prompts
from core.errors import BadInput
from core.store.signals import Topic
from app.workers import Background, WorkerRunner

MAX_RECENT = 8


def default_settings() -> QSettings:
    """The user's settings; `VISEMELAB_SETTINGS=/path/file.ini` redirects them (tests, CI)."""
    path = os.environ.get("VISEMELAB_SETTINGS")
    if path:
        return QSettings(path, QSettings.Format.IniFormat)
    return QSettings("VisemeLab", "VisemeLab")


class AppContext(QObject):
    """What every workspace and command needs; one per main window."""

    sigProjectChanged = Signal()             # a project was opened, created or closed
    sigRecordingsChanged = Signal()          # recordings were added, removed or updated
    sigMarkersChanged = Signal(str, object)  # rec_id, list of frames or None (all)
    sigCorrectionsChanged = Signal(str)      # rec_id whose correction log grew
    sigAlignmentChanged = Signal(str)        # rec_id
    sigFeaturesChanged = Signal(str)         # rec_id
    sigDatabaseChanged = Signal()            # the viseme DB was rebuilt
    sigModelsChanged = Signal()              # models were trained or removed
    sigEvaluationsChanged = Signal()         # an evaluation was stored
    sigMediaChanged = Signal(str)            # rec_id whose media was relinked
    sigStatusMessage = Signal(str, int)      # text, timeout in ms (0: until replaced)
    sigRecentChanged = Signal()              # the recent-projects list changed

    def __init__(self, settings: QSettings | None = None, prompts: Prompts | None = None,
                 parent: QObject | None = None):
        super().__init__(parent)
        from app.session_models import RecordingSession
        self.settings = settings if settings is not None else default_settings()
        self.prompts = prompts if prompts is not None else Prompts()
        self.undo_stack = QUndoStack(self)
        self.runner = WorkerRunner(self)
        self.background = Background(self)   # quick read-only work for views (spectrograms)
        self.project = None
        self.window = None   # the main window, parent of dialogs (set by MainWindow)
        self.session = RecordingSession(self, self)
        self._bridges: list[tuple[object, object]] = []
        self._sigStoreEvent.connect(self._emit_store_event, Qt.ConnectionType.QueuedConnection)

    # ---- project lifetime ---------------------------------------------------------------------
    def open_project(self, path: str | Path, relink: bool = True) -> None:
        """Open a .vlab project (ProjectError if unusable); ask for media that moved."""
        from core.store import Project
        project = Project.open(Path(path))
        try:
            project.verify()      # a damaged row is said now, not met by a view mid-draw
        except BaseException:
            project.close()
            raise
        self._set_project(project)
        if relink:
            self.relink_missing_media()
        self.sigProjectChanged.emit()
        self.status(f"Opened {Path(path).name}")

    def new_project(self, path: str | Path) -> None:
        """Create an empty project at `path` and make it the open one."""
        from core.store import Project
        self._set_project(Project.create(Path(path)))
        self.sigProjectChanged.emit()
        self.status(f"Created {Path(path).name}")

    def close_project(self) -> None:
        if self.project is None:
            return
        self.runner.shutdown()
        self.background.shutdown()
        self._set_project(None)
        self.sigProjectChanged.emit()

    def _set_project(self, project) -> None:
        old = self.project
        if old is not None:
            for sig, slot in self._bridges:
                sig.disconnect(slot)
            self._bridges = []
            self.session.close()
            old.close()
        self.undo_stack.clear()
        self.undo_stack.setClean()
        self.project = project
        if project is None:
            return
        project.events.changed.connect(self._on_store_event)
        self._bridges = [(project.events.changed, self._on_store_event)]
        self.add_recent(project.path)

    # The store emits in the thread that committed (a worker, for an import): hop to the GUI
    # thread first, so every public signal of the context is emitted where widgets live.
    _sigStoreEvent = Signal(object)          # private: a StoreEvent from any thread

    def _on_store_event(self, event) -> None:
        """A committed change, as a `core.store.StoreEvent`; relayed to the GUI thread."""
        if QThread.currentThread() is self.thread():
            self._emit_store_event(event)
        else:
            self._sigStoreEvent.emit(event)

    @Slot(object)
    def _emit_store_event(self, event) -> None:
        signal = {Topic.RECORDINGS: self.sigRecordingsChanged,
                  Topic.MARKERS: self.sigMarkersChanged,
                  Topic.CORRECTIONS: self.sigCorrectionsChanged,
                  Topic.ALIGNMENT: self.sigAlignmentChanged,
                  Topic.FEATURES: self.sigFeaturesChanged,
                  Topic.DATABASE: self.sigDatabaseChanged,
                  Topic.MODELS: self.sigModelsChanged,
                  Topic.EVALUATIONS: self.sigEvaluationsChanged}[event.topic]
        signal.emit(*event.args())

    # ---- the one write path -------------------------------------------------------------------
    # Every edit is a QUndoCommand pushed on `undo_stack`; the only other way to write is
    # `run_replacing`, for a job whose writes the stack cannot take back (a replacing import, a
    # database build). It clears the stack afterwards: its commands were made against the data
    # that was just replaced, so undoing them would apply old edits to new data.
    def run_replacing(self, label: str, fn, on_done=None, on_failed=None,
                      replaced=lambda result: True):
        """Run `fn(project, job)` in the worker; if it committed and `replaced(result)`, clear undo.

        The user is told in the status bar that the history was cleared. A failed or cancelled
        job rolled back and changed nothing, so the stack is kept. Returns the `Job`.
        """
        project = self.project

        def done(result) -> None:
            if self.project is not project:   # the project was closed or replaced meanwhile
                return
            if replaced(result) and self.undo_stack.count():
                self.undo_stack.clear()
                # after the runner's "<label>: finished" message, so the user sees this one
                QTimer.singleShot(0, self, lambda: self.status(
                    f"{label}: done — it cannot be undone, so the undo history was cleared", 0))
            if on_done is not None:
                on_done(result)
        return self.runner.run(label, lambda job: fn(project, job), on_done=done,
                               on_failed=on_failed)

    # ---- media that moved ---------------------------------------------------------------------
    def relink_missing_media(self) -> list[tuple[str, str, str]]:
        """Ask where each missing media file went and relink it; tracks are never touched.

        After one file is found, the others are looked for in the same folder first, so moving a
        whole corpus takes one answer. Returns what is still missing (the user skipped it).
        """
        project = self.project
        if project is None:
            return []
        still: list[tuple[str, str, str]] = []
        folders: list[Path] = []
        asking = True
        for rec_id, kind, rel in project.missing_media():
            name = Path(str(rel)).name
            found = next((d / name for d in folders if (d / name).is_file()), None)
            if found is None and asking:
                answer = self.prompts.relink(self.window, rec_id, kind, str(rel), project.root)
                if answer is None:
                    asking = False      # one "skip" skips the rest: do not nag
                else:
                    found = Path(answer)
                    folders.insert(0, found.parent)
            if found is None:
                still.append((rec_id, kind, rel))
                continue
            try:
                project.relink_media(rec_id, kind, found.resolve())
            except BadInput as exc:   # not a file: say so, keep the recording as it was
                self.prompts.error(self.window, "Relink media", str(exc))
                still.append((rec_id, kind, rel))
                continue
            self.sigMediaChanged.emit(rec_id)
        if still:
            self.status(f"{len(still)} media file(s) missing; their tracks are kept", 0)
        return still

    # ---- settings -----------------------------------------------------------------------------
    def recent_projects(self) -> list[str]:
        value = self.settings.value("recent_projects", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or []) if v]

    def add_recent(self, path: str | Path) -> None:
        p = str(Path(path).resolve())
        recent = [r for r in self.recent_projects() if r != p]
        self.settings.setValue("recent_projects", [p] + recent[:MAX_RECENT - 1])
        self.settings.sync()
        self.sigRecentChanged.emit()

    def status(self, text: str, timeout_ms: int = 4000) -> None:
        self.sigStatusMessage.emit(text, timeout_ms)
