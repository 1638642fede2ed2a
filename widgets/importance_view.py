"""What a forest relies on: importance shares per context group and the top single features.

The window model's groups are time offsets (-200 ms ... +200 ms) plus the timing of the current
phone; the triviseme forest's are context positions and durations. The widget only displays
the (name, share) pairs it is given.
"""
from __future__ import annotations

import html
from typing import Sequence

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QLabel, QScrollArea, QVBoxLayout, QWidget
from widgets.palette import MUTED

BAR = "#8ab4f8"


def _bars(rows: Sequence[tuple[str, float]], width: int = 24) -> str:
    """Rows of name, a bar of block characters scaled to the largest share, and the share."""
    top = max((v for _n, v in rows), default=0.0) or 1.0
    out = ["<table cellspacing=1>"]
    for name, v in rows:
        n = max(1, int(round(width * v / top))) if v > 0 else 0
        out.append(f"<tr><td style='padding-right:6px'>{html.escape(name)}</td>"
                   f"<td style='color:{BAR}'>{'█' * n}</td>"
                   f"<td style='color:{MUTED}; padding-left:6px'>{100 * v:.1f} %</td></tr>")
    out.append("</table>")
    return "".join(out)


class ImportanceView(QWidget):
    """Importance shares of a forest's context groups and its top features, as bars."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.label = QLabel("")
        self.label.setTextFormat(Qt.TextFormat.RichText)
        self.label.setAlignment(Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignLeft)
        self.label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.label.setWordWrap(True)
        scroll = QScrollArea()
        scroll.setWidget(self.label)
        scroll.setWidgetResizable(True)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(scroll)
        self.groups: list[tuple[str, float]] = []
        self.features: list[tuple[str, float]] = []

    def set_importances(self, groups: Sequence[tuple[str, float]],
                        features: Sequence[tuple[str, float]], title: str = "",
                        message: str = "") -> None:
        """Show group shares (in their order) and the top features (largest first)."""
        self.groups, self.features = list(groups), list(features)
        if message or not self.groups:
            self.label.setText(f"<span style='color:{MUTED}'>{html.escape(message)}</span>")
            return
        self.label.setText(
            (f"<b>{html.escape(title)}</b><br>" if title else "")
            + "<b>where in the context</b>" + _bars(self.groups)
            + "<br><b>top features</b>" + _bars(self.features))
