"""Regenerate every README screenshot from the demo project, offscreen.

    .venv/bin/python tools/screenshots.py            # all shots into docs/screenshots/
    .venv/bin/python tools/screenshots.py --only models --out /tmp/shots

It makes the demo project as `./run.sh demo` does (demo corpus → demo-output/demo.vlab → viseme
database, in a temporary folder), trains and stores MD-CART and KM-CART in it as the Models
workspace does, then takes each shot of SHOTS in its own process through the `gui --screenshot`
machinery (`app.cli.gui`), with fresh settings (a first-start layout). To add a screenshot for a
new workspace, add a row to SHOTS; `prepare` may start work in the window (it is waited for).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


@dataclass(frozen=True)
class Shot:
    """One screenshot: what the window shows, and the file it is written to."""

    name: str                        # docs/screenshots/<name>.png
    workspace: str
    recording: str | None = None     # HELD_OUT: an utterance the models did not train on
    frame: int | None = None         # frame index (0-based, as `gui --frame`)
    marker: int | None = None        # 1-6
    size: str = "1600x1000"
    prepare: Callable | None = None  # prepare(window): e.g. press a workspace's Analyse


def _analyse(window) -> None:
    ws = window.workspaces["analysis"]
    ws.analyse("all")


HELD_OUT = "{held_out}"
SHOTS: tuple[Shot, ...] = (
    Shot("tracking", "tracking", recording="demo_0002", frame=30, marker=3),
    Shot("alignment", "alignment", recording="demo_0002"),
    Shot("models", "models", recording=HELD_OUT),
    Shot("analysis", "analysis", prepare=_analyse),
)
ALGORITHMS = ("best", "md-cart", "km-cart")
"""The models stored in the screenshot project (names "BEST", "MD-CART", "KM-CART")."""


# ---- the demo project -----------------------------------------------------------------------

def make_project(folder: Path) -> Path:
    """The demo project (as `./run.sh demo` makes it) with best, MD- and KM-CART stored in it."""
    from app.workspaces import models_jobs as mj
    from core.demo.pipeline import run_pipeline
    from core.jobs import Job
    from core.store import Project
    report = run_pipeline(folder / "demo-output", build_only=True)
    with Project.open(report.project) as p:
        for alg in ALGORITHMS:
            res = mj.train_job(p, alg.upper(), mj.TrainSettings(algorithm=alg), Job())
            p.save_model(res.name, res.model_json, res.meta)
    return Path(report.project)


def held_out(project: Path) -> str:
    """An utterance the stored models were tested on, not trained on."""
    from core.store import Project
    with Project.open(project, readonly=True) as p:
        models = p.models()
    return str(models[0]["meta"]["split"]["test"][0])


# ---- one shot, in its own process -----------------------------------------------------------

def gui_argv(shot: Shot, project: Path, out: Path, held: str = "") -> list[str]:
    """The `visemelab gui` arguments of one shot (`held`: the held-out utterance)."""
    argv = ["gui", str(project), "--workspace", shot.workspace, "--size", shot.size,
            "--screenshot", str(out)]
    if shot.recording:
        argv += ["--recording", shot.recording.format(held_out=held)]
    if shot.frame is not None:
        argv += ["--frame", str(shot.frame)]
    if shot.marker is not None:
        argv += ["--marker", str(shot.marker)]
    return argv


def take(shot: Shot, project: Path, out: Path) -> None:
    """Open the window on `shot` as `gui --screenshot` does, prepare it, wait, grab it."""
    from app.cli import build_parser
    from app.cli import gui
    held = held_out(project) if shot.recording == HELD_OUT else ""
    args = build_parser().parse_args(gui_argv(shot, project, out, held))
    args.size_px = gui._window_size(args.size)
    from app.context import AppContext
    from app.main_window import MainWindow, create_app
    gui._quiet_platform_noise()
    app = create_app(sys.argv[:1])
    ctx = AppContext(prompts=gui._HeadlessPrompts())
    window = MainWindow(ctx)
    gui._set_up(window, ctx, args)
    window.show()
    app.processEvents()
    if shot.prepare is not None:
        shot.prepare(window)
        deadline = time.monotonic() + 300
        while ctx.runner.busy and time.monotonic() < deadline:
            app.processEvents()
            time.sleep(0.02)
    code = gui._screenshot(app, window, out)
    ctx.close_project()
    if code:
        raise SystemExit(code)


def _env(folder: Path) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO), QT_QPA_PLATFORM="offscreen",
                VISEMELAB_SETTINGS=str(folder / "settings.ini"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "screenshots",
                    help="folder for the PNGs (default: docs/screenshots)")
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="make only this shot (repeatable); names: "
                         + ", ".join(s.name for s in SHOTS))
    ap.add_argument("--take", default=None, help=argparse.SUPPRESS)      # internal: one shot
    ap.add_argument("--project", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    by_name = {s.name: s for s in SHOTS}
    if args.take:
        take(by_name[args.take], args.project, args.out / f"{args.take}.png")
        return 0
    unknown = [n for n in args.only if n not in by_name]
    if unknown:
        ap.error(f"unknown shot(s) {', '.join(unknown)}; names: {', '.join(by_name)}")
    from app.workspaces import available
    known = {name for name, _ in available()}
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="visemelab-shots-") as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        project = make_project(folder)
        print(f"demo project with {len(ALGORITHMS)} models made in "
              f"{time.perf_counter() - t0:.0f} s")
        for shot in SHOTS:
            if args.only and shot.name not in args.only:
                continue
            if shot.workspace not in known:
                print(f"skipped {shot.name}: no {shot.workspace} workspace in this build")
                continue
            res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--take",
                                  shot.name, "--project", str(project), "--out", str(args.out)],
                                 cwd=folder, env=_env(folder), capture_output=True, text=True,
                                 timeout=900)
            if res.returncode != 0:
                raise SystemExit(f"shot {shot.name} failed:\n{res.stdout}\n{res.stderr}")
            print(f"wrote {args.out / f'{shot.name}.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
