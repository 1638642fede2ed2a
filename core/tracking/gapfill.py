"""Filling gaps in a marker track: a hidden point predicted from the markers seen beside it
(a per-recording least-squares shape model, used where hiding synthetic gaps shows it beats the
temporal fill), else a natural cubic in time. Filled points become INTERPOLATED."""
from __future__ import annotations

import numpy as np

from core.model import MarkerTrack, PointStatus


def natural_cubic(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The natural cubic spline through (x, y) (x increasing, y (K, D)) evaluated at `at`.

    The same curve as scipy.interpolate.CubicSpline(x, y, bc_type="natural"), written out for
    the few knots a gap uses: importing SciPy's interpolate package costs more than tracking a
    short clip.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    h = np.diff(x)
    k = len(x)
    m = np.zeros_like(y)                                  # second derivatives, 0 at the ends
    if k > 2:
        a = np.zeros((k - 2, k - 2))
        i = np.arange(k - 2)
        a[i, i] = 2.0 * (h[:-1] + h[1:])
        a[i[1:], i[:-1]] = h[1:-1]
        a[i[:-1], i[1:]] = h[1:-1]
        s = np.diff(y, axis=0) / h[:, None]
        m[1:-1] = np.linalg.solve(a, 6.0 * (s[1:] - s[:-1]))
    at = np.asarray(at, dtype=np.float64)
    j = np.clip(np.searchsorted(x, at, side="right") - 1, 0, k - 2)
    hj = h[j][:, None]
    t1 = (x[j + 1] - at)[:, None]
    t0 = (at - x[j])[:, None]
    return (m[j] * t1 ** 3 + m[j + 1] * t0 ** 3) / (6.0 * hj) \
        + (y[j] / hj - m[j] * hj / 6.0) * t1 + (y[j + 1] / hj - m[j + 1] * hj / 6.0) * t0


MIN_SHAPE_FRAMES = 20     # co-visible frames needed to fit a marker's shape model
_EDGE = 3                 # known points per side a temporal fill uses
_MAX_TRIALS = 40          # synthetic gaps a shape model is validated on (evenly spread)
_OBSERVED = (PointStatus.AUTO, PointStatus.CORRECTED)


def _temporal_fill(pos: np.ndarray, left: np.ndarray, right: np.ndarray,
                   fill: np.ndarray) -> np.ndarray:
    """The fill in time: a natural cubic through the known points each side, or a line."""
    if len(left) >= 2 and len(right) >= 2:
        xs = np.concatenate([left, right])
        return natural_cubic(xs, pos[xs], fill)
    t = (fill - left[-1]) / (right[0] - left[-1])
    return pos[left[-1]] + t[:, None] * (pos[right[0]] - pos[left[-1]])


class _ShapeModel:
    """Marker i's position from markers `preds` on the same frame: a linear model (least
    squares) of its offset from the predictors' mean, on the predictors' offsets from it.
    The offsets make it independent of where the head is."""

    def __init__(self, xy: np.ndarray, i: int, preds: tuple[int, ...], train: np.ndarray):
        self.i, self.preds = i, preds
        x, y = self._design(xy, train), self._target(xy, train)
        self.coef, *_ = np.linalg.lstsq(x, y, rcond=None)

    def _ref(self, xy: np.ndarray, frames: np.ndarray) -> np.ndarray:
        return xy[frames][:, list(self.preds)].mean(axis=1)               # (n, 2)

    def _design(self, xy: np.ndarray, frames: np.ndarray) -> np.ndarray:
        rel = xy[frames][:, list(self.preds)] - self._ref(xy, frames)[:, None]
        return np.column_stack([np.ones(len(frames)), rel.reshape(len(frames), -1)])

    def _target(self, xy: np.ndarray, frames: np.ndarray) -> np.ndarray:
        return xy[frames, self.i] - self._ref(xy, frames)

    def predict(self, xy: np.ndarray, frames: np.ndarray) -> np.ndarray:
        return self._design(xy, frames) @ self.coef + self._ref(xy, frames)


def _shape_fill(xy: np.ndarray, model: _ShapeModel, lo: int, hi: int,
                fill: np.ndarray) -> np.ndarray:
    """The model's prediction on the gap, corrected by its residual at the known points
    `lo` and `hi` either side, interpolated linearly in time: the fill meets both ends."""
    edges = np.array([lo, hi])
    res = xy[edges, model.i] - model.predict(xy, edges)
    t = ((fill - lo) / (hi - lo))[:, None]
    return model.predict(xy, fill) + res[0] + t * (res[1] - res[0])


def _trial_gaps(ok: np.ndarray, length: int) -> list[int]:
    """Starts of synthetic gaps of `length` frames on frames where `ok` holds, each with
    `_EDGE` ok frames either side, not overlapping; at most `_MAX_TRIALS`, evenly spread."""
    win = length + 2 * _EDGE
    if len(ok) < win:
        return []
    run = np.convolve(ok.astype(np.int32), np.ones(win, np.int32), mode="valid") == win
    starts, s = [], 0
    while s < len(run):
        if run[s]:
            starts.append(s + _EDGE)
            s += win
        else:
            s += 1
    if len(starts) > _MAX_TRIALS:
        starts = [starts[k] for k in np.linspace(0, len(starts) - 1, _MAX_TRIALS).astype(int)]
    return starts


def _shape_wins(xy: np.ndarray, i: int, preds: tuple[int, ...],
                train: np.ndarray, length: int) -> bool:
    """Whether the shape fill beats the temporal fill on this recording: both fill synthetic
    gaps of `length` frames hidden on frames where marker i and the predictors were observed
    (the model refitted without the hidden frames); the lower mean error wins. No trial,
    no shape fill."""
    ok = np.zeros(len(xy), bool)
    ok[train] = True
    e_shape, e_time = [], []
    pos = xy[:, i]
    for s in _trial_gaps(ok, length):
        hide = np.arange(s, s + length)
        fit = np.setdiff1d(train, hide, assume_unique=True)
        if len(fit) < MIN_SHAPE_FRAMES:
            continue
        left, right = np.arange(s - _EDGE, s), np.arange(s + length, s + length + _EDGE)
        truth = pos[hide]
        e_time.append(np.hypot(*(_temporal_fill(pos, left, right, hide) - truth).T))
        m = _ShapeModel(xy, i, preds, fit)
        e_shape.append(np.hypot(*(_shape_fill(xy, m, left[-1], right[0], hide) - truth).T))
    if not e_shape:
        return False
    return float(np.mean(np.concatenate(e_shape))) < float(np.mean(np.concatenate(e_time)))


def interpolate_gaps(track: MarkerTrack, frames=None, max_gap: int | None = None,
                     include_flagged: bool | None = None) -> MarkerTrack:
    """Fill runs of missing points between known ones; filled points become INTERPOLATED.

    `frames` (an iterable of frame indices) limits filling to gaps that touch those frames;
    `max_gap` skips longer gaps. `include_flagged` also replaces the FLAGGED points inside
    `frames` (default: yes when `frames` is given, i.e. a person chose the frames; no for the
    whole track). CORRECTED points are never changed. Flags of filled points are kept, so the
    reason a point was missing or flagged stays visible. Returns a new track.

    Each gap of a marker is filled from the other markers when that is better on this
    recording (the shape fill), else in time (the temporal fill: a cubic through up to three
    known points on each side, linear with only one on a side). The shape fill predicts the
    marker from the markers observed (auto or corrected) on every frame of the gap, with a
    linear model of offsets from their mean fitted on this track's frames where all of them
    and the marker were observed, and adds the model's residual at the gap's two ends,
    interpolated linearly, so the fill joins the known points. It is used only with at least
    MIN_SHAPE_FRAMES such frames and when, on synthetic gaps of the same length hidden on
    those frames, its mean error is below the temporal fill's (decided per marker, predictor
    set and gap length, per track).
    """
    out = track.copy()
    n = out.n_frames
    sel = np.ones(n, bool) if frames is None else np.zeros(n, bool)
    if frames is not None:
        idx = np.array([f for f in frames if 0 <= f < n], dtype=np.intp)
        sel[idx] = True
    if include_flagged is None:
        include_flagged = frames is not None
    xy0 = track.xy.astype(np.float64)
    finite = np.isfinite(xy0).all(axis=2)
    obs = finite & np.isin(track.status, _OBSERVED)          # trusted positions, (F, M)
    decided: dict[tuple, bool] = {}
    for i in range(len(out.markers)):
        pos = out.xy[:, i]
        st = out.status[:, i]
        known = np.isfinite(pos).all(axis=1) & (st != PointStatus.MISSING)
        if include_flagged:
            known &= ~(sel & (st == PointStatus.FLAGGED))
        known |= (st == PointStatus.CORRECTED) & np.isfinite(pos).all(axis=1)
        gap = ~known
        if not gap.any() or known.sum() < 2:
            continue
        kidx = np.flatnonzero(known)
        d = np.diff(gap.astype(np.int8), prepend=0, append=0)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):   # gap = a..b-1
            if a == 0 or b >= n + 1 or b == n:
                continue                                # no known point on one side
            if max_gap is not None and b - a > max_gap:
                continue
            if not sel[a:b].any():
                continue
            left = kidx[kidx < a][-_EDGE:]
            right = kidx[kidx >= b][:_EDGE]
            fill = np.arange(a, b)
            vals = None
            lo, hi = int(left[-1]), int(right[0])
            preds = tuple(j for j in range(len(out.markers)) if j != i
                          and obs[fill, j].all() and finite[[lo, hi], j].all())
            if preds:
                train = np.flatnonzero(obs[:, i] & known & obs[:, list(preds)].all(axis=1))
                if len(train) >= MIN_SHAPE_FRAMES:
                    key = (i, preds, b - a)
                    if key not in decided:
                        decided[key] = _shape_wins(xy0, i, preds, train, b - a)
                    if decided[key]:
                        xk = xy0.copy()
                        xk[:, i] = pos                  # this marker's known points as now
                        vals = _shape_fill(xk, _ShapeModel(xy0, i, preds, train), lo, hi, fill)
            if vals is None:
                vals = _temporal_fill(pos, left, right, fill)
            out.xy[fill, i] = vals
            out.status[fill, i] = PointStatus.INTERPOLATED
            out.conf[fill, i] = np.float32(max(0.1, 0.5 - 0.03 * (b - a)))
            for f in fill:
                reasons = out.flags.setdefault((int(f), i), [])
                if not reasons:
                    reasons.append("missing")
    return out
