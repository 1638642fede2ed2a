"""Align the recordings of a project: one, or a batch in parallel that never replaces an
alignment a person made (imported or edited by hand) unless asked to."""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import BadInput, Cancelled
from ..jobs import Job
from ..model import Alignment
from .aligner import SAMPLE_RATE, AlignOptions, AlignReport, align_samples, \
    check_audio_covers_video, load_audio_16k
from .batch import run_parallel
from .calibrate import DEFAULT_DETAIL, DEFAULT_PRIOR, Calibration, apply_calibration, check_enough, \
    fit_calibration
from .confidence import is_automatic


@dataclass(frozen=True)
class AlignTask:
    """Everything one alignment needs, picklable (so a worker process can run it)."""

    rec_id: str
    audio: str                       # absolute path
    transcript: str
    video_duration: float = 0.0
    pronunciations: tuple = ()       # ((word, pron), ...)
    options: AlignOptions | None = None


def run_task(task: AlignTask) -> tuple[Alignment, AlignReport]:
    """Align one task (any process); BadInput on bad audio or transcript."""
    samples = load_audio_16k(task.audio)
    if task.video_duration:
        check_audio_covers_video(len(samples) / SAMPLE_RATE, task.video_duration, task.audio)
    return align_samples(samples, task.transcript, dict(task.pronunciations) or None,
                         source=task.audio, options=task.options)


def make_task(project, rec_id: str, pronunciations: dict[str, str] | None = None,
              options: AlignOptions | None = None) -> AlignTask:
    """The task of one recording; BadInput when it has no transcript or its audio is missing."""
    rec = project.recording(rec_id)
    if not rec.transcript.strip():
        raise BadInput("the recording has no transcript", where=f"recording {rec_id!r}",
                       hint="type the words spoken, or import a TextGrid instead")
    path = project.media_path(rec_id, "audio")
    if path is None or not path.exists():
        raise BadInput("audio file is missing", file=str(path or rec.audio or rec_id),
                       hint="relink the media (File ▸ Relink missing media)")
    video = rec.n_frames / rec.fps if rec.n_frames and rec.fps else 0.0
    return AlignTask(rec_id, str(path), rec.transcript, video,
                     tuple(sorted((pronunciations or {}).items())), options)


def pending_recordings(project) -> list:
    """Recordings with a transcript and audio but no stored alignment."""
    return [r for r in project.recordings()
            if r.transcript.strip() and r.audio and project.load_alignment(r.id) is None]


def plan_batch(project, replace: bool = False) -> tuple[list[str], dict[str, str]]:
    """(recordings to align, {recording: why it is skipped}): without `replace`, a recording
    that already has an alignment is skipped, and said whether a person made it."""
    todo: list[str] = []
    skipped: dict[str, str] = {}
    for r in project.recordings():
        if not (r.transcript.strip() and r.audio):
            continue
        al = project.load_alignment(r.id)
        if al is None or replace:
            todo.append(r.id)
        elif is_automatic(al):
            skipped[r.id] = "already aligned automatically (--replace aligns it again)"
        else:
            skipped[r.id] = ("has an alignment imported or edited by hand; not replaced "
                             "(--replace replaces it)")
    return todo, skipped


def hand_made(project, rec_ids: list[str]) -> list[str]:
    """Those of `rec_ids` whose stored alignment a person made (imported or edited by hand)."""
    return [r for r in rec_ids if (a := project.load_alignment(r)) is not None
            and not is_automatic(a)]


def align_recording(project, rec_id: str, pronunciations: dict[str, str] | None = None,
                    job: Job | None = None, options: AlignOptions | None = None
                    ) -> tuple[Alignment, AlignReport]:
    """Align one recording's audio to its transcript (nothing is stored).

    BadInput when the audio is missing, unreadable, empty or much shorter than the video, or the
    transcript is empty or has words outside the dictionary.
    """
    task = make_task(project, rec_id, pronunciations, options)
    samples = load_audio_16k(task.audio)
    if task.video_duration:
        check_audio_covers_video(len(samples) / SAMPLE_RATE, task.video_duration, task.audio)
    return align_samples(samples, task.transcript, pronunciations, source=task.audio, job=job,
                         options=options)


