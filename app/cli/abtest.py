"""CLI: `abtest make | run | analyse` — the perceptual A/B test of thesis Fig. 7.5 (METHOD §8).

`make` and `analyse` import only core; `run` opens the Qt rater window lazily.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from app.cli.progress import cli_job
from core.errors import BadInput


def register(sub) -> None:
    """Add `abtest` with its subcommands make, run and analyse."""
    p = sub.add_parser("abtest", help="perceptual A/B test: make stimuli, rate, analyse",
                       description="A paired-preference test of synthesised faces (thesis "
                                   "§7.3): `make` renders the stimuli and a balanced design, "
                                   "`run` opens the rater window, `analyse` reports the "
                                   "preferences.")
    s = p.add_subparsers(dest="abtest_command", metavar="STEP",
                         help="make (stimuli and design), run (the rater window) or analyse")
    p.set_defaults(func=lambda args: _usage(p))

    m = s.add_parser("make", help="render stimuli for held-out sentences and write the design",
                     description="Choose N sentences that no model was trained on (and no "
                                 "repeats of training sentences), render the face of every "
                                 "condition with the sentence's audio, and write TEST_DIR with "
                                 "trials.csv (trial,left,right,sentence), abtest.json and "
                                 "stimuli/. Conditions are named after the model files; "
                                 "--original adds the face driven by the measured channels.")
    m.add_argument("--project", required=True, metavar="P.vlab",
                   help="the project whose utterances (phones, audio, measured channels) to use")
    m.add_argument("--models", nargs="+", default=[], metavar="MODEL.json",
                   help="trained models to compare; each is a condition named after its file")
    m.add_argument("--original", action="store_true",
                   help="add the condition `original` (the measured channels)")
    m.add_argument("--sentences", type=int, required=True, metavar="N",
                   help="number of held-out sentences")
    m.add_argument("-o", "--output", required=True, metavar="TEST_DIR",
                   help="the test folder to write (new, or empty)")
    m.add_argument("--seed", type=int, default=0, help="randomisation seed (default 0)")
    m.add_argument("--fps", type=float, default=25.0, help="video frame rate (default 25)")
    m.add_argument("--size", default="640x480", metavar="WxH", help="video size (default 640x480)")
    m.add_argument("--blend-ramp", type=float, default=0.5, metavar="B",
                   help="synthesis blend ramp β in (0, 0.5] (default 0.5)")
    m.add_argument("--force", action="store_true",
                   help="replace a test in TEST_DIR that has no answers yet")
    m.add_argument("--quiet", action="store_true", help="no progress on stderr")
    m.set_defaults(func=cmd_make)

    r = s.add_parser("run", help="open the rater window for one rater (resumes where they stopped)",
                     description="Show each trial's two faces (play left 1, play right 2, both "
                                 "B, replay Space) and record left (←/L), right (→/R) or no "
                                 "preference (↓/N); each answer is saved at once. Condition "
                                 "names are never shown.")
    r.add_argument("test_dir", metavar="TEST_DIR", help="a folder made by `abtest make`")
    r.add_argument("--rater", required=True, metavar="NAME",
                   help="the rater's name (their answers and place are kept under it)")
    r.add_argument("--screenshot", default=None, metavar="OUT.png",
                   help="write a PNG of the window at the rater's next trial and exit "
                        "(records nothing)")
    r.add_argument("--size", default="1200x640", metavar="WxH",
                   help="window size for --screenshot (default 1200x640)")
    r.set_defaults(func=cmd_run)

    a = s.add_parser("analyse", help="preferences per pair, Bradley–Terry, rater consistency",
                     description="Print the table, and write analysis.json and the figure "
                                 "(like thesis Fig. 7.5) to DIR (default: TEST_DIR).")
    a.add_argument("test_dir", metavar="TEST_DIR", help="a test folder with responses.csv")
    a.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="where to write analysis.json and the figure (default: TEST_DIR)")
    a.add_argument("--figure", default="png", choices=("png", "pdf", "svg"),
                   help="figure format (default png)")
    a.set_defaults(func=cmd_analyse)


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise BadInput(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if w < 16 or h < 16 or w % 2 or h % 2 or w > 3840 or h > 2160:
        raise BadInput(f"--size {text!r}: width and height must be even, 16 to 3840×2160")
    return w, h


def cmd_make(args) -> int:
    from core.abtest.make import check_target, load_conditions, make_test
    from core.store import Project
    from core.synthesis import check_beta
    size = _size(args.size)
    if not 0 < args.fps <= 240:
        raise BadInput(f"--fps must be in (0, 240], got {args.fps}")
    try:
        beta = check_beta(args.blend_ramp)
    except BadInput:
        raise BadInput(f"--blend-ramp must be in (0, 0.5], got {args.blend_ramp}") from None
    load_conditions(args.models, args.original)          # bad models before opening anything
    check_target(Path(args.output), args.force)
    if not Path(args.project).is_file():
        raise BadInput("project file not found", file=args.project, where="--project")
    with Project.open(args.project, readonly=True) as project:
        rep = make_test(project, args.models, args.output, original=args.original,
                        n_sentences=args.sentences, seed=args.seed, force=args.force,
                        fps=args.fps, size=size, beta=beta,
                        job=cli_job("rendering ", quiet=args.quiet))
    print(f"wrote {rep.folder}: {len(rep.conditions)} conditions ({', '.join(rep.conditions)}), "
          f"{len(rep.sentences)} sentences, {rep.n_trials} trials, "
          f"{len(rep.conditions) * len(rep.sentences)} stimuli")
    if rep.excluded:
        print("not used as test sentences: " + ", ".join(f"{n} {why}"
                                                         for why, n in rep.excluded.items()))
    print(f"rate with: visemelab abtest run {rep.folder} --rater NAME")
    return 0


def cmd_run(args) -> int:
    import os
    from core.abtest import AbTest, RaterSession
    test = AbTest.open(args.test_dir)
    shot = args.screenshot
    if shot:
        from core.fileio import check_output_file
        check_output_file(shot)
        size = _size(args.size)
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                    or os.environ.get("QT_QPA_PLATFORM")) and sys.platform.startswith("linux")
    if headless and not shot:
        raise BadInput("the rater window needs a display, and none is available here",
                       hint="run it on a desktop session (or set QT_QPA_PLATFORM)")
    session = RaterSession(test.folder, test.design, args.rater, register=not shot)
    if session.finished and not shot:
        print(f"{session.rater} has answered all {session.total} trials: the test is finished "
              f"for this rater. Thank you!")
        return 0
    test.check_stimuli(session.order)
    if shot:
        if headless:
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
        from app.abtest_window import screenshot
        screenshot(test, session, shot, size)
        print(f"wrote {shot}")
        return 0
    from app.abtest_window import run_rater_window
    return run_rater_window(test, session)


def cmd_analyse(args) -> int:
    from core.abtest import AbTest, analyse, table_text
    from core.abtest.figure import write_figure
    from core.fileio import atomic_write_text, ensure_folder
    test = AbTest.open(args.test_dir, need_manifest=False)
    an = analyse(test)
    out = ensure_folder(args.output or test.folder)
    sys.stdout.write(table_text(an))
    atomic_write_text(out / "analysis.json",
                      json.dumps(an.as_dict(), indent=1, allow_nan=False) + "\n")
    fig = write_figure(an, out / f"analysis.{args.figure}")
    print(f"wrote {out / 'analysis.json'} and {fig}")
    return 0
