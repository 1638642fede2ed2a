"""Pure tier edits for the alignment editor: move, split, merge, insert, delete, relabel, snap.

A tier is a list of `Interval`s sorted by time; the phone tier is contiguous, a word tier may have
gaps. Every function returns a new list (the input is never changed) and raises BadInput when the
edit is impossible, so the undo commands can call them and the tests can test them without Qt.
A *boundary* is a time where an interval starts or ends, strictly inside the tier's domain;
moving one moves every edge at that time, so neighbours stay contiguous.
"""
from __future__ import annotations

import bisect
from dataclasses import replace
from typing import Literal

import numpy as np

from ..errors import BadInput
from ..model import SILENCE, Alignment, Interval

EPS = 1e-6
MIN_DURATION = 0.001
"""Shortest interval an edit may leave (s); a drag stops there instead of crossing a neighbour."""

SnapMode = Literal["off", "frames", "zero"]
SNAP_MODES: tuple[str, ...] = ("off", "frames", "zero")


def copy_tier(tier: list[Interval]) -> list[Interval]:
    return [Interval(float(iv.start), float(iv.end), str(iv.label)) for iv in tier]


def copy_alignment(al: Alignment) -> Alignment:
    """A deep copy (intervals and other tiers), so edits never alias the original."""
    from ..model import Tier
    return replace(al, phones=copy_tier(al.phones), words=copy_tier(al.words),
                   other_tiers=[Tier(t.name, t.kind, list(t.entries), t.xmin, t.xmax)
                                for t in al.other_tiers])


def with_tier(al: Alignment, tier: str, intervals: list[Interval]) -> Alignment:
    """A copy of `al` whose "phones" or "words" tier is `intervals`."""
    if tier not in ("phones", "words"):
        raise BadInput(f"unknown tier {tier!r}", hint="phones or words")
    out = copy_alignment(al)
    setattr(out, tier, copy_tier(intervals))
    return out


# ---------------------------------------------------------------- looking up

def boundary_times(tier: list[Interval], xmin: float, xmax: float) -> list[float]:
    """Sorted distinct edge times strictly inside (xmin, xmax)."""
    out: list[float] = []
    for t in sorted({round(v, 9) for iv in tier for v in (iv.start, iv.end)}):
        if xmin + EPS < t < xmax - EPS and not (out and abs(out[-1] - t) < EPS):
            out.append(float(t))
    return out


def interval_at(tier: list[Interval], t: float) -> int | None:
    """Index of the interval containing time t (the later one on a boundary), None in a gap."""
    starts = [iv.start for iv in tier]
    i = bisect.bisect_right(starts, t + EPS) - 1
    if 0 <= i < len(tier) and tier[i].start - EPS <= t <= tier[i].end + EPS:
        return i
    return None


def nearest_boundary(tier: list[Interval], t: float, xmin: float, xmax: float,
                     max_dist: float | None = None) -> float | None:
    """The boundary closest to t (within max_dist if given), or None."""
    b = boundary_times(tier, xmin, xmax)
    if not b:
        return None
    best = min(b, key=lambda v: abs(v - t))
    return best if max_dist is None or abs(best - t) <= max_dist else None


def next_boundary(tier: list[Interval], t: float, direction: int, xmin: float,
                  xmax: float) -> float | None:
    """The first boundary after t (direction > 0) or before it (< 0), or None."""
    b = boundary_times(tier, xmin, xmax)
    if direction > 0:
        later = [v for v in b if v > t + EPS]
        return later[0] if later else None
    earlier = [v for v in b if v < t - EPS]
    return earlier[-1] if earlier else None


def boundary_limits(tier: list[Interval], b: float, xmin: float, xmax: float,
                    min_duration: float = MIN_DURATION) -> tuple[float, float]:
    """How far boundary b can move: (lo, hi), keeping every touched interval ≥ min_duration."""
    lo, hi = xmin, xmax
    touching = False
    for iv in tier:
        if abs(iv.end - b) < EPS:
            lo, touching = max(lo, iv.start + min_duration), True
        elif iv.end < b - EPS:
            lo = max(lo, iv.end)            # cannot cross an earlier interval
        if abs(iv.start - b) < EPS:
            hi, touching = min(hi, iv.end - min_duration), True
        elif iv.start > b + EPS:
            hi = min(hi, iv.start)
    if not touching:
        raise BadInput(f"no boundary at {b:.4f} s")
    return lo, max(lo, hi)


# ---------------------------------------------------------------- edits

