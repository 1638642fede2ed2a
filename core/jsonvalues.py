"""The one numpy-to-JSON conversion: numpy scalars and arrays, tuples, sets and paths to plain
Python values (praatIO 6.2.1 wrote corrupt files from numpy floats; STYLE §8)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_default(obj: Any) -> Any:
    """A `json.dumps(default=...)` hook: one non-JSON value → a JSON one; TypeError otherwise."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (tuple, set, frozenset)):
        return list(obj)
    if hasattr(obj, "as_posix"):
        return obj.as_posix()
    raise TypeError(f"cannot store a {type(obj).__name__} as JSON")


def plain(obj: Any, finite: bool = False) -> Any:
    """A JSON-ready copy of `obj` (dict keys as str); with `finite`, NaN and ±inf become None."""
    if isinstance(obj, dict):
        return {str(k): plain(v, finite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [plain(v, finite) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist(), finite)
    if isinstance(obj, np.generic):
        obj = obj.item()
    elif hasattr(obj, "as_posix"):
        return obj.as_posix()
    if finite and isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def plain_finite(obj: Any) -> Any:
    """`plain(obj, finite=True)`: for reports and records, where NaN means "no value" (null)."""
    return plain(obj, finite=True)
