"""Encoding of arrays and dicts for SQLite: raw little-endian BLOBs and JSON text, never pickle."""
from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from typing import Any

import numpy as np

from ..jsonvalues import json_default as _jsonable

F8 = np.dtype("<f8")
F4 = np.dtype("<f4")
I1 = np.dtype("i1")


def to_blob(a: Any, dtype: np.dtype) -> bytes:
    """The raw bytes of `a` as the given (explicitly little-endian) dtype, C order."""
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


def from_blob(blob: bytes, dtype: np.dtype, shape: tuple[int, ...], native: type) -> np.ndarray:
    """A writable native-endian array of `shape` decoded from a BLOB written by to_blob."""
    return np.frombuffer(blob, dtype=dtype).reshape(shape).astype(native, copy=True)


def dumps(obj: Any) -> str:
    """JSON text of obj; numpy scalars/arrays and paths become plain values (NaN kept as NaN)."""
    return json.dumps(obj, default=_jsonable, ensure_ascii=False)


def loads(text: str | None, default: Any = None) -> Any:
    """Parse JSON text written by dumps; None/empty gives default."""
    return default if not text else json.loads(text)


def real(x: Any) -> float | None:
    """A float for an SQLite REAL column; NaN becomes NULL (SQLite cannot hold NaN)."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


def unreal(x: float | None) -> float:
    """Back from an SQLite REAL: NULL is NaN."""
    return math.nan if x is None else float(x)


def now() -> str:
    """The current time as ISO 8601 UTC with milliseconds."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")
