"""Tracking a whole video: start, forward and backward passes, resume from corrections, gap filling.

Public API (docs/CONTRACTS.md "Tracking"): `track_video`, `retrack`, `interpolate_gaps`, with
`TrackResult(track, report)` and `TrackReport`.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterator, Literal

import numpy as np

from core.errors import BadInput
from core.jobs import Job
from core.model import MARKERS, Alignment, MarkerTrack, PointStatus

from .detect import DetectParams, detect
from .identify import check_init, find_layout, median, snap_init
from .qc import add_flags, bilabial_flags, count_reasons
from .review import queue_summary
from .tracker import StepResult, Tracker, TrackParams
from .video import VideoReader

Direction = Literal["forward", "backward", "both"]
_BLOCK = 32           # frames per backward read block
_AHEAD = 16           # frames decoded in a row before tracking them (keeps both caches warm)
_RADII = (3.5, 7.0, 1.8)   # marker radius guesses (px) for the search at the start


@dataclass
class TrackReport:
    """What a tracking run did: frames, where it stopped and why, flags by reason, time taken."""

    video: str
    frames_total: int                 # readable frames of the video
    frames_claimed: int               # what the container said
    frames_read: int                  # frames tracked
    start: int
    end: int                          # exclusive
    stopped_at: int | None = None     # first unreadable frame, if the file ends early
    stop_reason: str = ""
    init: str = "auto"                # "auto" (layout) or "manual" (--init)
    init_frame: int = 0
    marker_radius: float = 0.0
    fps: float = 25.0
    size: tuple[int, int] = (0, 0)
    times_source: str = "nominal"
    flags_by_reason: dict[str, int] = field(default_factory=dict)
    flagged_frames: int = 0           # frames in the review queue (flagged, missing, interp.)
    flagged_points: int = 0
    missing_points: int = 0
    interpolated_points: int = 0
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        return d


@dataclass
class TrackResult:
    """A tracking run's track (one row per readable video frame) and its report."""

    track: MarkerTrack
    report: TrackReport


