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
                    "Exit 2 on bad input (unreadable or empty video, no markers found, a bad "
                    "--init); no output file is left behind then.")
    p.add_argument("video", help="the video file")
    p.add_argument("-o", "--output", required=True, help="output CSV (MARKERS.csv)")
    p.add_argument("--init", help='start positions on frame --start instead of finding the '
                                  'layout: "nose=x,y;chin=x,y;top=x,y;bottom=x,y;left=x,y;right=x,y"')
    p.add_argument("--start", type=int, default=0, help="first frame to track (default 0)")
    p.add_argument("--end", type=int, default=None, help="frame to stop before (default: all)")
    p.add_argument("--textgrid", help="phone alignment: also flag p/b/m closures with open lips")
    p.add_argument("--phone-tier", default="phones", help="phone tier of --textgrid")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_track)


def run_track(args) -> int:
    from core.errors import BadInput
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
    from core.fileio import check_output_file
    check_output_file(out)
    if args.textgrid:
        from app.cli.models import read_phones
        alignment = read_phones(args.textgrid, args.phone_tier, "xsampa")
    result = track_video(args.video, init=init, start=args.start, end=args.end,
                         job=cli_job("track ", quiet=args.quiet), alignment=alignment)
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
              f"{rep.flagged_frames} with flags; flags: {flags}) in {rep.seconds:.2f} s")
    for w in rep.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0
