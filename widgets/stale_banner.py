"""A slim banner saying which results are stale, with the one button that rebuilds them."""
from __future__ import annotations

import html

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QFrame, QHBoxLayout, QLabel, QPushButton, QWidget

STYLE = """
QFrame#staleBanner { background: #4a3b16; border: 1px solid #8a6d1e; border-radius: 4px; }
QFrame#staleBanner QLabel { color: #ffd98a; }
QFrame#staleBanner QPushButton { background: #8a6d1e; color: white; border: 1px solid #b08d2a;
                                 border-radius: 3px; padding: 3px 10px; font-weight: bold; }
QFrame#staleBanner QPushButton:disabled { background: #5a4a20; color: #b0a080; }
"""


class StaleBanner(QFrame):
    """Hidden while everything is current; shows a message and a Rebuild button otherwise."""

    sigRebuildRequested = Signal()           # the user asked to rebuild what is stale

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setObjectName("staleBanner")
        self.setStyleSheet(STYLE)
        self.label = QLabel("")
        self.label.setWordWrap(True)
        self.label.setTextFormat(Qt.TextFormat.RichText)
        self.button = QPushButton("Rebuild")
        self.button.clicked.connect(self.sigRebuildRequested)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(8, 4, 8, 4)
        lay.addWidget(self.label, 1)
        lay.addWidget(self.button)
        self.setVisible(False)

    def show_message(self, text: str, button: str = "Rebuild", tooltip: str = "") -> None:
        """Show `text` (plain) with the button labelled `button`; an empty text hides the banner."""
        self.label.setText(f"⚠ {html.escape(text)}" if text else "")
        self.button.setText(button)
        self.button.setToolTip(tooltip)
        self.setVisible(bool(text))

    def set_enabled(self, enabled: bool) -> None:
        self.button.setEnabled(enabled)
