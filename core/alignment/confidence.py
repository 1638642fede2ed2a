"""A confidence in [0, 1] for every aligned phone: how likely its start is within 20 ms of the truth.

A logistic model of seven measurements of the phone's start boundary: the strength and sharpness
of the spectral change there (refine.Evidence), the spectral contrast across it, the acoustic fit (pocketsphinx's
score per frame) of the phones either side, whether either is at the 30 ms minimum that the
HMM topology forces, and both durations. The coefficients were fitted once on vtl-speaker-a and
checked on the emuR hand labels (`benchmarks/eval_alignment.py --fit-confidence` prints them).
The first phone (starting at the recording's start) takes the confidence of its end.

An utterance whose mean score per frame is far below what matching speech gives (a wrong or
partly wrong transcript) gets every confidence capped at MISMATCH_CAP and a warning.
"""
from __future__ import annotations

import numpy as np

from ..model import Interval, Tier
from .refine import Evidence

TIER_NAME = "phone-confidence"
DOUBTFUL = 0.8
"""Phones below this confidence are "doubtful" (coloured and stepped through in the workspace):
about a sixth of the phones, whose boundaries are off by more than 20 ms 2–3 times as often as
the rest's (vtl-speaker-a and emuR alike)."""

MISMATCH_SCORE = -34.0
"""Mean pocketsphinx score per frame below which the transcript does not fit the audio (matching
speech measured -26 … -8 on vtl-speaker-a and emuR; wrong sentences -43 and below)."""
MISMATCH_CAP = 0.1

FEATURES = ("log_peak", "score_pf", "short", "log_dur_right", "log_dur_left", "local", "contrast")
_MEAN = np.array([0.458, -21.616, 0.207, -2.798, -2.791, 0.758, 4.118])
_SCALE = np.array([0.57, 19.503, 0.405, 0.536, 0.539, 0.256, 2.307])
_COEF = np.array([-0.522, -0.375, 0.306, 0.043, 0.415, -0.022, 0.236])
_INTERCEPT = -1.882


def boundary_features(phones: list[Interval], evidence: list[Evidence],
                      score_pf: list[float]) -> np.ndarray:
    """(N, len(FEATURES)) measurements of the start boundary of every phone (row 0: zeros)."""
    rows = np.zeros((len(phones), len(FEATURES)))
    for j in range(1, len(phones)):
        e = evidence[j]
        dl = max(phones[j - 1].end - phones[j - 1].start, 1e-3)
        dr = max(phones[j].end - phones[j].start, 1e-3)
        rows[j] = [np.log(e.peak + 1e-3), min(score_pf[j - 1], score_pf[j]),
                   float(min(dl, dr) <= 0.035), np.log(dr), np.log(dl), e.local, e.contrast]
    return rows


def error_probability(features: np.ndarray) -> np.ndarray:
    """P(boundary more than 20 ms off) for each row of boundary_features."""
    z = ((features - _MEAN) / _SCALE) @ _COEF + _INTERCEPT
    return 1.0 / (1.0 + np.exp(-z))


def phone_confidences(features: np.ndarray) -> list[float]:
    """Confidence of every phone from its boundary_features row: 1 − P(start > 20 ms off)."""
    phones = features
    if not len(phones):
        return []
    conf = 1.0 - error_probability(features)
    if len(phones) > 1:
        conf[0] = conf[1]
    else:
        conf[0] = 1.0
    return [float(np.clip(round(float(c), 2), 0.0, 1.0)) for c in conf]


def fit_score(phones: list[Interval], score_pf: list[float]) -> float:
    """Mean score per frame over the speech (non-silence) phones, weighted by duration."""
    w = np.array([p.end - p.start for p in phones if p.label != "sil"])
    s = np.array([sc for p, sc in zip(phones, score_pf) if p.label != "sil"])
    if not len(w) or w.sum() <= 0:
        return 0.0
    return float(np.sum(w * s) / w.sum())


def confidence_tier(phones: list[Interval], conf: list[float], xmin: float, xmax: float) -> Tier:
    """The `phone-confidence` interval tier: the phone intervals, each labelled with its number."""
    return Tier(TIER_NAME, "interval", [(p.start, p.end, f"{c:.2f}") for p, c in zip(phones, conf)],
                xmin, xmax)


def confidences_of(alignment) -> list[float] | None:
    """The confidence of each phone from the alignment's `phone-confidence` tier, or None when it
    has none or its intervals no longer match the phones (the alignment was edited by hand)."""
    tier = next((t for t in alignment.other_tiers
                 if t.name == TIER_NAME and t.kind == "interval"), None)
    if tier is None or len(tier.entries) != len(alignment.phones):
        return None
    out = []
    for (s, e, lab), p in zip(tier.entries, alignment.phones):
        if abs(float(s) - p.start) > 1e-6 or abs(float(e) - p.end) > 1e-6:
            return None
        try:
            out.append(float(lab))
        except ValueError:
            return None
    return out


def is_automatic(alignment) -> bool:
    """True when the alignment is the aligner's output untouched (its confidence tier still
    matches its phones); an imported or hand-edited alignment is not."""
    return alignment is not None and confidences_of(alignment) is not None


def doubtful_order(conf: list[float], labels: list[str], threshold: float = DOUBTFUL) -> list[int]:
    """Indices of the doubtful speech phones, worst first (ties: earlier first)."""
    idx = [i for i, (c, lab) in enumerate(zip(conf, labels)) if c < threshold and lab != "sil"]
    return sorted(idx, key=lambda i: (conf[i], i))
