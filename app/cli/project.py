"""CLI: `import`, `build-db`, `info` and `validate` — corpus in, viseme database out (core only)."""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from app.cli.progress import cli_job
from core.errors import BadInput

ALPHABETS = ("xsampa", "arpabet", "ipa", "sampa", "mocha", "auto")
MAX_LISTED = 20


def register(sub) -> None:
    """Add import, build-db, info and validate."""
    p = sub.add_parser("import", help="import a corpus folder into a project (created if absent)",
                       description="Read and validate every utterance of CORPUS_DIR, then write "
                                   "them all in one transaction: on any error nothing is written.")
    p.add_argument("corpus_dir", metavar="CORPUS_DIR")
    p.add_argument("--project", required=True, metavar="P.vlab")
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=ALPHABETS,
                   help="label alphabet of the phone tier (default: xsampa)")
    p.add_argument("--replace", action="store_true",
                   help="replace recordings already in the project (default: refuse)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("build-db", help="build the dynamic-viseme database of a project")
    p.add_argument("--project", required=True, metavar="P.vlab")
    p.add_argument("--channels", default=None, metavar="a,b,c",
                   help="comma-separated channels (default: all channels of the feature tracks)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_build_db)

    p = sub.add_parser("info", help="counts of utterances, phones, trivisemes, channels; coverage")
    p.add_argument("--project", required=True, metavar="P.vlab")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("validate", help="check TextGrids: print every problem (exit 2 on errors)")
    p.add_argument("files", nargs="+", metavar="FILE.TextGrid")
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
def _open_project(path: str, create: bool = False):
    """Open (or, with create, make) a project; a project made here is removed again on failure."""
    from core.store import Project
    p = Path(path)
    made = False
    if not p.exists():
        if not create:
            raise BadInput("project file not found", file=p,
                           hint="create one with: visemelab import CORPUS_DIR --project P.vlab")
        project = Project.create(p)
        made = True
    else:
        project = Project.open(p)
    try:
        yield project
    except BaseException:
        project.close()
        if made:
            for f in (p, Path(f"{p}-wal"), Path(f"{p}-shm"), Path(f"{p}-journal")):
                with contextlib.suppress(OSError):
                    f.unlink()
        raise
    else:
        project.close()


def cmd_import(args: argparse.Namespace) -> int:
    """visemelab import CORPUS_DIR --project P.vlab"""
    from core.project_ops import import_corpus
    folder = Path(args.corpus_dir)
    if not folder.is_dir():
        raise BadInput("corpus folder not found" if not folder.exists() else "not a folder",
                       file=folder)
    with _open_project(args.project, create=True) as project:
        report = import_corpus(project, folder, job=cli_job("import ", args.quiet),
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
    print(f"phones       {info['phones']}")
    print(f"trivisemes   {info['trivisemes']}")
    if info["channels"]:
        print(f"channels     {info['n_channels']}: {', '.join(info['channels'])}")
    else:
        print(f"channels     (no database yet; the feature tracks have "
              f"{', '.join(info['feature_channels']) or 'none'})")
    if info["missing_media"]:
        print(f"missing media {len(info['missing_media'])} file(s), e.g. {info['missing_media'][0]}")
    cov = info.get("coverage")
    if cov:
        pc = cov["phone_counts"]
        print(f"coverage     {len(pc)} phones, {len(cov['triphone_counts'])} distinct triphones")
        print("  per phone  " + " ".join(f"{p}:{n}" for p, n in pc.items()))
        if cov["unseen_phones"]:
            print(f"  unseen     {' '.join(cov['unseen_phones'])}")
        sparse = sorted(pc, key=lambda p: pc[p])[:5]
        for p in sparse:
            print(f"  {p}: {pc[p]} tokens; unseen left contexts "
                  f"{len(cov['unseen_left_contexts'].get(p, []))}, right "
                  f"{len(cov['unseen_right_contexts'].get(p, []))}")
    return 0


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
