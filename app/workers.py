"""Long work off the GUI thread: one job at a time in a QThread, with progress and cancel.

A job is a plain function `fn(job: core.jobs.Job) -> result` that calls `job.step()`. Its result
(or error, or cancellation) is handed back on the GUI thread, where the caller applies it — for
edits, as an undoable command — so the worker never touches widgets or the undo stack.
"""
from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable

from PySide6.QtCore import QMetaObject, QObject, Qt, QThread, Signal, Slot

from core.errors import Cancelled
from core.jobs import Job

JobFn = Callable[[Job], Any]


@dataclass
class JobOutcome:
    """How a job ended: `kind` is "done", "cancelled" or "failed"; result or error as it applies."""

    label: str
    kind: str
    result: Any = None
    error: BaseException | None = None
    trace: str = ""


class _Task(QObject):
    """Runs the function in the worker thread and reports through (queued) signals."""

    sigProgress = Signal(int, int, str)      # done, total, message
    sigEnded = Signal(object)                # JobOutcome

    def __init__(self, label: str, fn: JobFn, job: Job):
        super().__init__()
        self.label, self.fn, self.job = label, fn, job
        self._last_emit = 0.0
        job.progress = self._progress

    def _progress(self, done: int, total: int, message: str) -> None:
        now = time.monotonic()
        if done >= total or now - self._last_emit >= 0.05:   # at most ~20 updates a second
            self._last_emit = now
            self.sigProgress.emit(int(done), int(total), str(message))

    @Slot()
    def run(self) -> None:
        try:
            self.job.check()
            result = self.fn(self.job)
            if self.job.cancelled:
                raise Cancelled("cancelled by the user")
            outcome = JobOutcome(self.label, "done", result=result)
        except Cancelled as exc:
            outcome = JobOutcome(self.label, "cancelled", error=exc)
        except BaseException as exc:  # reported to the user on the GUI thread
            outcome = JobOutcome(self.label, "failed", error=exc, trace=traceback.format_exc())
        self.sigEnded.emit(outcome)


class WorkerRunner(QObject):
    """Runs one long job at a time in a QThread; callbacks run on the GUI thread."""

    sigStarted = Signal(str)                 # label of the job that started
    sigProgress = Signal(int, int, str)      # done, total, message
    sigFinished = Signal(object)             # JobOutcome, after the callbacks ran
    sigBusyChanged = Signal(bool)            # True while a job runs

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._thread: QThread | None = None
        self._task: _Task | None = None
        self._callbacks: dict[str, Callable[[JobOutcome], None] | None] = {}
        self.last_outcome: JobOutcome | None = None

    @property
    def busy(self) -> bool:
        return self._task is not None

    @property
    def label(self) -> str:
        return self._task.label if self._task is not None else ""

    def run(self, label: str, fn: JobFn, on_done: Callable[[Any], None] | None = None,
            on_failed: Callable[[JobOutcome], None] | None = None,
            on_cancelled: Callable[[JobOutcome], None] | None = None) -> Job:
        """Start `fn(job)` in the worker thread; raises RuntimeError if another job still runs."""
        if self.busy:
            raise RuntimeError(f"'{self.label}' is still running; wait for it or cancel it")
        if self._thread is None:
            # one long-lived thread: the store keeps one SQLite connection per thread
            self._thread = QThread()
            self._thread.setObjectName("visemelab-worker")
            self._thread.start()
        job = Job()
        task = _Task(label, fn, job)
        task.moveToThread(self._thread)
        task.sigProgress.connect(self._on_progress)
        task.sigEnded.connect(self._on_ended)
        self._task = task
        self._callbacks = {"done": on_done, "failed": on_failed, "cancelled": on_cancelled}
        self.sigBusyChanged.emit(True)
        self.sigStarted.emit(label)
        QMetaObject.invokeMethod(task, "run", Qt.ConnectionType.QueuedConnection)
        return job

    def cancel(self) -> None:
        """Ask the running job to stop at its next step (no-op when idle)."""
        if self._task is not None:
            self._task.job.cancel()

    def shutdown(self, timeout_ms: int = 60000) -> None:
        """Cancel any job and stop the worker thread, so no thread outlives the window."""
        self.cancel()
        thread, was_busy = self._thread, self.busy
        self._thread = None
        if thread is not None:
            thread.quit()
            thread.wait(timeout_ms)
        self._task = None
        self._callbacks = {}
        if was_busy:
            self.sigBusyChanged.emit(False)

    @Slot(int, int, str)
    def _on_progress(self, done: int, total: int, message: str) -> None:
        if self._task is not None:
            self.sigProgress.emit(done, total, message)

    @Slot(object)
    def _on_ended(self, outcome: JobOutcome) -> None:
        task = self.sender()
        if task is not self._task:     # ended after shutdown(): nobody is waiting for it
            return
        callbacks = self._callbacks
        task.deleteLater()
        self._task = None
        self._callbacks = {}
        cb = callbacks.get(outcome.kind)
        try:
            if cb is not None:
                cb(outcome.result if outcome.kind == "done" else outcome)
        except Exception as exc:  # applying the result failed: report it like a failed job
            outcome = JobOutcome(outcome.label, "failed", error=exc, trace=traceback.format_exc())
            if callbacks.get("failed") is not None:
                callbacks["failed"](outcome)
        self.last_outcome = outcome
        self.sigBusyChanged.emit(False)
        self.sigFinished.emit(outcome)