def move_boundary(tier: list[Interval], b: float, t: float, xmin: float, xmax: float,
                  min_duration: float = MIN_DURATION) -> tuple[list[Interval], float]:
    """Move the boundary at time b to t (clamped so that no interval vanishes or crosses).

    Returns the new tier and where the boundary landed.
    """
    lo, hi = boundary_limits(tier, b, xmin, xmax, min_duration)
    t = float(min(max(t, lo), hi))
    out = copy_tier(tier)
    for iv in out:
        if abs(iv.end - b) < EPS:
            iv.end = t
        if abs(iv.start - b) < EPS:
            iv.start = t
    return out, t


def move_linked(al: Alignment, tier: str, b: float, t: float,
                min_duration: float = MIN_DURATION) -> tuple[Alignment, float]:
    """Move boundary b of `tier` to t, and the other tier's boundary at the same time with it
    (a word edge that is also a phone edge stays one edge)."""
    ivs = getattr(al, tier)
    other_name = "words" if tier == "phones" else "phones"
    other = getattr(al, other_name)
    lo, hi = boundary_limits(ivs, b, al.xmin, al.xmax, min_duration)
    linked = any(abs(iv.start - b) < EPS or abs(iv.end - b) < EPS for iv in other)
    if linked:
        lo2, hi2 = boundary_limits(other, b, al.xmin, al.xmax, min_duration)
        lo, hi = max(lo, lo2), min(hi, hi2)
    t = float(min(max(t, lo), max(lo, hi)))
    new, t = move_boundary(ivs, b, t, al.xmin, al.xmax, min_duration)
    out = with_tier(al, tier, new)
    if linked:
        setattr(out, other_name, move_boundary(other, b, t, al.xmin, al.xmax, min_duration)[0])
    return out, t


def split(tier: list[Interval], index: int, t: float, right_label: str | None = None,
          min_duration: float = MIN_DURATION) -> list[Interval]:
    """Split interval `index` at t; the left part keeps the label, the right gets `right_label`
    (None: the same label)."""
    _check_index(tier, index)
    iv = tier[index]
    if not (iv.start + min_duration <= t <= iv.end - min_duration):
        raise BadInput(f"cannot split {iv.label!r} ({iv.start:.3f}-{iv.end:.3f} s) at {t:.3f} s",
                       hint="split inside the interval, not on or next to its edges")
    out = copy_tier(tier)
    out[index:index + 1] = [Interval(iv.start, float(t), iv.label),
                            Interval(float(t), iv.end, iv.label if right_label is None
                                     else right_label)]
    return out


def merge_labels(a: str, b: str) -> str:
    """Label of two merged intervals: Praat's concatenation, but a pause or empty part drops out
    (t + S = tS, sil + a = a, sil + sil = sil)."""
    parts = [s for s in (a.strip(), b.strip()) if s and s != SILENCE]
    return "".join(parts) if parts else (SILENCE if SILENCE in (a.strip(), b.strip()) else "")


def merge(tier: list[Interval], index: int, label: str | None = None) -> list[Interval]:
    """Merge interval `index` with the next one (they must touch); label: merge_labels unless
    given."""
    _check_index(tier, index)
    if index + 1 >= len(tier):
        raise BadInput(f"{tier[index].label!r} at {tier[index].start:.3f} s is the last interval: "
                       "nothing to merge it with")
    a, b = tier[index], tier[index + 1]
    if abs(a.end - b.start) > EPS:
        raise BadInput(f"{a.label!r} and {b.label!r} do not touch (gap {a.end:.3f}-{b.start:.3f} s)")
    out = copy_tier(tier)
    out[index:index + 2] = [Interval(a.start, b.end, merge_labels(a.label, b.label)
                                     if label is None else label)]
    return out


def insert(tier: list[Interval], t0: float, t1: float, label: str, xmin: float, xmax: float,
           min_duration: float = MIN_DURATION) -> tuple[list[Interval], int]:
    """Insert [t0, t1] labelled `label`: overlapped intervals are trimmed, covered ones removed.

    Returns the new tier and the new interval's index.
    """
    t0, t1 = sorted((float(t0), float(t1)))
    t0, t1 = max(t0, xmin), min(t1, xmax)
    if t1 - t0 < min_duration:
        raise BadInput(f"the interval to insert ({t0:.3f}-{t1:.3f} s) is empty",
                       hint="select a time range first")
    for iv in tier:            # a sliver left of a trimmed interval joins the new one
        if iv.start < t0 < iv.end and t0 - iv.start < min_duration:
            t0 = iv.start
        if iv.start < t1 < iv.end and iv.end - t1 < min_duration:
            t1 = iv.end
    out: list[Interval] = []
    for iv in copy_tier(tier):
        if iv.end <= t0 + EPS or iv.start >= t1 - EPS:
            out.append(iv)
            continue
        if iv.start < t0 - EPS:
            out.append(Interval(iv.start, t0, iv.label))
        if iv.end > t1 + EPS:
            out.append(Interval(t1, iv.end, iv.label))
    new = Interval(t0, t1, label)
    out.append(new)
    out.sort(key=lambda iv: (iv.start, iv.end))
    return out, out.index(new)


