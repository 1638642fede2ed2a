"""CLI: `align` — automatic phone alignment of one audio file, or of a whole project."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from app.cli.progress import cli_job


def register(sub) -> None:
    """Add the `align` subcommand."""
    p = sub.add_parser("align", help="automatic phone alignment with pocketsphinx",
                       description="Align AUDIO to its transcript (phones and words tiers, X-SAMPA), "
                                   "or with --project align every recording that has a transcript "
                                   "but no alignment.")
    p.add_argument("audio", nargs="?", help="audio file (any rate; resampled to 16 kHz mono)")
    p.add_argument("--text", help="the transcript")
    p.add_argument("-o", "--output", help="output TextGrid")
    p.add_argument("--project", help="align the recordings of this project instead")
    p.add_argument("--dict", dest="pron", help="extra pronunciations, one `word PH PH ...` per line")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=run_align)


def run_align(args) -> int:
    from core.alignment import align_audio, read_pronunciations
    from core.errors import BadInput

    pron = read_pronunciations(args.pron) if args.pron else None
    if args.project:
        from core.alignment_project import align_project
        from core.store import Project
        with Project.open(args.project) as project:
            summary = align_project(project, pron, job=cli_job("align "))
        print(json.dumps(summary, indent=2) if args.json else
              f"aligned {len(summary['aligned'])} recording(s); "
              f"{len(summary['failed'])} failed", file=sys.stdout)
        for rec_id, msg in summary["failed"].items():
            print(f"error: {rec_id}: {msg}", file=sys.stderr)
        return 2 if summary["failed"] else 0
    if not args.audio or args.text is None or not args.output:
        raise BadInput("align needs AUDIO, --text and -o OUT.TextGrid (or --project P.vlab)")
    from core.fileio import atomic_path, check_output_file
    from core.textgrid_io import write_alignment
    check_output_file(args.output)
    alignment, report = align_audio(args.audio, args.text, pron, job=cli_job("align "))
    with atomic_path(args.output) as tmp:
        write_alignment(alignment, tmp)
    summary = {"audio": str(args.audio), "output": str(Path(args.output)),
               "duration": report.audio_duration, "words": report.n_words, "phones": report.n_phones,
               "warnings": report.warnings,
               "intervals": [[p.start, p.end, p.label] for p in alignment.phones]}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"wrote {args.output}: {report.n_words} words, {report.n_phones} phones, "
              f"{report.audio_duration:.2f} s")
    return 0
