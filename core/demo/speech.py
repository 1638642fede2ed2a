"""Demo speech: sentences from the built-in lexicon, phone timing (espeak-ng or a model), audio.

With espeak-ng's shared library present, the sentence is spoken from its X-SAMPA phones (espeak's
phoneme input mode) and the phone boundaries are espeak's own phoneme events, so the TextGrid and
the audio agree exactly. Without it, a per-class duration table with jitter gives the timing and
no audio is written.
"""
from __future__ import annotations

import difflib
import json
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import BadInput
from ..model import SILENCE, Interval
from core.resources import resource_path

RESOURCES = resource_path("demo")
SAMPLE_RATE = 16000
"""Sample rate (Hz) of the written audio."""


@dataclass(frozen=True)
class Word:
    """One word of a sentence: spelling, X-SAMPA phones, and which phones carry the stress."""

    text: str
    phones: tuple[str, ...]
    stressed: tuple[bool, ...]


@dataclass(frozen=True)
class Sentence:
    """A sentence as phrases (split at commas) of words."""

    phrases: tuple[tuple[Word, ...], ...]

    @property
    def text(self) -> str:
        parts = [" ".join(w.text for w in ph) for ph in self.phrases]
        out = ", ".join(parts)
        return out[:1].upper() + out[1:] + "."


@dataclass
class SpeechPlan:
    """The timed speech of one utterance: phones and words tiers, and audio when synthesised."""

    text: str
    phones: list[Interval]
    words: list[Interval]
    duration: float
    audio: np.ndarray | None = None          # int16 mono at SAMPLE_RATE
    timing: str = "duration-model"           # or "espeak-ng"
    warnings: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# resources

def _load_json(name: str) -> dict:
    path = RESOURCES / name
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInput("demo resource missing", file=path,
                       hint="reinstall VisemeLab; resources/demo/ ships with it") from None
    except json.JSONDecodeError as exc:
        raise BadInput(f"invalid JSON: {exc.msg}", file=path, where=f"line {exc.lineno}") from None


def _parse_pron(text: str, pron: str, where: str) -> list[Word]:
    spell = text.split()
    groups = [g.split() for g in pron.split("|")]
    if len(spell) != len(groups):
        raise BadInput(f"entry {text!r} has {len(spell)} words but {len(groups)} pronunciations",
                       file=RESOURCES / "lexicon.json", where=where)
    words = []
    for s, g in zip(spell, groups):
        phones = tuple(p.lstrip("'") for p in g)
        stressed = tuple(p.startswith("'") for p in g)
        words.append(Word(s, phones, stressed))
    return words


@dataclass(frozen=True)
class Lexicon:
    """The demo word list: word classes → entries (each a list of Words), and sentence templates."""

    classes: dict
    templates: tuple[tuple[str, ...], ...]

    @classmethod
    @lru_cache(maxsize=1)
    def default(cls) -> "Lexicon":
        data = _load_json("lexicon.json")
        classes = {}
        for cname, entries in data["words"].items():
            classes[cname] = [_parse_pron(text, pron, f"words.{cname}.{text}")
                              for text, pron in entries.items()]
        templates = tuple(tuple(t) for t in data["templates"])
        for t in templates:
            for slot in t:
                if slot != "," and slot not in classes:
                    raise BadInput(f"template slot {slot!r} is not a word class",
                                   file=RESOURCES / "lexicon.json", where="templates")
        return cls(classes, templates)

    def phones(self) -> set[str]:
        """Every phone the lexicon uses."""
        return {p for entries in self.classes.values() for e in entries for w in e for p in w.phones}


def make_sentence(rng: np.random.Generator, lexicon: Lexicon | None = None) -> Sentence:
    """A random sentence from a random template (deterministic for the generator's state)."""
    lex = lexicon or Lexicon.default()
    template = lex.templates[int(rng.integers(len(lex.templates)))]
    phrases: list[list[Word]] = [[]]
    for slot in template:
        if slot == ",":
            phrases.append([])
            continue
        entries = lex.classes[slot]
        phrases[-1].extend(entries[int(rng.integers(len(entries)))])
    return Sentence(tuple(tuple(p) for p in phrases if p))


# ---------------------------------------------------------------------------------------------
# duration model (no TTS)

@lru_cache(maxsize=1)
def _articulation_table() -> dict:
    return _load_json("articulation.json")


