"""CLI: `demo` (write the demo corpus) and `demo-run` (the README's main job on the demo corpus)."""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
from pathlib import Path

from app.cli.paths import output_folder
from app.cli.progress import cli_job
from core.errors import BadInput

CODECS = ("MJPG", "mp4v")
DEFAULT_RUN_DIR = "demo-output"
_DEMO_FILE = re.compile(r"^(demo_\d{4}\.(TextGrid|markers\.csv|features\.csv|events\.json|avi|mp4|wav)"
                        r"|corpus\.json|\..*\.part|demo_\d{4}\..*\.tmp)$")


def register(sub) -> None:
    """Add `demo` and `demo-run`."""
    p = sub.add_parser("demo", help="write the demo corpus (simulated speaker) into a folder",
                       description="Generate a small corpus in the import folder format: "
                                   "TextGrids, marker and feature CSVs, marker video, audio "
                                   "(espeak-ng, when installed) and events.")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder to write the corpus into (created if absent)")
    _corpus_options(p, default_n=8)
    p.add_argument("--force", action="store_true",
                   help="write into DIR even if it holds files that are not a demo corpus")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("demo-run", help="the main job: demo corpus → project → database → "
                                        "trees → report (or the workstation on it)",
                       description="Generate the demo corpus (if not there), import it into "
                                   "DIR/demo.vlab and build the viseme database. With a display, "
                                   "open the workstation on it; otherwise (or with --headless) "
                                   "train and evaluate the trees, check the tracker and write "
                                   "DIR/report.md and DIR/report.json.")
    p.add_argument("--out", type=Path, default=Path(DEFAULT_RUN_DIR), metavar="DIR",
                   help=f"output folder (default: ./{DEFAULT_RUN_DIR})")
    p.add_argument("--headless", action="store_true",
                   help="never open the workstation: run the pipeline and write the report")
    _corpus_options(p, default_n=8)
    p.add_argument("--force", action="store_true",
                   help="write into DIR even if it holds files that are not a demo run's, "
                        "and replace a DIR/demo.vlab made with other settings")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_demo_run)


def _corpus_options(p: argparse.ArgumentParser, default_n: int) -> None:
    p.add_argument("--n", type=int, default=default_n, metavar="N",
                   help=f"number of utterances (default: {default_n})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--size", default="640x480", metavar="WxH", help="video size (default: 640x480)")
    p.add_argument("--codec", default="MJPG", choices=CODECS,
                   help="MJPG (.avi, default) or mp4v (.mp4)")
    p.add_argument("--no-audio", action="store_true", help="no speech audio (no espeak-ng)")


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' → (640, 480); BadInput otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text or "")
    if not m:
        raise BadInput(f"bad --size {text!r}", hint="write WIDTHxHEIGHT, e.g. 640x480 or 1280x720")
    return int(m.group(1)), int(m.group(2))


def _foreign_files(folder: Path) -> list[str]:
    """Names in `folder` that a demo corpus did not write (empty if it is ours or empty)."""
    from core.demo import is_demo_corpus
    if not folder.exists():
        return []
    if not folder.is_dir():
        raise BadInput("output path exists and is not a folder", file=folder)
    names = sorted(p.name for p in folder.iterdir())
    if not names or is_demo_corpus(folder):
        return []
    return [n for n in names if not _DEMO_FILE.match(n)]


def cmd_demo(args: argparse.Namespace) -> int:
    """visemelab demo --out DIR [--n 8] [--seed 0] [--size 640x480] [--codec MJPG|mp4v]"""
    from core.demo import generate_corpus
    size = parse_size(args.size)
    output_folder(args.out)
    foreign = _foreign_files(args.out)
    if foreign and not args.force:
        raise BadInput(f"the folder is not empty and is not a demo corpus ({len(foreign)} other "
                       f"file(s), e.g. {', '.join(foreign[:3])}); nothing was written",
                       file=args.out, hint="choose a new or empty folder, or pass --force")
    ids = generate_corpus(args.out, n_utterances=args.n, seed=args.seed, size=size,
                          codec=args.codec, with_audio=not args.no_audio,
                          job=cli_job("demo ", args.quiet))
    meta_audio = _audio_note(args.out)
    print(f"wrote {len(ids)} utterances ({ids[0]} … {ids[-1]}) to {args.out} "
          f"({size[0]}x{size[1]} {args.codec}; audio: {meta_audio})")
    return 0


def _audio_note(folder: Path) -> str:
    import json
    try:
        return str(json.loads((folder / "corpus.json").read_text(encoding="utf-8"))["audio"])
    except (OSError, ValueError, KeyError):
        return "?"


def gui_available() -> bool:
    """A display is there and the workstation can be started (the `gui` command is real)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False
    if os.environ.get("QT_QPA_PLATFORM", "") == "offscreen":
        return False
    try:
        return importlib.util.find_spec("app.main_window") is not None and \
            importlib.util.find_spec("PySide6") is not None
    except (ImportError, ValueError):
        return False


def cmd_demo_run(args: argparse.Namespace) -> int:
    """visemelab demo-run [--out DIR] [--headless]"""
    from core.demo.pipeline import is_run_folder, run_pipeline, summary_lines, write_report
    size = parse_size(args.size)
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise BadInput("output path exists and is not a folder", file=out)
    output_folder(out)
    if not args.force and not is_run_folder(out):
        raise BadInput("the folder holds files that are not a demo run's; nothing was written",
                       file=out, hint="choose a new or empty folder, or pass --force")
    use_gui = not args.headless and gui_available()
    job = cli_job("demo-run ", args.quiet)
    report = run_pipeline(out, n_utterances=args.n, seed=args.seed, size=size, codec=args.codec,
                          with_audio=not args.no_audio, build_only=use_gui, job=job,
                          replace_project=args.force)
    if use_gui:
        from app.main import main
        print(f"opening the workstation on {report.project}", file=sys.stderr)
        return main(["gui", report.project])
    md, js = write_report(report)
    for line in summary_lines(report):
        print(line)
    print(f"report: {md} (and {js.name}); finished in {report.seconds:.1f} s")
    return 0 if report.ok else 1
