"""CLI: `track` — track the six face markers of a video into a markers CSV with QC columns."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from app.cli.progress import cli_job


def register(sub) -> None:
    """Add the `track` subcommand."""
    p = sub.add_parser(
        "track", help="track the face markers of a video (with quality flags)",
        description="Track the six white face markers (nose, chin, top, bottom, left, right) of "
                    "VIDEO and write MARKERS.csv: the columns of a corpus <id>.markers.csv, then "
                    "<marker>_status and <marker>_conf for each marker. Progress goes to stderr. "
                    "With --markerless, the six points are MediaPipe face landmarks of a video "
                    "without markers. Exit 2 on bad input (unreadable or empty video, no "
                    "markers found, no face found, a bad --init); no output file is left "
                    "behind then.")
    p.add_argument("video", nargs="?", help="the video file")
    p.add_argument("-o", "--output", help="output CSV (MARKERS.csv)")
    p.add_argument("--project", help="track every pending (untracked) recording of this "
                                     "project instead, each with its tracking method")
    p.add_argument("--jobs", type=int, default=1, help="with --project: recordings tracked "
                                                       "at once (processes, default 1)")
    p.add_argument("--scheduler", help="with --project: run on this Dask scheduler "
                                       "(host:port) instead of local processes")
    p.add_argument("--init", help='start positions on frame --start instead of finding the '
                                  'layout: "nose=x,y;chin=x,y;top=x,y;bottom=x,y;left=x,y;right=x,y"')
    p.add_argument("--start", type=int, default=0, help="first frame to track (default 0)")
    p.add_argument("--end", type=int, default=None, help="frame to stop before (default: all)")
    p.add_argument("--markerless", action="store_true",
                   help="ordinary video without markers: the six points from MediaPipe face "
                        "landmarks (nose tip, chin, outer lip centres, lip corners)")
    p.add_argument("--textgrid", help="phone alignment: also flag p/b/m closures with open lips")
    p.add_argument("--phone-tier", default="phones", help="phone tier of --textgrid")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_track)


def run_track(args) -> int:
    from core.errors import BadInput
    if args.project:
        if args.video or args.output or args.init or args.markerless:
            raise BadInput("--project tracks the project's own videos: give no VIDEO, -o, "
                           "--init or --markerless with it", where="--project",
                           hint="choose markerless per recording in the Tracking workspace")
        return _run_project(args)
    if not args.video or not args.output:
        raise BadInput("give VIDEO and -o MARKERS.csv (or --project P.vlab)",
                       hint="visemelab track VIDEO -o MARKERS.csv")
    if args.jobs != 1 or args.scheduler:
        raise BadInput("--jobs and --scheduler go with --project", where="--jobs")
    from core.fileio import atomic_path
    from core.tracking import track_video
    from core.tracking.csvio import track_to_csv
    from core.tracking.identify import parse_init

    init = parse_init(args.init) if args.init is not None else None
    if args.start < 0:
        raise BadInput(f"--start {args.start} must be 0 or more", where="--start")
    alignment = None
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise BadInput("output is a folder, not a file", file=str(out), where="-o")
    from app.cli.paths import output_file
    output_file(out)
    if args.textgrid:
        from app.cli.models import read_phones
        alignment = read_phones(args.textgrid, args.phone_tier, "xsampa")
    job = cli_job("track ", quiet=args.quiet)
    if args.markerless:
        if init is not None:
            raise BadInput("--init gives marker positions; markerless tracking finds the face "
                           "itself", where="--init", hint="drop --init or --markerless")
        from core.tracking.markerless import track_markerless
        result = track_markerless(args.video, start=args.start, end=args.end, job=job,
                                  alignment=alignment)
    else:
        result = track_video(args.video, init=init, start=args.start, end=args.end, job=job,
                             alignment=alignment)
    rep = result.report
    with atomic_path(out) as tmp:
        tmp.write_text(track_to_csv(result.track, range(rep.start, rep.end)), encoding="utf-8")
    summary = rep.to_dict()
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        flags = ", ".join(f"{k} {v}" for k, v in sorted(rep.flags_by_reason.items())) or "none"
        print(f"wrote {out}: frames {rep.start}..{rep.end - 1} ({rep.frames_read} read, "
              f"{rep.flagged_frames} to review: {rep.flagged_points} flagged, "
              f"{rep.interpolated_points} interpolated, {rep.missing_points} missing points; "
              f"reasons: {flags}) in {rep.seconds:.2f} s")
    for w in rep.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0


def _run_project(args) -> int:
    """`track --project P`: every pending recording, in parallel; a summary per recording."""
    from core.store import Project
    from core.tracking.batch import track_project
    with Project.open(args.project) as project:
        rep = track_project(project, jobs=args.jobs, scheduler=args.scheduler,
                            job=cli_job("track ", quiet=args.quiet))
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2))
    else:
        for rid in rep.tracked:
            print(f"{rid}: tracked ({rep.methods[rid]}), {rep.review_frames[rid]} frame(s) "
                  "to review")
        print(f"tracked {len(rep.tracked)} recording(s) ({rep.runner}); "
              f"{len(rep.failed)} failed, {len(rep.skipped)} without a video")
    for rid, why in rep.failed.items():
        print(f"error: {rid}: {why}", file=sys.stderr)
    return 2 if rep.failed else 0
