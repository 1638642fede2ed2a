"""Audio–video sync of `say`-style videos: each bilabial stop's lip opening (video) against its
acoustic release (audio), read back from the muxed MP4 by stream timestamps.

Run: .venv/bin/python benchmarks/eval_sync.py
espeak-ng speaks the sentences; a stand-in model shuts the lips on bilabials and opens them on
vowels (tests/core/test_render_sync.py), so the opening's half-way instant is the stop's end.
Rendered at 100 frames/s to measure to 10 ms; the target is one frame at 25 frames/s (40 ms).
Prints, per stop, opening − release, with espeak's own boundaries and with the refined ones.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "core"))

import core.tts as tts  # noqa: E402
from core.phonetics import Inventory  # noqa: E402
from core.render import ChannelFace, render_channels_video  # noqa: E402
from core.render.say import speak_text, synthesise_track  # noqa: E402
from test_render_sync import LipsPredictor, decoded, opening_time, release_time  # noqa: E402

SENTENCES = ["the baby bought a puppy", "a bob", "a pop", "put a pea by a bee",
             "bin blue by p eight soon", "lay a bib upon a boat"]


def measure(tmp: Path) -> list[float]:
    inv = Inventory.default()
    out = []
    for text in SENTENCES:
        sp = speak_text(text)
        ph = sp.phones
        pairs = [(ph[i], ph[i + 1]) for i in range(len(ph) - 1)
                 if ph[i].label in ("b", "p") and inv.is_vowel(ph[i + 1].label)]
        track = synthesise_track(LipsPredictor(), sp, fps=200.0)
        mp4 = render_channels_video(track, tmp / "s.mp4", fps=100.0, audio=(sp.audio, sp.rate))
        vt, frames, at, x = decoded(mp4)
        face = ChannelFace(track, (640, 480))
        for stop, vowel in pairs:
            rel = release_time(at, x, stop.start + 0.02, vowel.start + 0.06)
            op = opening_time(vt, frames, face, stop.start - 0.02, vowel.end)
            out.append(1000 * (op - rel))
    return out


def main() -> int:
    if not tts.espeak_available():
        print("needs espeak-ng (Debian package espeak-ng)")
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="eval-sync-"))
    refined = measure(tmp)
    real = tts.refine_stops
    tts.refine_stops = lambda phones, audio, rate: phones
    try:
        raw = measure(tmp)
    finally:
        tts.refine_stops = real
    for name, v in (("espeak-ng boundaries", raw), ("refined stop boundaries (shipped)", refined)):
        a = [abs(x) for x in v]
        print(f"{name}: {len(v)} bilabial releases, opening - release (ms): "
              f"{', '.join(f'{x:+.0f}' for x in v)}")
        print(f"    mean |error| {sum(a) / len(a):.1f} ms, worst {max(a):.1f} ms, "
              f"within one 25 fps frame (40 ms): {sum(x < 40 for x in a)}/{len(a)}")
    return 0 if max(abs(x) for x in refined) < 40 else 1


if __name__ == "__main__":
    sys.exit(main())
