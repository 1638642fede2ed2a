"""Text (or a recording and its transcript) → timed phones → a synthesised track → mp4, TextGrid,
csv or Blender script, chosen by the output's suffix (the `say` command and the GUI use this)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..fileio import atomic_write_text, check_output_file
from ..jobs import Job
from ..model import Alignment, FeatureTrack, Interval

KINDS = {".mp4": "mp4", ".textgrid": "textgrid", ".csv": "csv", ".py": "blender"}
BEST = "best"
"""The name of a project's recommended model."""


@dataclass
class Spoken:
    """What is said: phones and words (seconds), and its audio (int16 or float, mono) and rate."""

    text: str
    alignment: Alignment
    audio: np.ndarray
    rate: int
    source: str                          # "espeak-ng (voice)" or "aligned: FILE"
    audio_path: Path | None = None       # the recording, in lip-sync mode
    warnings: list[str] = field(default_factory=list)

    @property
    def phones(self) -> list[Interval]:
        return self.alignment.phones

    @property
    def duration(self) -> float:
        return max(len(self.audio) / float(self.rate), self.alignment.xmax)


@dataclass
class SayResult:
    """What `say` wrote."""

    path: Path
    kind: str
    spoken: Spoken
    track: FeatureTrack | None
    model: str
    warnings: list[str] = field(default_factory=list)


def output_kind(path: str | Path) -> str:
    """mp4, textgrid, csv or blender from the suffix; BadInput for any other."""
    kind = KINDS.get(Path(path).suffix.lower())
    if kind is None:
        raise BadInput(f"unknown output format {Path(path).suffix or '(no suffix)'!r}", file=path,
                       hint="use .mp4 (face video with audio), .TextGrid (phones), .csv "
                            "(trajectories) or .py (Blender script)")
    return kind


def load_predictor(path: str | Path):
    """(predictor, label) from a model file: with model_from_text, the one place models load."""
    from ..models import load_model          # every model family (tree JSON or checked npz)
    model = load_model(path)
    return model, f"{model.algorithm} {Path(path).name}"


def model_from_text(text: str, file: str):
    """A predictor from a model's stored text (a project's model)."""
    from ..models import load_model_text
    return load_model_text(text, file=file)


def pick_project_model(models: list[dict], name: str | None = None) -> str:
    """`name`; else a model named `best`; else the latest of the recommended family; else the latest."""
    names = [m["name"] for m in models]
    if name is not None:
        return name
    if BEST in names:
        return BEST
    try:
        from ..models import BEST as best_family          # the family `best` stands for
    except ImportError:
        best_family = None
    if best_family:
        fam = [m["name"] for m in models
               if str((m.get("meta") or {}).get("algorithm", "")) in (best_family, BEST)]
        if fam:
            return fam[-1]
    return names[-1]


def project_predictor(project: str | Path, name: str | None = None):
    """(predictor, label) of a project's model: `name`, else its recommended (best), else the latest."""
    from ..store import Project
    with Project.open(project, readonly=True) as p:
        models = p.models()
        if not models:
            raise BadInput("the project has no trained model", file=project,
                           hint="train one (visemelab train --project P ...) or give --model M.json")
        pick = pick_project_model(models, name)
        text = p.load_model(pick)
    model = model_from_text(text, file=f"{project}:{pick}")
    return model, f"{model.algorithm} {pick} ({Path(project).name})"


def speak_text(text: str, voice: str | None = None, wpm: int = 160, mbrola: bool = True) -> Spoken:
    """Spoken text from espeak-ng: its phones, words and audio."""
    from .. import tts
    sp = tts.synthesise_text(text, voice=voice, wpm=wpm, mbrola=mbrola)
    return Spoken(text, sp.alignment(), sp.audio, sp.rate, f"espeak-ng ({sp.voice})",
                  warnings=list(sp.warnings))


