"""Parse stored models off the GUI thread: validating a big model's JSON takes a noticeable while.

Reads only (the store gives each thread its own connection), so it runs beside the worker
runner's one job instead of queueing behind it; results come back as a queued Qt signal.
"""
from __future__ import annotations

from PySide6.QtCore import QObject, QThreadPool, Signal


class ModelLoader(QObject):
    """Loads models of any family by name in a one-thread pool; emits sigLoaded on the GUI thread."""

    sigLoaded = Signal(str, str, object, str)   # name, sha, Model (None on error), error text

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._pool = QThreadPool(self)
        self._pool.setMaxThreadCount(1)
        self._pending: set[tuple[str, str]] = set()
        self.sigLoaded.connect(self._done)

    def load(self, project, name: str, sha: str) -> None:
        """Start loading model `name` (whose JSON has fingerprint `sha`) unless it already is."""
        key = (name, sha)
        if key in self._pending:
            return
        self._pending.add(key)
        self._pool.start(lambda: self._run(project, name, sha))

    def _run(self, project, name: str, sha: str) -> None:
        from core.models import load_model_text
        try:
            model = load_model_text(project.load_model(name), file=f"model {name}")
            self.sigLoaded.emit(name, sha, model, "")
        except Exception as exc:  # a closed project, a damaged model: say so, never crash
            self.sigLoaded.emit(name, sha, None, str(exc))

    def _done(self, name: str, sha: str, _model, _error: str) -> None:
        self._pending.discard((name, sha))

    @property
    def busy(self) -> bool:
        return bool(self._pending)

    def wait(self, timeout_ms: int = 30000) -> None:
        """Block until every load started has finished (before closing the project)."""
        self._pool.waitForDone(timeout_ms)
