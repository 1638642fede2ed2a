"""Score the tracker against the ground truth of a marker corpus (default ../shared/corpus/vtl-speaker-a).

For every video: point errors (median, 99th percentile, max; a point with no position counts as
an infinite error), frames with a point more than 3 px off and whether each is flagged (recall),
frames with all points within 1 px and how many of them are flagged (false flags), and every
occlusion event of `<id>.events.json` with whether the occluded marker is flagged on each of its
frames. Prints a table per video and the totals; `--json` writes everything.

Targets (issue 4): median <= 0.3 px, p99 <= 1.5 px, recall 100 %, false flags <= 2 %.

    .venv/bin/python benchmarks/eval_tracking.py [--corpus DIR] [--ids A_s1_0000 ...] [--limit N]
        [--textgrid] [--json OUT.json]

With `--conditions [NAME ...]` it renders the project's own test conditions instead
(core/demo/conditions.py: geometry, skin and lips, gain, resolution, marker size, teeth, blur,
codecs, head motion, fingers, highlights; `--seeds K` clips each) and prints, per condition, the
issue-9 figures: median error, worst per-clip p99, share of frames > 3 px off that are in the
review queue, confident-wrong points (auto, > 3 px off), clean frames (all <= 1 px) in the
queue (judged against the <= 2 % target) and, beside it, clean frames with a point whose
status is flagged ("st-flg", the same target on issue 9's literal "flagged"), and tracking time over decoding time of the same files (whole runs, one thread), and
the targets missed. Median and p99 cover every point (interpolated ones at their filled-in
position, missing ones as infinite); "(seen)" columns repeat p99 and clean-flagged without the
points a finger touches (the clip's `covered` events), beside the every-point figures, which
are the ones judged. docs/tracking.md explains each figure. `--combinations` scores harder
mixtures of the conditions (`COMBINATIONS`: fingers with glints, blur, teeth; over-exposed
colours), which are no targets but must fail safe (no confident-wrong points).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from core.errors import BadInput  # noqa: E402
from core.model import MARKERS, PointStatus  # noqa: E402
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


def evaluate_video(video: Path, alignment=None, truth=None, events=None) -> dict:
    """Track one video and score it against `<id>.markers.csv` and `<id>.events.json`
    (or the given truth and events)."""
    vid = video.stem
    if truth is None:
        truth = read_truth(video.with_name(vid + ".markers.csv"))
        events_path = video.with_name(vid + ".events.json")
        events = json.loads(events_path.read_text()) if events_path.exists() else {}
    events = events or {}
    c0 = time.process_time()
    t0 = time.perf_counter()
    res = track_video(video, alignment=alignment)
    secs = time.perf_counter() - t0
    cpu = time.process_time() - c0
    tr = res.track
    n = min(tr.n_frames, len(truth))
    err = np.hypot(*(tr.xy[:n] - truth[:n]).transpose(2, 0, 1))          # (n, 6)
    err = np.where(np.isfinite(err), err, np.inf)
    flagged = flagged_frames(tr)[:n]                  # in the review queue
    status_flagged = (tr.status[:n] == PointStatus.FLAGGED).any(axis=1)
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
    auto = tr.status[:n] == PointStatus.AUTO
    covered = np.zeros(err.shape, bool)                # points under a finger (unobservable)
    if "covered" in events:                            # every marker a finger touches
        for f, m in events["covered"]:
            if f < n:
                covered[f, MARKERS.index(m)] = True
    else:                                              # only the marker it was put on
        for ev in events.get("occlusions", []):
            fr = [f for f in ev["frames"] if f < n]
            covered[fr, MARKERS.index(ev["marker"])] = True
    seen_err = err[~covered]
    open_good = good & ~covered.any(axis=1)
    return {
        "p99_visible_px": float(np.percentile(seen_err, 99)) if seen_err.size else float("nan"),
        "good_visible": int(open_good.sum()), "good_visible_flagged":
            int((open_good & flagged).sum()),
        "confident_wrong": int((auto & (err > 3.0)).sum()),
        "id": vid, "frames": int(n), "seconds": round(secs, 3), "cpu_seconds": cpu,
        "median_px": float(np.median(err)), "p99_px": float(np.percentile(err, 99)),
        "max_px": float(err.max()), "no_position": int((~np.isfinite(err)).sum()),
        "max_finite_px": float(finite.max()) if len(finite) else float("nan"),
        "bad_frames": int(bad.sum()), "bad_flagged": int((bad & flagged).sum()),
        "good_frames": int(good.sum()), "good_flagged": int((good & flagged).sum()),
        "good_status_flagged": int((good & status_flagged).sum()),
        "good_unobserved": int((good & np.isin(tr.status[:n], (PointStatus.INTERPOLATED,
                                                              PointStatus.MISSING)).any(axis=1)).sum()),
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
        "good_status_flagged": sum(r["good_status_flagged"] for r in rows),
        "status_flag_rate": (sum(r["good_status_flagged"] for r in rows) / good) if good else 0.0,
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
    print(f"  frames with all points <= 1 px: {tot['good_frames']}, in the review queue "
          f"{tot['good_flagged']} ({100 * tot['false_flag_rate']:.2f} %), with a point of "
          f"status flagged {tot['good_status_flagged']} ({100 * tot['status_flag_rate']:.2f} %)",
          file=out)
    print(f"  occlusion events: {tot['occlusion_events']}, flagged on every frame: "
          f"{tot['occlusion_events_flagged']}", file=out)
    print(f"  tracking time {tot['seconds']} s ({tot['fps_tracked']} frames/s)", file=out)
    ok = meets_targets(tot)
    print("  targets: " + ", ".join(f"{k} {'OK' if v else 'MISSED'}" for k, v in ok.items()),
          file=out)


def decode_seconds(video: Path) -> float:
    """CPU time to decode every frame of a video (the tracker's own reader, luma), whole run."""
    from core.tracking.video import VideoReader
    t0 = time.process_time()
    with VideoReader(video, cache_size=0, luma=True) as r:
        for _ in r.iter_frames():
            pass
    return time.process_time() - t0


CONDITION_TARGETS = {"median_px": 0.15, "p99_clip_px": 1.0, "queue_recall": 1.0,
                     "confident_wrong": 0, "clean_flagged": 0.02, "time_ratio_720p": 1.5}


def evaluate_conditions(names: list[str] | None, seeds: int, out_dir: Path,
                        n_frames: int | None = None) -> list[dict]:
    """One row of figures per condition (clips rendered into out_dir)."""
    from core.demo.conditions import COMBINATIONS, CONDITIONS, make_clip
    conds = ([c for c in CONDITIONS + COMBINATIONS if c.name in names] if names
             else list(CONDITIONS))
    table = []
    for c in conds:
        rows, dec, refused = [], 0.0, []
        for k in range(seeds):
            cc = dataclasses.replace(c, seed=c.seed + k)
            video, xy, events = make_clip(cc, out_dir / f"{c.name}-{k}", n_frames)
            try:
                rows.append(evaluate_video(video, truth=xy, events=events))
            except BadInput as exc:               # refused (exit 2): nothing invented
                refused.append(str(exc).split(":")[1].strip()[:60])
                continue
            dec += decode_seconds(video)
            print(f"\r{c.name} {k + 1}/{seeds}", end="", file=sys.stderr)
        if not rows:
            table.append({"condition": c.name, "refused": refused})
            continue
        tot = totals(rows)
        trk = sum(r["cpu_seconds"] for r in rows)
        table.append({
            "condition": c.name, "size": f"{c.size[0]}x{c.size[1]}", "codec": c.codec,
            "clips": len(rows), "frames": tot["frames"], "median_px": tot["median_px"],
            "p99_clip_px": max(r["p99_px"] for r in rows),
            "p99_clip_visible_px": max(r["p99_visible_px"] for r in rows),
            "clean_visible_flagged": (sum(r["good_visible_flagged"] for r in rows)
                                      / max(1, sum(r["good_visible"] for r in rows))),
            "bad_frames": tot["bad_frames"], "queue_recall": tot["recall"],
            "confident_wrong": sum(r["confident_wrong"] for r in rows),
            "clean_frames": tot["good_frames"], "clean_flagged": tot["false_flag_rate"],
            "clean_status_flagged": tot["status_flag_rate"],
            "track_s": round(trk, 2), "decode_s": round(dec, 2),
            "time_ratio": round(trk / dec, 2) if dec else float("nan"), "refused": refused,
            "flags": {k: sum(r["flags"].get(k, 0) for r in rows)
                      for k in sorted({f for r in rows for f in r["flags"]})}})
    print(file=sys.stderr)
    return table


def missed_targets(r: dict) -> list[str]:
    """The issue-9 targets a condition's row misses, on the figures as the issue defines them
    (every point, every frame); `(seen)` figures are reported beside them, not instead."""
    t = CONDITION_TARGETS
    out = []
    if r["median_px"] > t["median_px"]:
        out.append("median")
    if r["p99_clip_px"] > t["p99_clip_px"]:
        out.append("p99")
    if r["queue_recall"] < t["queue_recall"]:
        out.append("queued")
    if r["confident_wrong"] > t["confident_wrong"]:
        out.append("conf-wrong")
    if r["clean_flagged"] > t["clean_flagged"]:
        out.append("clean")
    if r.get("clean_status_flagged", 0.0) > t["clean_flagged"]:
        out.append("st-flg")              # the same target on the status-flagged share
    if r["size"] == "1280x720" and r["time_ratio"] > t["time_ratio_720p"]:
        out.append("time")
    return out


def print_conditions(table: list[dict], out=sys.stdout) -> None:
    """The per-condition table, with each figure's target and the targets missed."""
    print(f"{'condition':<17}{'size':>10}{'codec':>6}{'frames':>7}{'median':>8}{'p99max':>8}"
          f"{'(seen)':>7}{'>3px':>6}{'queued':>8}{'conf-wrong':>11}{'clean':>7}{'flagged':>8}"
          f"{'(seen)':>7}{'st-flg':>7}{'t/dec':>7}  missed", file=out)
    for r in table:
        if "frames" not in r:
            print(f"{r['condition']:<17} refused: {'; '.join(r['refused'])}", file=out)
            continue
        print(f"{r['condition']:<17}{r['size']:>10}{r['codec']:>6}{r['frames']:>7}"
              f"{r['median_px']:>8.3f}{r['p99_clip_px']:>8.2f}{r['p99_clip_visible_px']:>7.2f}"
              f"{r['bad_frames']:>6}{100 * r['queue_recall']:>7.1f}%{r['confident_wrong']:>11}"
              f"{r['clean_frames']:>7}{100 * r['clean_flagged']:>7.1f}%"
              f"{100 * r['clean_visible_flagged']:>6.1f}%"
              f"{100 * r.get('clean_status_flagged', float('nan')):>6.1f}%{r['time_ratio']:>7.2f}  "
              f"{','.join(missed_targets(r)) or '-'}"
              f"{'  refused ' + str(len(r['refused'])) if r['refused'] else ''}", file=out)
    t = CONDITION_TARGETS
    print(f"targets: median <= {t['median_px']} px, p99 per clip <= {t['p99_clip_px']} px, "
          f"queued 100 %, confident-wrong 0, clean flagged <= {100 * t['clean_flagged']:.0f} %,"
          f" time <= {t['time_ratio_720p']}x decode at 720p (CPU time, whole runs)", file=out)
    print("median, p99max: error of every point of every frame (an interpolated point at its "
          "filled-in position, a missing one as infinite); p99max is the worst clip's 99th "
          "percentile. clean: frames whose points are all within 1 px; flagged: their share in "
          "the review queue (a flagged, missing or interpolated point, or a frame flag), judged "
          "against the <= 2 % target; st-flg: their share with a point whose status is flagged "
          "(issue 9 row 5's literal wording), printed beside it, not instead. (seen): the same without the points a finger touches / the frames with one "
          "(events 'covered'). missed: targets missed by the every-point figures.", file=out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    ap.add_argument("--ids", nargs="*", help="utterance ids (default: all videos)")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--textgrid", action="store_true", help="also check bilabial closures")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--conditions", nargs="*", default=None,
                    help="render and score the test conditions (all, or the named ones)")
    ap.add_argument("--combinations", action="store_true",
                    help="render and score the combinations of conditions (fingers with "
                         "glints, blur, teeth; over-exposed colours) instead")
    ap.add_argument("--seeds", type=int, default=2, help="clips per condition")
    ap.add_argument("--frames", type=int, default=None, help="frames per clip (default: whole)")
    a = ap.parse_args(argv)
    if a.combinations:
        from core.demo.conditions import COMBINATIONS
        a.conditions = [c.name for c in COMBINATIONS]
    if a.conditions is not None:
        import tempfile
        with tempfile.TemporaryDirectory(prefix="vl-conditions-") as tmp:
            table = evaluate_conditions(a.conditions, a.seeds, Path(tmp), a.frames)
        print_conditions(table)
        if a.json:
            a.json.write_text(json.dumps(table, indent=1))
        return 0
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
