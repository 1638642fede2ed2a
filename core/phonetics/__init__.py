"""Phonetics: the X-SAMPA inventory with METHOD §2's attributes, alphabet conversion, tree questions.

Tables live in `resources/phones/` (see `build.py` for how inventory.json is made from panphon).
"""
from .alphabets import (ALPHABETS, Alphabet, LabelIssue, convert_intervals, convert_intervals_report,
                        guess_alphabet, is_silence_label, labels_error, merge_silences,
                        normalise_silence, suggest, to_xsampa, unknown_label_error)
from .inventory import ATTRIBUTES, PHONES_DIR, Inventory, edit_distance
from .questions import (POSITIONS, Question, answer_matrix, phone_answers, priority_key,
                        question_set, triphone_indices)

__all__ = [
    "ALPHABETS", "ATTRIBUTES", "Alphabet", "Inventory", "LabelIssue", "PHONES_DIR", "POSITIONS",
    "Question", "answer_matrix", "convert_intervals", "convert_intervals_report", "edit_distance",
    "guess_alphabet", "is_silence_label", "labels_error", "merge_silences", "normalise_silence",
    "phone_answers", "priority_key", "question_set", "suggest", "to_xsampa", "triphone_indices",
    "unknown_label_error",
]