def delete(tier: list[Interval], index: int,
           give_to: Literal["both", "left", "right", "none"] = "both") -> list[Interval]:
    """Delete interval `index`; its time goes to its touching neighbours (split at its middle for
    "both"), or is left as a gap ("none", or when no neighbour touches it)."""
    _check_index(tier, index)
    out = copy_tier(tier)
    iv = out.pop(index)
    left = out[index - 1] if index > 0 and abs(out[index - 1].end - iv.start) < EPS else None
    right = out[index] if index < len(out) and abs(out[index].start - iv.end) < EPS else None
    if give_to == "none" or (left is None and right is None):
        return out
    if give_to == "both" and left is not None and right is not None:
        mid = (iv.start + iv.end) / 2
        left.end, right.start = mid, mid
    elif (give_to in ("left", "both") and left is not None) or right is None:
        left.end = iv.end
    else:
        right.start = iv.start
    return out


def relabel(tier: list[Interval], index: int, label: str) -> list[Interval]:
    """Give interval `index` a new label (stripped)."""
    _check_index(tier, index)
    out = copy_tier(tier)
    out[index].label = label.strip()
    return out


def _check_index(tier: list[Interval], index: int) -> None:
    if not 0 <= index < len(tier):
        raise BadInput(f"no interval {index} (the tier has {len(tier)})")


# ---------------------------------------------------------------- checks

def is_contiguous(tier: list[Interval], xmin: float, xmax: float, tol: float = EPS) -> bool:
    """True when the tier covers [xmin, xmax] without gaps or overlaps, each interval > 0 long."""
    if not tier:
        return False
    if abs(tier[0].start - xmin) > tol or abs(tier[-1].end - xmax) > tol:
        return False
    return all(iv.end - iv.start > 0 for iv in tier) and all(
        abs(a.end - b.start) <= tol for a, b in zip(tier, tier[1:]))


# ---------------------------------------------------------------- snapping

def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """Times of the video frames, i / fps."""
    return np.arange(max(int(n_frames), 0)) / float(fps)


def snap_to_frames(t: float, fps: float, n_frames: int | None = None) -> float:
    """The video frame time i / fps nearest to t (within the video when n_frames is given)."""
    i = round(t * fps)
    if n_frames is not None and n_frames > 0:
        i = min(max(i, 0), n_frames - 1)
    return float(i / fps)


def step_frame(t: float, fps: float, direction: int) -> float:
    """The next frame time after t (direction > 0) or before it (< 0); on a frame time, one frame
    further. This is a one-frame nudge that also lands on the frame grid."""
    k = t * fps
    if direction > 0:
        i = np.floor(k + 1e-6) + 1
    else:
        i = np.ceil(k - 1e-6) - 1
    return float(max(i, 0) / fps)


def zero_crossings(samples: np.ndarray) -> np.ndarray:
    """Sample indices i where the signal changes sign between i and i + 1 (or is 0 at i)."""
    x = np.asarray(samples, dtype=float)
    if len(x) < 2:
        return np.zeros(0, dtype=int)
    s = np.signbit(x)
    return np.flatnonzero((s[:-1] != s[1:]) | (x[:-1] == 0))


def snap_to_zero_crossing(t: float, samples: np.ndarray, sr: float,
                          window: float = 0.01) -> float:
    """Time of the zero crossing nearest to t within ±window (interpolated between the two
    samples), or t when there is none."""
    x = np.asarray(samples, dtype=float)
    c = int(round(t * sr))
    lo, hi = max(c - int(window * sr), 0), min(c + int(window * sr) + 2, len(x))
    if hi - lo < 2:
        return float(t)
    z = zero_crossings(x[lo:hi]) + lo
    if not len(z):
        return float(t)
    a, b = x[z], x[np.minimum(z + 1, len(x) - 1)]
    frac = np.where(a == b, 0.0, a / np.where(a == b, 1.0, a - b))
    times = (z + np.clip(frac, 0.0, 1.0)) / sr
    return float(times[np.argmin(np.abs(times - t))])


def snap(t: float, mode: SnapMode, fps: float | None = None, n_frames: int | None = None,
         samples: np.ndarray | None = None, sr: float | None = None) -> float:
    """Snap t by `mode`: "frames" (needs fps), "zero" (needs samples and sr), or "off"."""
    if mode == "frames" and fps:
        return snap_to_frames(t, fps, n_frames)
    if mode == "zero" and samples is not None and sr:
        return snap_to_zero_crossing(t, samples, sr)
    if mode not in SNAP_MODES:
        raise BadInput(f"unknown snap mode {mode!r}", hint=", ".join(SNAP_MODES))
    return float(t)
