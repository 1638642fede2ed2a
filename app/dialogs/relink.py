"""Ask where a moved media file went (never deletes anything if the user says skip)."""
from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog, QMessageBox, QWidget


def ask_relink(parent: QWidget | None, rec_id: str, kind: str, rel: str,
               root: Path) -> Path | None:
    """Explain what is missing, then let the user pick the file; None when they skip."""
    box = QMessageBox(parent)
    box.setIcon(QMessageBox.Icon.Warning)
    box.setWindowTitle("Media file not found")
    box.setText(f"The {kind} of recording “{rec_id}” is not where the project expects it:\n"
                f"{Path(root) / rel}")
    box.setInformativeText("Its tracks and corrections are kept either way. Locate the file now? "
                           "Other missing files in the same new folder are found automatically.")
    locate = box.addButton("Locate…", QMessageBox.ButtonRole.AcceptRole)
    box.addButton("Skip", QMessageBox.ButtonRole.RejectRole)
    box.exec()
    if box.clickedButton() is not locate:
        return None
    suffix = Path(rel).suffix
    path, _ = QFileDialog.getOpenFileName(parent, f"Where is {Path(rel).name}?", str(root),
                                          f"{kind} (*{suffix});;All files (*)")
    return Path(path) if path else None
