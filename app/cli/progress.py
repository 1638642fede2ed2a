"""Progress on stderr for long CLI steps, and a Job wired to Ctrl-C."""
from __future__ import annotations

import sys
import time

from core.jobs import Job


class StderrProgress:
    """Prints `message  done/total` on stderr, at most ~10 times a second; quiet if not wanted."""

    def __init__(self, label: str = "", quiet: bool = False) -> None:
        self.label = label
        self.quiet = quiet
        self._last = 0.0
        self._tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int, message: str = "") -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if done < total and now - self._last < 0.1:
            return
        self._last = now
        pct = f"{100.0 * done / total:5.1f}%" if total else ""
        line = f"{self.label}{pct} {done}/{total} {message}"
        if self._tty:
            sys.stderr.write("\r" + line[:120].ljust(120))
            if done >= total:
                sys.stderr.write("\n")
        elif done >= total or done == 0 or now - getattr(self, "_lastline", 0.0) > 2.0:
            self._lastline = now
            sys.stderr.write(line + "\n")
        sys.stderr.flush()


def cli_job(label: str = "", quiet: bool = False) -> Job:
    """A Job that reports to stderr (Ctrl-C raises KeyboardInterrupt, handled by the CLI)."""
    return Job(progress=StderrProgress(label, quiet))
