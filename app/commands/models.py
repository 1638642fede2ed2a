"""Undoable edits of the project's stored models: add a trained model, delete one, rename one.

Each command keeps the model's JSON text and metadata, so undo and redo write one state or the
other to the store (`Project.save_model` / `remove_model`), whose `models_changed` event
refreshes the views.
"""
from __future__ import annotations

from PySide6.QtGui import QUndoCommand

from core.errors import BadInput


def unique_name(existing, base: str) -> str:
    """`base`, or `base (2)`, `base (3)`… whichever is not in `existing`."""
    names = set(existing)
    if base not in names:
        return base
    k = 2
    while f"{base} ({k})" in names:
        k += 1
    return f"{base} ({k})"


def check_new_name(project, name: str, old: str | None = None) -> str:
    """The stripped name, or BadInput when it is empty or another model has it."""
    new = (name or "").strip()
    if not new:
        raise BadInput("a model needs a non-empty name", where="model name")
    taken = {m["name"] for m in project.models()} - ({old} if old else set())
    if new in taken:
        raise BadInput(f"there is already a model named {new!r}", where="model name",
                       hint="pick another name, or delete that model first")
    return new


class AddModel(QUndoCommand):
    """Store a newly trained model; undo removes it again, redo stores it back."""

    def __init__(self, project, name: str, model_json: str, meta: dict,
                 parent: QUndoCommand | None = None):
        super().__init__(f"Train model {name}", parent)
        self.project, self.name = project, name
        self.model_json, self.meta = model_json, dict(meta)

    def redo(self) -> None:
        self.project.save_model(self.name, self.model_json, self.meta)

    def undo(self) -> None:
        self.project.remove_model(self.name)


class DeleteModel(QUndoCommand):
    """Remove a stored model; undo stores it back with its JSON and settings unchanged."""

    def __init__(self, project, name: str, parent: QUndoCommand | None = None):
        super().__init__(f"Delete model {name}", parent)
        self.project, self.name = project, name
        self.model_json = project.load_model(name)        # BadInput if there is none
        self.meta = next(m["meta"] for m in project.models() if m["name"] == name)

    def redo(self) -> None:
        self.project.remove_model(self.name)

    def undo(self) -> None:
        self.project.save_model(self.name, self.model_json, self.meta)


class RenameModel(QUndoCommand):
    """Give a stored model another name (one transaction: store under the new, drop the old)."""

    def __init__(self, project, old: str, new: str, parent: QUndoCommand | None = None):
        new = check_new_name(project, new, old)
        super().__init__(f"Rename model {old} → {new}", parent)
        self.project, self.old, self.new = project, old, new
        self.model_json = project.load_model(old)
        self.meta = next(m["meta"] for m in project.models() if m["name"] == old)

    def _move(self, a: str, b: str) -> None:
        with self.project.transaction():
            self.project.save_model(b, self.model_json, self.meta)
            self.project.remove_model(a)

    def redo(self) -> None:
        self._move(self.old, self.new)

    def undo(self) -> None:
        self._move(self.new, self.old)
