"""Tracking speed against decode-only speed of the same file, both as whole processes, one core.

Builds test videos in a temporary folder, each about `--frames` frames long:

- 640x480, mp4v, the vtl-speaker-a clips one after another (the demo generator without ../shared);
- 1280x720, mp4v, the demo corpus (`core.demo.generate_corpus(size=(1280, 720))`);
- one video per resolution of the test conditions (core/demo/conditions.py): 360x288 MPEG-1
  (`small-360x288`), 1280x720 MJPG (`baseline`) and 1920x1080 MJPG (`full-hd`), each clips of
  that condition with successive seeds, re-encoded one after another with the condition's codec.

For each video it starts, in `--repeats` rounds after one warm-up round, three processes pinned
to one CPU (`--cpu`, so FFmpeg and OpenCV run one thread each):

- track: `python -m app track VIDEO -o CSV --quiet` (the command a user runs);
- decode: `python benchmarks/bench_tracking.py --decode bgr VIDEO`: Python, `import cv2` and a
  plain `cv2.VideoCapture.read()` loop (BGR frames);
- luma: the same with `--decode luma`: the decoding the tracker itself does (FFmpeg's luma plane,
  no colour conversion), without the tracker.

Each process's CPU time (user + system, the kernel's accounting of the finished child: start-up,
imports and exit included) is the main figure; the ratios track / decode are taken within each
round and their median is printed, with the wall-clock ratios beside them (a shared machine
inflates wall time unevenly). Targets (issue 9): track <= 1.5x both decodes, every video;
>= 10x real time at 640x480.

    .venv/bin/python benchmarks/bench_tracking.py [--frames 600] [--repeats 5] [--cpu N]
        [--only 720 ...] [--keep DIR] [--json OUT.json]
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

# the decode-only child imports nothing but cv2 (the rest is imported where it is used), so its
# start-up is Python's and OpenCV's alone

REPO = Path(__file__).resolve().parents[1]
VTL = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared")) / "corpus" / "vtl-speaker-a"
TARGET_RATIO = 1.5
TARGET_REALTIME = 10.0


# ----- the decode-only child: Python, cv2 and a read loop, nothing else -----------------------
def decode_main(mode: str, path: str) -> int:
    """Read every frame of `path` (BGR, or the luma plane as the tracker reads it)."""
    import cv2
    cv2.setNumThreads(1)
    if mode == "luma":
        cap = cv2.VideoCapture(path, cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, 1,
                                                      cv2.CAP_PROP_CONVERT_RGB, 0])
    else:
        cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, 1])
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    print(n)
    return 0 if n else 1


# ----- test videos ------------------------------------------------------------------------------
def concat(videos: list[Path], out: Path, n_frames: int, fourcc: str = "mp4v") -> tuple[int, float]:
    """Re-encode the clips one after another into `out` until n_frames; (frames, fps)."""
    import cv2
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
                writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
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


def condition_video(name: str, folder: Path, n_frames: int) -> tuple[Path, str, str]:
    """Clips of one test condition (seeds 0, 1, ...) re-encoded one after another."""
    import dataclasses

    from core.demo.conditions import CODECS, CONDITIONS, make_clip
    cond = next(c for c in CONDITIONS if c.name == name)
    fourcc, ext = CODECS[cond.codec]
    out = folder / f"bench_{name}{ext}"
    label = (out, f"{cond.size[0]}x{cond.size[1]}", f"{cond.codec}, {name}")
    if out.exists() and frame_count(out)[0] >= n_frames - 2:     # kept from an earlier run
        return label
    clips, total, seed = [], 0, 0
    while total < n_frames:
        video, xy, _ = make_clip(dataclasses.replace(cond, seed=seed), folder / f"{name}-{seed}")
        clips.append(video)
        total += len(xy)
        seed += 1
    concat(clips, out, n_frames, fourcc)
    return label


def videos(work: Path, n_frames: int, only: list[str] | None) -> list[tuple[str, str, Path]]:
    """(label, source, path) of every test video (the ones whose label contains an `only`)."""
    out = []

    def want(label: str) -> bool:
        return not only or any(o in label for o in only)

    if want("640x480"):
        path = work / "bench_640x480.mp4"
        src = "mp4v, vtl-speaker-a" if VTL.exists() else "mp4v, demo"
        if not (path.exists() and frame_count(path)[0] == n_frames):
            clips = (sorted(VTL.glob("*.mp4")) if VTL.exists()
                     else demo_clips(work / "demo480", (640, 480), 12))
            concat(clips, path, n_frames)
        out.append(("640x480", src, path))
    if want("1280x720"):
        path = work / "bench_1280x720.mp4"
        if not (path.exists() and frame_count(path)[0] == n_frames):
            concat(demo_clips(work / "demo720", (1280, 720), max(4, n_frames // 50 + 1)), path,
                   n_frames)
        out.append(("1280x720", "mp4v, demo", path))
    for name, label in (("small-360x288", "360x288"), ("baseline", "1280x720"),
                        ("full-hd", "1920x1080")):
        if want(label):
            path, size, src = condition_video(name, work / "cond", n_frames)
            out.append((size, src, path))
    return out


# ----- whole-process timing ---------------------------------------------------------------------
def run_child(cmd: list[str], cpu: int | None, env: dict) -> tuple[float, float, int]:
    """(CPU s = user + system, wall s, exit code) of one whole child process."""
    import subprocess
    import time
    def pin() -> None:
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         stdin=subprocess.DEVNULL, env=env, preexec_fn=pin, cwd=str(REPO))
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    p.returncode = os.waitstatus_to_exitcode(status)
    return ru.ru_utime + ru.ru_stime, wall, p.returncode


def frame_count(path: Path) -> tuple[int, float]:
    import cv2
    cap = cv2.VideoCapture(str(path))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    cap.release()
    return n, fps


def bench(path: Path, repeats: int, cpu: int | None, work: Path) -> dict:
    """Median figures of `repeats` rounds of track, BGR decode and luma decode processes."""
    import statistics
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    env.pop("QT_QPA_PLATFORM", None)
    # bytecode caches as an installed program has them (written in the warm-up round), kept
    # out of the repository
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(work / "pycache")
    py = sys.executable
    csv = work / "track.csv"
    cmds = {"track": [py, "-m", "app", "track", str(path), "-o", str(csv), "--quiet"],
            "decode": [py, str(Path(__file__).resolve()), "--decode", "bgr", str(path)],
            "luma": [py, str(Path(__file__).resolve()), "--decode", "luma", str(path)]}
    cpu_s: dict[str, list[float]] = {k: [] for k in cmds}
    wall_s: dict[str, list[float]] = {k: [] for k in cmds}
    for r in range(repeats + 1):                    # round 0 warms the file cache, not counted
        for k, cmd in cmds.items():
            c, w, code = run_child(cmd, cpu, env)
            if code != 0:
                raise SystemExit(f"{k} failed on {path} (exit {code}): {' '.join(cmd)}")
            if r:
                cpu_s[k].append(c)
                wall_s[k].append(w)
    n, fps = frame_count(path)
    med = statistics.median
    t, d, lu = med(cpu_s["track"]), med(cpu_s["decode"]), med(cpu_s["luma"])
    ratio = {k: round(med([a / b for a, b in zip(cpu_s["track"], cpu_s[k])]), 3)
             for k in ("decode", "luma")}
    wall = {k: round(med([a / b for a, b in zip(wall_s["track"], wall_s[k])]), 3)
            for k in ("decode", "luma")}
    return {"file": str(path), "frames": n, "fps": fps, "repeats": repeats, "cpu": cpu,
            "track_cpu_s": round(t, 3), "decode_cpu_s": round(d, 3), "luma_cpu_s": round(lu, 3),
            "track_ms_per_frame": round(1000 * t / max(n, 1), 3),
            "ratio_track_to_decode": ratio["decode"], "ratio_track_to_luma_decode": ratio["luma"],
            "wall_ratio": wall["decode"], "wall_ratio_luma": wall["luma"],
            "realtime_factor": round(n / fps / t, 1),
            "runs_cpu_s": {k: [round(x, 3) for x in v] for k, v in cpu_s.items()},
            "runs_wall_s": {k: [round(x, 3) for x in v] for k, v in wall_s.items()}}


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json
    import shutil
    import tempfile
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600, help="frames per test video")
    ap.add_argument("--repeats", type=int, default=5, help="counted rounds per video")
    ap.add_argument("--cpu", type=int, default=None,
                    help="CPU to pin every process to (default: the last one this process may use)")
    ap.add_argument("--only", nargs="*", default=None,
                    help="only the videos whose size contains one of these (e.g. 720 288)")
    ap.add_argument("--keep", type=Path, default=None, help="folder to keep the test videos in")
    ap.add_argument("--json", type=Path, default=None, help="write every figure as JSON here")
    ap.add_argument("--decode", nargs=2, metavar=("MODE", "VIDEO"), default=None,
                    help="(the decode-only child) read every frame of VIDEO: MODE bgr or luma")
    a = ap.parse_args(argv)
    if a.decode:
        return decode_main(*a.decode)
    if str(REPO) not in sys.path:
        sys.path.insert(0, str(REPO))
    cpu = a.cpu if a.cpu is not None else max(os.sched_getaffinity(0))
    work = a.keep or Path(tempfile.mkdtemp(prefix="bench-tracking-"))
    work.mkdir(parents=True, exist_ok=True)
    results = []
    for label, src, path in videos(work, a.frames, a.only):
        r = bench(path, a.repeats, cpu, work)
        r["label"], r["source"] = label, src
        results.append(r)
    print(f"whole processes pinned to CPU {cpu}, CPU time (user + system), median of "
          f"{a.repeats} rounds; ratios = track / decode within a round (wall-clock in brackets)")
    print(f"{'video':<10}{'codec, source':<26}{'frames':>7}{'track s':>9}{'decode s':>10}"
          f"{'luma s':>8}{'ratio':>7}{'luma':>6}{'x realtime':>12}{'[wall':>7}{'luma]':>7}")
    for r in results:
        print(f"{r['label']:<10}{r['source']:<26}{r['frames']:>7}{r['track_cpu_s']:>9.3f}"
              f"{r['decode_cpu_s']:>10.3f}{r['luma_cpu_s']:>8.3f}"
              f"{r['ratio_track_to_decode']:>7.2f}{r['ratio_track_to_luma_decode']:>6.2f}"
              f"{r['realtime_factor']:>12.1f}{r['wall_ratio']:>7.2f}{r['wall_ratio_luma']:>7.2f}")
    print("track = `python -m app track VIDEO -o CSV`; decode = Python + cv2 + a BGR read() loop; "
          "luma = the same reading only the luma plane, as the tracker does; all whole processes")
    ok_ratio = all(r["ratio_track_to_decode"] <= TARGET_RATIO
                   and r["ratio_track_to_luma_decode"] <= TARGET_RATIO for r in results)
    rt = [r for r in results if r["label"] == "640x480"]
    ok_rt = all(r["realtime_factor"] >= TARGET_REALTIME for r in rt)
    print(f"targets: track <= {TARGET_RATIO}x both decodes, every video "
          f"{'OK' if ok_ratio else 'MISSED'}"
          + (f"; >= {TARGET_REALTIME:g}x real time at 640x480 {'OK' if ok_rt else 'MISSED'}"
             if rt else ""))
    if a.json:
        a.json.write_text(json.dumps(results, indent=1))
    if a.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok_ratio and ok_rt else 1


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--decode":      # the child: no argparse either
        raise SystemExit(decode_main(sys.argv[2], sys.argv[3]))
    raise SystemExit(main())
