"""Preview of a corpus folder before importing it: what will come in, and what is wrong."""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (QDialog, QDialogButtonBox, QLabel, QListWidget, QListWidgetItem,
                               QTreeWidget, QTreeWidgetItem, QVBoxLayout, QWidget)


def _yes(flag) -> str:
    return "✓" if flag else "–"


class ImportPreviewDialog(QDialog):
    """Shows read_corpus(strict=False)'s utterances and problems; Import or Cancel."""

    def __init__(self, folder: Path, preview, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle(f"Import {Path(folder).name}")
        self.resize(720, 520)
        lay = QVBoxLayout(self)
        utts = list(preview.utterances)
        problems = list(preview.problems)
        lay.addWidget(QLabel(f"<b>{len(utts)}</b> recording(s) in <tt>{folder}</tt>; "
                             f"<b>{len(problems)}</b> problem(s)."))
        table = QTreeWidget()
        table.setRootIsDecorated(False)
        table.setHeaderLabels(["recording", "video", "audio", "phones", "markers", "features",
                               "duration"])
        for u in utts:
            r = u.recording
            it = QTreeWidgetItem([r.id, _yes(r.video), _yes(r.audio),
                                  str(len(u.alignment.phones)) if u.alignment else "–",
                                  _yes(u.markers is not None), _yes(u.features is not None),
                                  f"{r.duration:.2f} s" if r.duration else ""])
            table.addTopLevelItem(it)
        table.setColumnWidth(0, 160)
        lay.addWidget(table, 3)
        lay.addWidget(QLabel("Problems:" if problems else "No problems found."))
        plist = QListWidget()
        for p in problems:
            item = QListWidgetItem(str(p))
            item.setForeground(QColor("#ff9f43"))
            plist.addItem(item)
        plist.setVisible(bool(problems))
        lay.addWidget(plist, 2)
        n_errors = sum(1 for p in problems if str(p).startswith("error:"))
        if n_errors:   # the import is all or nothing, like `visemelab import`: say so up front
            note = QLabel(f"<b>{n_errors}</b> recording(s) have errors. An import is all or "
                          "nothing, so fix them (or move them out of the folder) and import again.")
            note.setWordWrap(True)
            note.setStyleSheet("color: #ff6b6b;")
            lay.addWidget(note)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Cancel)
        ok = buttons.addButton("Import", QDialogButtonBox.ButtonRole.AcceptRole)
        ok.setEnabled(bool(utts) and not n_errors)
        self.import_button = ok
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        lay.addWidget(buttons)
        self.table, self.problems = table, plist
        self.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose, False)