def phone_class(phone: str) -> str:
    """The articulation class of an X-SAMPA phone (BadInput if the demo tables lack it)."""
    table = _articulation_table()["phones"]
    if phone not in table:
        raise BadInput(f"phone {phone!r} has no entry in the demo articulation table",
                       file=RESOURCES / "articulation.json", where="phones")
    return table[phone]["class"]


def _tiers_from_ms(sentence: Sentence, bounds: list[list[tuple[int, int]]], total: int
                   ) -> tuple[list[Interval], list[Interval]]:
    """Phones and words tiers from per-phrase (start_ms, end_ms) phone bounds (already offset)."""
    phones: list[Interval] = []
    words: list[Interval] = []

    def add_sil(a: int, b: int) -> None:
        if b > a:
            phones.append(Interval(a / 1000, b / 1000, SILENCE))
            words.append(Interval(a / 1000, b / 1000, SILENCE))

    cursor = 0
    for k, phrase in enumerate(sentence.phrases):
        pb = bounds[k]
        add_sil(cursor, pb[0][0])
        i = 0
        for w in phrase:
            seg = pb[i:i + len(w.phones)]
            for (a, b), ph in zip(seg, w.phones):
                phones.append(Interval(a / 1000, b / 1000, ph))
            words.append(Interval(seg[0][0] / 1000, seg[-1][1] / 1000, w.text.lower()))
            i += len(w.phones)
        cursor = pb[-1][1]
    add_sil(cursor, total)
    return phones, words


def duration_plan(sentence: Sentence, rng: np.random.Generator, lead: float = 0.25,
                  trail: float = 0.25, pause: float = 0.15) -> SpeechPlan:
    """Timing from the per-class duration table: stress and phrase-final lengthening, jitter."""
    classes = _articulation_table()["classes"]
    rate = float(rng.uniform(0.85, 1.15))
    bounds = []
    t = int(round(lead * 1000))
    for k, phrase in enumerate(sentence.phrases):
        if k:
            t += int(round(pause * 1000))
        pb = []
        for wi, w in enumerate(phrase):
            final = wi == len(phrase) - 1
            for ph, st in zip(w.phones, w.stressed):
                cls = phone_class(ph)
                ms = classes[cls]["ms"] * rate
                if cls.endswith("vowel") or cls in ("diphthong", "schwa"):
                    ms *= 1.25 if st else 0.85
                if final:
                    ms *= 1.2
                ms *= float(np.exp(rng.normal(0.0, 0.15)))
                d = max(30, int(round(ms)))
                pb.append((t, t + d))
                t += d
        bounds.append(pb)
    total = t + int(round(trail * 1000))
    phones, words = _tiers_from_ms(sentence, bounds, total)
    return SpeechPlan(sentence.text, phones, words, total / 1000)


# ---------------------------------------------------------------------------------------------
# espeak-ng through its shared library (phoneme events give the exact phone timing), in a
# fresh process per utterance: the library carries state between calls. The machinery is
# core.tts's (one worker, core/espeak_worker.py); the demo speaks phoneme strings through it.

DEMO_HINT = "reinstall espeak-ng, or generate the demo without audio"


def espeak_available() -> bool:
    """Whether espeak-ng's library can be loaded (then the demo has audio)."""
    from .. import tts
    return tts.espeak_available()


def speak(phrases: list[str], voice: str = "en-us", wpm: int = 170, pitch: int = 50
          ) -> tuple[int, list[tuple[np.ndarray, list[tuple[str, int]]]]]:
    """(sample rate, [(int16 audio, [(phoneme, sample), ...]) per phrase]) from a fresh espeak-ng.

    Raises BadInput if the worker fails (espeak-ng missing or broken)."""
    from .. import tts
    try:
        rate, res = tts.speak(list(phrases), voice, wpm, pitch, input="phonemes")
    except BadInput as exc:
        raise BadInput(exc.message, file=exc.file, where=exc.where, hint=DEMO_HINT) from None
    return rate, [(r["audio"], r["events"]) for r in res]


@lru_cache(maxsize=1)
def _espeak_maps() -> tuple[dict, dict, dict, frozenset, str]:
    data = _load_json("espeak.json")
    to_e, stressed = data["to_espeak"], data["stressed"]
    back = {v: k for k, v in to_e.items()}
    back.update(data["from_espeak"])
    return to_e, stressed, back, frozenset(data["pauses"]), data["voice"]


