"""Questions the application asks the user, behind one object so tests can answer them.

`Prompts` opens real dialogs; a test passes its own subclass (or sets attributes) to inject
answers, e.g. where a moved video went, without any window appearing.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog, QMessageBox, QWidget


class Prompts:
    """Default answers come from dialogs; override any method to answer programmatically."""

    def new_project_path(self, parent: QWidget | None) -> Path | None:
        path, _ = QFileDialog.getSaveFileName(parent, "New project", "",
                                              "VisemeLab project (*.vlab)")
        if not path:
            return None
        return Path(path if path.endswith(".vlab") else path + ".vlab")

    def open_project_path(self, parent: QWidget | None) -> Path | None:
        path, _ = QFileDialog.getOpenFileName(parent, "Open project", "",
                                              "VisemeLab project (*.vlab)")
        return Path(path) if path else None

    def corpus_folder(self, parent: QWidget | None) -> Path | None:
        path = QFileDialog.getExistingDirectory(parent, "Import corpus folder")
        return Path(path) if path else None

    def confirm_import(self, parent: QWidget | None, folder: Path, preview) -> bool:
        from app.dialogs.import_preview import ImportPreviewDialog
        return ImportPreviewDialog(folder, preview, parent).exec() == ImportPreviewDialog.Accepted

    def relink(self, parent: QWidget | None, rec_id: str, kind: str, rel: str,
               root: Path) -> Path | None:
        from app.dialogs.relink import ask_relink
        return ask_relink(parent, rec_id, kind, rel, root)

    def export_path(self, parent: QWidget | None, title: str, suggested: str,
                    filters: str) -> Path | None:
        """Where to write an export (a file-save dialog); None when cancelled."""
        path, _ = QFileDialog.getSaveFileName(parent, title, suggested, filters)
        return Path(path) if path else None

    def abtest_rater(self, parent: QWidget | None) -> tuple[Path, str] | None:
        """The A/B test folder to rate and the rater's name; None when cancelled."""
        from PySide6.QtWidgets import QInputDialog
        folder = QFileDialog.getExistingDirectory(parent, "A/B test folder (made by abtest make)")
        if not folder:
            return None
        name, ok = QInputDialog.getText(parent, "Rater", "Your name (your answers are kept under it):")
        return (Path(folder), name.strip()) if ok and name.strip() else None

    def error(self, parent: QWidget | None, title: str, text: str) -> None:
        QMessageBox.critical(parent, title, text)

    def confirm(self, parent: QWidget | None, title: str, text: str) -> bool:
        return QMessageBox.question(parent, title, text) == QMessageBox.StandardButton.Yes


def error_text(error: BaseException | str, trace: str = "") -> str:
    """The text to show for a failed job or action: a VisemeLab error as it is (it names the
    file and what is wrong); anything else is a bug, said so, with its trace on stderr."""
    from core.errors import VisemeLabError
    if isinstance(error, (VisemeLabError, str)):
        return str(error)
    if trace:
        import sys
        print(trace, file=sys.stderr)
    return (f"An internal error (a bug in VisemeLab): {type(error).__name__}: {error}\n\n"
            "Nothing half-done was saved. The details were printed on the console.")

