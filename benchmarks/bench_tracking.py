"""Tracking speed against decode-only speed on the same file, in the same run, on one core.

Builds two long test videos in a temporary folder: 640x480 from the vtl-speaker-a clips (or the
demo generator when ../shared is absent) and 1280x720 from the demo generator
(`core.demo.generate_corpus(size=(1280, 720))`), each the concatenation of several utterances.
For each it times, in `--repeats` rounds, a plain `cv2.VideoCapture.read()` loop (BGR frames),
the tracker's own decode alone (`VideoReader(luma=True)`: FFmpeg's luma plane, no colour
conversion) and `core.tracking.track_video`, all with one OpenCV thread and one FFmpeg decoding
thread, and prints frames, ms/frame, both ratios of tracking to decode (target <= 2.0 against
each) and the real-time factor (target >= 10x at 640x480), medians over the rounds. The main
figures are CPU time of this process (other work on a shared machine inflates wall time
unevenly); wall-clock ratios are printed beside them.

    .venv/bin/python benchmarks/bench_tracking.py [--frames 600] [--repeats 5] [--keep DIR]
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from core.tracking import track_video  # noqa: E402
from core.tracking.video import VideoReader  # noqa: E402

VTL = REPO.parent / "shared" / "corpus" / "vtl-speaker-a"


def concat(videos: list[Path], out: Path, n_frames: int) -> tuple[int, float]:
    """Re-encode the clips one after another (mp4v) into `out` until n_frames; (frames, fps)."""
    writer = None
    fps = 25.0
    n = 0
    for v in videos:
        cap = cv2.VideoCapture(str(v))
        fps = cap.get(cv2.CAP_PROP_FPS) or fps
        while n < n_frames:
            ok, img = cap.read()
            if not ok:
                break
            if writer is None:
                h, w = img.shape[:2]
                writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            writer.write(img)
            n += 1
        cap.release()
        if n >= n_frames:
            break
    if writer is not None:
        writer.release()
    return n, fps


def demo_clips(folder: Path, size: tuple[int, int], n_utt: int) -> list[Path]:
    from core.demo import generate_corpus
    ids = generate_corpus(folder, n_utterances=n_utt, seed=3, size=size, codec="mp4v",
                          with_audio=False)
    return [folder / f"{i}.mp4" for i in ids]


def decode_only(path: Path) -> tuple[float, float, int]:
    """(CPU s, wall s, frames) of a plain read loop, one decoding thread."""
    c, t = time.process_time(), time.perf_counter()
    cap = cv2.VideoCapture(str(path), cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, 1])
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return time.process_time() - c, time.perf_counter() - t, n


def decode_luma(path: Path) -> tuple[float, float, int]:
    """(CPU s, wall s, frames) of reading the luma plane only, as the tracker does."""
    c, t = time.process_time(), time.perf_counter()
    r = VideoReader(path, cache_size=0, luma=True)
    n = sum(1 for _ in r.iter_frames())
    r.release()
    return time.process_time() - c, time.perf_counter() - t, n


def tracking(path: Path) -> tuple[float, float, int, dict]:
    """(CPU s, wall s, frames, flags) of track_video, one decoding thread."""
    c, t = time.process_time(), time.perf_counter()
    res = track_video(path)
    return (time.process_time() - c, time.perf_counter() - t, res.report.frames_read,
            res.report.flags_by_reason)


def bench(path: Path, repeats: int) -> dict:
    """Median of `repeats` rounds, each timing BGR decode, luma decode and tracking back to back.

    CPU time (this process only) is the main figure, because other work on a shared machine
    inflates wall time unevenly; ratios are taken within each round (the three runs of a round
    see the same machine) and their median is reported.
    """
    dec, luma, trk, dec_w, luma_w, trk_w = [], [], [], [], [], []
    n_dec = n_trk = 0
    flags: dict = {}
    for _ in range(repeats):
        c, w, n_dec = decode_only(path)
        dec.append(c)
        dec_w.append(w)
        c, w, _ = decode_luma(path)
        luma.append(c)
        luma_w.append(w)
        c, w, n_trk, flags = tracking(path)
        trk.append(c)
        trk_w.append(w)
    cap = cv2.VideoCapture(str(path))
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    cap.release()
    med = statistics.median
    d, lu, t = med(dec), med(luma), med(trk)
    return {"file": str(path), "size": list(size), "frames": n_trk, "fps": fps,
            "repeats": repeats,
            "decode_ms_per_frame": round(1000 * d / max(n_dec, 1), 3),
            "decode_luma_ms_per_frame": round(1000 * lu / max(n_dec, 1), 3),
            "track_ms_per_frame": round(1000 * t / max(n_trk, 1), 3),
            "ratio_track_to_decode": round(med([b / a for a, b in zip(dec, trk)]), 3),
            "ratio_track_to_luma_decode": round(med([b / a for a, b in zip(luma, trk)]), 3),
            "realtime_factor": round(n_trk / fps / t, 1),
            "wall_ratio": round(med([b / a for a, b in zip(dec_w, trk_w)]), 3),
            "wall_ratio_luma": round(med([b / a for a, b in zip(luma_w, trk_w)]), 3),
            "wall_realtime_factor": round(n_trk / fps / med(trk_w), 1),
            "decode_cpu_s": [round(x, 3) for x in dec], "decode_luma_cpu_s": [round(x, 3) for x in luma],
            "track_cpu_s": [round(x, 3) for x in trk],
            "decode_wall_s": [round(x, 3) for x in dec_w],
            "decode_luma_wall_s": [round(x, 3) for x in luma_w],
            "track_wall_s": [round(x, 3) for x in trk_w], "flags_by_reason": flags}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600, help="frames per test video")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--keep", type=Path, default=None, help="folder to keep the test videos in")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)                       # the one-core figure
    VideoReader.decode_threads = 1
    work = a.keep or Path(tempfile.mkdtemp(prefix="bench-tracking-"))
    work.mkdir(parents=True, exist_ok=True)
    results = []
    if VTL.exists():
        clips480 = sorted(VTL.glob("*.mp4"))
        src480 = "vtl-speaker-a clips"
    else:
        clips480 = demo_clips(work / "demo480", (640, 480), 12)
        src480 = "demo generator"
    clips720 = demo_clips(work / "demo720", (1280, 720), max(4, a.frames // 50 + 1))
    for label, clips, src in (("640x480", clips480, src480),
                              ("1280x720", clips720, "demo generator")):
        out = work / f"bench_{label}.mp4"
        n, _ = concat(clips, out, a.frames)
        r = bench(out, a.repeats)
        r["label"], r["source"] = label, src
        results.append(r)
    print(f"CPU time of this process, one thread, median of {a.repeats} rounds; ratios are "
          "tracking / decode within a round (wall-clock ratios in brackets)")
    print(f"{'video':<10}{'source':<22}{'frames':>7}{'decode ms/f':>13}{'luma ms/f':>11}"
          f"{'track ms/f':>12}{'ratio':>8}{'ratio luma':>12}{'x realtime':>12}"
          f"{'[wall ratio':>13}{'luma]':>7}")
    for r in results:
        print(f"{r['label']:<10}{r['source']:<22}{r['frames']:>7}{r['decode_ms_per_frame']:>13.3f}"
              f"{r['decode_luma_ms_per_frame']:>11.3f}{r['track_ms_per_frame']:>12.3f}"
              f"{r['ratio_track_to_decode']:>8.2f}{r['ratio_track_to_luma_decode']:>12.2f}"
              f"{r['realtime_factor']:>12.1f}{r['wall_ratio']:>13.2f}{r['wall_ratio_luma']:>7.2f}")
    print("decode = a plain cv2 read() loop (BGR frames); luma = the decode the tracker itself "
          "uses (VideoReader, luma plane only, no colour conversion); track = track_video, "
          "decode included")
    ok_ratio = all(r["ratio_track_to_decode"] <= 2.0 and r["ratio_track_to_luma_decode"] <= 2.0
                   for r in results)
    ok_rt = results[0]["realtime_factor"] >= 10.0
    print(f"targets: ratio <= 2.0 against both decodes at both sizes "
          f"{'OK' if ok_ratio else 'MISSED'}; >= 10x real time at 640x480 on one core "
          f"{'OK' if ok_rt else 'MISSED'}")
    if a.json:
        a.json.write_text(json.dumps(results, indent=1))
    if a.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok_ratio and ok_rt else 1


if __name__ == "__main__":
    raise SystemExit(main())
