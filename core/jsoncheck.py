"""Validation of JSON read from files (models, shape-key maps): one message format, naming the
file and the JSON path of the value that is wrong."""
from __future__ import annotations

import json
import math

import numpy as np

from .errors import BadInput

KINDS = {
    "int": "int (a whole number)", "num": "a finite number", "str": "str (text)",
    "bool": "bool (true or false)", "list": "list (a JSON array)", "dict": "dict (a JSON object)",
}


def _is(v, kind: str) -> bool:
    if kind == "int":
        return isinstance(v, int) and not isinstance(v, bool)
    if kind == "num":
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    return isinstance(v, {"str": str, "bool": bool, "list": list, "dict": dict}[kind])


class JsonCheck:
    """Typed field access that raises `error` (BadInput or a subclass) naming file and place."""

    error: type[BadInput] = BadInput

    def __init__(self, file: str | None = None):
        self.file = file

    def fail(self, where: str, msg: str, hint: str | None = None):
        raise self.error(msg, file=self.file, where=where or None, hint=hint)

    def typed(self, v, where: str, kind: str):
        """`v` if it is of `kind` (see KINDS), else the error."""
        if not _is(v, kind):
            try:
                shown = json.dumps(v)[:40]
            except (TypeError, ValueError):
                shown = repr(v)[:40]
            self.fail(where, f"expected {KINDS[kind]}, got {shown}")
        return v

    def get(self, obj, key: str, where: str, kind: str, optional: bool = False):
        """`obj[key]`, checked to be of `kind`; None for an absent optional key."""
        if not isinstance(obj, dict):
            self.fail(where, f"expected an object, got {type(obj).__name__}")
        if key not in obj:
            if optional:
                return None
            self.fail(where, f"missing field '{key}'")
        return self.typed(obj[key], f"{where}.{key}" if where else key, kind)

    def number(self, v, where: str) -> float:
        """A finite number as float."""
        return float(self.typed(v, where, "num"))

    def vector(self, obj, key: str, where: str, n: int) -> np.ndarray:
        """`obj[key]` as n finite numbers."""
        v = self.get(obj, key, where, "list")
        if len(v) != n:
            self.fail(f"{where}.{key}", f"expected {n} numbers, got {len(v)}")
        for i, x in enumerate(v):
            self.typed(x, f"{where}.{key}[{i}]", "num")
        return np.array(v, dtype=np.float64)
