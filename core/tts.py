"""Text → timed X-SAMPA phones and audio with espeak-ng (an MBROLA voice when one is installed).

espeak-ng runs through its shared library in a fresh process per call (core/espeak_worker.py:
the library keeps state between calls); its phoneme events give the phone boundaries, so the
phones and the audio agree exactly. espeak's phoneme names are mapped to X-SAMPA through
resources/tts/espeak_xsampa.json.
"""
from __future__ import annotations

import base64
import ctypes
import ctypes.util
import json
import re
import shutil
import subprocess
import sys
import unicodedata
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import BadInput
from .fileio import atomic_path
from .model import SILENCE, Alignment, Interval
from core.resources import resource_path

WORKER = Path(__file__).with_name("espeak_worker.py")
TABLE = resource_path("tts", "espeak_xsampa.json")
MBROLA_DIRS = (Path("/usr/share/mbrola"), Path("/usr/lib/mbrola"), Path("/usr/local/share/mbrola"))
INSTALL_HINT = "install espeak-ng (Debian/Ubuntu: sudo apt-get install espeak-ng)"
_PUNCT = set(".,;:!?'\"’‘“”-–—()[]…/&%")
_WORD = re.compile(r"[^\W_]+(?:['’][^\W_]+)*")
_AVAILABLE: bool | None = None


@dataclass
class Speech:
    """Spoken text: timed phones and words (seconds) and int16 mono audio at `rate`."""

    text: str
    voice: str
    rate: int
    audio: np.ndarray
    phones: list[Interval]
    words: list[Interval]
    warnings: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return len(self.audio) / float(self.rate)

    def alignment(self) -> Alignment:
        """The phones and words as an Alignment over [0, duration]."""
        return Alignment(list(self.phones), list(self.words), 0.0, self.duration)


def espeak_available() -> bool:
    """Whether espeak-ng's shared library can be loaded."""
    global _AVAILABLE
    if _AVAILABLE is None:
        name = ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1"
        try:
            ctypes.CDLL(name)
            _AVAILABLE = True
        except OSError:
            _AVAILABLE = False
    return _AVAILABLE


def require_espeak() -> None:
    """BadInput saying how to install espeak-ng when its library is missing."""
    if not espeak_available():
        raise BadInput("espeak-ng is not installed (its library libespeak-ng was not found)",
                       hint=INSTALL_HINT)


def speak(phrases: list[str], voice: str = "en-us", wpm: int = 170, pitch: int = 50,
          input: str = "phonemes") -> tuple[int, list[dict]]:
    """(sample rate, one {"audio": int16, "events": [(name, sample)], "words": [...]} per phrase).

    `input` is "phonemes" (espeak phoneme strings) or "text". BadInput if the worker fails.
    """
    request = json.dumps({"voice": voice, "wpm": int(wpm), "pitch": int(pitch),
                          "phrases": list(phrases), "input": input})
    try:
        proc = subprocess.run([sys.executable, "-I", str(WORKER)], input=request, text=True,
                              capture_output=True, timeout=120)
        out = json.loads(proc.stdout)
    except (OSError, subprocess.SubprocessError, ValueError) as exc:
        raise BadInput(f"espeak-ng worker failed: {exc}", file=WORKER, hint=INSTALL_HINT) from None
    if "error" in out:
        raise BadInput(f"espeak-ng: {out['error']}", hint=INSTALL_HINT)
    res = [{"audio": np.frombuffer(base64.b64decode(r["audio"]), dtype="<i2").astype(np.int16),
            "events": [(str(n), int(k)) for n, k in r["events"]],
            "words": [tuple(int(v) for v in w) for w in r.get("words", [])]}
           for r in out["results"]]
    return int(out["rate"]), res


