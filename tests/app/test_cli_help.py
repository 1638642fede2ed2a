"""Every subcommand has a description and every option and argument a help text."""
from __future__ import annotations

import argparse

from app.cli import build_parser


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_and_option_is_described():
    missing = []
    for name, p in _subparsers(build_parser()).items():
        if not (p.description or "").strip():
            missing.append(f"{name}: no description")
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not (a.help or "").strip() or a.help == argparse.SUPPRESS:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}: no help")
    assert not missing, "\n".join(missing)


def test_command_map_names_the_module_of_every_subcommand():
    import importlib

    from app.cli import COMMAND_MODULES, COMMANDS
    seen = {}
    for name in COMMAND_MODULES:
        p = argparse.ArgumentParser()
        sub = p.add_subparsers()
        importlib.import_module(name).register(sub)
        seen.update({cmd: name for cmd in sub.choices})
    assert seen == COMMANDS
    for cmd in COMMANDS:             # one command's parser: only that command, same options
        only = _subparsers(build_parser(cmd))
        assert cmd in only
        full = _subparsers(build_parser())[cmd]
        assert ([a.option_strings for a in only[cmd]._actions]
                == [a.option_strings for a in full._actions])
