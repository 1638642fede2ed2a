"""The workstation's dark-theme colours and the placeholder label, in one place."""
from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QWidget

BACKGROUND = "#16181d"
TEXT = "#c8ccd4"
MUTED = "#8a8f98"


def message_label(parent: QWidget | None = None) -> QLabel:
    """A centred, wrapping, muted label shown in place of a plot that has nothing to draw."""
    label = QLabel("", parent)
    label.setAlignment(Qt.AlignmentFlag.AlignCenter)
    label.setStyleSheet(f"color: {MUTED}; font-size: 11pt;")
    label.setWordWrap(True)
    return label
