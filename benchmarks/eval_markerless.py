"""Score markerless tracking against the MediaPipe landmarks of ../shared/corpus/grid-s1.

For every `.mpg` of the corpus (20 of its 200 utterances have their video): track it with
`track_markerless`, compare the six points with `<id>.markers.csv` (median and 95th percentile
of the point distance over frames where both have a point), count the frames where one side
has points and the other not, the frames in the review queue, and the speed (frames/s, one
thread, in CPU time: wall time on a shared machine is skewed by others' load). Targets
(issue 9): median <= 0.5 px, p95 <= 1.5 px, >= 25 frames/s at 360x288.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eval_markerless.py [--corpus DIR]
        [--limit N] [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from core.tracking.markerless import track_markerless  # noqa: E402
from core.tracking.review import review_frames  # noqa: E402

SHARED = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))
DEFAULT_CORPUS = SHARED / "corpus" / "grid-s1"
TARGETS = {"median_px": 0.5, "p95_px": 1.5, "fps": 25.0}


def read_points(csv_path: Path) -> np.ndarray:
    """(F, 6, 2) points of a `<id>.markers.csv` (NaN for empty cells)."""
    data = np.atleast_2d(np.genfromtxt(csv_path, delimiter=",", skip_header=1))
    return data[:, 2:14].reshape(-1, 6, 2)


def evaluate_video(video: Path) -> tuple[dict, np.ndarray]:
    """Track one video; its row and the point errors."""
    ref = read_points(video.with_suffix(".markers.csv"))
    t0, c0 = time.perf_counter(), time.process_time()
    res = track_markerless(video)
    secs, cpu = time.perf_counter() - t0, time.process_time() - c0
    xy = res.track.xy
    n = min(len(ref), len(xy))
    mine = np.isfinite(xy[:n]).all(axis=(1, 2))
    theirs = np.isfinite(ref[:n]).all(axis=(1, 2))
    both = mine & theirs
    err = np.hypot(*(xy[:n][both] - ref[:n][both]).transpose(2, 0, 1)).ravel()
    row = {"id": video.stem, "frames": int(n), "compared": int(both.sum()),
           "presence_mismatch": int((mine != theirs).sum()),
           "median_px": float(np.median(err)) if len(err) else float("nan"),
           "p95_px": float(np.percentile(err, 95)) if len(err) else float("nan"),
           "max_px": float(err.max()) if len(err) else float("nan"),
           "review_frames": int(review_frames(res.track)[:n].sum()),
           "flags": res.report.flags_by_reason, "seconds": secs, "cpu_seconds": cpu,
           "fps": n / cpu}
    return row, err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    videos = sorted(a.corpus.glob("*.mpg"))[:a.limit]
    if not videos:
        print(f"no .mpg videos in {a.corpus}", file=sys.stderr)
        return 2
    rows, errs = [], []
    print(f"{'id':<10}{'frames':>7}{'cmp':>5}{'miss≠':>6}{'median':>9}{'p95':>8}{'max':>8}"
          f"{'review':>7}{'fps':>7}  flags")
    for v in videos:
        row, err = evaluate_video(v)
        rows.append(row)
        errs.append(err)
        print(f"{row['id']:<10}{row['frames']:>7}{row['compared']:>5}{row['presence_mismatch']:>6}"
              f"{row['median_px']:>9.4f}{row['p95_px']:>8.4f}{row['max_px']:>8.3f}"
              f"{row['review_frames']:>7}{row['fps']:>7.1f}  {row['flags']}")
    e = np.concatenate(errs)
    frames = sum(r["frames"] for r in rows)
    secs = sum(r["cpu_seconds"] for r in rows)
    wall = sum(r["seconds"] for r in rows)
    tot = {"videos": len(rows), "frames": frames, "median_px": float(np.median(e)),
           "p95_px": float(np.percentile(e, 95)), "max_px": float(e.max()),
           "presence_mismatch": sum(r["presence_mismatch"] for r in rows),
           "review_frames": sum(r["review_frames"] for r in rows), "fps": frames / secs,
           "fps_wall": frames / wall}
    print(f"ALL: {tot['videos']} videos, {frames} frames: median {tot['median_px']:.4f} px, p95 "
          f"{tot['p95_px']:.4f} px, max {tot['max_px']:.3f} px, presence mismatches "
          f"{tot['presence_mismatch']}, frames to review {tot['review_frames']} "
          f"({100 * tot['review_frames'] / frames:.1f} %), {tot['fps']:.1f} frames/s of CPU time "
          f"({tot['fps_wall']:.1f} wall clock), whole runs")
    ok = all(tot[k] <= v for k, v in TARGETS.items() if k != "fps") and tot["fps"] >= 25
    print("targets " + ("met" if ok else "NOT met") + f": {TARGETS}")
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "total": tot}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
