"""Automatic phone alignment: audio + transcript → timed X-SAMPA phones and words (pocketsphinx).

Uses pocketsphinx's bundled en-us acoustic model and CMU dictionary, no network. Two passes on
16 kHz mono audio: a word alignment (`set_align_text`), then a phone alignment from it
(`set_alignment`), with `bestpath=False`, which the phone alignment needs. When the word pass
loses the grammar (search beam too narrow for the recording) it is repeated once with wide beams.

Times: pocketsphinx numbers 10 ms frames from the first sample; a segment starting at frame k is
reported at k × 10 ms plus `AlignOptions.frame_offset` (0 by default: the frame-start
convention, which measured best on the ground-truthed corpus; see benchmarks/eval_alignment.py).
`AlignOptions.frame_rate` 200 (5 ms frames) runs with the bundled model but measured worse on
four of five data sets and 25 % slower (docs/alignment.md). The feature state is reset before
every recording, so an alignment does not depend on what the decoder aligned before.
A second pass (`refine.py`) moves each boundary to the nearest strong spectral change, and every
phone gets a confidence (`confidence.py`), written as the `phone-confidence` tier.
"""
from __future__ import annotations

import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import SILENCE, Alignment, Interval
from . import confidence as cf
from .refine import RefineOptions, move_edges, refine_phones

SAMPLE_RATE = 16000
FRAME_S = 0.01                      # pocketsphinx frame step
MIN_AUDIO_S = 0.05
_WORD_RE = re.compile(r"[^\W_]+(?:['’][^\W_]+)*")
_ALT_RE = re.compile(r"\(\d+\)$")
WIDE_BEAMS = {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80}
"""Search beams of the retry when the default beams lose the word grammar."""


@dataclass(frozen=True)
class AlignOptions:
    """Tunable aligner settings (defaults are the measured best; see the module docstring)."""

    frame_offset: float = 0.0        # seconds added to every pocketsphinx frame time
    frame_rate: int = 100            # pocketsphinx frames per second (its -frate)
    retry_wide_beams: bool = True    # repeat a failed word pass with WIDE_BEAMS
    silprob: float | None = None     # pause insertion probability (None: the model's default)
    refine: RefineOptions = field(default_factory=RefineOptions)   # the spectral-change pass


@dataclass
class AlignReport:
    """What the aligner did: words, phones, the audio length and any warnings."""

    n_words: int = 0
    n_phones: int = 0
    audio_duration: float = 0.0
    warnings: list[str] = field(default_factory=list)
    confidence: list[float] = field(default_factory=list)   # one per phone interval
    fit: float = 0.0                  # mean pocketsphinx score per speech frame
    features: object = None           # (N, k) boundary measurements the confidence came from


def load_audio_16k(path: str | Path) -> np.ndarray:
    """Read audio as 16 kHz mono int16, resampling and mixing down as needed."""
    samples, sr = read_audio(path)
    return to_16k_int16(samples, sr, str(path))


def read_audio(path: str | Path) -> tuple[np.ndarray, int]:
    """Mono float64 samples in [-1, 1] and the sample rate; BadInput if unreadable or empty."""
    import soundfile as sf

    path = Path(path)
    if not path.exists():
        raise BadInput("audio file not found", file=str(path))
    if not path.is_file():
        raise BadInput("is a folder, not an audio file", file=str(path))
    if path.stat().st_size == 0:
        raise BadInput("audio file is empty (0 bytes)", file=str(path))
    try:
        data, sr = sf.read(str(path), dtype="float64", always_2d=True)
    except Exception as exc:  # soundfile raises LibsndfileError / RuntimeError / TypeError
        raise BadInput(f"cannot read audio: {exc}", file=str(path),
                       hint="use WAV, FLAC or OGG (16-bit PCM WAV is safest)") from exc
    if data.size == 0 or len(data) < sr * MIN_AUDIO_S:
        raise BadInput(f"audio is empty ({len(data)} samples, shorter than "
                       f"{MIN_AUDIO_S * 1000:.0f} ms)", file=str(path))
    if not np.isfinite(data).all():           # a float WAV can hold them; "silent" would mislead
        bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
        raise BadInput(f"audio holds {len(bad)} NaN or infinite sample(s), the first at "
                       f"{bad[0] / sr:.3f} s", file=str(path), hint="the file is damaged")
    return data.mean(axis=1), int(sr)