def espeak_phonemes(phrase: tuple[Word, ...]) -> str:
    """The espeak-ng phoneme string of a phrase (stress mark before the stressed vowel)."""
    to_e, stressed, _, _, _ = _espeak_maps()
    out = []
    for w in phrase:
        s = ""
        for ph, st in zip(w.phones, w.stressed):
            s += ("'" + stressed.get(ph, to_e.get(ph, ph))) if st else to_e.get(ph, ph)
        out.append(s)
    return " ".join(out)


def _speech_events(events: list[tuple[str, int]]) -> list[list] | None:
    """espeak's phoneme events → [label, start, end] of the speech between the leading and final
    pauses, names mapped to X-SAMPA (a merged event such as `aI@` split into its phones)."""
    _, _, back, pauses, _ = _espeak_maps()
    rows: list[list] = []
    end = None
    for k, (name, sample) in enumerate(events):
        if name in pauses:
            if rows:
                end = sample
                break
            continue
        if rows and rows[-1][2] is None:
            rows[-1][2] = sample
        mapped = back.get(name, name)
        rows.append([mapped, sample, None])
    if not rows or end is None:
        return None  # the speech never ended with a pause event
    rows[-1][2] = end
    out: list[list] = []
    for label, a, b in rows:  # split merged events, 60/40 for two phones
        if isinstance(label, list):
            cuts = np.cumsum([0.0] + [1.0 / len(label)] * len(label))
            if len(label) == 2:
                cuts = np.array([0.0, 0.6, 1.0])
            edges = [a + int(round(c * (b - a))) for c in cuts]
            out.extend([lab, edges[j], edges[j + 1]] for j, lab in enumerate(label))
        else:
            out.append([label, a, b])
    # espeak realises some phones (final l, r before a consonant) inside the vowel before them,
    # with zero length: give such a phone the last 40 % of its predecessor
    for i, row in enumerate(out):
        if row[2] <= row[1]:
            if i == 0:
                return None
            prev = out[i - 1]
            m = prev[1] + int(round(0.6 * (prev[2] - prev[1])))
            prev[2] = row[1] = m
            row[2] = max(row[2], m)
    return out


def match_events(expected: list[str], events: list[tuple[str, int]]) -> list[int] | None:
    """Start sample of each expected phone, plus the end of the last one; None if they disagree.

    Pause events before the first phone are skipped; a pause after the speech ends it. An extra
    event inside the speech is merged into the phone before it; a one-for-one substitution keeps
    the expected label with espeak's timing; a missing phone makes the match fail.
    """
    rows = _speech_events(events)
    if rows is None:
        return None
    speech = [r[0] for r in rows]
    sm = difflib.SequenceMatcher(a=expected, b=speech, autojunk=False)
    starts: list[int | None] = [None] * len(expected)
    for op, i1, i2, j1, j2 in sm.get_opcodes():
        if op == "equal" or (op == "replace" and i2 - i1 == j2 - j1):
            for k in range(i2 - i1):
                starts[i1 + k] = rows[j1 + k][1]
        elif op == "insert" and i1 > 0:
            continue  # an extra event: the phone before it absorbs its time
        else:
            return None
    if any(s is None for s in starts):
        return None
    out = [int(s) for s in starts] + [int(rows[-1][2])]
    if any(b <= a for a, b in zip(out, out[1:])):
        return None
    return out


