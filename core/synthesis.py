"""Synthesis (METHOD §5): triphones → leaf means stretched over their segments → overlapping blend.

Vectorised over time samples: each instant finds its phone k once, then mixes visemes k-1, k
and k+1 with the piecewise-linear weights r, c, l.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from .errors import BadInput
from .model import FeatureTrack, Interval
from .visemes import triphones as make_triphones

DEFAULT_BETA = 0.5


class Predictor(Protocol):
    """Anything that maps triphones to (N, C, n_points) trajectories (a Model or a baseline)."""

    channels: tuple[str, ...]

    def predict(self, triphones: list[tuple[str, str, str]]) -> np.ndarray: ...


@dataclass
class Segment:
    """One stretched viseme: its segment, the instants of its points and their values (C, n)."""

    index: int                       # centre phone index
    triphone: tuple[str, str, str]
    start: float
    end: float
    times: np.ndarray                # (n_points,)
    values: np.ndarray               # (C, n_points)


MAX_BETA = 0.5
"""Widest blend ramp: half the phone on each side."""


def check_beta(beta: float, name: str = "blend ramp β") -> float:
    """β as a float, or BadInput when outside (0, MAX_BETA] (the one check of β)."""
    try:
        b = float(beta)
    except (TypeError, ValueError):
        b = float("nan")
    if not (math.isfinite(b) and 0.0 < b <= MAX_BETA):
        raise BadInput(f"{name} must be in (0, {MAX_BETA:g}], got {beta!r}", where="beta")
    return b


def blend_weights(u: np.ndarray, beta: float = DEFAULT_BETA, first: np.ndarray | bool = False,
                  last: np.ndarray | bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (r, c, l) of visemes k-1, k, k+1 at relative positions u in [0, 1] of phone k.

    r = 0.5·max(0, 1 - u/β), l = 0.5·max(0, 1 - (1-u)/β), c = 1 - r - l; on the first (last)
    phone the missing left (right) neighbour's weight goes to the centre.
    """
    u = np.asarray(u, dtype=np.float64)
    r = 0.5 * np.maximum(0.0, 1.0 - u / beta)
    l = 0.5 * np.maximum(0.0, 1.0 - (1.0 - u) / beta)
    r = np.where(first, 0.0, r)
    l = np.where(last, 0.0, l)
    return r, 1.0 - r - l, l


MAX_RATE = 100_000.0
"""Highest output rate in Hz (far above any video rate; a typo like 1e9 would exhaust memory)."""


def check_rate(rate: float) -> float:
    """The output rate as a float, or BadInput unless 0 < rate <= MAX_RATE."""
    r = float(rate)
    if not (math.isfinite(r) and 0.0 < r <= MAX_RATE):
        raise BadInput(f"output rate must be a positive number of Hz up to {MAX_RATE:g}, "
                       f"got {rate!r}", where="rate")
    return r


def _grid(phones: Sequence[Interval], rate: float) -> np.ndarray:
    rate = check_rate(rate)
    start, end = float(phones[0].start), float(phones[-1].end)
    n = int(math.floor((end - start) * rate + 1e-9)) + 1
    return start + np.arange(n) / rate


def _check_phones(phones: Sequence[Interval]) -> None:
    if not phones:
        raise BadInput("no phones to synthesise", hint="the phone tier is empty")
    prev = -math.inf
    for i, p in enumerate(phones):
        if not (math.isfinite(p.start) and math.isfinite(p.end)) or p.end < p.start \
                or p.start < prev - 1e-9:
            raise BadInput(f"phone {i} ({p.label!r}, {p.start}-{p.end} s) is out of order or "
                           f"has a negative duration", where=f"phone {i}")
        prev = p.end


def segments(predictor: Predictor, phones: Sequence[Interval]) -> list[Segment]:
    """Each triphone's predicted trajectory stretched over its segment (left start → right end)."""
    _check_phones(phones)
    tps = make_triphones(list(phones))
    traj = np.asarray(predictor.predict([tp.labels for tp in tps]), dtype=np.float64)
    out = []
    for tp, v in zip(tps, traj):
        s, _, _, e = tp.times
        out.append(Segment(tp.index, tp.labels, s, e, np.linspace(s, e, v.shape[-1]), v))
    return out


def synthesise(predictor: Predictor, phones: list[Interval], rate: float = 25.0,
               beta: float = DEFAULT_BETA, times: np.ndarray | None = None) -> FeatureTrack:
    """Blend the stretched visemes into a track at `rate` Hz (or at the given `times`).

    A predictor with its own synthesis path (`synthesise_track`: the static viseme, the window
    and triviseme forests) is asked to use it.
    """
    beta = check_beta(beta)
    own = getattr(predictor, "synthesise_track", None)
    if callable(own):
        return own(list(phones), rate=rate, beta=beta, times=times)
    _check_phones(phones)
    tps = make_triphones(list(phones))
    traj = np.asarray(predictor.predict([tp.labels for tp in tps]), dtype=np.float64)  # (K, C, n)
    return blend(traj, tuple(predictor.channels), phones, rate, beta, times)


def blend(traj: np.ndarray, channels: tuple[str, ...], phones: Sequence[Interval],
          rate: float = 25.0, beta: float = DEFAULT_BETA, times: np.ndarray | None = None
          ) -> FeatureTrack:
    """The overlapping blend of per-phone visemes traj (K, C, n), each stretched over its
    triphone's segment, at `rate` Hz or at `times`."""
    beta = check_beta(beta)
    _check_phones(phones)
    tps = make_triphones(list(phones))
    K, C, npts = traj.shape
    t = _grid(phones, rate) if times is None else np.asarray(times, dtype=np.float64).ravel()
    starts = np.array([p.start for p in phones], dtype=np.float64)
    ends = np.array([p.end for p in phones], dtype=np.float64)
    seg_s = np.array([tp.left.start for tp in tps], dtype=np.float64)
    seg_e = np.array([tp.right.end for tp in tps], dtype=np.float64)

    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, K - 1)
    dur = ends[k] - starts[k]
    u = np.clip(np.divide(t - starts[k], dur, out=np.full_like(t, 0.5), where=dur > 0), 0.0, 1.0)
    r, c, l = blend_weights(u, beta, first=k == 0, last=k == K - 1)

    def value(j: np.ndarray) -> np.ndarray:
        """(T, C) viseme j's stretched trajectory at the instants t (linear between points)."""
        span = seg_e[j] - seg_s[j]
        pos = np.divide(t - seg_s[j], span, out=np.zeros_like(t), where=span > 0)
        pos = np.clip(pos, 0.0, 1.0) * (npts - 1)
        i0 = np.minimum(pos.astype(np.int64), npts - 2)
        f = (pos - i0)[:, None]
        return traj[j, :, i0] * (1.0 - f) + traj[j, :, i0 + 1] * f

    out = c[:, None] * value(k)
    out += r[:, None] * value(np.maximum(k - 1, 0))
    out += l[:, None] * value(np.minimum(k + 1, K - 1))
    return FeatureTrack(tuple(channels), t, out)
