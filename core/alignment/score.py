"""Boundary error of an alignment against a reference: phones paired by edit distance, not by label.

Pairing with substitutions (not only identical labels) keeps boundaries whose phone the aligner
labelled differently (e.g. ARPAbet AH as `V` against a reference `@`) in the score, so the figure
is not flattered by dropping the hard cases. A silence is never paired with a speech phone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import SILENCE, Interval

_SUB = 1.0          # substitution cost; an insertion or deletion costs 1
_EPS = 1e-9


@dataclass
class BoundaryScore:
    """Signed errors (hyp − ref, seconds) of the paired phone starts, and how many there were."""

    errors: np.ndarray          # (N,) signed seconds
    n_reference: int            # reference boundaries that could be paired (inside the domain)
    labels: list[tuple[str, str]]   # (left, right) reference labels of each boundary

    @property
    def abs_ms(self) -> np.ndarray:
        """|error| in ms, rounded to 0.01 ms so that float noise does not tip thresholds."""
        return np.round(np.abs(self.errors) * 1000.0, 2)

    def summary(self) -> dict:
        """Median, 90th percentile, share within 20 / 40 ms, bias and coverage."""
        a = self.abs_ms
        if not len(a):
            return {"n": 0, "n_reference": self.n_reference}
        return {"n": int(len(a)), "n_reference": int(self.n_reference),
                "coverage": float(len(a) / max(self.n_reference, 1)),
                "median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
                "within_20ms": float(np.mean(a <= 20.0)), "within_40ms": float(np.mean(a <= 40.0)),
                "bias_ms": float(np.mean(self.errors) * 1000.0)}

    def __add__(self, other: "BoundaryScore") -> "BoundaryScore":
        return BoundaryScore(np.concatenate([self.errors, other.errors]),
                             self.n_reference + other.n_reference, self.labels + other.labels)

    @classmethod
    def empty(cls) -> "BoundaryScore":
        return cls(np.zeros(0), 0, [])


def _cost(a: str, b: str) -> float:
    if a == b:
        return 0.0
    if (a == SILENCE) != (b == SILENCE):
        return 2.0 + _EPS        # never pair a pause with a phone: delete + insert instead
    return _SUB + _EPS           # on ties prefer a match plus an insertion to a substitution


def pair_phones(ref: list[str], hyp: list[str]) -> list[tuple[int, int]]:
    """Index pairs (i, j) of an edit-distance alignment of two label sequences (matches and
    substitutions), in order."""
    n, m = len(ref), len(hyp)
    d = np.zeros((n + 1, m + 1))
    d[:, 0] = np.arange(n + 1)
    d[0, :] = np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i, j] = min(d[i - 1, j - 1] + _cost(ref[i - 1], hyp[j - 1]),
                          d[i - 1, j] + 1.0, d[i, j - 1] + 1.0)
    pairs: list[tuple[int, int]] = []
    i, j = n, m
    while i > 0 and j > 0:
        if abs(d[i, j] - (d[i - 1, j - 1] + _cost(ref[i - 1], hyp[j - 1]))) < 1e-12:
            pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif abs(d[i, j] - (d[i - 1, j] + 1.0)) < 1e-12:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


def boundary_errors(ref: list[Interval], hyp: list[Interval], xmin: float = 0.0,
                    xmax: float | None = None) -> BoundaryScore:
    """Start-time errors of the paired phones, for every reference start inside (xmin, xmax)."""
    end = float("inf") if xmax is None else xmax - 1e-6
    inside = [i for i, p in enumerate(ref) if xmin + 1e-6 < p.start < end]
    pairs = pair_phones([p.label for p in ref], [p.label for p in hyp])
    errs, labels = [], []
    for i, j in pairs:
        if xmin + 1e-6 < ref[i].start < end:
            errs.append(hyp[j].start - ref[i].start)
            labels.append((ref[i - 1].label if i else "", ref[i].label))
    return BoundaryScore(np.asarray(errs, dtype=float), len(inside), labels)


def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of `scores` for the positives (ties count half)."""
    pos, neg = scores[positive], scores[~positive]
    if not len(pos) or not len(neg):
        return float("nan")
    order = np.argsort(np.r_[pos, neg], kind="mergesort")
    ranks = np.empty(len(order))
    allv = np.r_[pos, neg][order]
    i = 0
    while i < len(allv):                 # average ranks of ties
        j = i
        while j + 1 < len(allv) and allv[j + 1] == allv[i]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2 + 1
        i = j + 1
    return float((ranks[:len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))
