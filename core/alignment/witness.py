"""The video as a witness: lip closure and release bound /p b m/, lip rounding marks /w/.

From a marker track (top and bottom lip, left and right corner) at the video rate: the mouth
opening a(t) = bottom_y − top_y (pixels, image y down). The lips are closed where a(t) is below
lo + CLOSED_SHARE × (hi − lo) (lo, hi: the 2nd and 90th percentiles of the recording); the
closure's onset and release are the interpolated crossing times. A bilabial phone whose start
is more than `tolerance` (default: one video frame) from the onset of the closure it overlaps,
or whose end is more than that from its release (a stop: only an end before the release, since
the burst and aspiration follow it), is flagged.

What the video cannot tell is not flagged: a closure the phone shares with another labial phone
(/b V m/, /f { m/: a short vowel between need not reopen the lips past the threshold, so one
closure spans them) has its onset at the first of them and its release at the last, and says
nothing about the edges inside it; a closure shorter than a frame may fall between two frames,
so "no lip closure" is claimed only where the lips stay more than half open (above the midpoint
of lo and hi) from a frame before the phone to a frame after it; a closure running into the
start or end of the video (lips at rest) has no onset or release there.

Only a start, off by at most MAX_SUGGEST_FRAMES frames, gets the video's time as a suggestion.
Measured without the aligner (reference boundary − video time): on vtl-speaker-a (exact
markers, 25 fps) the closure onset precedes the true /p b m/ start by a median 4.5 ms, 95 %
within 20 ms; on the EMA sets (MOCHA, Haskins, XRMB lip aperture, 5 starts) by 7–12 ms. The
release precedes the acoustic end by 13–36 ms and varies (burst, aspiration, nasal release), so
an end is flagged to be checked, never snapped. With the aligner on vtl-speaker-a, snapping the
suggested starts brings them from a median 36.5 ms to 7.2 ms off (docs/alignment.md, "Video
witness"). Before the shared-closure rule the onset of /b/ in /b V m/ was taken for /m/'s,
and snapping made the suggested starts worse. A /w/ whose narrowest lip width (the rounding
peak) lies more than a frame outside it is flagged without a suggestion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from ..model import SILENCE, Alignment, MarkerTrack
from . import edit as ae

BILABIALS = frozenset({"p", "b", "m"})
ROUNDED_GLIDES = frozenset({"w"})
STOPS = frozenset({"p", "b"})
"""A stop may end after the lips open (burst, aspiration): only an early end is flagged."""
MAX_SUGGEST_FRAMES = 3
"""A disagreement larger than this many frames is flagged without a suggestion (check it)."""
_SHARES_CLOSURE = BILABIALS | {SILENCE}
LABIAL_CLOSERS = BILABIALS | {"f", "v"}
"""Phones that bring the lips (near) together: one closure of the video may span several of them
(/b V m/, /f { m/: a short vowel between need not open the lips past the threshold)."""
CLOSED_SHARE = 0.2


@dataclass(frozen=True)
class WitnessFlag:
    """A phone boundary the video disagrees with."""

    phone: int                  # index into alignment.phones
    edge: str                   # "start" or "end"
    time: float                 # the boundary now (s)
    video_time: float | None    # where the video puts it (None: no suggestion)
    reason: str

    @property
    def offset(self) -> float:
        """Boundary minus video time (s); 0 without a suggestion."""
        return 0.0 if self.video_time is None else self.time - self.video_time


def _column(track: MarkerTrack, name: str, axis: int) -> np.ndarray:
    if name not in track.markers:
        raise BadInput(f"the marker track has no {name!r} marker",
                       hint="the video witness needs the top, bottom, left and right lip markers")
    v = track.xy[:, track.markers.index(name), axis].astype(float)
    ok = np.isfinite(v)
    if ok.sum() < 2:
        return np.full(len(v), np.nan)
    idx = np.arange(len(v))
    return np.interp(idx, idx[ok], v[ok])      # fill missing frames linearly


def mouth_opening(track: MarkerTrack) -> tuple[np.ndarray, np.ndarray]:
    """(times, bottom_y − top_y in pixels) of every frame; missing frames interpolated."""
    return np.asarray(track.times, float), _column(track, "bottom", 1) - _column(track, "top", 1)


def lip_width(track: MarkerTrack) -> np.ndarray:
    """right_x − left_x of every frame (pixels)."""
    return _column(track, "right", 0) - _column(track, "left", 0)


def closures(times: np.ndarray, opening: np.ndarray) -> list[tuple[float | None, float | None]]:
    """(onset, release) times of each lip closure, interpolated between frames; None where the
    closure runs into the start or end of the video (lips at rest: no onset or release seen)."""
    a = np.asarray(opening, float)
    if len(a) < 3 or not np.all(np.isfinite(a)):
        return []
    lo, hi = np.percentile(a, 2), np.percentile(a, 90)
    if hi - lo <= 1e-6:
        return []
    thr = lo + CLOSED_SHARE * (hi - lo)
    closed = a < thr
    out = []
    k = 0
    while k < len(a):
        if not closed[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(a) and closed[j + 1]:
            j += 1
        on = None if k == 0 else _cross(times, a, k - 1, thr)
        off = None if j == len(a) - 1 else _cross(times, a, j, thr)
        out.append((on, off))
        k = j + 1
    return out


def _midpoint(opening: np.ndarray) -> float:
    """Halfway between closed and open (the 2nd and 90th percentiles); +inf without data."""
    a = np.asarray(opening, float)
    if len(a) < 3 or not np.all(np.isfinite(a)):
        return float("inf")
    return float(0.5 * (np.percentile(a, 2) + np.percentile(a, 90)))


def _cross(times: np.ndarray, a: np.ndarray, i: int, thr: float) -> float:
    """Time where a crosses thr between frames i and i + 1."""
    d = a[i + 1] - a[i]
    f = 0.5 if abs(d) < 1e-12 else (thr - a[i]) / d
    return float(times[i] + min(max(f, 0.0), 1.0) * (times[i + 1] - times[i]))


def witness_flags(alignment: Alignment, track: MarkerTrack, fps: float,
                  tolerance: float | None = None) -> list[WitnessFlag]:
    """The phone boundaries that disagree with the lips by more than `tolerance` (one frame)."""
    tol = (1.0 / fps) if tolerance is None else float(tolerance)
    times, opening = mouth_opening(track)
    events = closures(times, opening)
    half_open = _midpoint(opening)
    flags: list[WitnessFlag] = []
    phones = alignment.phones
    for i, p in enumerate(phones):
        if p.label in BILABIALS:
            t0, t1 = times[0], times[-1]
            spans = [(t0 if on is None else on, t1 if off is None else off, on, off)
                     for on, off in events]
            near = [e for e in spans if e[1] >= p.start - 2 * tol and e[0] <= p.end + 2 * tol]
            if not near:
                # a closure shorter than a frame can fall between two frames: claim none only
                # where the lips stay more than half open around the whole phone
                sel = (times >= p.start - tol) & (times <= p.end + tol)
                if sel.any() and np.min(opening[sel]) > half_open:
                    flags.append(WitnessFlag(i, "start", p.start, None,
                                             f"/{p.label}/ but the video shows no lip closure"))
                continue
            c0, c1, on, off = max(near, key=lambda e: min(e[1], p.end) - max(e[0], p.start))
            # a closure shared with another labial phone: its onset (release) is that phone's
            if on is not None and _shared(phones, range(i), c0, c1, tol):
                on = None
            if off is not None and _shared(phones, range(i + 1, len(phones)), c0, c1, tol):
                off = None
            prev = phones[i - 1].label if i > 0 else SILENCE
            nxt = phones[i + 1].label if i + 1 < len(phones) else SILENCE
            # lips may rest closed in a pause, and one closure spans two bilabials: no onset
            # (release) of this phone's own there
            if on is not None and prev not in _SHARES_CLOSURE and abs(p.start - on) > tol:
                flags.append(_flag(i, "start", p.start, on, tol, p.label, "closure"))
            # the phone cannot end before the lips open; a stop may end after (burst, aspiration)
            late_ok = p.label in STOPS
            if off is not None and nxt not in _SHARES_CLOSURE and (
                    p.end < off - tol or (p.end > off + tol and not late_ok)):
                flags.append(_flag(i, "end", p.end, off, tol, p.label, "release"))
        elif p.label in ROUNDED_GLIDES:
            width = lip_width(track)
            sel = (times >= p.start - 3 * tol) & (times <= p.end + 3 * tol)
            if sel.sum() >= 3 and np.all(np.isfinite(width[sel])):
                t_round = float(times[sel][np.argmin(width[sel])])
                if t_round < p.start - tol or t_round > p.end + tol:
                    flags.append(WitnessFlag(i, "start", p.start, None,
                                             f"/{p.label}/: the lips are most rounded at "
                                             f"{t_round:.3f} s, outside it"))
    return flags


def _shared(phones, idx, c0: float, c1: float, tol: float) -> bool:
    """Whether a labial phone among `idx` overlaps the closure [c0, c1] by over half a frame."""
    return any(phones[k].label in LABIAL_CLOSERS
               and min(phones[k].end, c1) - max(phones[k].start, c0) > 0.5 * tol for k in idx)


def _flag(i: int, edge: str, t: float, video: float, tol: float, label: str,
          event: str) -> WitnessFlag:
    """A flag for a boundary `t` the video puts at `video`; no suggestion when far apart."""
    far = abs(t - video) > MAX_SUGGEST_FRAMES * tol
    verb = "starts" if edge == "start" else "ends"
    suggest = edge == "start" and not far
    return WitnessFlag(i, edge, t, round(video, 6) if suggest else None,
                       f"/{label}/ {verb} {1000 * (t - video):+.0f} ms from the lip {event}"
                       + ("" if suggest else " (check it by ear)"))


def snap_to_video(alignment: Alignment, flags: list[WitnessFlag]) -> Alignment:
    """A copy with each suggested boundary moved to the video's time (linked word edges follow;
    a move that would cross a neighbour stops at it)."""
    al = ae.copy_alignment(alignment)
    for f in flags:
        if f.video_time is None:
            continue
        b = al.phones[f.phone].start if f.edge == "start" else al.phones[f.phone].end
        if not (al.xmin + ae.EPS < b < al.xmax - ae.EPS):
            continue
        al, _ = ae.move_linked(al, "phones", b, f.video_time)
    return al