def to_16k_int16(mono: np.ndarray, sr: int, source: str = "audio") -> np.ndarray:
    """Resample mono float samples to 16 kHz int16; BadInput if they are silent."""
    from scipy.signal import resample_poly

    if sr != SAMPLE_RATE:
        g = np.gcd(int(sr), SAMPLE_RATE)
        mono = resample_poly(mono, SAMPLE_RATE // g, int(sr) // g)
    peak = float(np.max(np.abs(mono))) if len(mono) else 0.0
    if not np.isfinite(peak) or peak < 1e-4:
        raise BadInput("audio is silent (all samples near zero)", file=source)
    return np.clip(mono * 32767.0, -32768, 32767).astype(np.int16)


def transcript_tokens(text: str) -> list[str]:
    """Words of a transcript as written (punctuation dropped, inner apostrophes kept)."""
    return [w.replace("’", "'") for w in _WORD_RE.findall(text)]


def transcript_words(text: str) -> list[str]:
    """Lower-case dictionary keys of a transcript's words."""
    return [w.lower() for w in transcript_tokens(text)]


def _arpabet_phones() -> frozenset[str]:
    from ..phonetics.inventory import load_json
    return frozenset(load_json("arpabet.json")["phones"])


def read_pronunciations(path: str | Path) -> dict[str, str]:
    """A user pronunciation list: one `word PH PH ...` per line (CMU ARPAbet, stress optional).

    A word the CMU dictionary knows gets the pronunciation as one more variant.
    """
    out: dict[str, str] = {}
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"cannot read pronunciation list: {exc}", file=str(path)) from exc
    known = _arpabet_phones()
    for n, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            raise BadInput("expected `word PHONE PHONE ...`", file=str(path), where=f"line {n}")
        phones = [re.sub(r"[012]$", "", p).upper() for p in parts[1:]]
        bad = [p for p in phones if p not in known]
        if bad:
            raise BadInput(f"not ARPAbet phones: {', '.join(bad)}", file=str(path),
                           where=f"line {n}", hint="use the 39 CMU phones, e.g. HH AH0 L OW1")
        out[parts[0].lower()] = " ".join(phones)
    return out


# ---------------------------------------------------------------- the decoder

_local = threading.local()


def _decoder(pronunciations: dict[str, str] | None, wide: bool, silprob: float | None,
             frame_rate: int = 100):
    """A pocketsphinx decoder for these settings, reused within a thread (loading takes ~0.1 s)."""
    from pocketsphinx import Decoder

    key = (tuple(sorted((pronunciations or {}).items())), wide, silprob, int(frame_rate))
    cache = getattr(_local, "decoders", None)
    if cache is None:
        cache = _local.decoders = {}
    dec = cache.get(key)
    if dec is None:
        kw = dict(WIDE_BEAMS) if wide else {}
        if silprob is not None:
            kw["silprob"] = float(silprob)
        if int(frame_rate) != 100:
            kw["frate"] = int(frame_rate)
        dec = Decoder(lm=None, bestpath=False, loglevel="FATAL", **kw)
        for w, pron in (pronunciations or {}).items():
            _add_pronunciation(dec, w, pron)
        if len(cache) >= 4:
            cache.clear()
        cache[key] = dec
    return dec


def _add_pronunciation(dec, word: str, pron: str) -> None:
    """Add `pron` for `word`: as the word if it is new, else as its next variant `word(n)` (the
    aligner then picks whichever pronunciation fits the audio)."""
    name, n = word, 1
    while True:
        have = dec.lookup_word(name)
        if have is None:
            break
        if have.split() == pron.split():
            return
        n += 1
        name = f"{word}({n})"
    try:
        dec.add_word(name, pron, True)
    except RuntimeError as exc:
        raise BadInput(f"pocketsphinx refused the pronunciation of {word!r}: {pron} ({exc})",
                       hint="use ARPAbet phones") from exc


def missing_words(transcript: str, pronunciations: dict[str, str] | None = None) -> list[str]:
    """Words of the transcript that neither the CMU dictionary nor `pronunciations` knows."""
    dec = _decoder(pronunciations, False, None)
    return sorted({w for w in transcript_words(transcript) if dec.lookup_word(w) is None})