def align_batch(project, rec_ids: list[str], pronunciations: dict[str, str] | None = None,
                job: Job | None = None, jobs: int = 1
                ) -> tuple[dict[str, Alignment], dict[str, str], dict[str, list[str]]]:
    """Align `rec_ids` (up to `jobs` at once) without storing: ({id: alignment}, {id: error},
    {id: warnings}). On cancel, Cancelled carries what was done in `.partial`."""
    job = job or Job()
    done: dict[str, Alignment] = {}
    failed: dict[str, str] = {}
    warnings: dict[str, list[str]] = {}
    tasks = []
    for rec_id in rec_ids:
        try:
            tasks.append(make_task(project, rec_id, pronunciations))
        except BadInput as exc:
            failed[rec_id] = str(exc)
    try:
        for task, result in run_parallel(run_task, tasks, jobs, job, "aligning"):
            if isinstance(result, Exception):
                failed[task.rec_id] = str(result)
            else:
                done[task.rec_id] = result[0]
                if result[1].warnings:
                    warnings[task.rec_id] = list(result[1].warnings)
    except Cancelled as exc:
        exc.partial = (done, failed, warnings)
        raise
    return done, failed, warnings


def align_pending(project, pronunciations: dict[str, str] | None = None,
                  job: Job | None = None, jobs: int = 1
                  ) -> tuple[dict[str, Alignment], dict[str, str]]:
    """Align the pending recordings without storing them: ({rec_id: alignment}, {rec_id: error})."""
    done, failed, _ = align_batch(project, [r.id for r in pending_recordings(project)],
                                  pronunciations, job, jobs)
    return done, failed


def fit_project_calibration(project, pronunciations: dict[str, str] | None = None,
                            job: Job | None = None, jobs: int = 1,
                            prior: float = DEFAULT_PRIOR, detail: str = DEFAULT_DETAIL
                            ) -> tuple[Calibration, dict[str, str]]:
    """Fit the project's labelling convention: its hand-made alignments against automatic
    alignments of the same recordings (aligned again, not stored). Returns (calibration,
    {recording: why it could not be aligned}); BadInput when there are too few hand-made
    alignments (core.alignment.calibrate.check_enough) and nothing is aligned then."""
    ids = hand_made(project, [r.id for r in project.recordings()
                              if r.transcript.strip() and r.audio])
    hands = {r: project.load_alignment(r) for r in ids}
    check_enough(len(ids), sum(max(len(a.phones) - 1, 0) for a in hands.values()))
    done, failed, _ = align_batch(project, ids, pronunciations, job, jobs)
    used = [r for r in ids if r in done]
    cal = fit_calibration([(hands[r], done[r]) for r in used], prior=prior, detail=detail,
                          source=f"hand-made alignments of {', '.join(used)}")
    check_enough(cal.n_recordings, cal.n_boundaries)
    return cal, failed


def align_pending_calibrated(project, pronunciations: dict[str, str] | None = None,
                             job: Job | None = None, jobs: int = 1,
                             prior: float = DEFAULT_PRIOR, detail: str = DEFAULT_DETAIL) -> dict:
    """Fit the project's calibration (fit_project_calibration), then align the recordings that
    have no alignment and calibrate them; nothing is stored. {"calibration", "done",
    "failed", "warnings", "fit_failed"}; BadInput when there are too few hand-made alignments."""
    calibration, fit_failed = fit_project_calibration(project, pronunciations, job, jobs, prior,
                                                      detail)
    todo, _ = plan_batch(project)
    done, failed, warnings = align_batch(project, todo, pronunciations, job, jobs)
    return {"calibration": calibration, "fit_failed": fit_failed, "failed": failed,
            "warnings": warnings,
            "done": {r: apply_calibration(a, calibration) for r, a in done.items()}}


def align_project(project, pronunciations: dict[str, str] | None = None,
                  job: Job | None = None, jobs: int = 1, replace: bool = False,
                  calibration: Calibration | None = None) -> dict:
    """Align the project's recordings (see plan_batch) and store each success; failures and
    skipped recordings are reported. On cancel the finished ones are stored, then Cancelled.

    With a `calibration`, every new alignment is calibrated (apply_calibration) before it is
    stored, and a hand-made alignment is never replaced, even with `replace` (those are what a
    calibration is fitted on)."""
    todo, skipped = plan_batch(project, replace)
    if calibration is not None and replace:
        for rec_id in hand_made(project, todo):
            todo.remove(rec_id)
            skipped[rec_id] = "has an alignment imported or edited by hand; kept (calibrating)"

    def fix(alignments: dict[str, Alignment]) -> dict[str, Alignment]:
        if calibration is None:
            return alignments
        return {r: apply_calibration(a, calibration) for r, a in alignments.items()}
    try:
        done, failed, warnings = align_batch(project, todo, pronunciations, job, jobs)
    except Cancelled as exc:
        with project.transaction():
            for rec_id, alignment in fix(exc.partial[0]).items():
                project.save_alignment(rec_id, alignment)
        raise
    done = fix(done)
    with project.transaction():
        for rec_id, alignment in done.items():
            project.save_alignment(rec_id, alignment)
    return {"aligned": list(done), "failed": failed, "skipped": skipped, "warnings": warnings}
