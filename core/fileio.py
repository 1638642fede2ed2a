"""Safe file output: write to a temporary file beside the target, rename on success."""
from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import BadInput

_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM}


def _file_in_the_way(folder: Path, what: str) -> None:
    """BadInput if `folder`, or the nearest of its parents that exists, is not a folder."""
    if folder.exists() and not folder.is_dir():
        raise BadInput(f"the {what} is a file, not a folder", file=folder,
                       hint="choose a folder, or another name")
    for parent in folder.parents:
        if parent.exists():
            if not parent.is_dir():
                raise BadInput(f"cannot make the {what}: {parent} is a file, not a folder",
                               file=folder)
            break


def ensure_folder(folder: str | Path, what: str = "output folder") -> Path:
    """Make `folder` (and its parents) if needed; BadInput if a file is in the way or it cannot be
    made, naming the path."""
    folder = Path(folder)
    _file_in_the_way(folder, what)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot make the {what}: {exc.strerror or exc}", file=folder) from None
    return folder


def check_output_file(target: str | Path) -> Path:
    """BadInput unless `target` can be written as a file: not a folder, and no file where its
    folder should be (checked before long work, so it does not fail at the end)."""
    target = Path(target)
    if target.is_dir():
        raise BadInput("the output is a folder, not a file", file=target,
                       hint="give a file name inside it")
    _file_in_the_way(target.parent, "folder of the output file")
    return target


def check_output_folder(folder: str | Path) -> Path:
    """BadInput unless `folder` is, or can be made as, a folder (nothing is made)."""
    folder = Path(folder)
    _file_in_the_way(folder, "output folder")
    return folder


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; it replaces `target` only if the block succeeds.

    The target's folder is made if needed. A target that is a folder, or a folder that cannot
    be made or written, is a BadInput naming the path. On any exception (or Ctrl-C) the
    temporary file is removed and `target` is untouched.
    """
    target = check_output_file(target)
    ensure_folder(target.parent, "folder of the output file")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    except OSError as exc:
        raise BadInput(f"cannot write in this folder: {exc.strerror or exc}",
                       file=target) from None
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)      # mkstemp makes 0600; give the file normal permissions
    try:
        yield tmp_path
        try:
            os.replace(tmp_path, target)
        except OSError as exc:
            raise BadInput(f"cannot write the output: {exc.strerror or exc}", file=target) from None
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS:   # disk full, read-only...
            raise BadInput(f"cannot write the output: {exc.strerror or exc}",
                           file=target) from None
        raise


def atomic_write_text(target: str | Path, text: str) -> None:
    """Write text to `target` atomically (UTF-8)."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
