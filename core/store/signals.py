"""The change events a Project emits after a commit, and how events of one transaction merge."""
from __future__ import annotations

from ..events import Signal


class ProjectEvents:
    """What changed in a project, emitted after the change is committed (payload in comments).

    Emitted in the thread that committed, after the outermost transaction, once per signal and
    recording per transaction; nothing is emitted for a rolled-back transaction.
    """

    def __init__(self) -> None:
        self.recordings_changed = Signal()   # ()  added, updated, removed or relinked
        self.markers_changed = Signal()      # (rec_id: str, frames: list[int] | None)  None = all
        self.corrections_changed = Signal()  # (rec_id: str)  the correction log grew
        self.alignment_changed = Signal()    # (rec_id: str)
        self.features_changed = Signal()     # (rec_id: str)
        self.database_changed = Signal()     # ()  the viseme database was rebuilt
        self.models_changed = Signal()       # ()
        self.evaluations_changed = Signal()  # ()


def merge_events(pending: list[tuple[str, tuple]]) -> list[tuple[str, tuple]]:
    """One event per (signal, recording), frames of markers_changed united; first-seen order."""
    merged: dict[tuple, list] = {}
    for name, args in pending:
        key = (name, args[0] if args else None)
        if name == "markers_changed":
            old = merged.get(key)
            if old is None:
                merged[key] = [args[0], None if args[1] is None else set(args[1])]
            elif old[1] is not None:
                old[1] = None if args[1] is None else old[1] | set(args[1])
        else:
            merged.setdefault(key, list(args))
    out = []
    for (name, _), args in merged.items():
        if name == "markers_changed" and args[1] is not None:
            args = [args[0], sorted(args[1])]
        out.append((name, tuple(args)))
    return out
