"""Seek-and-draw time of the tracking workspace vs decode only, 720p MJPG and mp4v demo videos.

Usage: QT_QPA_PLATFORM=offscreen .venv/bin/python benchmarks/bench_seek.py [--seconds 24] [--n 60]
       [--load K] [--out DIR] [--json OUT.json]

For each codec it makes one 1280×720 recording of about `--seconds` (demo utterances joined into
one video, markers and phones shifted to match), imports it into a project, opens the
workstation offscreen and times, per frame: `session.set_frame(i)` + a synchronous repaint of the
video view (frame cache lookup/decode, QImage/QPixmap conversion, marker overlay, timeline/plot
cursors), at a person's pace (8 a second), for random seeks with no cache at all (every seek decodes: the worst case, as before
the background prefill has reached a frame), with the session's cache after its prefill (a 720p
frame is 2.7 MB, so the default 320 MB cache holds about 115 frames of a longer recording:
random seeks beyond them still decode), then stepping back and forth around a seek (the
workspace's ← / → keys), sequential steps as fast as possible and play at the video's rate. In the same run it times decode only:
`VideoReader.frame(i)` on a fresh reader (random and sequential) and, for reference, plain
OpenCV (`set(CAP_PROP_POS_FRAMES)` + `read()`). `--load K` keeps K busy processes running
during the measurements (a loaded machine); they stop by themselves after 10 minutes at most.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

CODEC_EXT = {"MJPG": ".avi", "mp4v": ".mp4"}
PACE = 0.12          # s between a person's seeks and key presses (about 8 a second)


def stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"median_ms": round(float(np.median(a)), 2),
            "p95_ms": round(float(np.percentile(a, 95)), 2),
            "max_ms": round(float(a.max()), 2), "n": int(len(a))}


def _burn(seconds: float) -> None:
    """Busy loop for at most `seconds` (a load generator)."""
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        x = (x * 31 + 7) % 1000003


def long_recording(base: Path, codec: str, seconds: float, fps: float = 25.0) -> Path:
    """A corpus folder with one recording `long_0000` of at least `seconds`, at 1280x720."""
    import cv2

    from core.demo import generate_corpus
    from core.model import Alignment, Interval
    from core.textgrid_io import read_alignment, write_alignment
    parts = base / f"{codec}-parts"
    n_utt = max(1, int(np.ceil(seconds / 2.0)))
    ids = generate_corpus(parts, n_utterances=n_utt, seed=7, size=(1280, 720), codec=codec,
                          fps=fps, with_audio=False)
    folder = base / codec
    folder.mkdir(parents=True, exist_ok=True)
    uid = "long_0000"
    writer = cv2.VideoWriter(str(folder / f"{uid}{CODEC_EXT[codec]}"),
                             cv2.VideoWriter_fourcc(*codec), fps, (1280, 720))
    header = ""
    rows: list[np.ndarray] = []
    phones: list[Interval] = []
    words: list[Interval] = []
    n = 0
    for k in ids:
        cap = cv2.VideoCapture(str(parts / f"{k}{CODEC_EXT[codec]}"))
        m = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            writer.write(img)
            m += 1
        cap.release()
        text = (parts / f"{k}.markers.csv").read_text().splitlines()
        header = text[0]
        data = np.array([[float(v) for v in line.split(",")] for line in text[1:m + 1]])
        data[:, 0] += n
        data[:, 1] = data[:, 0] / fps
        rows.append(data)
        t0 = n / fps
        al = read_alignment(parts / f"{k}.TextGrid")
        phones += [Interval(p.start + t0, p.end + t0, p.label) for p in al.phones]
        words += [Interval(w.start + t0, w.end + t0, w.label) for w in al.words]
        n += m
        if n >= seconds * fps:
            break
    writer.release()
    data = np.concatenate(rows)
    lines = [header] + [f"{int(r[0])},{r[1]:.4f}," + ",".join(f"{v:.3f}" for v in r[2:])
                        for r in data]
    (folder / f"{uid}.markers.csv").write_text("\n".join(lines) + "\n")
    write_alignment(Alignment(phones=phones, words=words, xmin=0.0, xmax=n / fps),
                    folder / f"{uid}.TextGrid")
    return folder


def decode_only(video: Path, order: list[int]) -> list[float]:
    """ms per VideoReader.frame(i) on a fresh reader (what the workspace's reader does)."""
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


def opencv_seek(video: Path, order: list[int]) -> list[float]:
    """ms per plain OpenCV seek + read (set(CAP_PROP_POS_FRAMES, i), then read())."""
    import cv2
    cap = cv2.VideoCapture(str(video))
    out = []
    for i in order:
        t0 = time.perf_counter()
        cap.set(cv2.CAP_PROP_POS_FRAMES, int(i))
        cap.read()
        out.append((time.perf_counter() - t0) * 1000)
    cap.release()
    return out


def seek_and_draw(app, window, rec_id: str, order: list[int], pace_s: float = 0.0,
                  warm: bool = True) -> list[float]:
    """ms per set_frame + synchronous repaint, one every `pace_s` (0: as fast as possible);
    `warm` waits for the background prefill first."""
    ws = window.workspaces["tracking"]
    s = window.ctx.session
    s.set_recording("")
    window.open_recording(rec_id)
    app.processEvents()
    if warm:
        t0 = time.perf_counter()
        while not s.frames.idle() and time.perf_counter() - t0 < 60:
            time.sleep(0.01)
    else:
        s.frames.close()                   # no prefill, no read-ahead: every seek decodes
        from core.frame_cache import FrameCache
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


def back_and_forth(rng, n: int, count: int) -> list[int]:
    """Seeks to random frames, each followed by stepping 3 back and 3 forward (← / →)."""
    out: list[int] = []
    for f in rng.integers(5, n - 5, count):
        f = int(f)
        out += [f, f - 1, f - 2, f - 3, f - 2, f - 1, f, f + 1, f + 2, f + 3]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=24.0, help="length of each test recording")
    ap.add_argument("--n", type=int, default=60, help="random seeks per codec")
    ap.add_argument("--load", type=int, default=0, help="busy processes running meanwhile")
    ap.add_argument("--out", type=Path, default=None, help="folder for the corpora (default temp)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here as JSON")
    args = ap.parse_args(argv)
    from PySide6.QtCore import QSettings

    from app.context import AppContext
    from app.main_window import MainWindow, create_app
    from core.project_ops import import_corpus
    from core.store import Project
    from core.tracking import VideoReader

    base = args.out or Path(tempfile.mkdtemp(prefix="bench-seek-"))
    app = create_app()
    results = {}
    burners = [mp.Process(target=_burn, args=(600.0,), daemon=True) for _ in range(args.load)]
    for codec in ("MJPG", "mp4v"):
        folder = long_recording(base, codec, args.seconds)
        proj = base / f"{codec}.vlab"
        if proj.exists():
            proj.unlink()
        with Project.create(proj) as p:
            import_corpus(p, folder)
            rec = "long_0000"
            video = p.media_path(rec, "video")
            n = p.load_markers(rec).n_frames
        probe = VideoReader(video, cache_size=0)
        how = ("JPEG packets, one decode a seek" if probe.jpeg else
               f"FFmpeg, key frames at most {probe.key_gap} apart")
        probe.release()
        rng = np.random.default_rng(0)
        random_order = [int(i) for i in rng.integers(0, n, args.n)]
        steps = back_and_forth(rng, n, max(2, args.n // 10))
        seq = list(range(min(n, 250)))
        ctx = AppContext(settings=QSettings(str(base / "s.ini"), QSettings.Format.IniFormat))
        w = MainWindow(ctx)
        w.resize(1600, 1000)
        w.show()
        app.processEvents()
        w.open_project(proj)
        fps = ctx.project.recording(rec).fps or 25.0
        for b in burners:
            if not b.is_alive() and b.exitcode is None:
                b.start()
        r = {"frames": n, "video": video.name, "reader": how, "load_processes": args.load,
             "decode_random": stats(decode_only(video, random_order)),
             "decode_sequential": stats(decode_only(video, seq)),
             "opencv_seek_random": stats(opencv_seek(video, random_order)),
             "seek_draw_random_no_cache": stats(seek_and_draw(app, w, rec, random_order,
                                                              PACE, warm=False)),
             "seek_draw_random_cache": stats(seek_and_draw(app, w, rec, random_order, PACE)),
             "seek_draw_steps_cache": stats(seek_and_draw(app, w, rec, steps, PACE)),
             "seek_draw_sequential": stats(seek_and_draw(app, w, rec, seq)),
             "seek_draw_play": stats(seek_and_draw(app, w, rec, seq, 1.0 / fps))}
        w.close()
        app.processEvents()
        results[codec] = r
        print(f"\n{codec} 1280x720, {n} frames ({video.name}; reader: {how}; "
              f"{args.load} busy processes)")
        for k, v in r.items():
            if isinstance(v, dict):
                print(f"  {k:26s} median {v['median_ms']:7.2f} ms   p95 {v['p95_ms']:7.2f} ms   "
                      f"max {v['max_ms']:7.2f} ms")
    for b in burners:
        if b.is_alive():
            b.terminate()
            b.join(5)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    worst = max(v["seek_draw_random_no_cache"]["p95_ms"] for v in results.values())
    print(f"\nworst p95 random seek+draw with no cache: {worst:.1f} ms (target ≤ 50 ms)")
    return 0 if worst <= 50 else 1


if __name__ == "__main__":
    sys.exit(main())
