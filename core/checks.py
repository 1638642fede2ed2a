"""Bounds and strict parsers that every reader shares: numbers, times, rates and labels."""
from __future__ import annotations

import math
import re

MAX_TIME_S = 1.0e6
"""Largest time (seconds, about 11.6 days) any file or project may hold; beyond it is absurd."""

MIN_RATE_HZ, MAX_RATE_HZ = 0.1, 1.0e5
"""Sample rates a track may have; outside them the times are wrong, not the rate."""

MAX_FRAMES = 1_000_000
"""Most frames a track read from a file may have (11 hours at 25 fps)."""

MAX_LABEL_LENGTH = 64
"""Longest phone label (characters); longer ones are refused before any suggestion is made."""

_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_NAN = frozenset({"nan", "+nan", "-nan"})


def strict_float(text: str) -> float:
    """A decimal number as written in a CSV (ASCII digits, no `_`, `nan` allowed); ValueError else.

    Python's float() also takes `1_0`, Arabic-Indic digits and surrounding blanks; data files
    must not.
    """
    s = text.strip()
    if s.lower() in _NAN:
        return math.nan
    if not _NUMBER.fullmatch(s):
        raise ValueError(f"not a decimal number: {short(s)}")
    return float(s) + 0.0


def time_problem(value: float) -> str | None:
    """Why `value` cannot be a time in seconds (non-finite, negative or absurd), or None."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"{value!r} is not a number"
    if math.isnan(value):
        return "a time is NaN"
    if math.isinf(value):
        return f"a time is {'' if value > 0 else '-'}infinite"
    if value < 0:
        return f"a time is negative ({value:g} s)"
    if value > MAX_TIME_S:
        return f"a time of {value:.6g} s is absurd (at most {MAX_TIME_S:g} s)"
    return None


def rate_problem(rate: float) -> str | None:
    """Why `rate` (Hz) cannot be a track's sample rate, or None."""
    if not math.isfinite(rate) or not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        return (f"the sample times give a frame rate of {rate:.6g} Hz (expected "
                f"{MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz)")
    return None


def label_problem(label: str) -> str | None:
    """Why `label` is too long to be a phone label, or None."""
    if len(label) > MAX_LABEL_LENGTH:
        return (f"a label of {len(label)} characters ({short(label)}) is too long for a phone "
                f"label (at most {MAX_LABEL_LENGTH})")
    return None


def short(text: str, limit: int = 40) -> str:
    """repr() of `text`, cut to `limit` characters with its length said (for messages)."""
    if len(text) <= limit:
        return repr(text)
    return repr(text[:limit]) + f"... ({len(text)} characters)"
