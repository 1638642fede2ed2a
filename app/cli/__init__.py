"""The `visemelab` command line: one parser, subcommands registered by small modules.

Exit codes: 0 success, 2 bad input (message names the file and what is wrong), 1 a bug,
130 cancelled (Ctrl-C). Each subcommand module defines `register(subparsers)`, which adds its
parsers with `set_defaults(func=...)`; a func takes the parsed args and returns an exit code.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from core.errors import BadInput, Cancelled, ProjectError, VisemeLabError

COMMAND_MODULES = (
    "app.cli.demo",       # demo (generate the demo corpus), demo-run (the README main job)
    "app.cli.project",    # demo, import, build-db, info, validate
    "app.cli.models",     # train, synth, evaluate, experiment, plot-fit
    "app.cli.track",      # track
    "app.cli.align",      # align
    "app.cli.gui",        # gui
    "app.cli.export",     # export, export-map (shape-key animation for Blender)
    "app.cli.say",        # say (text or a recording → face video, TextGrid, csv, Blender)
    "app.cli.abtest",     # abtest make | run | analyse (the perceptual A/B test)
    "app.cli.analysis",   # plot-ensemble, analyse (errors, closure, lag)
)

COMMANDS: dict[str, str] = {
    "demo": "app.cli.demo", "demo-run": "app.cli.demo",
    "import": "app.cli.project", "build-db": "app.cli.project", "info": "app.cli.project",
    "validate": "app.cli.project",
    "train": "app.cli.models", "synth": "app.cli.models", "evaluate": "app.cli.models",
    "experiment": "app.cli.models", "plot-fit": "app.cli.models",
    "track": "app.cli.track", "align": "app.cli.align", "gui": "app.cli.gui",
    "export": "app.cli.export", "export-map": "app.cli.export",
    "say": "app.cli.say", "side-by-side": "app.cli.say", "abtest": "app.cli.abtest",
    "plot-ensemble": "app.cli.analysis", "analyse": "app.cli.analysis",
}
"""Subcommand -> the module that registers it (tests/app/test_cli_help.py keeps it complete).

A run registers only its own command's module: some modules read their choices and defaults
from heavy packages (the models and experiments pull in SciPy and Matplotlib), and a `track`
or `align` run should not pay for importing them."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or with `command` (a known subcommand name) only of the
    module that registers it (same options and help for that command, less to import)."""
    parser = argparse.ArgumentParser(prog="visemelab",
                                     description="Data-driven visual speech synthesis workstation.")
    parser.add_argument("--version", action="version", version="visemelab 0.1.0")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = (COMMANDS[command],) if command in COMMANDS else COMMAND_MODULES
    for name in modules:
        importlib.import_module(name).register(sub)
    return parser


def _tolerant_streams() -> None:
    """Print non-UTF-8 file names (surrogate-escaped) as their bytes instead of failing."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="surrogateescape")


def run(argv: list[str]) -> int:
    """Parse argv, run the subcommand, and map errors to exit codes with a clear message."""
    _tolerant_streams()
    parser = build_parser(argv[0] if argv else None)
    if not argv:
        argv = ["gui"] if "gui" in parser._subparsers._group_actions[0].choices else ["--help"]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 0 for --help, 2 for a usage error
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (BadInput, ProjectError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Cancelled:
        print("cancelled; nothing half-written was left behind", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("interrupted; nothing half-written was left behind", file=sys.stderr)
        return 130
    except VisemeLabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except Exception:  # a bug: show it whole
        traceback.print_exc()
        return 1
