"""Phonetic context as numbers: the design matrices of the window and triviseme forests.

A phone is its binary attributes (METHOD §2); phones the inventory lacks take the attributes of
the nearest inventory phone. Instants before the first phone or after the last are silence.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..model import SILENCE, Interval

WINDOW_OFFSETS: tuple[float, ...] = tuple(round(-0.2 + 0.04 * k, 3) for k in range(11))
"""Time offsets (s) of the window model: -200 to +200 ms in 40 ms steps."""
CONTEXT = 2
"""Phones of context on each side of a triviseme forest's centre phone."""


class PhoneTable:
    """Attribute vectors of phone labels (cached); `unknown` collects labels not in the inventory."""

    def __init__(self) -> None:
        from ..phonetics import ATTRIBUTES, Inventory
        self.inventory = Inventory.default()
        self.attributes = tuple(ATTRIBUTES)
        self.phones = tuple(self.inventory.phones)
        self._index = {p: i for i, p in enumerate(self.phones)}
        self._rows: dict[str, np.ndarray] = {}

    def vector(self, label: str) -> np.ndarray:
        """(A,) float32 attributes of a label (the nearest known phone's for an unknown one)."""
        row = self._rows.get(label)
        if row is None:
            known = label if self.inventory.is_known(label) else self.inventory.nearest(label)
            row = np.zeros(len(self.attributes), dtype=np.float32)
            if known is not None:
                row[:] = np.asarray(self.inventory.vector(known), dtype=np.float32)
            self._rows[label] = row
        return row

    def matrix(self, labels: Sequence[str]) -> np.ndarray:
        """(K, A) attributes of several labels."""
        if not len(labels):
            return np.zeros((0, len(self.attributes)), dtype=np.float32)
        return np.stack([self.vector(lb) for lb in labels])

    def identity(self, labels: Sequence[str]) -> np.ndarray:
        """(K, P) one-hot phone identity (zeros for a label outside the inventory)."""
        out = np.zeros((len(labels), len(self.phones)), dtype=np.float32)
        for k, lb in enumerate(labels):
            j = self._index.get(lb)
            if j is not None:
                out[k, j] = 1.0
        return out


_TABLE: PhoneTable | None = None


def table() -> PhoneTable:
    """The shared PhoneTable of the default inventory."""
    global _TABLE
    if _TABLE is None:
        _TABLE = PhoneTable()
    return _TABLE


@dataclass(frozen=True)
class FeatureNames:
    """What each column of a design matrix is (for importances)."""

    names: tuple[str, ...]
    groups: tuple[str, ...]                  # e.g. "-80 ms", "phone -1", "timing"


