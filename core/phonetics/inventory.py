"""The X-SAMPA phone inventory and the binary articulatory attributes of METHOD §2."""
from __future__ import annotations

import json
from functools import lru_cache

import numpy as np

from ..checks import MAX_LABEL_LENGTH, short
from ..errors import BadInput
from core.resources import resource_path

PHONES_DIR = resource_path("phones")

ATTRIBUTES: tuple[str, ...] = (
    "vowel", "consonant", "silence",
    "bilabial", "labiodental", "dental", "alveolar", "postalveolar", "palatal", "velar", "glottal",
    "stop", "nasal", "fricative", "affricate", "approximant", "lateral",
    "voiced",
    "high", "mid", "low", "front", "central", "back",
    "rounded", "diphthong", "long", "schwa", "rhotic",
)
"""The binary attribute names, in the column order of `Inventory.vector`."""

_ATTR_INDEX = {name: i for i, name in enumerate(ATTRIBUTES)}


def load_json(name: str) -> dict:
    """One table of resources/phones/ as a dict."""
    return json.loads((PHONES_DIR / name).read_text(encoding="utf-8"))


def edit_distance(a: str, b: str) -> int:
    """Levenshtein distance between two short strings."""
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


def nearest_label(label: str, candidates, fold_case: bool = False) -> str | None:
    """The candidate closest to `label` by edit distance (first on ties), None when nothing is
    close or the label is longer than any phone label may be (so the work stays bounded)."""
    if len(label) > MAX_LABEL_LENGTH:
        return None
    key = label.lower() if fold_case else label
    best, best_d = None, None
    for c in candidates:
        d = edit_distance(key, c.lower() if fold_case else c)
        if best_d is None or d < best_d:
            best, best_d = c, d
    if best is None or best_d > max(1, (len(label) + 1) // 2):
        return None
    return best


class Inventory:
    """A phone set: X-SAMPA labels (incl. "sil") with one boolean attribute vector each."""

    def __init__(self, phones: tuple[str, ...], matrix: np.ndarray, ipa: dict[str, str] | None = None):
        if matrix.shape != (len(phones), len(ATTRIBUTES)):
            raise ValueError("attribute matrix does not match phones × ATTRIBUTES")
        self.phones: tuple[str, ...] = tuple(phones)
        self.matrix: np.ndarray = np.asarray(matrix, dtype=bool)   # (P, A), read-only
        self.matrix.setflags(write=False)
        self.ipa: dict[str, str] = dict(ipa or {})
        self._index = {p: i for i, p in enumerate(self.phones)}
        self._aliases: dict[str, str] | None = None

    @classmethod
    def from_table(cls, table: dict) -> "Inventory":
        """Build from the inventory.json structure."""
        if list(table["attributes"]) != list(ATTRIBUTES):
            raise ValueError("inventory table was made for another attribute list; regenerate it")
        rows = table["phones"]
        m = np.zeros((len(rows), len(ATTRIBUTES)), dtype=bool)
        for i, row in enumerate(rows):
            for name in row["attributes"]:
                m[i, _ATTR_INDEX[name]] = True
        return cls(tuple(r["label"] for r in rows), m, {r["label"]: r["ipa"] for r in rows})

    @classmethod
    def default(cls) -> "Inventory":
        """The shipped English inventory (resources/phones/inventory.json), loaded once."""
        return _default_inventory()

    def __len__(self) -> int:
        return len(self.phones)

    def __contains__(self, label: str) -> bool:
        return label in self._index

    def is_known(self, label: str) -> bool:
        return label in self._index

    def index(self, label: str) -> int:
        """Row of `label` in `matrix`; BadInput (with the nearest known label) if unknown."""
        try:
            return self._index[label]
        except KeyError:
            near = self.nearest(label)
            raise BadInput(f"unknown phone label {short(label)} (not in the X-SAMPA inventory)",
                           hint=f"nearest known label: {near!r}" if near else None) from None

    def vector(self, label: str) -> np.ndarray:
        """Attribute vector of `label` in ATTRIBUTES order (a copy, bool)."""
        return self.matrix[self.index(label)].copy()

    def attributes(self, label: str) -> dict[str, bool]:
        row = self.matrix[self.index(label)]
        return {name: bool(v) for name, v in zip(ATTRIBUTES, row)}

    def has(self, label: str, attribute: str) -> bool:
        return bool(self.matrix[self.index(label), _ATTR_INDEX[attribute]])

    def is_vowel(self, label: str) -> bool:
        return self.has(label, "vowel")

    def is_silence(self, label: str) -> bool:
        return self.has(label, "silence")

    def with_attribute(self, attribute: str) -> list[str]:
        """All phones that have `attribute`, in inventory order."""
        col = self.matrix[:, _ATTR_INDEX[attribute]]
        return [p for p, v in zip(self.phones, col) if v]

    def nearest(self, label: str) -> str | None:
        """The known label closest to `label`: itself, an X-SAMPA alias target, else by edit distance."""
        if label in self._index:
            return label
        if len(label) > MAX_LABEL_LENGTH:
            return None
        if self._aliases is None:
            self._aliases = load_json("xsampa.json")["aliases"]
        alias = self._aliases.get(label)
        if alias in self._index:
            return alias
        for p in self.phones:                       # differs only in case, e.g. "SIL", "D" vs "d"
            if p.lower() == label.lower():
                return p
        if any(ord(ch) > 127 for ch in label):      # IPA where X-SAMPA was expected: ɑ → A
            from .alphabets import _ipa_to_xsampa
            xs = _ipa_to_xsampa(label.strip(), self)
            if xs in self._index:
                return xs
        near = nearest_label(label, self.phones)
        # a "nearest" label sharing no symbol with the label (ɑ → p) would only mislead
        return near if near is not None and set(near.lower()) & set(label.lower()) else None


@lru_cache(maxsize=1)
def _default_inventory() -> Inventory:
    return Inventory.from_table(load_json("inventory.json"))
