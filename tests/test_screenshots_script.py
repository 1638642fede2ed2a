"""tools/screenshots.py: every shot names a workspace of the app and parses as `gui` arguments;
the README shows each picture it makes."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from app.cli import build_parser
from app.workspaces import WORKSPACES

REPO = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("screenshots", REPO / "tools" / "screenshots.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["screenshots"] = mod          # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_every_shot_is_a_valid_gui_call_and_in_the_readme(tmp_path):
    mod = _script()
    names = [s.name for s in mod.SHOTS]
    assert len(names) == len(set(names))
    registered = {n for n, _ in WORKSPACES}
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for shot in mod.SHOTS:
        assert shot.workspace in registered, shot
        args = build_parser().parse_args(mod.gui_argv(shot, tmp_path / "p.vlab",
                                                      tmp_path / f"{shot.name}.png", "u1"))
        assert args.workspace == shot.workspace and args.screenshot.name == f"{shot.name}.png"
        assert args.recording in (None, "u1") or args.recording == shot.recording
        assert f"docs/screenshots/{shot.name}.png" in readme, shot.name
        assert (REPO / "docs" / "screenshots" / f"{shot.name}.png").is_file()