def _run(dec, raw: bytes, words: list[str]):
    """Both passes; the alignment tree, or None when the word pass found no path.

    The feature computation is reset first: pocketsphinx carries its cepstral mean over from the
    last utterance, so a reused decoder aligned the same audio differently depending on what it
    had aligned before (by up to 17 ms at the first boundary)."""
    dec.reinit_feat()
    dec.set_align_text(" ".join(words))
    dec.start_utt()
    dec.process_raw(raw, no_search=False, full_utt=True)
    dec.end_utt()
    if dec.hyp() is None:
        return None
    dec.set_alignment()
    dec.start_utt()
    dec.process_raw(raw, no_search=False, full_utt=True)
    dec.end_utt()
    return dec.get_alignment()


def _is_filler(name: str) -> bool:
    return name.startswith(("<", "[", "+")) or name.upper() == "SIL"


def align_samples(samples: np.ndarray, transcript: str, pronunciations: dict[str, str] | None = None,
                  source: str = "audio", job: Job | None = None,
                  options: AlignOptions | None = None) -> tuple[Alignment, AlignReport]:
    """Align 16 kHz int16 samples to a transcript; returns phones and words tiers."""
    job = job or Job()
    opt = options or AlignOptions()
    tokens = transcript_tokens(transcript)
    words = [t.lower() for t in tokens]
    if not words:
        raise BadInput("the transcript has no words", file=source,
                       hint="give the words spoken in the recording")
    missing = missing_words(transcript, pronunciations)
    if missing:
        raise BadInput(f"{len(missing)} word(s) not in the pronunciation dictionary: "
                       f"{', '.join(missing)}", file=source,
                       hint="add them to a pronunciation list (`word PH PH ...`, ARPAbet) and "
                            "pass it with --dict")
    duration = len(samples) / SAMPLE_RATE
    if duration < MIN_AUDIO_S:
        raise BadInput(f"audio is empty ({len(samples)} samples)", file=source)
    report = AlignReport(audio_duration=duration)
    job.step(0, 3, "word alignment")
    raw = np.ascontiguousarray(samples, dtype=np.int16).tobytes()
    result = None
    try:
        result = _run(_decoder(pronunciations, False, opt.silprob, opt.frame_rate), raw, words)
        if result is None and opt.retry_wide_beams:
            job.step(1, 3, "word alignment (wide beams)")
            result = _run(_decoder(pronunciations, True, opt.silprob, opt.frame_rate), raw, words)
            if result is not None:
                report.warnings.append("the default search beams lost the transcript; "
                                       "aligned with wide beams")
    except RuntimeError as exc:
        raise BadInput(f"the aligner failed: {exc}", file=source,
                       hint="check that the transcript matches the audio") from exc
    if result is None:
        raise BadInput("the aligner found no alignment of the transcript to the audio",
                       file=source, hint="check that the transcript matches the audio")
    job.step(2, 3, "refining boundaries")
    phones, word_iv, scored = _tiers(result, tokens, opt.frame_offset, 1.0 / opt.frame_rate)
    phones, word_iv = _tidy(phones, duration), _tidy(word_iv, duration)
    phones, evidence, moved = refine_phones(phones, samples, SAMPLE_RATE, opt.refine)
    word_iv = _tidy(move_edges(word_iv, moved), duration)
    score_pf = _score_per_frame(phones, scored)
    report.features = cf.boundary_features(phones, evidence, score_pf)
    report.confidence = cf.phone_confidences(report.features)
    report.fit = cf.fit_score(phones, score_pf)
    report.n_words = sum(1 for w in word_iv if w.label != SILENCE)
    report.n_phones = sum(1 for p in phones if p.label != SILENCE)
    _check_fit(report, phones, source)
    al = Alignment(phones=phones, words=word_iv, xmin=0.0, xmax=duration)
    al.other_tiers.append(cf.confidence_tier(phones, report.confidence, 0.0, duration))
    job.step(3, 3, "aligned")
    return al, report


LONG_AUDIO_SPEECH_SHARE = 0.4
"""Audio whose aligned speech covers less than this share (and leaves > 2 s) is reported."""
SLOW_PHONES_PER_S = 6.0
"""Fewer phones per second of audio than this: the audio is far longer than the transcript."""


