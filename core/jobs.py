"""Progress reporting and cancellation for long work, shared by the CLI and the GUI workers."""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable

from .errors import Cancelled

ProgressFn = Callable[[int, int, str], None]  # (done, total, message)


@dataclass
class Job:
    """Handle a long function receives: report progress with step(), poll cancel with check()."""

    progress: ProgressFn | None = None
    cancel_event: threading.Event = field(default_factory=threading.Event)

    def step(self, done: int, total: int, message: str = "") -> None:
        """Report that `done` of `total` units are finished, then honour a pending cancel."""
        if self.progress is not None:
            self.progress(done, total, message)
        self.check()

    def check(self) -> None:
        """Raise Cancelled if cancel() was called."""
        if self.cancel_event.is_set():
            raise Cancelled("cancelled by the user")

    def cancel(self) -> None:
        """Ask the job to stop at its next check()."""
        self.cancel_event.set()

    @property
    def cancelled(self) -> bool:
        return self.cancel_event.is_set()


def null_job() -> Job:
    """A job that reports nowhere and is never cancelled."""
    return Job()
