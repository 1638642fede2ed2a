"""CLI: `import`, `build-db`, `info` and `validate` — corpus in, viseme database out (core only)."""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from app.cli.paths import output_file
from app.cli.progress import cli_job
from core.errors import BadInput

ALPHABETS = ("xsampa", "arpabet", "ipa", "sampa", "mocha", "auto")
MAX_LISTED = 20


def register(sub) -> None:
    """Add import, build-db, info and validate."""
    p = sub.add_parser("import", help="import a corpus folder into a project (created if absent)",
                       description="Read and validate every utterance of CORPUS_DIR, then write "
                                   "them all in one transaction: on any error nothing is written.")
    p.add_argument("corpus_dir", metavar="CORPUS_DIR",
                   help="a corpus folder (<id>.TextGrid + <id>.features.csv / markers.csv / "
                        "video / .wav), or MOCHA-TIMIT, Haskins or XRMB EMA files")
    p.add_argument("--project", required=True, metavar="P.vlab",
                   help="the project to import into (created if it does not exist)")
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=ALPHABETS,
                   help="label alphabet of the phone tier (default: xsampa)")
    p.add_argument("--replace", action="store_true",
                   help="replace recordings already in the project (default: refuse)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("build-db", help="build the dynamic-viseme database of a project",
                       description="Cut every aligned utterance of the project into trivisemes "
                                   "(a phone with its neighbours, its channels resampled to 10 "
                                   "points) and store them as the project's viseme database, "
                                   "replacing the previous one. Training reads this database.")
    p.add_argument("--project", required=True, metavar="P.vlab", help="the project")
    p.add_argument("--channels", default=None, metavar="a,b,c",
                   help="comma-separated channels (default: all channels of the feature tracks)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_build_db)

    p = sub.add_parser("info", help="counts of utterances, phones, trivisemes, channels; coverage",
                       description="What a project holds: utterances (aligned, sources), phone "
                                   "tokens, trivisemes and channels of the viseme database, "
                                   "missing media, and the database's coverage (tokens per "
                                   "phone, rarest phones, phones never seen).")
    p.add_argument("--project", required=True, metavar="P.vlab", help="the project")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("validate", help="check TextGrids: print every problem (exit 2 on errors)",
                       description="Read each TextGrid as an import would and print every "
                                   "problem with file, tier and time: unknown labels (with the "
                                   "nearest known one), gaps, overlaps, labels past the track.")
    p.add_argument("files", nargs="+", metavar="FILE.TextGrid", help="the TextGrids to check")
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=ALPHABETS,
                   help="label alphabet of the phone tier (default: xsampa)")
    p.add_argument("--track-end", type=float, default=None, metavar="SECONDS",
                   help="end of the feature track, to report labels past it")
    p.set_defaults(func=cmd_validate)


def _print_problems(problems: list[str], out=None) -> None:
    out = out if out is not None else sys.stderr
    for line in problems[:MAX_LISTED]:
        print(f"warning: {line}", file=out)
    if len(problems) > MAX_LISTED:
        print(f"warning: ... and {len(problems) - MAX_LISTED} more", file=out)


@contextlib.contextmanager
def _open_project(path: str):
    """Open an existing project (BadInput when there is none)."""
    from core.store import Project
    p = Path(path)
    if not p.exists():
        raise BadInput("project file not found", file=p,
                       hint="create one with: visemelab import CORPUS_DIR --project P.vlab")
    with Project.open(p) as project:
        project.verify()          # a damaged row anywhere: refused before anything is written
        yield project


def cmd_import(args: argparse.Namespace) -> int:
    """visemelab import CORPUS_DIR --project P.vlab"""
    from core.project_ops import import_corpus_to
    folder = Path(args.corpus_dir)
    if not folder.is_dir():
        raise BadInput("corpus folder not found" if not folder.exists() else "not a folder",
                       file=folder)
    if not Path(args.project).exists():
        output_file(args.project, "--project")
    report = import_corpus_to(args.project, folder, job=cli_job("import ", args.quiet),
                              phone_tier=args.tier, replace_existing=args.replace,
                              alphabet=args.alphabet)
    _print_problems(report.problems)
    print(f"imported {report.n_utterances} utterances ({report.n_phones} phones; "
          f"{report.n_with_features} with features, {report.n_with_markers} with markers, "
          f"{report.n_with_video} with video, {report.n_with_audio} with audio) from {folder} "
          f"into {args.project}" + (f"; replaced {len(report.replaced)}" if report.replaced else ""))
    return 0


