"""Questions the alignment workspace asks: which tiers and alphabet a TextGrid to import uses."""
from __future__ import annotations

from dataclasses import dataclass

from PySide6.QtWidgets import (QComboBox, QDialog, QDialogButtonBox, QFormLayout, QLabel,
                               QVBoxLayout, QWidget)

ALPHABET_CHOICES = (("auto", "guess from the labels"), ("xsampa", "X-SAMPA"),
                    ("arpabet", "ARPAbet (CMU, forced aligners)"), ("ipa", "IPA"),
                    ("sampa", "SAMPA / emu (ANDOSL)"), ("mocha", "MOCHA-TIMIT"))


@dataclass
class ImportChoice:
    """What the user chose for an import."""

    phone_tier: str
    word_tier: str | None
    alphabet: str


def ask_import_options(parent: QWidget | None, file_name: str, tiers: list[str],
                       phone_guess: str | None, word_guess: str | None) -> ImportChoice | None:
    """Ask for the phone tier, word tier and alphabet of a TextGrid (None: cancelled)."""
    dlg = QDialog(parent)
    dlg.setWindowTitle("Import TextGrid")
    phone = QComboBox()
    phone.addItems(tiers)
    if phone_guess in tiers:
        phone.setCurrentText(phone_guess)
    words = QComboBox()
    words.addItem("(none)", None)
    for t in tiers:
        words.addItem(t, t)
    if word_guess in tiers:
        words.setCurrentIndex(tiers.index(word_guess) + 1)
    alphabet = QComboBox()
    for key, text in ALPHABET_CHOICES:
        alphabet.addItem(text, key)
    form = QFormLayout()
    form.addRow("Phone tier", phone)
    form.addRow("Word tier", words)
    form.addRow("Phone labels", alphabet)
    buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok
                               | QDialogButtonBox.StandardButton.Cancel)
    buttons.accepted.connect(dlg.accept)
    buttons.rejected.connect(dlg.reject)
    lay = QVBoxLayout(dlg)
    lay.addWidget(QLabel(f"<b>{file_name}</b><br>The phones are converted to X-SAMPA; every "
                         "other tier is kept and written back on export."))
    lay.addLayout(form)
    lay.addWidget(buttons)
    if dlg.exec() != QDialog.DialogCode.Accepted:
        return None
    return ImportChoice(phone.currentText(), words.currentData(), alphabet.currentData())
