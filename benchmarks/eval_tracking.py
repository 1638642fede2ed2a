"""Score the tracker against the ground truth of a marker corpus (default ../shared/corpus/vtl-speaker-a).

For every video: point errors (median, 99th percentile, max; a point with no position counts as
an infinite error), frames with a point more than 3 px off and whether each is flagged (recall),
frames with all points within 1 px and how many of them are flagged (false flags), and every
occlusion event of `<id>.events.json` with whether the occluded marker is flagged on each of its
frames. Prints a table per video and the totals; `--json` writes everything.

Targets (issue 4): median <= 0.3 px, p99 <= 1.5 px, recall 100 %, false flags <= 2 %.

    .venv/bin/python benchmarks/eval_tracking.py [--corpus DIR] [--ids A_s1_0000 ...] [--limit N]
        [--textgrid] [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from core.model import MARKERS  # noqa: E402
from core.tracking import track_video  # noqa: E402
from core.tracking.qc import flagged_frames  # noqa: E402

DEFAULT_CORPUS = REPO.parent / "shared" / "corpus" / "vtl-speaker-a"
VIDEO_EXT = {".mp4", ".avi", ".mpg", ".mov", ".mkv"}
TARGETS = {"median_px": 0.3, "p99_px": 1.5, "recall": 1.0, "false_flag_rate": 0.02}


def read_truth(csv_path: Path) -> np.ndarray:
    """(F, 6, 2) true marker positions of a `<id>.markers.csv`."""
    data = np.genfromtxt(csv_path, delimiter=",", skip_header=1)
    data = np.atleast_2d(data)
    return data[:, 2:2 + 2 * len(MARKERS)].reshape(-1, len(MARKERS), 2)


def evaluate_video(video: Path, alignment=None) -> dict:
    """Track one video and score it against `<id>.markers.csv` and `<id>.events.json`."""
    vid = video.stem
    truth = read_truth(video.with_name(vid + ".markers.csv"))
    events_path = video.with_name(vid + ".events.json")
    events = json.loads(events_path.read_text()) if events_path.exists() else {}
    t0 = time.perf_counter()
    res = track_video(video, alignment=alignment)
    secs = time.perf_counter() - t0
    tr = res.track
    n = min(tr.n_frames, len(truth))
    err = np.hypot(*(tr.xy[:n] - truth[:n]).transpose(2, 0, 1))          # (n, 6)
    err = np.where(np.isfinite(err), err, np.inf)
    flagged = flagged_frames(tr)[:n]
    worst = err.max(axis=1)
    bad = worst > 3.0
    good = worst <= 1.0
    occ = []
    for ev in events.get("occlusions", []):
        m = MARKERS.index(ev["marker"])
        frames = [f for f in ev["frames"] if f < n]
        hit = [f for f in frames if tr.flags.get((f, m))]
        reasons = sorted({r for f in frames for r in tr.flags.get((f, m), [])})
        occ.append({"marker": ev["marker"], "frames": frames, "flagged": len(hit),
                    "all_flagged": len(hit) == len(frames), "reasons": reasons,
                    "max_err_px": float(err[frames, m].max()) if frames else 0.0,
                    "status": sorted({int(tr.status[f, m]) for f in frames})})
    finite = err[np.isfinite(err)]
    return {
        "id": vid, "frames": int(n), "seconds": round(secs, 3),
        "median_px": float(np.median(err)), "p99_px": float(np.percentile(err, 99)),
        "max_px": float(err.max()), "no_position": int((~np.isfinite(err)).sum()),
        "max_finite_px": float(finite.max()) if len(finite) else float("nan"),
        "bad_frames": int(bad.sum()), "bad_flagged": int((bad & flagged).sum()),
        "good_frames": int(good.sum()), "good_flagged": int((good & flagged).sum()),
        "flagged_frames": int(flagged.sum()), "flags": res.report.flags_by_reason,
        "occlusions": occ, "flicker": [e["frames"] for e in events.get("flicker", [])],
        "errors": err,                      # kept for the totals; dropped from JSON
        "unflagged_bad": [int(f) for f in np.flatnonzero(bad & ~flagged)],
    }


def totals(rows: list[dict]) -> dict:
    """Corpus-wide figures from per-video rows."""
    err = np.concatenate([r["errors"].ravel() for r in rows]) if rows else np.zeros(0)
    bad = sum(r["bad_frames"] for r in rows)
    good = sum(r["good_frames"] for r in rows)
    occ = [o for r in rows for o in r["occlusions"]]
    frames = sum(r["frames"] for r in rows)
    secs = sum(r["seconds"] for r in rows)
    return {
        "videos": len(rows), "frames": frames, "points": int(err.size),
        "median_px": float(np.median(err)) if err.size else float("nan"),
        "p99_px": float(np.percentile(err, 99)) if err.size else float("nan"),
        "max_px": float(err.max()) if err.size else float("nan"),
        "no_position": int((~np.isfinite(err)).sum()),
        "bad_frames": bad, "bad_flagged": sum(r["bad_flagged"] for r in rows),
        "recall": (sum(r["bad_flagged"] for r in rows) / bad) if bad else 1.0,
        "good_frames": good, "good_flagged": sum(r["good_flagged"] for r in rows),
        "false_flag_rate": (sum(r["good_flagged"] for r in rows) / good) if good else 0.0,
        "flagged_frames": sum(r["flagged_frames"] for r in rows),
        "occlusion_events": len(occ),
        "occlusion_events_flagged": sum(1 for o in occ if o["all_flagged"]),
        "seconds": round(secs, 2), "fps_tracked": round(frames / secs, 1) if secs else 0.0,
    }


def meets_targets(tot: dict) -> dict[str, bool]:
    """Which acceptance targets the totals meet."""
    return {"median_px": tot["median_px"] <= TARGETS["median_px"],
            "p99_px": tot["p99_px"] <= TARGETS["p99_px"],
            "recall": tot["recall"] >= TARGETS["recall"],
            "false_flag_rate": tot["false_flag_rate"] <= TARGETS["false_flag_rate"],
            "occlusions": tot["occlusion_events_flagged"] == tot["occlusion_events"]}


def evaluate(videos: list[Path], with_textgrid: bool = False, progress=None) -> tuple[list, dict]:
    """Score many videos; returns (rows, totals)."""
    rows = []
    for k, v in enumerate(videos):
        alignment = None
        if with_textgrid:
            from core.textgrid_io import read_alignment
            alignment = read_alignment(v.with_suffix(".TextGrid"))
        rows.append(evaluate_video(v, alignment))
        if progress:
            progress(k + 1, len(videos), v.stem)
    return rows, totals(rows)


def print_table(rows: list[dict], tot: dict, out=sys.stdout) -> None:
    head = (f"{'video':<11}{'frames':>7}{'med':>7}{'p99':>7}{'max':>7}{'>3px':>6}{'flg':>5}"
            f"{'<=1px':>7}{'flg':>5}{'flagged':>8}  occlusions / flags")
    print(head, file=out)
    for r in rows:
        occ = "; ".join(f"{o['marker']}@{o['frames'][0]}-{o['frames'][-1]}:"
                        f"{o['flagged']}/{len(o['frames'])} {'+'.join(o['reasons'])}"
                        for o in r["occlusions"])
        flags = ",".join(f"{k}={v}" for k, v in sorted(r["flags"].items()))
        print(f"{r['id']:<11}{r['frames']:>7}{r['median_px']:>7.3f}{r['p99_px']:>7.3f}"
              f"{r['max_px']:>7.2f}{r['bad_frames']:>6}{r['bad_flagged']:>5}"
              f"{r['good_frames']:>7}{r['good_flagged']:>5}{r['flagged_frames']:>8}  "
              f"{occ + ' | ' if occ else ''}{flags}", file=out)
    print(file=out)
    print(f"TOTAL {tot['videos']} videos, {tot['frames']} frames, {tot['points']} points: "
          f"median {tot['median_px']:.3f} px, p99 {tot['p99_px']:.3f} px, max {tot['max_px']:.2f}"
          f" px, points without position {tot['no_position']}", file=out)
    print(f"  frames with a point > 3 px off: {tot['bad_frames']}, flagged {tot['bad_flagged']} "
          f"(recall {100 * tot['recall']:.1f} %)", file=out)
    print(f"  frames with all points <= 1 px: {tot['good_frames']}, flagged "
          f"{tot['good_flagged']} ({100 * tot['false_flag_rate']:.2f} %)", file=out)
    print(f"  occlusion events: {tot['occlusion_events']}, flagged on every frame: "
          f"{tot['occlusion_events_flagged']}", file=out)
    print(f"  tracking time {tot['seconds']} s ({tot['fps_tracked']} frames/s)", file=out)
    ok = meets_targets(tot)
    print("  targets: " + ", ".join(f"{k} {'OK' if v else 'MISSED'}" for k, v in ok.items()),
          file=out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    ap.add_argument("--ids", nargs="*", help="utterance ids (default: all videos)")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--textgrid", action="store_true", help="also check bilabial closures")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    found = sorted(p for p in a.corpus.iterdir() if p.suffix.lower() in VIDEO_EXT
                   and p.with_name(p.stem + ".markers.csv").exists()) if a.corpus.is_dir() else []
    videos = [p for p in found if p.stem in set(a.ids)] if a.ids else found
    videos = videos[: a.limit] if a.limit else videos
    if not videos:
        print(f"no videos in {a.corpus}", file=sys.stderr)
        return 2
    rows, tot = evaluate(videos, a.textgrid,
                         progress=lambda d, t, m: print(f"\r{d}/{t} {m}", end="", file=sys.stderr))
    print(file=sys.stderr)
    print_table(rows, tot)
    if a.json:
        clean = [{k: v for k, v in r.items() if k != "errors"} for r in rows]
        a.json.write_text(json.dumps({"videos": clean, "totals": tot,
                                      "targets": TARGETS, "met": meets_targets(tot)}, indent=1))
    return 0 if all(meets_targets(tot).values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