@lru_cache(maxsize=1)
def _table() -> dict:
    try:
        return json.loads(TABLE.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BadInput(f"cannot read the espeak → X-SAMPA table: {exc}", file=TABLE) from None


def mbrola_voice(voice: str = "en-us") -> str | None:
    """The espeak name of an installed MBROLA voice for `voice` (binary and data), or None."""
    if shutil.which("mbrola") is None:
        return None
    for name in _table().get("mbrola_voices", {}).get(voice, []):
        db = name.removeprefix("mb-")
        if any((d / db).exists() for d in MBROLA_DIRS):
            return name
    return None


def to_xsampa(name: str, word: str = "") -> list[str]:
    """X-SAMPA phones of one espeak phoneme event name (BadInput naming it when unknown)."""
    from .phonetics import Inventory
    table = _table()["from_espeak"]
    mapped = table.get(name, name)
    phones = mapped if isinstance(mapped, list) else [mapped]
    inv = Inventory.default()
    bad = [p for p in phones if not inv.is_known(p)]
    if bad:
        raise BadInput(f"espeak-ng phoneme {name!r}" + (f" (in {word!r})" if word else "")
                       + " has no X-SAMPA mapping", file=TABLE,
                       hint="add it to from_espeak in this table")
    return phones


def check_text(text: str) -> list[str]:
    """The words of `text`; BadInput for empty text or characters espeak cannot say as words."""
    if not isinstance(text, str) or not text.strip():
        raise BadInput("the text is empty", hint="give a sentence to say, e.g. \"bin blue at f two\"")
    for ch in text:
        if ch.isspace() or ch in _PUNCT or ch.isdigit():
            continue
        if ch.isalpha() and "LATIN" in unicodedata.name(ch, ""):
            continue
        word = next((w for w in text.split() if ch in w), ch)
        label = unicodedata.name(ch, f"U+{ord(ch):04X}")
        raise BadInput(f"espeak-ng cannot pronounce {word!r}: the character {ch!r} ({label}) is "
                       f"not a Latin letter, digit or punctuation",
                       hint="write the sentence in Latin letters (English spelling)")
    words = _WORD.findall(text)
    if not words:
        raise BadInput("the text has no words to say (only punctuation)",
                       hint="give a sentence to say")
    return words


def _segments(events: list[tuple[str, int]], n_samples: int
              ) -> tuple[list[list], int, int]:
    """espeak events → [name, start, end] phone rows and sil rows; plus speech start and end."""
    table = _table()
    pauses, absorbed = set(table["pauses"]), set(table["absorbed"])
    rows: list[list] = []
    for name, sample in events:
        sample = min(max(sample, 0), n_samples)
        if rows and rows[-1][2] is None:
            rows[-1][2] = sample
        if name in absorbed:
            continue                           # a modifier: the phone before keeps its time
        rows.append([SILENCE if name in pauses else name, sample, None])
    if rows and rows[-1][2] is None:
        rows[-1][2] = n_samples
    while rows and rows[0][0] == SILENCE:
        rows.pop(0)
    while rows and rows[-1][0] == SILENCE:
        rows.pop()
    if not rows:
        raise BadInput("espeak-ng produced no phones for the text", hint="give a sentence to say")
    return rows, rows[0][1], rows[-1][2]


def _split(rows: list[list], words: list[tuple[int, int, int]], text: str) -> list[list]:
    """Map names to X-SAMPA (merged events split), fix zero-length phones, merge silences."""
    def word_at(sample: int) -> str:
        w = [x for x in words if x[2] <= sample]
        return text[w[-1][0] - 1: w[-1][0] - 1 + w[-1][1]] if w else ""

    out: list[list] = []
    for name, a, b in rows:
        if name == SILENCE:
            if b > a:
                if out and out[-1][0] == SILENCE:
                    out[-1][2] = b
                else:
                    out.append([SILENCE, a, b])
            continue
        phones = to_xsampa(name, word_at(a))
        cuts = [0.0, 0.6, 1.0] if len(phones) == 2 else list(np.linspace(0, 1, len(phones) + 1))
        edges = [a + int(round(c * (b - a))) for c in cuts]
        out.extend([p, edges[j], edges[j + 1]] for j, p in enumerate(phones))
    # a phone realised with zero length (espeak folds some into the phone before): last 40 %
    for i, row in enumerate(out):
        if row[2] <= row[1] and i > 0:
            prev = out[i - 1]
            m = prev[1] + int(round(0.6 * (prev[2] - prev[1])))
            prev[2] = row[1] = m
            row[2] = max(row[2], m + 1)
    out = [r for r in out if r[2] > r[1]]
    return out


def _tokens(text: str) -> list[tuple[int, int, str]]:
    """(start, end, word) of each whitespace-separated token with a letter or digit, lower case."""
    out = []
    for m in re.finditer(r"\S+", text):
        word = m.group().strip(".,;:!?\"“”‘’'()[]…").lower()
        if any(c.isalnum() for c in word):
            out.append((m.start(), m.end(), word))
    return out


def _word_tier(phones: list[Interval], words: list[tuple[int, int, int]], text: str,
               offset: float, rate: int, end: float) -> list[Interval]:
    """Words tier from espeak's word events (text position, sample), named by the text's tokens."""
    tokens = _tokens(text)

    def name(pos: int) -> str:
        for a, b, w in tokens:
            if a <= pos - 1 < b:
                return w
        return ""

    events = [(w[2] / rate + offset, name(w[0])) for w in words]
    tier: list[Interval] = []
    for k, (s, word) in enumerate(events):
        nxt = events[k + 1][0] if k + 1 < len(events) else end
        mine = [p for p in phones if p.label != SILENCE and s - 1e-6 <= p.start < nxt - 1e-6]
        if not (mine and word):
            continue
        if tier and tier[-1].label == word and abs(tier[-1].end - mine[0].start) < 1e-9:
            tier[-1] = Interval(tier[-1].start, mine[-1].end, word)   # a token spoken as 2 words
        else:
            tier.append(Interval(mine[0].start, mine[-1].end, word))
    out: list[Interval] = []
    t = 0.0
    for w in tier:
        if w.start < t:
            continue
        if w.start > t:
            out.append(Interval(t, w.start, SILENCE))
        out.append(w)
        t = w.end
    if end > t:
        out.append(Interval(t, end, SILENCE))
    return out


def _envelope(audio: np.ndarray, rate: int, win: float = 0.010, hop: float = 0.0025
              ) -> tuple[np.ndarray, np.ndarray]:
    """(times, dB) short-time energy of int16 audio (window centres)."""
    x = np.asarray(audio, dtype=np.float64)
    w, h = max(1, int(win * rate)), max(1, int(hop * rate))
    if len(x) <= w:
        return np.zeros(0), np.zeros(0)
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    idx = np.arange(0, len(x) - w, h)
    return (idx + w / 2) / rate, 10 * np.log10((c[idx + w] - c[idx]) / w + 1e-3)


def refine_stops(phones: list[Interval], audio: np.ndarray, rate: int,
                 level: float = 0.3, min_phone: float = 0.02) -> list[Interval]:
    """Move each stop's boundaries to its acoustic closure and release (energy dip around it).

    espeak's events put some stops' ends at the release and others' at the next vowel's onset
    (tens of ms later); aligned corpora, and the lips, close at the closure and open at the
    release. The dip is where the energy lies below `level` of the way from its minimum to its
    maximum near the stop; a stop after a pause keeps its start, one before a pause is left.
    """
    from .phonetics import Inventory
    inv = Inventory.default()
    t, db = _envelope(audio, rate)
    out = [Interval(p.start, p.end, p.label) for p in phones]
    for i in range(1, len(out) - 1):
        p, prev, nxt = out[i], out[i - 1], out[i + 1]
        if p.label == SILENCE or nxt.label == SILENCE or not inv.is_known(p.label) \
                or not inv.attributes(p.label).get("stop"):
            continue                                   # a stop before a pause has no release
        after_pause = prev.label == SILENCE
        a = p.start if after_pause else max(prev.start + 0.5 * prev.duration, p.start - 0.08)
        b = min(nxt.start + 0.5 * nxt.duration, p.end + 0.08)
        m = (t >= a) & (t <= b)
        if m.sum() < 4:
            continue
        tt, e = t[m], db[m]
        lo, hi = float(e.min()), float(e.max())
        if hi - lo < 6.0:
            continue                                   # no clear closure: keep espeak's times
        below = e < lo + level * (hi - lo)
        runs, k = [], 0
        while k < len(below):                          # runs of the dip, as [first, last] index
            if below[k]:
                j = k
                while j + 1 < len(below) and below[j + 1]:
                    j += 1
                runs.append((k, j))
                k = j + 1
            else:
                k += 1
        near = [r for r in runs if tt[r[1]] >= p.start - 0.05 and tt[r[0]] <= p.end + 0.05]
        if not near:
            continue
        r0, r1 = max(near, key=lambda r: r[1] - r[0])
        start, end = float(tt[r0]), float(tt[r1]) + 0.0025
        if not after_pause and start - prev.start >= min_phone and end - start >= min_phone:
            out[i - 1] = Interval(prev.start, start, prev.label)
            p = out[i] = Interval(start, p.end, p.label)
        if nxt.end - end >= min_phone and end - p.start >= min_phone:
            out[i] = Interval(p.start, end, p.label)
            out[i + 1] = Interval(end, nxt.end, nxt.label)
    return out


def synthesise_text(text: str, voice: str | None = None, wpm: int = 160, pitch: int = 50,
                    lead: float = 0.3, trail: float = 0.3, mbrola: bool = True) -> Speech:
    """Speak `text`: timed X-SAMPA phones and words, and the audio, with `lead`/`trail` s of silence."""
    check_text(text)
    require_espeak()
    base = voice or _table()["voice"]
    warnings: list[str] = []
    chosen = (mbrola_voice(base) if mbrola else None) or base
    try:
        rate, res = speak([text], chosen, wpm, pitch, input="text")
    except BadInput as exc:
        if chosen == base:
            raise
        warnings.append(f"MBROLA voice {chosen} failed ({exc}); used {base}")
        chosen = base
        rate, res = speak([text], chosen, wpm, pitch, input="text")
    r = res[0]
    audio = r["audio"]
    rows, s0, s1 = _segments(r["events"], len(audio))
    rows = _split(rows, r["words"], text)
    lead_n, trail_n = int(round(lead * rate)), int(round(trail * rate))
    seg = audio[s0:s1].astype(np.float64)
    peak = float(np.max(np.abs(seg))) if seg.size else 0.0
    if peak > 0:
        seg *= 0.7 * 32767 / peak
    wav = np.concatenate([np.zeros(lead_n), seg, np.zeros(trail_n)])
    wav16 = np.clip(np.round(wav), -32768, 32767).astype(np.int16)
    off = lead_n - s0
    phones = [Interval(0.0, lead_n / rate, SILENCE)]
    for label, a, b in rows:
        iv = Interval((a + off) / rate, (b + off) / rate, label)
        if label == SILENCE and phones[-1].label == SILENCE:
            phones[-1] = Interval(phones[-1].start, iv.end, SILENCE)
        else:
            phones.append(iv)
    end = len(wav16) / rate
    phones.append(Interval(phones[-1].end, end, SILENCE))
    phones = refine_stops(phones, wav16, int(rate))
    words = _word_tier(phones, r["words"], text, off / rate, rate, end)
    named = {w.label for w in words}
    missing = [w for _, _, w in _tokens(text) if w not in named]
    if missing:
        warnings.append(f"no word timing for {', '.join(missing[:5])}")
    return Speech(text, chosen, int(rate), wav16, phones, words, warnings)


def write_wav(speech: Speech, path: str | Path) -> Path:
    """Write the speech's audio as a 16-bit WAV, atomically."""
    import soundfile as sf
    path = Path(path)
    with atomic_path(path) as tmp:
        sf.write(str(tmp), speech.audio, speech.rate, subtype="PCM_16", format="WAV")
    return path
