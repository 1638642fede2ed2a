"""Align every recording of a project that has a transcript and audio but no alignment."""
from __future__ import annotations

from .alignment import align_audio, check_audio_covers_video
from .errors import BadInput
from .jobs import Job


def pending_recordings(project) -> list:
    """Recordings with a transcript and audio but no stored alignment."""
    return [r for r in project.recordings()
            if r.transcript.strip() and r.audio and project.load_alignment(r.id) is None]


def align_project(project, pronunciations: dict[str, str] | None = None,
                  job: Job | None = None) -> dict:
    """Align the pending recordings; each success is stored at once, failures are reported."""
    job = job or Job()
    todo = pending_recordings(project)
    aligned: list[str] = []
    failed: dict[str, str] = {}
    for k, rec in enumerate(todo):
        job.step(k, len(todo), f"aligning {rec.id}")
        try:
            path = project.media_path(rec.id, "audio")
            if path is None or not path.exists():
                raise BadInput("audio file is missing", file=str(path or rec.audio))
            alignment, report = align_audio(path, rec.transcript, pronunciations)
            if rec.n_frames and rec.fps:
                check_audio_covers_video(report.audio_duration, rec.n_frames / rec.fps, str(path))
        except BadInput as exc:
            failed[rec.id] = str(exc)
            continue
        project.save_alignment(rec.id, alignment)
        aligned.append(rec.id)
    job.step(len(todo), len(todo), "alignment done")
    return {"aligned": aligned, "failed": failed}
