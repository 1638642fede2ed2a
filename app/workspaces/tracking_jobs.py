"""The long tracking jobs the workspace runs in a worker (no Qt): plain functions of a Job."""
from __future__ import annotations

import os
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
    method: str | None = None        # markers | markerless; None: guessed from the video


def _sub_job(job: Job, k: int, n: int, label: str) -> Job:
    """A Job whose progress is the k-th of n parts of `job`, sharing its cancel event."""
    def progress(done: int, total: int, msg: str) -> None:
        frac = (k + (done / total if total else 0.0)) / n
        job.step(int(frac * 1000), 1000, f"{label}: {msg}" if msg else label)
    return Job(progress=progress, cancel_event=job.cancel_event)


def default_jobs(n_tasks: int) -> int:
    """Processes for a batch in the GUI: one core left for the interface."""
    return max(1, min(n_tasks, (os.cpu_count() or 1) - 1))


def track_many(tasks: list[TrackTask], job: Job, jobs: int = 1
               ) -> tuple[list[tuple[TrackTask, MarkerTrack, str]], dict[str, str]]:
    """Track each recording's video from scratch with its method, `jobs` at a time.

    Returns (results [(task, track, method)], failed: rec_id -> why); a recording that
    cannot be tracked (no markers, no face) does not stop the others; when none could be
    tracked, the first one's BadInput is raised. Cancel drops every result (nothing applied).
    """
    from core.errors import BadInput
    from core.parallel import iter_tasks
    from core.tracking.batch import BatchTask, track_task
    by_id = {t.rec_id: t for t in tasks}
    out, failed = [], {}
    first: BadInput | None = None
    if jobs <= 1:
        from core.tracking.method import has_markers, track_with
        for k, task in enumerate(tasks):
            try:
                method = task.method or ("markers" if has_markers(task.video) else "markerless")
                res = track_with(method, task.video,
                                 job=_sub_job(job, k, len(tasks), task.rec_id))
            except BadInput as exc:
                failed[task.rec_id] = str(exc)
                first = first or exc
                continue
            out.append((task, res.track, method))
    else:
        todo = [BatchTask(t.rec_id, str(t.video), t.method) for t in tasks]
        job.step(0, len(todo), f"tracking {len(todo)} recordings, {jobs} at a time")
        for k, res in enumerate(iter_tasks(track_task, todo, jobs)):
            job.check()
            if res.track is None:
                failed[res.rec_id] = res.error
            else:
                out.append((by_id[res.rec_id], res.track, res.method))
            job.step(k + 1, len(todo), res.rec_id)
    if failed and not out:                # nothing tracked: the job failed, with the reason
        raise first or BadInput(next(iter(failed.values())))
    job.step(1000, 1000, "done")
    return out, failed


def retrack_from(video: Path, track: MarkerTrack, frame: int, direction: str,
                 job: Job, method: str = "markers") -> MarkerTrack:
    """Re-track from `frame` in `direction` with `method`; corrected points are kept."""
    from core.tracking.method import retrack_with
    return retrack_with(method, video, track.copy(), int(frame), direction=direction, job=job)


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
