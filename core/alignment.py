"""Automatic phone alignment: audio + transcript → timed X-SAMPA phones and words (pocketsphinx).

Uses pocketsphinx's bundled en-us acoustic model and CMU dictionary, no network. Two passes on
16 kHz mono audio: a word alignment (`set_align_text`), then a phone alignment from it
(`set_alignment`), with `bestpath=False`, which the phone alignment needs.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BadInput
from .jobs import Job
from .model import SILENCE, Alignment, Interval

SAMPLE_RATE = 16000
FRAME_S = 0.01                      # pocketsphinx frame step
_WORD_RE = re.compile(r"[a-z0-9']+")


@dataclass
class AlignReport:
    """What the aligner did: words, phones, the audio length and any warnings."""

    n_words: int = 0
    n_phones: int = 0
    audio_duration: float = 0.0
    warnings: list[str] = field(default_factory=list)


def load_audio_16k(path: str | Path) -> np.ndarray:
    """Read audio as 16 kHz mono int16, resampling and mixing down as needed."""
    import soundfile as sf
    from scipy.signal import resample_poly

    path = Path(path)
    if not path.is_file():
        raise BadInput("audio file not found", file=str(path))
    try:
        data, sr = sf.read(str(path), dtype="float64", always_2d=True)
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError
        raise BadInput(f"cannot read audio: {exc}", file=str(path),
                       hint="use WAV, FLAC or OGG (16-bit PCM WAV is safest)") from exc
    if data.size == 0 or len(data) < sr * 0.05:
        raise BadInput("audio is empty (shorter than 50 ms)", file=str(path))
    mono = data.mean(axis=1)
    if sr != SAMPLE_RATE:
        g = np.gcd(int(sr), SAMPLE_RATE)
        mono = resample_poly(mono, SAMPLE_RATE // g, int(sr) // g)
    peak = float(np.max(np.abs(mono))) or 1.0
    if peak < 1e-4:
        raise BadInput("audio is silent (all samples near zero)", file=str(path))
    return np.clip(mono * 32767.0, -32768, 32767).astype(np.int16)


def transcript_words(text: str) -> list[str]:
    """Lower-case words of a transcript, punctuation dropped, apostrophes kept."""
    return _WORD_RE.findall(text.lower().replace("’", "'"))


def read_pronunciations(path: str | Path) -> dict[str, str]:
    """A user pronunciation list: one `word PH PH ...` per line (CMU ARPAbet, stress optional)."""
    out: dict[str, str] = {}
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"cannot read pronunciation list: {exc}", file=str(path)) from exc
    for n, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            raise BadInput("expected `word PHONE PHONE ...`", file=str(path), where=f"line {n}")
        out[parts[0].lower()] = " ".join(re.sub(r"\d", "", p).upper() for p in parts[1:])
    return out


def _decoder():
    from pocketsphinx import Decoder
    return Decoder(lm=None, bestpath=False, loglevel="FATAL")


def _arpabet_to_xsampa(label: str) -> str:
    from .phonetics import to_xsampa
    return to_xsampa(label, "arpabet")


def align_samples(samples: np.ndarray, transcript: str, pronunciations: dict[str, str] | None = None,
                  source: str = "audio", job: Job | None = None) -> tuple[Alignment, AlignReport]:
    """Align 16 kHz int16 samples to a transcript; returns phones and words tiers."""
    job = job or Job()
    words = transcript_words(transcript)
    if not words:
        raise BadInput("the transcript has no words", file=source)
    dec = _decoder()
    for w, pron in (pronunciations or {}).items():
        dec.add_word(w, pron, True)
    missing = sorted({w for w in words if dec.lookup_word(w) is None})
    if missing:
        raise BadInput(f"words not in the pronunciation dictionary: {', '.join(missing)}",
                       file=source, hint="add them to a pronunciation list (`word PH PH ...`, "
                                         "ARPAbet) and pass it with --dict")
    job.step(0, 3, "word alignment")
    raw = samples.astype(np.int16).tobytes()
    try:
        dec.set_align_text(" ".join(words))
        dec.start_utt(); dec.process_raw(raw, no_search=False, full_utt=True); dec.end_utt()
        job.step(1, 3, "phone alignment")
        dec.set_alignment()
        dec.start_utt(); dec.process_raw(raw, no_search=False, full_utt=True); dec.end_utt()
        result = dec.get_alignment()
    except RuntimeError as exc:
        raise BadInput(f"the aligner failed: {exc}", file=source,
                       hint="check that the transcript matches the audio") from exc
    if result is None:
        raise BadInput("the aligner found no alignment", file=source,
                       hint="check that the transcript matches the audio")
    duration = len(samples) / SAMPLE_RATE
    phones: list[Interval] = []
    word_iv: list[Interval] = []
    for w in result:
        ws, we = w.start * FRAME_S, (w.start + w.duration) * FRAME_S
        is_sil = w.name.startswith("<") or w.name.upper() in ("SIL", "<SIL>")
        word_iv.append(Interval(ws, we, SILENCE if is_sil else re.sub(r"\(\d+\)$", "", w.name)))
        for p in w:
            ps, pe = p.start * FRAME_S, (p.start + p.duration) * FRAME_S
            label = SILENCE if p.name.upper() in ("SIL", "+NSN+", "+SPN+") else _arpabet_to_xsampa(p.name)
            phones.append(Interval(ps, pe, label))
    job.step(2, 3, "tiers")
    phones = _tidy(phones, duration)
    word_iv = _tidy(word_iv, duration)
    report = AlignReport(n_words=sum(1 for w in word_iv if w.label != SILENCE),
                         n_phones=sum(1 for p in phones if p.label != SILENCE),
                         audio_duration=duration)
    job.step(3, 3, "aligned")
    return Alignment(phones=phones, words=word_iv, xmin=0.0, xmax=duration), report


def _tidy(ivs: list[Interval], duration: float) -> list[Interval]:
    """Make a tier contiguous over [0, duration]: pad with sil, merge adjacent silences."""
    out: list[Interval] = []
    t = 0.0
    for iv in sorted(ivs, key=lambda i: i.start):
        if iv.end <= iv.start:
            continue
        if iv.start > t + 1e-9:
            out.append(Interval(t, iv.start, SILENCE))
        start = max(iv.start, t)
        if iv.end > start:
            out.append(Interval(start, min(iv.end, duration), iv.label))
        t = out[-1].end if out else t
    if t < duration - 1e-9:
        out.append(Interval(t, duration, SILENCE))
    merged: list[Interval] = []
    for iv in out:
        if iv.end - iv.start <= 1e-9:
            continue
        if merged and iv.label == SILENCE and merged[-1].label == SILENCE:
            merged[-1] = Interval(merged[-1].start, iv.end, SILENCE)
        else:
            merged.append(Interval(round(iv.start, 6), round(iv.end, 6), iv.label))
    return merged


def align_audio(audio_path: str | Path, transcript: str, pronunciations: dict[str, str] | None = None,
                job: Job | None = None) -> tuple[Alignment, AlignReport]:
    """Align an audio file (any rate or channel count) to its transcript."""
    samples = load_audio_16k(audio_path)
    return align_samples(samples, transcript, pronunciations, source=str(audio_path), job=job)


def check_audio_covers_video(audio_duration: float, video_duration: float, source: str) -> None:
    """Refuse audio much shorter than its video (a wrong or truncated file)."""
    if video_duration > 0 and audio_duration < 0.8 * video_duration - 0.1:
        raise BadInput(f"audio is {audio_duration:.2f} s but the video is {video_duration:.2f} s",
                       file=source, hint="the audio file is truncated or belongs to another recording")
