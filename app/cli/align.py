"""CLI: `align` — automatic phone alignment of one audio file, or of a whole project."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from app.cli.progress import cli_job


def register(sub) -> None:
    """Add the `align` subcommand."""
    p = sub.add_parser("align", help="automatic phone alignment with pocketsphinx",
                       description="Align AUDIO to its transcript (phones, words and "
                                   "phone-confidence tiers, X-SAMPA), or with --project align every "
                                   "recording that has a transcript but no alignment (in parallel "
                                   "with --jobs; an existing alignment is kept unless --replace). "
                                   "--calibrate first learns the project's labelling convention "
                                   "from its hand-made alignments (docs/alignment-calibration.md).")
    p.add_argument("audio", nargs="?", help="audio file (any rate; resampled to 16 kHz mono)")
    p.add_argument("--text", help="the transcript")
    p.add_argument("-o", "--output", help="output TextGrid")
    p.add_argument("--project", help="align the recordings of this project instead")
    p.add_argument("--dict", dest="pron", help="extra pronunciations, one `word PH PH ...` per line")
    p.add_argument("--jobs", type=int, default=1,
                   help="with --project: recordings aligned at once (processes; default 1)")
    p.add_argument("--replace", action="store_true",
                   help="with --project: also align recordings that already have an alignment, "
                        "replacing it even if it was imported or edited by hand")
    p.add_argument("--calibrate", action="store_true",
                   help="with --project: learn the project's labelling convention from its "
                        "alignments made or corrected by hand (they are aligned again "
                        "automatically and compared, per boundary class; at least 3 recordings "
                        "and 30 boundaries), store it in the project, print the shifts, then "
                        "align the pending recordings with it")
    p.add_argument("--calibration", metavar="CAL.json",
                   help="apply this calibration file (written by --write-calibration) to the "
                        "automatic boundaries, for AUDIO or with --project")
    p.add_argument("--write-calibration", metavar="CAL.json",
                   help="with --calibrate: also write the fitted calibration to this JSON file")
    p.add_argument("--shrinkage", type=float, default=None, metavar="K",
                   help="with --calibrate: a class of n boundaries gets weight n/(n+K) on its "
                        "own median, K/(n+K) on the class above it (default 1)")
    p.add_argument("--detail", choices=("class", "direction", "manner", "phone"), default=None,
                   help="with --calibrate: the boundary classes only, or split by direction "
                        "(silence/speech), by the manners of the phones either side, or by "
                        "those and the phones either side (default phone; every level is "
                        "shrunk toward the one above it)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(func=run_align)


def run_align(args) -> int:
    from core.alignment import align_audio, read_pronunciations
    from core.alignment.calibrate import DEFAULT_DETAIL, DEFAULT_PRIOR, Calibration
    from core.errors import BadInput

    if (args.write_calibration or args.shrinkage is not None or args.detail) \
            and not args.calibrate:
        raise BadInput("--write-calibration, --shrinkage and --detail go with --project P "
                       "--calibrate")
    if args.calibrate and not args.project:
        raise BadInput("--calibrate needs --project P (it learns from the project's hand-made "
                       "alignments)")
    if args.shrinkage is not None and args.shrinkage < 0:
        raise BadInput(f"--shrinkage must be at least 0 (got {args.shrinkage})")
    pron = read_pronunciations(args.pron) if args.pron else None
    if args.project:
        from core.alignment.project import align_project, fit_project_calibration
        from core.store import Project
        if args.jobs < 1:
            raise BadInput(f"--jobs must be at least 1 (got {args.jobs})")
        if args.calibrate and args.calibration:
            raise BadInput("give either --calibrate (fit from the project) or --calibration "
                           "CAL.json, not both")
        calibration = Calibration.load(args.calibration) if args.calibration else None
        with Project.open(args.project) as project:
            project.verify()
            if args.calibrate:
                calibration, fit_failed = fit_project_calibration(
                    project, pron, job=cli_job("calibrate "), jobs=args.jobs,
                    prior=DEFAULT_PRIOR if args.shrinkage is None else args.shrinkage,
                    detail=args.detail or DEFAULT_DETAIL)
                project.set_alignment_calibration(calibration.to_json())
                for rec_id, msg in fit_failed.items():
                    print(f"warning: {rec_id}: not used for the calibration: {msg}",
                          file=sys.stderr)
                if args.write_calibration:
                    calibration.save(args.write_calibration)
                if not args.json:
                    print(f"calibration from {calibration.n_recordings} hand-made alignment(s), "
                          f"{calibration.n_boundaries} boundaries ({calibration.n_excluded} more "
                          f"than {calibration.max_abs_s * 1000:.0f} ms off left out); shift "
                          f"added to the automatic boundaries:")
                    for line in calibration.describe():
                        print("  " + line)
            summary = align_project(project, pron, job=cli_job("align "), jobs=args.jobs,
                                    replace=args.replace, calibration=calibration)
        if calibration is not None:
            summary["calibration"] = calibration.to_json()
        print(json.dumps(summary, indent=2) if args.json else
              f"aligned {len(summary['aligned'])} recording(s); "
              f"{len(summary['failed'])} failed; {len(summary['skipped'])} skipped",
              file=sys.stdout)
        for rec_id, msg in summary["skipped"].items():
            print(f"skipped: {rec_id}: {msg}", file=sys.stderr)
        for rec_id, msgs in summary["warnings"].items():
            for m in msgs:
                print(f"warning: {rec_id}: {m}", file=sys.stderr)
        for rec_id, msg in summary["failed"].items():
            print(f"error: {rec_id}: {msg}", file=sys.stderr)
        return 2 if summary["failed"] else 0
    if not args.audio or args.text is None or not args.output:
        raise BadInput("align needs AUDIO, --text and -o OUT.TextGrid (or --project P.vlab)")
    from app.cli.paths import output_file
    from core.fileio import atomic_path
    from core.textgrid_io import write_alignment
    output_file(args.output)
    calibration = Calibration.load(args.calibration) if args.calibration else None
    alignment, report = align_audio(args.audio, args.text, pron, job=cli_job("align "))
    if calibration is not None:
        from core.alignment.calibrate import apply_calibration
        alignment = apply_calibration(alignment, calibration)
    with atomic_path(args.output) as tmp:
        write_alignment(alignment, tmp)
    summary = {"audio": str(args.audio), "output": str(Path(args.output)),
               "duration": report.audio_duration, "words": report.n_words, "phones": report.n_phones,
               "warnings": report.warnings, "fit": round(report.fit, 2),
               "confidence": [round(c, 2) for c in report.confidence],
               "intervals": [[p.start, p.end, p.label] for p in alignment.phones]}
    for w in report.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        from core.alignment.confidence import DOUBTFUL
        doubtful = sum(1 for c, p in zip(report.confidence, alignment.phones)
                       if c < DOUBTFUL and p.label != "sil")
        print(f"wrote {args.output}: {report.n_words} words, {report.n_phones} phones, "
              f"{report.audio_duration:.2f} s; {doubtful} doubtful phone(s) (confidence < "
              f"{DOUBTFUL}, tier phone-confidence)")
    return 0