def _arrays(phones: Sequence[Interval]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    starts = np.array([p.start for p in phones], dtype=np.float64)
    ends = np.array([p.end for p in phones], dtype=np.float64)
    return starts, ends, [p.label for p in phones]


def window_width(n_offsets: int, relative: int = CONTEXT) -> int:
    """Columns of window_features."""
    return n_offsets * len(table().attributes) + 4 + (2 * relative + 1) * \
        (len(table().attributes) + 2)


def window_features(phones: Sequence[Interval], times: np.ndarray,
                    offsets: Sequence[float] = WINDOW_OFFSETS,
                    relative: int = CONTEXT) -> np.ndarray:
    """(T, window_width) float32 per instant t: the attributes of the phone active at t+o for
    every offset o; the position in, the duration of, the time since the start of and the time
    to the end of the phone active at t; then for the phones k-r..k+r around that phone k their
    attributes, start time relative to t and duration (exact boundaries, which the time grid
    of offsets only samples)."""
    tab = table()
    t = np.asarray(times, dtype=np.float64).ravel()
    starts, ends, labels = _arrays(phones)
    attrs = np.vstack([tab.matrix(labels), tab.vector(SILENCE)[None, :]])   # last row: outside
    K = len(phones)
    A = attrs.shape[1]
    out = np.empty((len(t), window_width(len(offsets), relative)), dtype=np.float32)
    for j, o in enumerate(offsets):
        q = t + float(o)
        k = np.searchsorted(starts, q, side="right") - 1
        outside = (k < 0) | (q > ends[-1])
        k = np.where(outside, K, np.clip(k, 0, K - 1))
        out[:, j * A:(j + 1) * A] = attrs[k]
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, K - 1)
    dur = ends[k] - starts[k]
    since = np.clip(t - starts[k], 0.0, None)
    pos = np.divide(since, dur, out=np.full_like(t, 0.5), where=dur > 0)
    base = len(offsets) * A
    out[:, base] = np.clip(pos, 0.0, 1.0)
    out[:, base + 1] = dur
    out[:, base + 2] = since
    out[:, base + 3] = np.clip(ends[k] - t, 0.0, None)
    col = base + 4
    for d in range(-relative, relative + 1):
        kk = k + d
        beyond = (kk < 0) | (kk >= K)
        kc = np.clip(kk, 0, K - 1)
        out[:, col:col + A] = attrs[np.where(beyond, K, kc)]
        edge = np.where(kk < 0, starts[0], ends[-1])
        out[:, col + A] = np.where(beyond, edge, starts[kc]) - t
        out[:, col + A + 1] = np.where(beyond, 0.0, ends[kc] - starts[kc])
        col += A + 2
    return out


def window_names(offsets: Sequence[float] = WINDOW_OFFSETS,
                 relative: int = CONTEXT) -> FeatureNames:
    """Names and groups of the window_features columns."""
    attrs = table().attributes
    names, groups = [], []
    for o in offsets:
        g = f"{o * 1000:+.0f} ms"
        names += [f"{g} {a}" for a in attrs]
        groups += [g] * len(attrs)
    names += ["position in phone", "phone duration", "time since phone start",
              "time to phone end"]
    groups += ["timing"] * 4
    for d in range(-relative, relative + 1):
        g = f"phone {d:+d}"
        names += [f"{g} {a}" for a in attrs] + [f"{g} start", f"{g} duration"]
        groups += [g] * len(attrs) + ["timing"] * 2
    return FeatureNames(tuple(names), tuple(groups))


def context_features(phones: Sequence[Interval], context: int = CONTEXT) -> np.ndarray:
    """(K, (2c+1)·A + 3·P + 2c+1) float32 per phone: attributes of phones k-c..k+c, identity of
    k-1, k, k+1, and the durations of k-c..k+c (silence, zero length, beyond the edges)."""
    tab = table()
    starts, ends, labels = _arrays(phones)
    K = len(phones)
    c = int(context)
    pad = [SILENCE] * c
    lab = pad + labels + pad
    dur = np.concatenate([np.zeros(c), ends - starts, np.zeros(c)]).astype(np.float32)
    attrs = tab.matrix(lab)
    ident = tab.identity(lab)
    blocks = [attrs[c + d:c + d + K] for d in range(-c, c + 1)]
    blocks += [ident[c + d:c + d + K] for d in (-1, 0, 1)]
    blocks.append(np.stack([dur[c + d:c + d + K] for d in range(-c, c + 1)], axis=1))
    return np.hstack(blocks).astype(np.float32)


def context_names(context: int = CONTEXT) -> FeatureNames:
    """Names and groups of the context_features columns."""
    tab = table()
    names, groups = [], []
    for d in range(-context, context + 1):
        g = f"phone {d:+d}"
        names += [f"{g} {a}" for a in tab.attributes]
        groups += [g] * len(tab.attributes)
    for d in (-1, 0, 1):
        g = f"phone {d:+d}"
        names += [f"{g} is {p}" for p in tab.phones]
        groups += [g] * len(tab.phones)
    for d in range(-context, context + 1):
        names.append(f"phone {d:+d} duration")
        groups.append("durations")
    return FeatureNames(tuple(names), tuple(groups))
