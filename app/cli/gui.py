"""`visemelab gui [PROJECT.vlab]`: the workstation; `--screenshot OUT.png` renders a state headless."""
from __future__ import annotations

import os
import sys
from pathlib import Path


def register(sub) -> None:
    """Add the `gui` subcommand."""
    p = sub.add_parser("gui", help="open the workstation (or render a screenshot headless)",
                       description="Open the VisemeLab workstation. With --screenshot, render "
                                   "the given workspace/recording/frame offscreen to a PNG.")
    p.add_argument("project", nargs="?", type=Path, help="project file (.vlab) to open")
    p.add_argument("--workspace", default=None, help="workspace to show (e.g. tracking)")
    p.add_argument("--recording", default=None, help="recording id to open")
    p.add_argument("--frame", type=int, default=None,
                   help="frame index to show, counted from 0 (the GUI shows index N as frame N+1)")
    p.add_argument("--marker", type=int, default=None, help="marker (1-6) to select")
    p.add_argument("--model", type=Path, default=None, metavar="M.json",
                   help="show this model file in the Models workspace (not stored in the project)")
    p.add_argument("--size", default="1600x1000", help="window size WxH for --screenshot")
    p.add_argument("--screenshot", type=Path, default=None,
                   help="write a PNG of that state and exit (offscreen when there is no display)")
    p.set_defaults(func=run)


def run(args) -> int:
    from core.errors import BadInput
    if args.screenshot is not None and not (os.environ.get("DISPLAY")
                                            or os.environ.get("WAYLAND_DISPLAY")):
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    if args.project is not None and not args.project.exists():
        raise BadInput("project file not found", file=str(args.project),
                       hint="create one with `visemelab import` or File ▸ New in the GUI")
    args.size_px = _window_size(args.size)
    if args.marker is not None and not 1 <= args.marker <= 6:
        raise BadInput(f"--marker {args.marker}: markers are numbered 1 to 6")
    if args.screenshot is not None:
        from app.cli.paths import output_file
        output_file(args.screenshot, "--screenshot")
    from app.context import AppContext
    from app.dialogs import Prompts
    from app.main_window import MainWindow, create_app

    _quiet_platform_noise()
    app = create_app(sys.argv[:1])
    prompts = _HeadlessPrompts() if args.screenshot is not None else Prompts()
    ctx = AppContext(prompts=prompts)
    window = MainWindow(ctx)
    try:
        _set_up(window, ctx, args)
    except BaseException:
        window.close()
        ctx.close_project()  # stops the frame cache's thread and closes the project file
        app.processEvents()
        raise
    if args.screenshot is None:
        window.show()
        return int(app.exec())
    return _screenshot(app, window, args.screenshot)


def _set_up(window, ctx, args) -> None:
    """Open the project, workspace, recording, marker and frame the arguments ask for."""
    from core.errors import BadInput
    if args.screenshot is not None:
        window.resize(*args.size_px)
    if args.project is not None:
        ctx.open_project(args.project)     # ProjectError → exit 2 with the message
    if args.workspace is not None:
        if args.workspace not in window.workspaces:
            raise BadInput(f"unknown workspace '{args.workspace}'",
                           hint=f"one of: {', '.join(window.workspaces)}")
        window.set_workspace(args.workspace)
    if args.model is not None:
        if args.workspace is None:
            window.set_workspace("models")
        window.workspaces["models"].show_model_file(args.model)
    ws = window.tabs.currentWidget()
    if args.recording is not None:
        if ctx.project is None or args.recording not in [r.id for r in ctx.project.recordings()]:
            raise BadInput(f"no recording '{args.recording}' in the project",
                           file=str(args.project))
        ws.set_recording(args.recording)
    if args.marker is not None and ctx.session.track is not None:
        ctx.session.select_marker(args.marker - 1)
    if args.frame is not None:
        _say_if_clamped(ctx, args.frame)
        ws.set_frame(args.frame)


def _say_if_clamped(ctx, frame: int) -> None:
    """A warning on stderr when --frame is outside the open recording (the view clamps it)."""
    n = ctx.session.n_frames
    if n and not 0 <= frame < n:
        shown = min(max(frame, 0), n - 1)
        print(f"warning: --frame {frame} is outside the recording's frames 0-{n - 1}; "
              f"showing frame {shown}", file=sys.stderr)


def _window_size(text: str) -> tuple[int, int]:
    """--size WxH → (w, h) within 320..10000 pixels a side; BadInput otherwise."""
    from app.cli.demo import parse_size
    from core.errors import BadInput
    w, h = parse_size(text)
    if not (320 <= w <= 10000 and 240 <= h <= 10000):
        raise BadInput(f"--size {w}x{h} is out of range", hint="e.g. 1600x1000")
    return w, h


def _screenshot(app, window, out: Path) -> int:
    window.show()
    for _ in range(5):
        app.processEvents()
    window.refresh_recordings()
    app.processEvents()
    for ws in window.workspaces.values():    # background loads (e.g. a model) finish first
        if hasattr(ws, "settle"):
            ws.settle()
    app.processEvents()
    out.parent.mkdir(parents=True, exist_ok=True)
    ok = window.grab().save(str(out), "PNG")
    window.ctx.session.close()
    window.close()
    app.processEvents()
    if not ok:
        from core.errors import BadInput
        raise BadInput("could not write the screenshot", file=str(out))
    print(out)
    return 0


def _quiet_platform_noise() -> None:
    """Drop the offscreen plugin's one harmless warning; print every other Qt message."""
    from PySide6.QtCore import qInstallMessageHandler

    def handler(mode, context, message: str) -> None:
        if "does not support propagateSizeHints" not in message:
            print(message, file=sys.stderr)
    qInstallMessageHandler(handler)


class _HeadlessPrompts:
    """Answers for a non-interactive run: never ask, report errors on stderr."""

    def relink(self, *a):
        return None

    def error(self, parent, title, text):
        print(f"error: {title}: {text}", file=sys.stderr)

    def __getattr__(self, name):
        return lambda *a, **k: None
