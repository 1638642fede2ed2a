"""The Synthesis workspace's long work, as plain functions the worker runs (no Qt here):
prepare what to show (speech or an utterance, models' tracks), and the exports."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.errors import BadInput
from core.jobs import Job
from core.model import SILENCE, FeatureTrack, Interval, MarkerTrack

FPS = 25.0


@dataclass
class Shown:
    """Everything the workspace plays: phones, audio, measured and synthesised tracks, video."""

    text: str
    rec_id: str | None
    phones: list[Interval]
    audio: np.ndarray | None           # float32 mono in [-1, 1]
    rate: int
    measured: FeatureTrack | None
    models: list[tuple[str, FeatureTrack]]
    video: Path | None = None
    markers: MarkerTrack | None = None
    audio_path: Path | None = None     # the recording's own audio file (an utterance)
    predictors: dict = field(default_factory=dict)     # model name → predictor (for Blender)
    fps: float = FPS
    warnings: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        ends = [tr.end for _, tr in self.models]
        ends += [self.measured.end] if self.measured is not None else []
        ends += [self.phones[-1].end] if self.phones else []
        if self.audio is not None and self.rate:
            ends.append(len(self.audio) / self.rate)
        return max(ends or [0.0])


def load_model(project, name: str):
    """A stored model (loaded like every model `say` loads)."""
    from core.render.say import model_from_text
    return model_from_text(project.load_model(name), file=f"model {name}")


def prepare(project, models: list[str], text: str = "", rec_id: str | None = None,
            job: Job | None = None) -> Shown:
    """Speak `text` (or take utterance `rec_id`), and synthesise it with each named model."""
    from core.render.mp4 import read_audio
    from core.render.say import speak_text
    job = job or Job()
    if not models and rec_id is None:
        raise BadInput("choose a model to synthesise with", hint="train one in the Models workspace")
    job.step(0, 2 + len(models), "speaking" if rec_id is None else "reading the utterance")
    warnings: list[str] = []
    if rec_id is None:
        spoken = speak_text(text)
        phones, audio, rate = spoken.phones, spoken.audio.astype(np.float32) / 32768.0, spoken.rate
        measured = markers = video = audio_path = None
        warnings += spoken.warnings
    else:
        u = project.utterance(rec_id)
        if u.alignment is None:
            raise BadInput(f"utterance {rec_id} has no phones", hint="align it first")
        phones = u.alignment.phones
        measured, markers = u.features, u.markers
        video = project.media_path(rec_id, "video")
        audio_path = project.media_path(rec_id, "audio")
        audio, rate = None, 0
        if video is not None and not video.exists():
            video = None
        if audio_path is not None and audio_path.exists():
            x, rate = read_audio(audio_path)
            audio = x.mean(axis=0)
        else:
            audio_path = None
        text = u.recording.transcript or " ".join(w.label for w in u.alignment.words
                                                  if w.label != SILENCE)
    from core.evaluation import synthesise_any
    tracks, preds = [], {}
    for k, name in enumerate(models):
        job.step(1 + k, 2 + len(models), f"synthesising with {name}")
        model = load_model(project, name)
        tracks.append((name, synthesise_any(model, phones, rate=100.0)))
        preds[name] = model
    job.step(2 + len(models), 2 + len(models), "ready")
    return Shown(text, rec_id, list(phones), audio, rate, measured, tracks, video, markers,
                 audio_path, preds, warnings=warnings)


def _audio_source(shown: Shown):
    if shown.audio_path is not None:
        return shown.audio_path
    if shown.audio is not None:
        return (shown.audio, shown.rate)
    return None


def export_mp4(shown: Shown, path: Path, job: Job | None = None) -> Path:
    """One face (a single model, spoken text) or the side-by-side of everything shown."""
    from core.render import render_channels_video, render_side_by_side
    single = len(shown.models) == 1 and shown.measured is None and shown.video is None
    if single:
        return render_channels_video(shown.models[0][1], path, fps=shown.fps,
                                     audio=_audio_source(shown), job=job)
    return render_side_by_side(path, phones=shown.phones, measured=shown.measured,
                               synthesised=shown.models, video=shown.video, markers=shown.markers,
                               audio=_audio_source(shown), fps=shown.fps, job=job)


def export_csv(shown: Shown, path: Path, job: Job | None = None) -> Path:
    """`time,<source>.<channel>...` at the video rate: measured (if any) and every model."""
    from core.fileio import atomic_write_text
    from core.render import frame_times, sample_channels
    from core.model import CHANNELS
    times = frame_times(shown.duration, shown.fps)
    cols, names = [], []
    sources = ([("measured", shown.measured)] if shown.measured is not None else []) + shown.models
    for name, tr in sources:
        cols.append(sample_channels(tr, times))
        names += [f"{name}.{c}" for c in CHANNELS]
    v = np.hstack(cols) if cols else np.zeros((len(times), 0))
    lines = [",".join(["time"] + names)]
    lines += [f"{t:.4f}," + ",".join(f"{x:.4f}" for x in row) for t, row in zip(times, v)]
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def export_blender(shown: Shown, path: Path, model: str, project=None,
                   job: Job | None = None) -> tuple[Path, list[str]]:
    """The Blender script of one model's track (map fitted to its training data, audio strip)."""
    from core.export import animate, write_blender_script
    from core.export.autofit import clipping_warnings, default_map_for
    from core.tts import Speech, write_wav
    track = dict(shown.models)[model]
    utts = None
    if project is not None:
        ids = set((getattr(shown.predictors[model], "training", {}) or {}).get("utterances") or [])
        utts = [u for u in project.utterances() if not ids or u.recording.id in ids]
    skmap = default_map_for(shown.predictors[model], utts)
    anim = animate(track, skmap, fps=shown.fps)
    wav = shown.audio_path
    if wav is None and shown.audio is not None:
        wav = path.with_suffix(".wav")
        pcm = np.clip(np.round(shown.audio * 32767), -32768, 32767).astype(np.int16)
        write_wav(Speech(shown.text, "", shown.rate, pcm, shown.phones, []), wav)
    write_blender_script(anim, path, audio=str(Path(wav).resolve()) if wav else None,
                         source=f"{model}: {shown.text}")
    return path, clipping_warnings(track, skmap)
