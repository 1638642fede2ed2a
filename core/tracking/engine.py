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
from .gapfill import MIN_SHAPE_FRAMES, interpolate_gaps, natural_cubic  # noqa: F401 (public here too)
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


__all__ = ["TrackReport", "TrackResult", "track_video", "retrack", "interpolate_gaps", "MARKERS"]
