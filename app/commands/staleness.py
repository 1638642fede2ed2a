"""Undoable replacement of stored models by their retrained versions (the Rebuild action)."""
from __future__ import annotations

from PySide6.QtGui import QUndoCommand


class ReplaceModels(QUndoCommand):
    """Store retrained models under their names (one step); undo puts the old ones back."""

    def __init__(self, project, new: list[tuple[str, str, dict]], parent: QUndoCommand | None = None):
        super().__init__(f"Retrain {len(new)} stale model(s)", parent)
        self.project = project
        self.new = [(n, j, dict(m)) for n, j, m in new]
        metas = {m["name"]: m["meta"] for m in project.models()}
        self.old = [(n, project.load_model(n), dict(metas[n])) for n, _j, _m in new]

    def _store(self, rows) -> None:
        with self.project.transaction():
            for name, text, meta in rows:
                self.project.save_model(name, text, meta)

    def redo(self) -> None:
        self._store(self.new)

    def undo(self) -> None:
        self._store(self.old)