def _resample(audio: np.ndarray, rate: int) -> np.ndarray:
    """Band-limited resampling to SAMPLE_RATE through the FFT (zero-padded against wrap-around)."""
    x = np.asarray(audio, dtype=np.float64)
    if rate == SAMPLE_RATE or x.size == 0:
        return x
    pad = 256
    xp = np.concatenate([np.zeros(pad), x, np.zeros(pad)])
    n_in = len(xp)
    n_out = int(round(n_in * SAMPLE_RATE / rate))
    spec = np.fft.rfft(xp)
    keep = min(len(spec), n_out // 2 + 1)
    y = np.fft.irfft(spec[:keep], n_out) * (n_out / n_in)
    off = int(round(pad * SAMPLE_RATE / rate))
    return y[off:off + int(round(len(x) * SAMPLE_RATE / rate))]


def espeak_plan(sentence: Sentence, rng: np.random.Generator, lead: float = 0.25,
                trail: float = 0.25, pause: float = 0.15) -> SpeechPlan | None:
    """Timing and 16 kHz audio from espeak-ng; None if espeak is missing or spoke other phones."""
    if not espeak_available():
        return None
    _, _, _, _, voice = _espeak_maps()
    wpm = int(rng.integers(150, 186))
    pitch = int(rng.integers(38, 62))
    rate, spoken = speak([espeak_phonemes(ph) for ph in sentence.phrases], voice, wpm, pitch)
    ms16 = SAMPLE_RATE // 1000
    pieces = [np.zeros(int(round(lead * 1000)) * ms16)]
    t = int(round(lead * 1000))
    bounds = []
    for k, phrase in enumerate(sentence.phrases):
        if k:
            p = int(round(pause * 1000))
            pieces.append(np.zeros(p * ms16))
            t += p
        audio, events = spoken[k]
        expected = [ph for w in phrase for ph in w.phones]
        marks = match_events(expected, events)
        if marks is None:
            return None
        seg = audio[marks[0]:marks[-1]]
        ms = [int(round((m - marks[0]) * 1000.0 / rate)) for m in marks]
        if any(b <= a for a, b in zip(ms, ms[1:])):
            return None
        y = _resample(seg, rate)
        n = ms[-1] * ms16
        y = np.pad(y, (0, max(0, n - len(y))))[:n]
        pieces.append(y)
        bounds.append([(t + a, t + b) for a, b in zip(ms, ms[1:])])
        t += ms[-1]
    trail_ms = int(round(trail * 1000))
    pieces.append(np.zeros(trail_ms * ms16))
    total = t + trail_ms
    wav = np.concatenate(pieces)
    peak = float(np.max(np.abs(wav))) if wav.size else 0.0
    gain = 0.7 * 32767 / peak if peak > 0 else 1.0
    wav16 = np.clip(np.round(wav * gain), -32768, 32767).astype(np.int16)
    phones, words = _tiers_from_ms(sentence, bounds, total)
    return SpeechPlan(sentence.text, phones, words, total / 1000, audio=wav16, timing="espeak-ng")


def plan_utterance(rng: np.random.Generator, with_audio: bool = True, fps: float = 25.0,
                   tries: int = 8) -> SpeechPlan:
    """A random sentence, timed by espeak-ng (with audio) when wanted and possible, else by the model.

    The trailing silence is chosen so that the last video frame falls on the end of the TextGrid.
    """
    lead = float(rng.uniform(0.18, 0.35))
    trail = float(rng.uniform(0.18, 0.30))
    pause = float(rng.uniform(0.12, 0.20))
    warnings: list[str] = []
    for _ in range(tries):
        sentence = make_sentence(rng)
        sub = np.random.default_rng(rng.integers(2 ** 63))
        plan = None
        if with_audio:
            try:
                plan = espeak_plan(sentence, sub, lead, trail, pause)
            except BadInput as exc:  # espeak-ng is broken: time the phones by the model
                warnings.append(f"{exc}; no audio for this utterance")
                with_audio = False
        if plan is None and with_audio and espeak_available():
            warnings.append(f"espeak-ng spoke other phones for {sentence.text!r}; sentence redrawn")
            continue
        if plan is None:
            plan = duration_plan(sentence, sub, lead, trail, pause)
        plan.warnings.extend(warnings)
        return _snap_to_frames(plan, fps)
    raise BadInput("espeak-ng disagreed with the demo lexicon on every sentence tried",
                   file=RESOURCES / "espeak.json", hint="check the X-SAMPA → espeak map")


def _snap_to_frames(plan: SpeechPlan, fps: float) -> SpeechPlan:
    """Stretch the final silence so that the TextGrid ends on (or just after) a frame time."""
    n = int(np.ceil(plan.duration * fps - 1e-9))
    end_ms = int(np.ceil(n / fps * 1000 - 1e-6))
    total_ms = int(round(plan.duration * 1000))
    extra = end_ms - total_ms
    if extra <= 0:
        return plan
    end = end_ms / 1000
    plan.phones[-1] = Interval(plan.phones[-1].start, end, plan.phones[-1].label)
    plan.words[-1] = Interval(plan.words[-1].start, end, plan.words[-1].label)
    if plan.audio is not None:
        plan.audio = np.concatenate([plan.audio, np.zeros(extra * SAMPLE_RATE // 1000, np.int16)])
    plan.duration = end
    return plan
