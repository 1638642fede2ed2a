"""Seek-and-draw time of the tracking workspace vs decode only, 720p MJPG and mp4v demo videos.

Usage: QT_QPA_PLATFORM=offscreen .venv/bin/python benchmarks/bench_seek.py [--n 60] [--out DIR]

For each codec it makes a 1280×720 demo corpus, imports it into a project, opens the workstation
offscreen and times, per frame: `session.set_frame(i)` + a synchronous repaint of the video view
(frame cache lookup/decode, QImage/QPixmap conversion, marker overlay, timeline/plot cursors),
with the cache warm (background prefill done) and cold (no cache: every seek decodes).
It compares that with `VideoReader.frame(i)` alone (decode only) on a fresh reader, for random
seeks, sequential steps as fast as possible, and sequential play at the video's frame rate.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


def stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"median_ms": round(float(np.median(a)), 2), "p95_ms": round(float(np.percentile(a, 95)), 2),
            "max_ms": round(float(a.max()), 2), "n": int(len(a))}


def decode_only(video: Path, order: list[int]) -> list[float]:
    from core.tracking import VideoReader
    reader = VideoReader(video)
    out = []
    try:
        for i in order:
            t0 = time.perf_counter()
            reader.frame(int(i))
            out.append((time.perf_counter() - t0) * 1000)
    finally:
        reader.release()
    return out


def seek_and_draw(app, window, rec_id: str, order: list[int], pace_s: float = 0.0,
                  warm: bool = True) -> list[float]:
    """ms per set_frame + synchronous repaint; `warm` waits for the background prefill first."""
    ws = window.workspaces["tracking"]
    s = window.ctx.session
    s.set_recording("")
    window.open_recording(rec_id)
    app.processEvents()
    if warm:
        t0 = time.perf_counter()
        while not s.frames.idle() and time.perf_counter() - t0 < 30:
            time.sleep(0.01)
    else:
        s.frames.close()                   # no prefill, no read-ahead: every seek decodes
        from widgets.frame_cache import FrameCache
        s.frames = FrameCache(s.reader, read_ahead=0)
    s.set_frame(order[0] + 1 if order[0] == 0 else 0)
    app.processEvents()
    out = []
    for i in order:
        t0 = time.perf_counter()
        s.set_frame(int(i))
        ws.view.viewport().repaint()
        ws.timeline.repaint()
        app.processEvents()
        out.append((time.perf_counter() - t0) * 1000)
        if pace_s:
            rest = pace_s - (time.perf_counter() - t0)
            if rest > 0:
                time.sleep(rest)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="random seeks per codec")
    ap.add_argument("--out", type=Path, default=None, help="folder for the corpora (default temp)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here as JSON")
    args = ap.parse_args(argv)
    from PySide6.QtCore import QSettings

    from app.context import AppContext
    from app.main_window import MainWindow, create_app
    from core.demo import generate_corpus
    from core.project_ops import import_corpus
    from core.store import Project

    base = args.out or Path(tempfile.mkdtemp(prefix="bench-seek-"))
    app = create_app()
    results = {}
    for codec in ("MJPG", "mp4v"):
        folder = base / codec
        ids = generate_corpus(folder, n_utterances=1, seed=7, size=(1280, 720), codec=codec,
                              with_audio=False)
        proj = base / f"{codec}.vlab"
        if proj.exists():
            proj.unlink()
        with Project.create(proj) as p:
            import_corpus(p, folder)
            video = p.media_path(ids[0], "video")
            n = p.load_markers(ids[0]).n_frames
        rng = np.random.default_rng(0)
        random_order = [int(i) for i in rng.integers(0, n, args.n)]
        seq = list(range(n))
        ctx = AppContext(settings=QSettings(str(base / "s.ini"), QSettings.Format.IniFormat))
        w = MainWindow(ctx)
        w.resize(1600, 1000)
        w.show()
        app.processEvents()
        w.open_project(proj)
        fps = ctx.project.recording(ids[0]).fps or 25.0
        r = {"frames": n, "video": video.name,
             "decode_random": stats(decode_only(video, random_order)),
             "decode_sequential": stats(decode_only(video, seq)),
             "seek_draw_random_cold": stats(seek_and_draw(app, w, ids[0], random_order,
                                                          warm=False)),
             "seek_draw_random": stats(seek_and_draw(app, w, ids[0], random_order)),
             "seek_draw_sequential": stats(seek_and_draw(app, w, ids[0], seq)),
             "seek_draw_play": stats(seek_and_draw(app, w, ids[0], seq, 1.0 / fps))}
        w.close()
        app.processEvents()
        results[codec] = r
        print(f"\n{codec} 1280x720, {n} frames ({video.name})")
        for k, v in r.items():
            if isinstance(v, dict):
                print(f"  {k:22s} median {v['median_ms']:7.2f} ms   p95 {v['p95_ms']:7.2f} ms   "
                      f"max {v['max_ms']:7.2f} ms")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    worst = max(v["seek_draw_random"]["p95_ms"] for v in results.values())
    print(f"\nworst p95 random seek+draw with the cache warm: {worst:.1f} ms (target ≤ 50 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