def align_recording(text: str, audio: str | Path, job: Job | None = None) -> Spoken:
    """Lip-sync mode: a recording's phones from the aligner (its transcript is `text`)."""
    from ..alignment import align_audio
    from .mp4 import read_audio
    if not str(text).strip():
        raise BadInput("the transcript is empty", hint="give the words spoken in the recording")
    samples, rate = read_audio(audio)
    al, report = align_audio(audio, text, job=job)
    return Spoken(text, al, samples[0], rate, f"aligned: {Path(audio).name}",
                  audio_path=Path(audio), warnings=list(report.warnings))


def synthesise_track(predictor, spoken: Spoken, fps: float = 25.0, beta: float = 0.5
                     ) -> FeatureTrack:
    """The predictor's trajectories over the spoken phones, sampled at the video rate."""
    from ..evaluation import synthesise_any
    return synthesise_any(predictor, spoken.phones, rate=fps, beta=beta)


def track_csv(track: FeatureTrack) -> str:
    """`time,<channels>` with one row per sample (the same format as `synth`)."""
    lines = ["time," + ",".join(track.channels)]
    for t, row in zip(track.times, track.values):
        lines.append(f"{t:.4f}," + ",".join(f"{v:.4f}" for v in row))
    return "\n".join(lines) + "\n"


def say(text: str, out: str | Path, predictor=None, model_label: str = "", *,
        audio: str | Path | None = None, fps: float = 25.0, size: tuple[int, int] = (640, 480),
        beta: float = 0.5, voice: str | None = None, wpm: int = 160, skmap=None,
        fit_stats=None, object_name: str | None = None, title: str | None = None,
        job: Job | None = None) -> SayResult:
    """Say `text` (or animate `audio` with its transcript `text`) and write `out` by its suffix."""
    from .mp4 import fps_fraction
    out = Path(out)
    kind = output_kind(out)
    check_output_file(out)
    fps_fraction(fps)
    if kind != "textgrid" and predictor is None:
        raise BadInput("a model is needed to synthesise the face",
                       hint="give --model M.json, or --project P to use its best model")
    spoken = align_recording(text, audio, job) if audio is not None else speak_text(text, voice, wpm)
    warnings = list(spoken.warnings)
    if kind == "textgrid":
        from ..textgrid_io import write_alignment
        write_alignment(spoken.alignment, out)
        return SayResult(out, kind, spoken, None, model_label, warnings)
    track = synthesise_track(predictor, spoken, fps, beta)
    if kind == "csv":
        atomic_write_text(out, track_csv(track))
    elif kind == "mp4":
        from .video import render_channels_video
        render_channels_video(track, out, fps=fps, audio=(spoken.audio, spoken.rate), size=size,
                              title=title, job=job)
    else:
        warnings += _write_blender(track, spoken, out, predictor, skmap, fit_stats, fps,
                                   object_name, model_label)
    return SayResult(out, kind, spoken, track, model_label, warnings)


def _write_blender(track, spoken: Spoken, out: Path, predictor, skmap, fit_stats, fps: float,
                   object_name, label: str) -> list[str]:
    """The Blender script (and, for spoken text, its WAV beside it for the audio strip)."""
    from ..export import animate, write_blender_script
    from ..export.autofit import clipping_warnings, default_map_for
    if skmap is None:
        skmap = default_map_for(predictor, fit_stats)
    anim = animate(track, skmap, fps=fps)
    if spoken.audio_path is not None:
        wav = spoken.audio_path.resolve()
    else:
        from ..tts import Speech, write_wav
        wav = out.with_suffix(".wav").resolve()
        write_wav(Speech(spoken.text, "", spoken.rate, np.asarray(spoken.audio, dtype=np.int16),
                         spoken.phones, spoken.alignment.words), wav)
    write_blender_script(anim, out, object_name=object_name, audio=str(wav),
                         source=f"{label}: {spoken.text}")
    return clipping_warnings(track, skmap)
