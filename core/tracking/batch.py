"""Batch tracking: every pending recording of a project, in parallel (joblib or a Dask cluster).

Each recording is tracked with its own method (stored, else guessed from the video). A
recording that cannot be tracked (no markers, no face, unreadable video) is reported and the
others go on. Results are saved as they arrive, one transaction each, so a cancel keeps what
was finished; nothing already tracked is touched.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from core.errors import BadInput, Cancelled
from core.jobs import Job
from core.model import MarkerTrack, PointStatus
from core.parallel import check_jobs, iter_tasks


@dataclass(frozen=True)
class BatchTask:
    """One recording to track."""

    rec_id: str
    video: str
    method: str | None            # None: guessed from the video in the worker


@dataclass
class BatchOutcome:
    """What one task gave: a track (and its method and review count) or the reason it failed."""

    rec_id: str
    track: MarkerTrack | None = None
    method: str = ""
    review_frames: int = 0
    seconds: float = 0.0
    error: str = ""


@dataclass
class BatchReport:
    """A batch run: what was tracked, what failed, what was skipped, and where it ran."""

    tracked: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    review_frames: dict[str, int] = field(default_factory=dict)
    methods: dict[str, str] = field(default_factory=dict)
    runner: str = ""

    def to_dict(self) -> dict:
        return {"tracked": self.tracked, "failed": self.failed, "skipped": self.skipped,
                "review_frames": self.review_frames, "methods": self.methods,
                "runner": self.runner}


def is_tracked(track: MarkerTrack | None) -> bool:
    """Whether a stored track has any point at all."""
    return track is not None and track.n_frames > 0 and not (
        track.status == PointStatus.MISSING).all()


def pending_tasks(project) -> tuple[list[BatchTask], list[str]]:
    """(tasks, skipped ids): recordings with a readable video and no track yet."""
    tasks, skipped = [], []
    for rec in project.recordings():
        path = project.media_path(rec.id, "video") if rec.video else None
        if path is None or not Path(path).exists():
            skipped.append(rec.id)
            continue
        if is_tracked(project.load_markers(rec.id)):
            continue
        tasks.append(BatchTask(rec.id, str(path), project.tracking_method(rec.id)))
    return tasks, skipped


def track_task(task: BatchTask) -> BatchOutcome:
    """Track one recording (runs in a worker process); bad input becomes the outcome's error."""
    import time

    from .method import has_markers, track_with
    t0 = time.perf_counter()
    try:
        method = task.method or ("markers" if has_markers(task.video) else "markerless")
        res = track_with(method, task.video)
    except BadInput as exc:
        return BatchOutcome(task.rec_id, error=str(exc), seconds=time.perf_counter() - t0)
    return BatchOutcome(task.rec_id, res.track, method, res.report.flagged_frames,
                        time.perf_counter() - t0)


def track_project(project, jobs: int = 1, scheduler: str | None = None,
                  job: Job | None = None) -> BatchReport:
    """Track every pending recording of `project`; saves each result as it arrives."""
    check_jobs(jobs, "--jobs")
    tasks, skipped = pending_tasks(project)
    report = BatchReport(skipped=skipped,
                         runner=f"dask {scheduler}" if scheduler else f"joblib, {jobs} job(s)")
    n = len(tasks)
    if job is not None:
        job.step(0, max(n, 1), f"tracking {n} recording(s)")
    done = 0
    gen = iter_tasks(track_task, tasks, jobs, scheduler)
    try:
        for out in gen:
            if job is not None:
                job.check()
            done += 1
            if out.track is None:
                report.failed[out.rec_id] = out.error
            elif is_tracked(project.load_markers(out.rec_id)):
                report.failed[out.rec_id] = "tracked meanwhile; kept the stored track"
            else:
                with project.transaction():
                    project.save_markers(out.rec_id, out.track)
                    if project.tracking_method(out.rec_id) is None:
                        project.set_tracking_method(out.rec_id, out.method)
                report.tracked.append(out.rec_id)
                report.review_frames[out.rec_id] = out.review_frames
                report.methods[out.rec_id] = out.method
            if job is not None:
                job.step(done, n, f"{out.rec_id} ({done}/{n})")
    except Cancelled:
        gen.close()
        raise
    return report
