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


class Background(QObject):
    """Quick read-only computations off the GUI thread (no progress, no cancel; the latest wins).

    For work a view needs when something opens (a spectrogram), which must not wait for the
    runner's one long job. `submit(key, fn)` runs `fn()` in a pool thread; `sigDone(key, result)`
    is emitted on the GUI thread, only for the latest submission of that key.
    """

    sigDone = Signal(object, object)         # key, result of fn()
    _sigResult = Signal(object, int, object)  # private: key, token, result (from a pool thread)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        # a Python thread, not QThreadPool + QRunnable.create: the pool deletes a finished
        # QRunnable behind shiboken's back, and a later QObject at the same address came back
        # as that stale QRunnable wrapper (crashes in pyqtgraph when a window was built)
        from concurrent.futures import ThreadPoolExecutor
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="background")
        self._futures: set = set()
        self._tokens: dict[object, int] = {}
        self._sigResult.connect(self._on_result, Qt.ConnectionType.QueuedConnection)

    def submit(self, key, fn: Callable[[], Any]) -> None:
        """Compute `fn()` in the background; an earlier pending result of `key` is dropped."""
        token = self._tokens.get(key, 0) + 1
        self._tokens[key] = token

        def run() -> None:
            if self._tokens.get(key) != token:   # superseded before it started
                return
            try:
                result = fn()
            except Exception as exc:             # delivered as the result: the view says why
                result = exc
            try:
                self._sigResult.emit(key, token, result)
            except RuntimeError:                 # the receiver was deleted meanwhile
                pass
        fut = self._pool.submit(run)
        self._futures.add(fut)
        fut.add_done_callback(self._futures.discard)

    def _wait(self, timeout_ms: int) -> None:
        from concurrent.futures import wait
        wait(list(self._futures), timeout=timeout_ms / 1000.0)

    def settle(self, timeout_ms: int = 30000) -> None:
        """Wait for pending work and deliver its results (screenshots, tests)."""
        from PySide6.QtCore import QCoreApplication
        self._wait(timeout_ms)
        QCoreApplication.processEvents()

    def shutdown(self, timeout_ms: int = 30000) -> None:
        """Drop pending results and wait for the running computation, so no thread outlives us."""
        self._tokens.clear()
        self._wait(timeout_ms)

    @Slot(object, int, object)
    def _on_result(self, key, token: int, result) -> None:
        if self._tokens.get(key) == token:
            del self._tokens[key]
            self.sigDone.emit(key, result)
