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


def held_out_predictions(fit: Callable, Xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """(predicted, measured) of every row, each half of the utterances predicted by a forest
    fitted on the other half (utterances alternate between halves); None with < 2 utterances."""
    if len(Xs) < 2:
        return None
    halves = [list(range(0, len(Xs), 2)), list(range(1, len(Xs), 2))]
    pred, meas = [], []
    for a, b in (halves, halves[::-1]):
        model = fit(np.vstack([Xs[i] for i in a]), np.vstack([ys[i] for i in a]))
        pred.append(model.predict(np.vstack([Xs[i] for i in b])))
        meas.append(np.vstack([ys[i] for i in b]))
    return np.vstack(pred), np.vstack(meas)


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