def cmd_build_db(args: argparse.Namespace) -> int:
    """visemelab build-db --project P.vlab [--channels a,b,c]"""
    from core.project_ops import build_database
    channels = [c.strip() for c in args.channels.split(",") if c.strip()] if args.channels else None
    with _open_project(args.project) as project:
        report = build_database(project, channels, job=cli_job("build-db ", args.quiet))
    _print_problems(report.problems)
    print(f"built {report.n_trivisemes} trivisemes from {report.n_utterances} utterances "
          f"({report.n_phones} phones); left out {report.skipped_missing_data} segments with "
          f"missing data and {report.skipped_past_end} past the end of their track"
          + (f"; {len(report.utterances_without_data)} utterances without alignment or features"
             if report.utterances_without_data else ""))
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """visemelab info --project P.vlab [--json]"""
    from core.project_ops import project_info
    with _open_project(args.project) as project:
        info = project_info(project)
    if args.json:
        print(json.dumps(info, indent=1, sort_keys=False, default=str))
        return 0
    print(f"project      {info['project']}")
    print(f"utterances   {info['utterances']} ({info['aligned_utterances']} aligned; sources: "
          f"{', '.join(info['sources']) or '-'})")
    print(f"phones       {info['phones']} tokens in the alignments (silences included)")
    print(f"trivisemes   {info['trivisemes']}")
    if info["channels"]:
        print(f"channels     {info['n_channels']}: {', '.join(info['channels'])}")
    else:
        print(f"channels     (no database yet; the feature tracks have "
              f"{', '.join(info['feature_channels']) or 'none'})")
    stale = info.get("stale") or {}
    if stale.get("database") or stale.get("models"):
        what = (["database"] if stale.get("database") else []) + list(stale.get("models", []))
        print(f"stale        {', '.join(what)} ({stale.get('reason', '')}; rebuild with "
              "build-db and retrain)")
    if info["missing_media"]:
        print(f"missing media {len(info['missing_media'])} file(s), e.g. {info['missing_media'][0]}")
    cov = info.get("coverage")
    if cov:
        for line in coverage_lines(info):
            print(line)
    return 0


def coverage_lines(info: dict, per_line: int = 8, rarest: int = 5) -> list[str]:
    """The `info` coverage section: tokens per phone as a table, unseen and rarest phones."""
    cov = info["coverage"]
    pc = {p: n for p, n in cov["phone_counts"].items() if p != "sil"}
    unseen = [p for p in cov["unseen_phones"] if p != "sil"]
    width = max((len(p) for p in pc), default=1) + 1
    lines = [f"coverage     {info['n_distinct_phones']} of {info['n_inventory_phones']} phones "
             f"seen (and silence, {info['silence_tokens']} tokens), "
             f"{info['n_distinct_triphones']} distinct triphones",
             "  tokens per phone (X-SAMPA):"]
    cells = [f"{p:<{width}}{n:>4}" for p, n in pc.items()]
    for k in range(0, len(cells), per_line):
        lines.append("    " + "   ".join(cells[k:k + per_line]))
    if unseen:
        lines.append(f"  phones never seen ({len(unseen)}): {' '.join(unseen)}")
    sparse = sorted(pc, key=lambda p: (pc[p], p))[:rarest]
    if sparse:
        n_inv = info["n_inventory_phones"] + 1          # contexts include silence
        lines.append(f"  rarest phones: tokens, and how many of the {n_inv} possible neighbours "
                     "were never seen on each side:")
        for p in sparse:
            left = len(cov["unseen_left_contexts"].get(p, []))
            right = len(cov["unseen_right_contexts"].get(p, []))
            lines.append(f"    {p:<{width}}{pc[p]:>4} token{'s' if pc[p] != 1 else ' '}   "
                         f"never seen left {left}, right {right}")
    return lines


def cmd_validate(args: argparse.Namespace) -> int:
    """visemelab validate FILE.TextGrid... : every problem with file, tier and time."""
    import math

    from core.textgrid_io import validate_textgrid
    if args.track_end is not None and not (math.isfinite(args.track_end) and args.track_end > 0):
        raise BadInput(f"--track-end must be a positive number of seconds, got {args.track_end}")
    n_err = n_warn = 0
    for f in args.files:
        try:
            problems = validate_textgrid(f, phone_tier=args.tier, alphabet=args.alphabet,
                                         track_end=args.track_end)
        except BadInput as exc:
            print(f"error: {exc}")
            n_err += 1
            continue
        for p in problems:
            sev = getattr(p, "severity", "error")
            where = ": ".join(x for x in (str(p.file or f), f"tier {p.tier}" if p.tier else "",
                                          f"{p.time:.3f} s" if p.time is not None else "") if x)
            print(f"{sev}: {where}: {p.message}")
            n_err += sev == "error"
            n_warn += sev != "error"
        if not problems:
            print(f"ok: {f}")
    print(f"{len(args.files)} file(s): {n_err} error(s), {n_warn} warning(s)", file=sys.stderr)
    return 2 if n_err else 0
