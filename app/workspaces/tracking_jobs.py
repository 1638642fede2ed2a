"""The long tracking jobs the workspace runs in a worker (no Qt): plain functions of a Job."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.jobs import Job
from core.model import MarkerTrack, PointStatus


@dataclass
class TrackTask:
    """One recording to track: where its video is and the track it has now (None: none)."""

    rec_id: str
    video: Path
    old: MarkerTrack | None


def _sub_job(job: Job, k: int, n: int, label: str) -> Job:
    """A Job whose progress is the k-th of n parts of `job`, sharing its cancel event."""
    def progress(done: int, total: int, msg: str) -> None:
        frac = (k + (done / total if total else 0.0)) / n
        job.step(int(frac * 1000), 1000, f"{label}: {msg}" if msg else label)
    return Job(progress=progress, cancel_event=job.cancel_event)


def track_many(tasks: list[TrackTask], job: Job) -> list[tuple[TrackTask, MarkerTrack]]:
    """Track each recording's video from scratch; all or nothing (cancel drops every result)."""
    from core.tracking import track_video
    out = []
    for k, task in enumerate(tasks):
        res = track_video(task.video, job=_sub_job(job, k, len(tasks), task.rec_id))
        out.append((task, res.track))
    job.step(1000, 1000, "done")
    return out


def retrack_from(video: Path, track: MarkerTrack, frame: int, direction: str,
                 job: Job) -> MarkerTrack:
    """Re-track from `frame` in `direction`; corrected points are kept by the engine."""
    from core.tracking import retrack
    return retrack(video, track.copy(), int(frame), direction=direction, job=job)


def is_tracked(track: MarkerTrack | None) -> bool:
    return track is not None and track.n_frames > 0 and not (
        track.status == PointStatus.MISSING).all()


def gap_around(track: MarkerTrack, frame: int) -> list[int]:
    """The run of frames around `frame` where some point is missing or flagged ([] if none)."""
    bad = ((track.status == PointStatus.MISSING) | (track.status == PointStatus.FLAGGED)).any(1)
    if not (0 <= frame < track.n_frames) or not bad[frame]:
        return []
    a = b = frame
    while a > 0 and bad[a - 1]:
        a -= 1
    while b < track.n_frames - 1 and bad[b + 1]:
        b += 1
    return list(range(a, b + 1))


def nudge_xy(xy: np.ndarray, dx: float, dy: float) -> tuple[float, float]:
    return (float(xy[0]) + dx, float(xy[1]) + dy)
