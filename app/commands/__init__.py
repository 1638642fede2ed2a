"""Every user action that edits data is a QUndoCommand, one module per workspace.

Commands write straight to the project store (SQLite commits each edit at once); the store's
events tell the views what changed, so commands never touch widgets.
"""
from enum import IntEnum


class CommandId(IntEnum):
    """QUndoCommand.id() values for commands that merge (mergeWith)."""

    NUDGE_MARKER = 1001
