"""Articulation gain: how far a forest's predictions are stretched about the channel mean.

Averaging many trees pulls predictions towards the mean (under-articulation). The gain is
measured, never set by hand: the training utterances are cut in two, a forest with the same
settings fitted on each half predicts the other, and per channel
- "calibrated": the least-squares slope of the measured on the predicted values (the gain that
  minimises held-out RMSE);
- "matched": the ratio of their standard deviations (predictions as varied as the speaker,
  the global-variance idea of statistical speech synthesis), capped at the calibrated slope
  plus MATCH_HEADROOM so noisy data (low correlation) is not blown up;
- "none": 1.
Only training utterances take part.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

MATCH_HEADROOM = 0.1
"""How far above the RMSE-optimal slope the matched gain may go."""


def held_out_parts(fit: Callable, Xs: Sequence[np.ndarray], ys: Sequence[np.ndarray],
                   models: list | None = None) -> list[np.ndarray] | None:
    """Each utterance's rows predicted by a forest fitted on the other half of the utterances
    (utterances alternate between halves), in the order given; None with < 2 utterances.
    `models`, when given, receives (indices of the utterances it predicted, fitted model) of
    both halves."""
    if len(Xs) < 2:
        return None
    halves = [list(range(0, len(Xs), 2)), list(range(1, len(Xs), 2))]
    out: list = [None] * len(Xs)
    for a, b in (halves, halves[::-1]):
        model = fit(np.vstack([Xs[i] for i in a]), np.vstack([ys[i] for i in a]))
        pred = model.predict(np.vstack([Xs[i] for i in b]))
        pred = pred.reshape(len(pred), -1)
        if models is not None:
            models.append((tuple(b), model))
        at = 0
        for i in b:
            out[i] = pred[at:at + len(Xs[i])]
            at += len(Xs[i])
    return out


def held_out_predictions(fit: Callable, Xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """(predicted, measured) of every row, each half of the utterances predicted by a forest
    fitted on the other half (utterances alternate between halves); None with < 2 utterances."""
    parts = held_out_parts(fit, Xs, ys)
    if parts is None:
        return None
    return np.vstack(parts), np.vstack([np.asarray(y).reshape(len(y), -1) for y in ys])


def residual_offsets(parts: Sequence[np.ndarray], ys: Sequence[np.ndarray], n_channels: int
                     ) -> list[np.ndarray]:
    """(C,) per utterance: the mean of its measured minus held-out predicted values per channel
    (outputs channel-major), the offset of that utterance its phones do not explain."""
    out = []
    for p, y in zip(parts, ys):
        d = (np.asarray(y).reshape(len(y), -1) - p).reshape(len(y), n_channels, -1)
        out.append(d.mean(axis=(0, 2)))
    return out


def gains(pred: np.ndarray, meas: np.ndarray, n_channels: int, mode: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """(centre (O,), gain (O,)) per output column; the columns of one channel share a gain
    (outputs are channel-major: C blocks of O / C columns)."""
    O = pred.shape[1]
    per = O // n_channels
    centre = meas.mean(axis=0)
    g = np.ones(O)
    if mode == "none":
        return centre, g
    for c in range(n_channels):
        cols = slice(c * per, (c + 1) * per)
        p = (pred[:, cols] - centre[cols]).ravel()
        y = (meas[:, cols] - centre[cols]).ravel()
        vp = float(np.mean(p * p))
        if vp <= 0:
            continue
        slope = float(np.mean(p * y)) / vp
        k = slope
        if mode == "matched":
            k = min(float(np.sqrt(np.mean(y * y) / vp)), slope + MATCH_HEADROOM)
        g[cols] = max(k, 0.0)
    return centre, g
