"""Tree questions about triphones (METHOD §4): attribute and identity questions, answered in bulk."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal, Sequence

import numpy as np

from ..errors import BadInput
from .inventory import ATTRIBUTES, Inventory, load_json

POSITIONS: tuple[str, ...] = ("L", "C", "R")
_POS_INDEX = {p: i for i, p in enumerate(POSITIONS)}
_POS_WORD = {"L": "left", "C": "centre", "R": "right"}
_ATTR_INDEX = {a: i for i, a in enumerate(ATTRIBUTES)}


@dataclass(frozen=True)
class Question:
    """Does the phone at `position` have attribute `name` (kind "attr") / is it phone `name` ("phone")?"""

    position: Literal["L", "C", "R"]
    kind: Literal["attr", "phone"]
    name: str

    def __post_init__(self):
        if self.position not in _POS_INDEX:
            raise BadInput(f"question position must be L, C or R, not {self.position!r}")
        if self.kind not in ("attr", "phone"):
            raise BadInput(f"question kind must be 'attr' or 'phone', not {self.kind!r}")
        if self.kind == "attr" and self.name not in _ATTR_INDEX:
            raise BadInput(f"unknown attribute {self.name!r} in a question",
                           hint="one of " + ", ".join(ATTRIBUTES))

    @property
    def text(self) -> str:
        """Readable form, e.g. "C is vowel", "L is 'p'"."""
        if self.kind == "attr":
            return f"{self.position} is {self.name}"
        return f"{self.position} is {self.name!r}"

    @property
    def description(self) -> str:
        """Longer form for tooltips, e.g. "Is the centre phone a vowel?"."""
        what = self.name if self.kind == "attr" else f"/{self.name}/"
        return f"Is the {_POS_WORD[self.position]} phone {what}?"

    def to_dict(self) -> dict:
        return {"position": self.position, "kind": self.kind, "name": self.name}

    @classmethod
    def from_dict(cls, d: dict) -> "Question":
        return cls(d["position"], d["kind"], d["name"])


def question_set(inventory: Inventory | None = None) -> list[Question]:
    """Every attribute question (position × attribute), then every identity question (position × phone).

    "sil" gets no identity question: it would repeat the `silence` attribute question.
    """
    inv = inventory or Inventory.default()
    qs = [Question(p, "attr", a) for p in POSITIONS for a in ATTRIBUTES]
    qs += [Question(p, "phone", ph) for p in POSITIONS for ph in inv.phones
           if not inv.is_silence(ph)]
    return qs


def phone_answers(questions: Sequence[Question], inventory: Inventory | None = None) -> np.ndarray:
    """(P, Q) bool: the answer of each question when its position holds inventory phone p."""
    inv = inventory or Inventory.default()
    table = np.zeros((len(inv), len(questions)), dtype=bool)
    for j, q in enumerate(questions):
        if q.kind == "attr":
            table[:, j] = inv.matrix[:, _ATTR_INDEX[q.name]]
        else:
            table[inv.index(q.name), j] = True
    return table


def triphone_indices(triphones: Sequence[tuple[str, str, str]],
                     inventory: Inventory | None = None) -> np.ndarray:
    """(N, 3) int array of inventory rows; BadInput naming the first unknown label."""
    inv = inventory or Inventory.default()
    lut = inv._index
    if any(len(t) != 3 for t in triphones):
        raise BadInput("every triphone must have exactly three labels (left, centre, right)")
    flat = [lab for t in triphones for lab in t]
    try:
        idx = np.fromiter((lut[lab] for lab in flat), dtype=np.intp, count=len(flat))
    except KeyError:
        bad = next(i for i, lab in enumerate(flat) if lab not in lut)
        inv.index(flat[bad])                     # raises BadInput with a suggestion
        raise
    return idx.reshape(len(triphones), 3)


def answer_matrix(triphones: Sequence[tuple[str, str, str]], questions: Sequence[Question],
                  inventory: Inventory | None = None) -> np.ndarray:
    """(N, Q) bool answers of every triphone to every question, vectorised over phones (C order)."""
    inv = inventory or Inventory.default()
    questions = list(questions)
    idx = triphone_indices(triphones, inv)
    table = phone_answers(questions, inv)
    out = np.empty((len(questions), len(idx)), dtype=bool)       # transposed: rows are questions
    pos = np.array([_POS_INDEX[q.position] for q in questions], dtype=np.intp)
    for k in range(3):
        cols = np.flatnonzero(pos == k)
        if cols.size:
            out[cols] = np.take(table[:, cols].T, idx[:, k], axis=1)
    return np.ascontiguousarray(out.T)       # row gathers (A[members]) are what trees do most


@lru_cache(maxsize=1)
def _priority() -> tuple[dict[str, int], dict[str, int]]:
    t = load_json("question_priority.json")
    attrs = {a: i for i, a in enumerate(t["attributes"])}
    missing = [a for a in ATTRIBUTES if a not in attrs]
    if missing:
        raise ValueError(f"question_priority.json lacks attributes {missing}")
    return attrs, {p: i for i, p in enumerate(t["positions"])}


def priority_key(question: Question, inventory: Inventory | None = None) -> tuple:
    """Sort key for tie-breaking: smaller wins (attribute questions first, by the resources list)."""
    attrs, positions = _priority()
    if question.kind == "attr":
        return (0, attrs[question.name], positions[question.position], "")
    inv = inventory or Inventory.default()
    rank = inv.phones.index(question.name) if question.name in inv else len(inv)
    return (1, positions[question.position], rank, question.name)
