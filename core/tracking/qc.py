"""Quality control of a track: the reasons a point is flagged, and the alignment (bilabial) check.

Reasons are short stable strings (the GUI and the CLI summary key on them):
`missing`, `extra_detection`, `jump`, `geometry`, `low_contrast`, `distractor`, `occlusion`,
`bilabial_open` (a frame-level flag, marker index -1), `collapse` (two markers on one blob);
markerless tracking adds `face_lost`, `damaged_frame`, `jitter` and `low_presence`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.model import Alignment, MarkerTrack, PointStatus

from .identify import BOTTOM, CHIN, LEFT, NOSE, RIGHT, TOP
from .review import review_frames

REASONS: tuple[str, ...] = ("missing", "extra_detection", "jump", "geometry", "low_contrast",
                            "distractor", "occlusion", "bilabial_open", "collapse",
                            "face_lost", "damaged_frame", "jitter", "low_presence")
BILABIALS = frozenset({"p", "b", "m"})


@dataclass(frozen=True)
class QCParams:
    """Thresholds of the quality checks (order slack is a fraction of the mouth width)."""

    jump_frac: float = 0.2           # px/frame limit as a fraction of the face scale (nose-chin)
    width_range: tuple[float, float] = (0.5, 1.7)   # mouth width / the first frames' width
    order_margin_frac: float = 0.05  # slack for the corner and vertical order checks
    low_contrast: float = 0.5        # contrast below this fraction of the marker's own
    occlusion_area: float = 0.6      # blob area below this fraction of the marker's own
    merged_area: float = 1.5         # ... or above this: merged with a bright neighbour
    distractor_gap: float = 1.5      # px between a bright blob's box and the centroid window
    distractor_shift: float = 0.3    # px the centroid moves between two window sizes
    bilabial_open: float = 0.35      # lip gap above this fraction of the utterance's range


def geometry_problems(xy: np.ndarray, ref_width: float, p: QCParams) -> list[int]:
    """Markers of one frame (6, 2; array or list) in a layout violation (order, mouth width).

    NaN positions are skipped.
    """
    if not (ref_width > 0 and math.isfinite(ref_width)):
        return []
    tol = p.order_margin_frac * ref_width
    pts = xy.tolist() if isinstance(xy, np.ndarray) else xy
    (nx, ny), (cx, cy), (tx, ty), (bx, by), (lx, ly), (rx, ry) = pts
    bad: set[int] = set()
    # comparisons with NaN are False, so each check is written as "violated if"
    if ny >= ty:
        bad.update((NOSE, TOP))
    if ty >= by + tol:
        bad.update((TOP, BOTTOM))
    if by >= cy:
        bad.update((BOTTOM, CHIN))
    for mid, mx in ((TOP, tx), (BOTTOM, bx)):
        if lx >= mx - tol:
            bad.update((LEFT, mid))
        if rx <= mx + tol:
            bad.update((RIGHT, mid))
    w = math.hypot(rx - lx, ry - ly)
    lo, hi = p.width_range
    if math.isfinite(w) and not (lo * ref_width <= w <= hi * ref_width):
        bad.update((LEFT, RIGHT))
    return sorted(bad)


def bilabial_flags(track: MarkerTrack, alignment: Alignment, p: QCParams = QCParams()
                   ) -> dict[tuple[int, int], list[str]]:
    """Frame flags for p/b/m phones during which the lips do not close.

    The lip gap (bottom_y - top_y) is compared with the utterance's own range (5th to 95th
    percentile): a closure whose smallest gap stays above `bilabial_open` of that range is open.
    """
    out: dict[tuple[int, int], list[str]] = {}
    try:
        t, b = track.marker_index("top"), track.marker_index("bottom")
    except ValueError:
        return out
    usable = np.isin(track.status[:, [t, b]], (PointStatus.AUTO, PointStatus.CORRECTED,
                                                PointStatus.FLAGGED)).all(axis=1)
    gap = track.xy[:, b, 1] - track.xy[:, t, 1]
    good = usable & np.isfinite(gap)
    if good.sum() < 5:
        return out
    lo, hi = np.percentile(gap[good], [5, 95])
    if hi - lo < 1e-6:
        return out
    times = track.times
    for ph in alignment.phones:
        if ph.label not in BILABIALS:
            continue
        frames = np.flatnonzero((times >= ph.start) & (times < ph.end))
        frames = frames[good[frames]]
        if len(frames) == 0:
            continue
        if (gap[frames].min() - lo) > p.bilabial_open * (hi - lo):
            for f in frames:
                out[(int(f), -1)] = ["bilabial_open"]
    return out


def add_flags(track: MarkerTrack, flags: dict[tuple[int, int], list[str]]) -> None:
    """Merge reasons into track.flags (in place), keeping each reason once."""
    for key, reasons in flags.items():
        have = track.flags.setdefault(key, [])
        for r in reasons:
            if r not in have:
                have.append(r)


def flagged_frames(track: MarkerTrack) -> np.ndarray:
    """(F,) True for frames in the review queue (one definition: `review.review_frames`)."""
    return review_frames(track)


def count_reasons(track: MarkerTrack) -> dict[str, int]:
    """Number of flagged points (or frames, for frame flags) per reason."""
    counts = {r: 0 for r in REASONS}
    for reasons in track.flags.values():
        for r in reasons:
            counts[r] = counts.get(r, 0) + 1
    return {k: v for k, v in counts.items() if v}
