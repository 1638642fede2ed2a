"""The review queue: the one definition of which points and frames need a person's look.

A point needs review while it was not observed or not trusted: status FLAGGED, INTERPOLATED
(filled in, never seen) or MISSING. It leaves the queue when someone accepts it (CORRECTED) or
the tracker sees it cleanly again (AUTO). A frame-level flag (marker -1, e.g. `bilabial_open`)
keeps its frame in the queue until every point of the frame is CORRECTED (accepted). The flag
list, N/P, the timeline, the recordings list and the CLI summary all ask this module.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.model import MarkerTrack, PointStatus

REVIEW_STATUSES: tuple[int, ...] = (int(PointStatus.FLAGGED), int(PointStatus.INTERPOLATED),
                                    int(PointStatus.MISSING))


@dataclass(frozen=True)
class ReviewRow:
    """One frame of the queue: the markers to look at and every reason, per marker."""

    frame: int
    time: float
    markers: tuple[int, ...]                     # marker indices in the queue
    reasons: tuple[tuple[str, tuple[str, ...]], ...]   # (marker name or "frame", reasons)

    def reason_text(self) -> str:
        """`bottom: occlusion, interpolated; frame: bilabial_open` (every reason, per marker)."""
        return "; ".join(f"{who}: {', '.join(rs)}" for who, rs in self.reasons)

    def all_reasons(self) -> tuple[str, ...]:
        out: list[str] = []
        for _who, rs in self.reasons:
            out.extend(r for r in rs if r not in out)
        return tuple(out)


def review_points(track: MarkerTrack) -> np.ndarray:
    """(F, M) True for the points in the review queue."""
    return np.isin(track.status, REVIEW_STATUSES)


def _frame_flagged(track: MarkerTrack) -> np.ndarray:
    """(F,) True where a frame-level flag is pending (some point of the frame not accepted)."""
    out = np.zeros(track.n_frames, bool)
    for (f, m), reasons in track.flags.items():
        if m < 0 and reasons and 0 <= f < track.n_frames:
            out[f] = True
    if out.any():
        out &= ~(track.status == PointStatus.CORRECTED).all(axis=1)
    return out


def review_frames(track: MarkerTrack) -> np.ndarray:
    """(F,) True for the frames in the review queue."""
    if track.n_frames == 0:
        return np.zeros(0, bool)
    return review_points(track).any(axis=1) | _frame_flagged(track)


def point_reasons(track: MarkerTrack, frame: int, marker: int) -> tuple[str, ...]:
    """Why point (frame, marker) is in the queue: its stored reasons, then its status."""
    st = int(track.status[frame, marker])
    if st not in REVIEW_STATUSES:
        return ()
    out = list(track.flags.get((frame, marker), []))
    if st == PointStatus.INTERPOLATED:
        out.append("interpolated")
    elif st == PointStatus.MISSING and "missing" not in out:
        out.append("missing")
    elif st == PointStatus.FLAGGED and not out:
        out.append("flagged")
    return tuple(out)


def review_row(track: MarkerTrack, frame: int) -> ReviewRow | None:
    """The queue entry of one frame, or None when it needs no review."""
    if not (0 <= frame < track.n_frames) or not review_frames(track)[frame]:
        return None
    return _row(track, frame, _frame_flagged(track)[frame])


def _row(track: MarkerTrack, f: int, frame_flag: bool) -> ReviewRow:
    markers = tuple(int(m) for m in np.flatnonzero(np.isin(track.status[f], REVIEW_STATUSES)))
    reasons = [(track.markers[m], point_reasons(track, f, m)) for m in markers]
    if frame_flag:
        reasons.append(("frame", tuple(track.flags.get((f, -1), []))))
    return ReviewRow(f, float(track.times[f]), markers, tuple(reasons))


def review_rows(track: MarkerTrack) -> list[ReviewRow]:
    """Every frame of the queue, in order."""
    ff = _frame_flagged(track)
    frames = np.flatnonzero(review_points(track).any(axis=1) | ff)
    return [_row(track, int(f), bool(ff[f])) for f in frames]


def next_in_queue(track: MarkerTrack, frame: int, direction: int) -> int | None:
    """The next (direction > 0) or previous queued frame from `frame`, or None."""
    frames = np.flatnonzero(review_frames(track))
    if direction > 0:
        later = frames[frames > frame]
        return int(later[0]) if len(later) else None
    earlier = frames[frames < frame]
    return int(earlier[-1]) if len(earlier) else None


def acceptable_points(track: MarkerTrack, frame: int) -> list[int]:
    """Markers that accepting `frame` confirms: its flagged and interpolated points, and all
    points with a position when a frame-level flag is pending (missing points need a position)."""
    st = track.status[frame]
    has_xy = np.isfinite(track.xy[frame]).all(axis=1)
    want = np.isin(st, (PointStatus.FLAGGED, PointStatus.INTERPOLATED))
    if _frame_flagged(track)[frame]:
        want |= st == PointStatus.AUTO
    return [int(m) for m in np.flatnonzero(want & has_xy)]


def queue_summary(track: MarkerTrack, a: int = 0, b: int | None = None) -> dict[str, int]:
    """Counts over frames a..b-1: queued frames, and queued points by status."""
    b = track.n_frames if b is None else b
    st = track.status[a:b]
    return {"review_frames": int(review_frames(track)[a:b].sum()),
            "flagged_points": int((st == PointStatus.FLAGGED).sum()),
            "interpolated_points": int((st == PointStatus.INTERPOLATED).sum()),
            "missing_points": int((st == PointStatus.MISSING).sum())}
