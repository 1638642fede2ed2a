"""One way to make a workspace action: text, slot, shortcuts scoped to the workspace, tooltip."""
from __future__ import annotations

from typing import Callable, Sequence

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QWidget


def make_action(owner: QWidget, text: str, slot: Callable[[], object],
                keys: Sequence[str] | str = (), tip: str = "", short: str = "") -> QAction:
    """A QAction on `owner` whose shortcuts work while focus is inside it; the tooltip shows the key."""
    keys = [keys] if isinstance(keys, str) else list(keys)
    a = QAction(text, owner)
    if short:
        a.setIconText(short)
    if keys:
        a.setShortcuts([QKeySequence(k) for k in keys])
    a.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
    a.setToolTip(f"{tip or text}" + (f"  ({keys[0]})" if keys else ""))
    a.triggered.connect(lambda _checked=False: slot())
    owner.addAction(a)
    return a
