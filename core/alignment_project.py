"""Align every recording of a project that has a transcript and audio but no alignment."""
from __future__ import annotations

from .alignment import SAMPLE_RATE, AlignOptions, AlignReport, align_samples, \
    check_audio_covers_video, load_audio_16k
from .errors import BadInput
from .jobs import Job
from .model import Alignment


def pending_recordings(project) -> list:
    """Recordings with a transcript and audio but no stored alignment."""
    return [r for r in project.recordings()
            if r.transcript.strip() and r.audio and project.load_alignment(r.id) is None]


def align_recording(project, rec_id: str, pronunciations: dict[str, str] | None = None,
                    job: Job | None = None, options: AlignOptions | None = None
                    ) -> tuple[Alignment, AlignReport]:
    """Align one recording's audio to its transcript (nothing is stored).

    BadInput when the audio is missing, unreadable, empty or much shorter than the video, or the
    transcript is empty or has words outside the dictionary.
    """
    rec = project.recording(rec_id)
    if not rec.transcript.strip():
        raise BadInput("the recording has no transcript", where=f"recording {rec_id!r}",
                       hint="type the words spoken, or import a TextGrid instead")
    path = project.media_path(rec_id, "audio")
    if path is None or not path.exists():
        raise BadInput("audio file is missing", file=str(path or rec.audio or rec_id),
                       hint="relink the media (File ▸ Relink missing media)")
    samples = load_audio_16k(path)
    if rec.n_frames and rec.fps:
        check_audio_covers_video(len(samples) / SAMPLE_RATE, rec.n_frames / rec.fps, str(path))
    return align_samples(samples, rec.transcript, pronunciations, source=str(path), job=job,
                         options=options)


def align_pending(project, pronunciations: dict[str, str] | None = None,
                  job: Job | None = None) -> tuple[dict[str, Alignment], dict[str, str]]:
    """Align the pending recordings without storing them: ({rec_id: alignment}, {rec_id: error})."""
    job = job or Job()
    todo = pending_recordings(project)
    done: dict[str, Alignment] = {}
    failed: dict[str, str] = {}
    for k, rec in enumerate(todo):
        job.step(k, len(todo), f"aligning {rec.id}")
        try:
            done[rec.id] = align_recording(project, rec.id, pronunciations)[0]
        except BadInput as exc:
            failed[rec.id] = str(exc)
    job.step(len(todo), len(todo), "alignment done")
    return done, failed


def align_project(project, pronunciations: dict[str, str] | None = None,
                  job: Job | None = None) -> dict:
    """Align the pending recordings and store each success; failures are reported."""
    done, failed = align_pending(project, pronunciations, job)
    with project.transaction():
        for rec_id, alignment in done.items():
            project.save_alignment(rec_id, alignment)
    return {"aligned": list(done), "failed": failed}
