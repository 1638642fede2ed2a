"""Benchmark: face rendering at 640×480 (target ≥ 100 frames/s) and `say` text → mp4 (≤ 5 s).

Run: OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_render.py [--frames N] [--repeat R]
Same-run baselines: plain H.264 encoding of ready-made frames (what any renderer pays), and the
CLI's start-up (`visemelab --version`) for `say`. The model for `say` is trained on
../shared/corpus/vtl-speaker-a when present, else on a demo corpus. Best of R runs (shared machine).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.model import CHANNELS, FeatureTrack  # noqa: E402
from core.render import ChannelFace, Mp4Writer, render_channels_video  # noqa: E402

SENTENCE = "Bob will place the blue pin at F two now please"   # 10 words


def best(fn, repeat: int) -> float:
    out = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def moving_track(seconds: float) -> FeatureTrack:
    t = np.arange(int(seconds * 100) + 1) / 100.0
    rest = np.array([29.0, 42.0, 82.0, -37.0, 36.0, 73.0, 40.0])
    v = np.tile(rest, (len(t), 1))
    s = np.sin(2 * np.pi * 3 * t) ** 2
    v[:, 1] += 14 * s
    v[:, 2] += 10 * s
    v[:, 3] -= 3 * np.cos(2 * np.pi * 1.3 * t)
    v[:, 4] += 3 * np.cos(2 * np.pi * 1.3 * t)
    return FeatureTrack(CHANNELS, t, v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    n, fps = a.frames, 25.0
    track = moving_track(n / fps)
    times = np.arange(n) / fps
    tmp = Path(tempfile.mkdtemp(prefix="bench-render-"))
    face = ChannelFace(track, (640, 480))
    frames = list(face.frames(times))

    def encode():
        w = Mp4Writer(tmp / "enc.mp4", (640, 480), fps)
        for f in frames:
            w.write(f)
        w.close()

    def draw():
        for _ in face.frames(times):
            pass
    sr = 22050
    audio = (np.zeros(int(n / fps * sr), np.int16), sr)

    def full():
        render_channels_video(track, tmp / "full.mp4", fps=fps, audio=audio)

    t_enc, t_draw, t_full = best(encode, a.repeat), best(draw, a.repeat), best(full, a.repeat)
    print(f"640x480, {n} frames, best of {a.repeat}:")
    print(f"  baseline: H.264 encoding of ready frames  {n / t_enc:7.1f} frames/s")
    print(f"  drawing the face only                     {n / t_draw:7.1f} frames/s "
          f"({t_enc / t_draw:.2f}x the encoder's rate)")
    print(f"  render_channels_video (draw+encode+audio) {n / t_full:7.1f} frames/s "
          f"({t_full / t_enc:.2f}x the encoding time)  target >= 100")

    env = dict(os.environ, PYTHONPATH=str(REPO))
    py = [sys.executable, "-m", "app"]
    shared = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared")) / "corpus" / "vtl-speaker-a"
    corpus = shared
    if not shared.exists():
        corpus = tmp / "demo"
        subprocess.run(py + ["demo", "-o", str(corpus), "--n", "8"], check=True, env=env,
                       capture_output=True)
    model = tmp / "md.json"
    subprocess.run(py + ["train", str(corpus), "--algorithm", "md-cart", "-o", str(model),
                         "--quiet"], check=True, env=env, capture_output=True)

    def startup():
        subprocess.run(py + ["--version"], check=True, env=env, capture_output=True)

    def say():
        subprocess.run(py + ["say", SENTENCE, "--model", str(model), "-o", str(tmp / "say.mp4"),
                             "--quiet"], check=True, env=env, capture_output=True)

    def say_tg():
        subprocess.run(py + ["say", SENTENCE, "-o", str(tmp / "say.TextGrid")], check=True,
                       env=env, capture_output=True)
    t_start, t_tg, t_say = best(startup, a.repeat), best(say_tg, a.repeat), best(say, a.repeat)
    print(f"say, 10 words ({SENTENCE!r}), model trained on {corpus.name}:")
    print(f"  baseline: CLI start-up (--version)        {t_start:6.2f} s")
    print(f"  say -o .TextGrid (espeak-ng only)         {t_tg:6.2f} s")
    print(f"  say -o .mp4 (text -> face video + audio)  {t_say:6.2f} s "
          f"({t_say / t_start:.1f}x start-up)  target <= 5 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
