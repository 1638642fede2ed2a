"""Strict reading of the test's small CSV files: text, header, field counts, with the row named."""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Sequence

from ..errors import BadInput


def read_text(path: str | Path, what: str) -> str:
    """The file as UTF-8 text; BadInput if missing, a folder, binary or not UTF-8."""
    p = Path(path)
    if not p.exists():
        raise BadInput(f"{what} not found", file=str(p))
    if p.is_dir():
        raise BadInput(f"is a folder, not a {what}", file=str(p))
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise BadInput(f"cannot read the {what}: {exc.strerror or exc}", file=str(p)) from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        line = raw.count(b"\n", 0, nul) + 1
        raise BadInput(f"binary data (a NUL byte) in the {what}", file=str(p), where=f"row {line}",
                       hint="the file is damaged; restore it from a copy")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise BadInput(f"the {what} is not UTF-8 text (bad byte at offset {exc.start})",
                       file=str(p), where=f"row {line}") from None


def read_table(path: str | Path, columns: Sequence[str], what: str
               ) -> list[tuple[int, dict[str, str]]]:
    """(row number, {column: stripped value}) of every data row; row 1 is the header.

    The header must name every column of `columns` (any order, extra columns ignored);
    blank lines are skipped; a row with another number of fields is a BadInput naming it.
    """
    text = read_text(path, what)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader, None)
    except csv.Error as exc:
        raise BadInput(f"unreadable header: {exc}", file=str(path), where="row 1") from None
    if header is None:
        raise BadInput(f"the {what} is empty", file=str(path),
                       hint=f"its first row must be the header {','.join(columns)}")
    names = [h.strip().lower() for h in header]
    missing = [c for c in columns if c not in names]
    if missing:
        raise BadInput(f"missing column(s) {', '.join(missing)}", file=str(path), where="row 1",
                       hint=f"the header must be {','.join(columns)}; found {','.join(header)}")
    dup = sorted({n for n in names if names.count(n) > 1 and n in columns})
    if dup:
        raise BadInput(f"column(s) {', '.join(dup)} given twice", file=str(path), where="row 1")
    idx = {c: names.index(c) for c in columns}
    rows: list[tuple[int, dict[str, str]]] = []
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise BadInput(f"unreadable row: {exc}", file=str(path),
                           where=f"row {reader.line_num}") from None
        line = reader.line_num
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(header):
            raise BadInput(f"{len(fields)} field(s) where the header has {len(header)}",
                           file=str(path), where=f"row {line}",
                           hint="a row may have been cut off or edited by hand")
        rows.append((line, {c: fields[i].strip() for c, i in idx.items()}))
    return rows