def _check_fit(report: AlignReport, phones: list[Interval], source: str) -> None:
    """Warn of a transcript that does not fit the audio, or audio far longer than it."""
    if report.fit < cf.MISMATCH_SCORE:
        report.confidence = [min(c, cf.MISMATCH_CAP) for c in report.confidence]
        report.warnings.append(
            f"{source}: the transcript does not seem to match the audio (acoustic fit "
            f"{report.fit:.0f} per frame; matching speech scores above {cf.MISMATCH_SCORE:.0f}): "
            "every phone has low confidence; check the transcript")
    speech = sum(p.end - p.start for p in phones if p.label != SILENCE)
    dur = report.audio_duration
    rate = report.n_phones / max(dur, 1e-9)
    if dur - speech > 2.0 and (speech < LONG_AUDIO_SPEECH_SHARE * dur or rate < SLOW_PHONES_PER_S):
        report.warnings.append(
            f"{source}: the audio ({dur:.1f} s) is far longer than the transcript "
            f"({report.n_words} words, {report.n_phones} phones aligned over {speech:.1f} s of "
            "speech): the rest is silence or speech the transcript does not have")


def _score_per_frame(phones: list[Interval], scored: list[tuple[float, float, float]]) -> list[float]:
    """Pocketsphinx's score per frame for each phone interval (duration-weighted over overlaps)."""
    out = []
    for p in phones:
        num = den = 0.0
        for s, e, spf in scored:
            ov = min(e, p.end) - max(s, p.start)
            if ov > 0:
                num, den = num + ov * spf, den + ov
        out.append(num / den if den > 0 else 0.0)
    return out


def _tiers(result, tokens: list[str], offset: float, frame_s: float = FRAME_S
           ) -> tuple[list[Interval], list[Interval], list[tuple[float, float, float]]]:
    """Phone and word intervals of pocketsphinx's alignment (words spelt as in the transcript),
    and (start, end, score per frame) of every phone segment."""
    from ..phonetics import to_xsampa

    phones: list[Interval] = []
    words: list[Interval] = []
    scored: list[tuple[float, float, float]] = []
    k = 0
    for w in result:
        ws, we = w.start * frame_s + offset, (w.start + w.duration) * frame_s + offset
        if _is_filler(w.name):
            label = SILENCE
        else:
            label = tokens[k] if k < len(tokens) else _ALT_RE.sub("", w.name)
            k += 1
        words.append(Interval(ws, we, label))
        for p in w:
            ps, pe = p.start * frame_s + offset, (p.start + p.duration) * frame_s + offset
            lab = SILENCE if (label == SILENCE or _is_filler(p.name)) else to_xsampa(p.name, "arpabet")
            phones.append(Interval(ps, pe, lab))
            scored.append((ps, pe, float(p.score) / max(int(p.duration), 1)))
    return phones, words, scored


def _tidy(ivs: list[Interval], duration: float) -> list[Interval]:
    """Make a tier contiguous over [0, duration]: pad with sil, merge adjacent silences."""
    out: list[Interval] = []
    t = 0.0
    for iv in sorted(ivs, key=lambda i: i.start):
        start, end = max(iv.start, t, 0.0), min(iv.end, duration)
        if end <= start + 1e-9:
            continue
        if start > t + 1e-9:
            out.append(Interval(t, start, SILENCE))
        out.append(Interval(start, end, iv.label))
        t = end
    if t < duration - 1e-9:
        out.append(Interval(t, duration, SILENCE))
    merged: list[Interval] = []
    for iv in out:
        if merged and iv.label == SILENCE and merged[-1].label == SILENCE:
            merged[-1] = Interval(merged[-1].start, iv.end, SILENCE)
        else:
            merged.append(Interval(iv.start, iv.end, iv.label))
    for i, iv in enumerate(merged):   # round, keeping neighbours on the same boundary
        iv.start = 0.0 if i == 0 else merged[i - 1].end
        iv.end = duration if i == len(merged) - 1 else round(iv.end, 6)
    return merged


def align_audio(audio_path: str | Path, transcript: str, pronunciations: dict[str, str] | None = None,
                job: Job | None = None,
                options: AlignOptions | None = None) -> tuple[Alignment, AlignReport]:
    """Align an audio file (any rate or channel count) to its transcript."""
    samples = load_audio_16k(audio_path)
    return align_samples(samples, transcript, pronunciations, source=str(audio_path), job=job,
                         options=options)


def check_audio_covers_video(audio_duration: float, video_duration: float, source: str) -> None:
    """Refuse audio much shorter than its video (a wrong or truncated file)."""
    if video_duration > 0 and audio_duration < 0.8 * video_duration - 0.1:
        raise BadInput(f"audio is {audio_duration:.2f} s but the video is {video_duration:.2f} s",
                       file=source, hint="the audio file is truncated or belongs to another recording")