# ----- start ------------------------------------------------------------------------------------
def _radius_from(areas: np.ndarray) -> float:
    a = np.asarray(areas, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(np.sqrt(median(a) / np.pi)) if len(a) else DetectParams().radius


def _auto_start(reader: VideoReader, start: int, end: int, params: TrackParams,
                job: Job | None) -> tuple[int, np.ndarray, float]:
    """The first clear frame: the layout is found there and, in place, on the next two frames.

    Requiring it three times over keeps bright spots of a face without markers (highlights,
    teeth, eyes) from passing for markers by chance.
    """
    run: list[tuple[int, object]] = []
    last = min(end, start + params.max_init_frames)
    need = min(3, last - start)
    radii = list(_RADII)
    for i, frame in reader.iter_frames(start, last):
        if job is not None:
            job.check()
        lay = None
        for r in radii:
            lay = find_layout(detect(frame, None, params.detect.guess(r)))
            if lay is not None:
                if r != radii[0]:                # keep looking at this scale first
                    radii.remove(r)
                    radii.insert(0, r)
                    run = []
                break
        if lay is None:
            run = []
            continue
        if run:
            prev = run[-1][1]
            size = np.hypot(*(lay.xy[5] - lay.xy[4]))
            if np.hypot(*(lay.xy - prev.xy).T).max() >= 0.15 * size:
                run = []
        run.append((i, lay))
        if len(run) >= need:
            f0, lay0 = run[0]
            return f0, lay0.xy, _radius_from(lay0.area)
    raise BadInput(f"no face markers found in frames {start}..{last - 1}: could not find six "
                   "white markers in the expected layout (nose, lips, corners, chin)",
                   file=str(reader.path),
                   hint="this tracker needs a face with six white markers; give their positions "
                        "with --init \"nose=x,y;chin=x,y;top=x,y;bottom=x,y;left=x,y;right=x,y\" "
                        "if they are there; a video without markers can be tracked from face "
                        "landmarks with --markerless")


def _best_scale(frame: np.ndarray, xy: np.ndarray, params: TrackParams, snap: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """snap_init() at the marker scale that explains most of the given points."""
    best = None
    for r in _RADII:
        p = params.detect.guess(r)
        det = detect(frame, None, p)
        got = snap_init(xy, det, frame, p.window, snap_radius=max(snap, 2.5 * r))
        if best is None or got[2].sum() > best[2].sum():
            best = got
    return best


def _manual_start(reader: VideoReader, init: dict, start: int,
                  params: TrackParams) -> tuple[np.ndarray, float]:
    xy = check_init(init, reader.size)
    frame = reader.frame(start)
    snapped, area, found = _best_scale(frame, xy, params, 8.0)
    if not found.any():
        raise BadInput("no marker-like blob near any --init position", file=str(reader.path),
                       where=f"frame {start}", hint="check the positions are x,y in pixels "
                       "of this frame (origin top-left)")
    return snapped, _radius_from(area[found])


# ----- passes -----------------------------------------------------------------------------------
def _frames(reader: VideoReader, a: int, b: int, backward: bool) -> Iterator[tuple[int, np.ndarray]]:
    """Frames a..b-1 forward, or b-1..a backward (read in blocks, then reversed).

    Forward frames are decoded a few at a time and then handed out: decoding and tracking
    alternate less often, so each runs with its own data still in the CPU caches (10-15 %
    less CPU time than one frame at a time).
    """
    if not backward:
        block: list[tuple[int, np.ndarray]] = []
        for item in reader.iter_frames(a, b):
            block.append(item)
            if len(block) == _AHEAD:
                yield from block
                block = []
        yield from block
        return
    hi = b
    while hi > a:
        lo = max(a, hi - _BLOCK)
        block = reader.read_range(lo, hi)
        for k in range(len(block) - 1, -1, -1):
            yield lo + k, block[k]
        if len(block) < hi - lo:
            return
        hi = lo


def _write(track: MarkerTrack, f: int, res: StepResult, keep: np.ndarray | None = None) -> None:
    """Store one step's result in frame f, except the markers where keep is True."""
    if keep is None or not keep.any():
        track.xy[f] = res.xy
        track.status[f] = res.status
        track.conf[f] = res.conf
        todo = range(len(track.markers))
    else:
        todo = [i for i in range(len(track.markers)) if not keep[i]]
        track.xy[f, todo] = res.xy[todo]
        track.status[f, todo] = res.status[todo]
        track.conf[f, todo] = res.conf[todo]
    flags = track.flags
    for i in todo:
        if res.reasons[i]:
            flags[(f, i)] = res.reasons[i]
        elif (f, i) in flags:
            del flags[(f, i)]


def _run(tracker: Tracker, reader: VideoReader, track: MarkerTrack, a: int, b: int,
         backward: bool, job: Job | None, done0: int, total: int,
         respect_corrections: bool = False) -> int:
    """Track frames a..b-1 (in the given direction) into `track`; returns frames processed."""
    n = 0
    for f, frame in _frames(reader, a, b, backward):
        keep = None
        fixed = None
        if respect_corrections:
            keep = track.status[f] == PointStatus.CORRECTED
            if keep.any():
                fixed = {int(i): track.xy[f, i].copy() for i in np.flatnonzero(keep)}
        res = tracker.step(frame, fixed)
        _write(track, f, res, keep)
        n += 1
        if job is not None and (n % 10 == 0):
            job.step(done0 + n, total, f"tracking frame {f}")
    return n


def _summarise(report: TrackReport, track: MarkerTrack, a: int, b: int) -> None:
    """Counts of the review queue (core.tracking.review) and of the flags by reason."""
    report.flags_by_reason = count_reasons(track)
    q = queue_summary(track, a, b)
    report.flagged_frames = q["review_frames"]        # frames in the review queue
    report.flagged_points = q["flagged_points"]
    report.missing_points = q["missing_points"]
    report.interpolated_points = q["interpolated_points"]


# ----- public API -------------------------------------------------------------------------------
def track_video(path: str | Path, init: dict[str, tuple[float, float]] | None = None,
                start: int = 0, end: int | None = None, job: Job | None = None,
                alignment: Alignment | None = None,
                params: TrackParams | None = None) -> TrackResult:
    """Track the six face markers through frames start..end-1 of a video.

    `init` gives the markers' positions on frame `start` ({name: (x, y)}); without it the first
    clear frame is found from the expected layout. With an `alignment`, bilabial closures with
    open lips are flagged too. The track has one row per readable frame; rows outside
    start..end-1 are missing. A file that ends early is tracked to its last readable frame and
    the report says where it stopped. BadInput for unreadable files, bad ranges, a bad `init`
    and videos without markers.
    """
    t0 = time.perf_counter()
    params = params or TrackParams()
    reader = VideoReader(path, cache_size=4, luma=True)
    try:
        n = reader.n_frames
        start = int(start)
        end = n if end is None else int(end)
        if start < 0 or start >= n:
            raise BadInput(f"--start {start} is outside the video (0..{n - 1})", file=str(path))
        if end <= start:
            raise BadInput(f"--end {end} must be after --start {start}", file=str(path))
        end = min(end, n)
        if init is not None:
            xy0, radius = _manual_start(reader, init, start, params)
            f0, how = start, "manual"
        else:
            f0, xy0, radius = _auto_start(reader, start, end, params, job)
            how = "auto"
        frame0 = reader.frame(f0)
        total = end - start
        track = MarkerTrack.empty(reader.n_frames, reader.fps)
        tracker = Tracker(xy0, frame0, radius, params)
        res0 = tracker.step(frame0)              # frame f0 itself, through the same checks
        _write(track, f0, res0)
        done = 1
        done += _run(tracker, reader, track, f0 + 1, end, False, job, done, total)
        end = min(end, reader.n_frames)          # the file may have ended early
        if f0 > start:                           # frames before the first clear one
            back = Tracker(track.xy[f0].copy() if np.isfinite(track.xy[f0]).all() else xy0,
                           frame0, radius, params, ref_width=tracker.ref_width)
            done += _run(back, reader, track, start, f0, True, job, done, total)
        track = _finish(track, reader, start, end, params, alignment)
        report = TrackReport(video=str(path), frames_total=reader.n_frames,
                             frames_claimed=reader.n_frames_claimed, frames_read=done,
                             start=start, end=end, stopped_at=reader.stopped_at,
                             stop_reason=reader.stop_reason, init=how, init_frame=f0,
                             marker_radius=round(radius, 3), fps=reader.fps, size=reader.size,
                             times_source=reader.times_source)
        if reader.stopped_at is not None:
            report.warnings.append(f"video ends early: frame {reader.stopped_at} of "
                                   f"{reader.n_frames_claimed} could not be read "
                                   f"({reader.stop_reason}); tracked up to frame "
                                   f"{reader.stopped_at - 1}")
        _summarise(report, track, start, end)
        _check_plausible(track, start, end, reader, report)
        report.seconds = round(time.perf_counter() - t0, 3)
        if job is not None:
            job.step(total, total, "tracking done")
        return TrackResult(track, report)
    finally:
        reader.release()


def _check_plausible(track: MarkerTrack, a: int, b: int, reader: VideoReader,
                     report: TrackReport) -> None:
    """Refuse a track that lost the markers on most frames: there were probably none."""
    missed = 0
    total = max(1, (b - a) * len(track.markers))
    for (f, _m), reasons in track.flags.items():
        if a <= f < b and _m >= 0 and "missing" in reasons:
            missed += 1
    seen = 1.0 - missed / total
    if seen < 0.25:
        raise BadInput(f"the markers were found on only {100 * seen:.0f} % of the points "
                       f"tracked; this does not look like a video with face markers",
                       file=str(reader.path), hint="check the video, or start with --init")
    if seen < 0.8:
        report.warnings.append(f"markers were not detected on {100 * (1 - seen):.0f} % of the "
                               "points; check the flagged frames")


def _finish(track: MarkerTrack, reader: VideoReader, a: int, b: int, params: TrackParams,
            alignment: Alignment | None) -> MarkerTrack:
    """Trim to the readable length, use container times, fill short gaps, check bilabials."""
    n = reader.n_frames
    if track.n_frames != n:
        track = MarkerTrack(track.markers, track.times[:n], track.xy[:n], track.status[:n],
                            track.conf[:n], {k: v for k, v in track.flags.items() if k[0] < n})
    times = reader.times
    track.times = np.asarray(times[:n], dtype=np.float64)
    track = interpolate_gaps(track, frames=range(a, b), max_gap=params.max_gap,
                             include_flagged=False)
    if alignment is not None:
        add_flags(track, bilabial_flags(track, alignment, params.qc))
    return track


def _start_state(reader: VideoReader, track: MarkerTrack, f: int, params: TrackParams
                 ) -> tuple[np.ndarray, float]:
    """Positions at frame f to resume from (gaps filled from the nearest known frame), radius."""
    xy = track.xy[f].copy()
    for i in np.flatnonzero(~np.isfinite(xy).all(axis=1)):
        ok = np.flatnonzero(np.isfinite(track.xy[:, i]).all(axis=1))
        if len(ok) == 0:
            raise BadInput(f"marker {track.markers[i]} has no position anywhere in the track",
                           where=f"frame {f}", hint="correct it on one frame first")
        xy[i] = track.xy[ok[np.argmin(np.abs(ok - f))], i]
    frame = reader.frame(f)
    _, area, found = _best_scale(frame, xy, params, 3.0)
    if found.sum() < min(3, len(xy)):
        raise BadInput(f"no face markers found near the tracked points on frame {f} "
                       f"({int(found.sum())} of {len(xy)} points are on a marker-like blob)",
                       file=str(reader.path), where=f"frame {f}",
                       hint="if the video has no markers, re-track it with the markerless "
                            "method; otherwise correct the points on this frame first")
    radius = _radius_from(area[found])
    return xy, radius


def retrack(video_path: str | Path, track: MarkerTrack, from_frame: int,
            direction: Direction = "forward", job: Job | None = None,
            params: TrackParams | None = None, until: int | None = None) -> MarkerTrack:
    """Resume tracking from frame `from_frame` (typically one a person corrected).

    Forward tracks from_frame+1..end (or `until`), backward from_frame-1..0 (or `until`), both
    does both. Points with status CORRECTED are never changed; they are used as trusted
    positions when the tracker passes them. Returns a new track.
    """
    if direction not in ("forward", "backward", "both"):
        raise BadInput(f"direction must be forward, backward or both, not {direction!r}")
    params = params or TrackParams()
    out = track.copy()
    reader = VideoReader(video_path, cache_size=2, luma=True)
    try:
        n = min(reader.n_frames, out.n_frames)
        f = int(from_frame)
        if not 0 <= f < n:
            raise BadInput(f"frame {f} is outside the track (0..{n - 1})", file=str(video_path))
        xy0, radius = _start_state(reader, out, f, params)
        frame0 = reader.frame(f)
        total = 0
        spans = []
        if direction in ("forward", "both"):
            b = n if until is None or direction == "both" else min(n, int(until) + 1)
            spans.append((f + 1, b, False))
            total += b - f - 1
        if direction in ("backward", "both"):
            a = 0 if until is None or direction == "both" else max(0, int(until))
            spans.append((a, f, True))
            total += f - a
        done = 0
        for a, b, backward in spans:
            if b <= a:
                continue
            tracker = Tracker(xy0, frame0, radius, params)
            done += _run(tracker, reader, out, a, b, backward, job, done, total,
                         respect_corrections=True)
        lo = min((s[0] for s in spans), default=f)
        hi = max((s[1] for s in spans), default=f + 1)
        out = interpolate_gaps(out, frames=range(lo, hi), max_gap=params.max_gap,
                               include_flagged=False)
        if job is not None:
            job.step(total, total, "retracking done")
        return out
    finally:
        reader.release()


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


__all__ = ["TrackReport", "TrackResult", "track_video", "retrack", "interpolate_gaps", "MARKERS"]
