"""The one rule for where commands write: the folder an output goes into must already exist.

An output file (`-o`, `--screenshot`, a new `--project`) must not be a folder, and its folder
must exist. An output folder (`--out`) may exist (it must be a folder) or is made, but the
folder it goes into must exist. Otherwise the command writes nothing and exits with 2, so that a
typing error in a path never makes a tree of folders somewhere unexpected.
"""
from __future__ import annotations

from pathlib import Path

from core.errors import BadInput
from core.fileio import check_output_file, check_output_folder

_HINT = "make that folder first: VisemeLab writes only into folders that exist"


def output_file(path: str | Path, flag: str = "-o") -> Path:
    """`path` as an output file of a command, checked by the rule above (BadInput otherwise)."""
    path = check_output_file(path)
    parent = path.absolute().parent
    if not parent.exists():
        raise BadInput(f"the folder {str(parent)!r} of the output does not exist", file=path,
                       where=flag, hint=_HINT)
    return path


def output_folder(path: str | Path, flag: str = "--out") -> Path:
    """`path` as an output folder of a command, checked by the rule above (BadInput otherwise)."""
    path = check_output_folder(path)
    parent = path.absolute().parent
    if not path.exists() and not parent.exists():
        raise BadInput(f"the folder {str(parent)!r} that the output folder goes into does not "
                       "exist", file=path, where=flag, hint=_HINT)
    return path
