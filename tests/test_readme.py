"""The README names every command and experiment, and runs the CLI the way a new user can."""
from __future__ import annotations

import re
from pathlib import Path

from app.cli import build_parser
from core.experiments import KINDS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_the_command_table_lists_every_command_and_experiment():
    import argparse
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    table = [ln for ln in README.splitlines() if ln.startswith("| `")]
    listed = {re.match(r"\| `([\w-]+)", ln).group(1) for ln in table}
    assert set(sub.choices) <= listed, set(sub.choices) - listed
    row = next(ln for ln in table if ln.startswith("| `experiment"))
    assert all(f"`{k}`" in row for k in KINDS), [k for k in KINDS if f"`{k}`" not in row]


def test_shell_examples_use_a_command_that_is_on_the_path():
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    activated = False                  # a reader goes top to bottom in one shell
    for block in blocks:
        for line in block.splitlines():
            activated |= line.startswith("source .venv/bin/activate")
            if line.startswith("visemelab "):
                assert activated, f"`{line}` needs the venv: activate it first"
