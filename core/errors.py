"""The one exception hierarchy of VisemeLab; every error a user can act on comes from here."""
from __future__ import annotations


class VisemeLabError(Exception):
    """Base class of every error VisemeLab raises on purpose."""


class BadInput(VisemeLabError):
    """Input the user gave is wrong: says which file, where in it, what is wrong and a hint.

    The CLI maps it to exit code 2.
    """

    def __init__(self, message: str, file: str | None = None, where: str | None = None,
                 hint: str | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.where = where
        self.hint = hint
        super().__init__(str(self))

    def __str__(self) -> str:  # "file: where: message (hint: ...)"
        parts = [p for p in (self.file, self.where) if p]
        text = ": ".join(parts + [self.message])
        if self.hint:
            text += f" (hint: {self.hint})"
        return text


class ProjectError(VisemeLabError):
    """The project file itself is unusable (not a project, corrupt, newer schema, locked)."""


class ModelError(BadInput):
    """A model file is of another schema or was edited into nonsense."""


class Cancelled(VisemeLabError):
    """A long job was cancelled by the user; nothing half-written is left behind."""
