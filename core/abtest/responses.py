"""Raters and their answers: `raters.csv` (rater, slot) and `responses.csv` (rater, trial, choice).

Both files are only ever appended to, one row per event, flushed and fsynced before the call
returns, so an answer given is an answer kept, and a rater can stop at any moment and resume.
When a rater answers a trial again (after going back), the later row supersedes the earlier.
"""
from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ..errors import BadInput
from .csvcheck import read_table
from .design import Design, Trial

Choice = Literal["left", "right", "none"]
CHOICES: tuple[str, ...] = ("left", "right", "none")
RESPONSE_COLUMNS = ("rater", "trial", "choice")
RATER_COLUMNS = ("rater", "slot")
_RATER = re.compile(r"^[^\x00-\x1f,\"\x7f]{1,64}$")


@dataclass(frozen=True)
class Response:
    """One answer; `row` is its row in responses.csv (1 is the header)."""

    rater: str
    trial: str
    choice: str
    row: int = 0


def check_rater_name(name: str) -> str:
    """The rater's name, stripped; BadInput if empty, too long, or with commas/quotes/controls."""
    text = (name or "").strip()
    if not _RATER.match(text):
        raise BadInput(f"rater name {name!r} is not usable",
                       hint="1-64 characters, no commas, quotes or control characters")
    return text


def append_row(path: Path, header: tuple[str, ...], row: tuple) -> None:
    """Append one CSV row (the header first if the file is new), flushed and fsynced."""
    new = not path.exists() or path.stat().st_size == 0
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if new:
        w.writerow(header)
    w.writerow(row)
    data = buf.getvalue().encode("utf-8")
    try:
        with open(path, "ab") as f:
            if not new and _ends_without_newline(path):
                data = b"\n" + data             # a torn last row stays a row of its own
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if new:
            _fsync_dir(path.parent)
    except OSError as exc:
        raise BadInput(f"cannot save the answer: {exc.strerror or exc}", file=str(path),
                       hint="check the disk; the answers given so far are kept") from None


def _ends_without_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() == 0:
            return False
        f.seek(-1, os.SEEK_END)
        return f.read(1) != b"\n"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_raters(path: str | Path) -> dict[str, int]:
    """{rater: slot} from raters.csv ({} when the file does not exist yet)."""
    p = Path(path)
    if not p.exists():
        return {}
    out: dict[str, int] = {}
    for line, row in read_table(p, RATER_COLUMNS, what="raters file"):
        where = f"row {line}"
        try:
            name = check_rater_name(row["rater"])
        except BadInput as exc:
            raise BadInput(exc.message, file=str(p), where=where, hint=exc.hint) from None
        try:
            slot = int(row["slot"])
        except ValueError:
            raise BadInput(f"slot {row['slot']!r} is not a whole number", file=str(p),
                           where=where) from None
        if slot < 0:
            raise BadInput(f"slot {slot} is negative", file=str(p), where=where)
        if name in out:
            raise BadInput(f"rater {name!r} is listed twice", file=str(p), where=where)
        out[name] = slot
    return out


def read_responses(path: str | Path, design: Design | None = None,
                   raters: dict[str, int] | None = None) -> list[Response]:
    """Every row of responses.csv, checked: choice, known trial (with `design`), known rater
    (with `raters`: those raters.csv lists); BadInput naming the row of the first bad one.
    [] if the file is absent."""
    p = Path(path)
    if not p.exists():
        return []
    out: list[Response] = []
    for line, row in read_table(p, RESPONSE_COLUMNS, what="responses file"):
        where = f"row {line}"
        rater, trial, choice = row["rater"], row["trial"], row["choice"].lower()
        if not rater:
            raise BadInput("empty rater", file=str(p), where=where)
        try:
            check_rater_name(rater)
        except BadInput as exc:
            raise BadInput(exc.message, file=str(p), where=where, hint=exc.hint) from None
        if choice not in CHOICES:
            raise BadInput(f"choice {row['choice']!r} is not one of left, right, none",
                           file=str(p), where=where)
        if design is not None and trial not in design.by_id:
            raise BadInput(f"unknown trial id {trial!r}", file=str(p), where=where,
                           hint="trials.csv has no such trial; was the file copied from "
                                "another test?")
        if raters is not None and rater not in raters:
            raise BadInput(f"unknown rater {rater!r}", file=str(p), where=where,
                           hint="raters.csv does not list this rater; raters are registered "
                                "by `visemelab abtest run`")
        out.append(Response(rater, trial, choice, line))
    return out


def latest(responses: list[Response]) -> dict[tuple[str, str], Response]:
    """{(rater, trial): the rater's last answer to it} (later rows supersede earlier ones)."""
    out: dict[tuple[str, str], Response] = {}
    for r in responses:
        out[(r.rater, r.trial)] = r
    return out


class RaterSession:
    """One rater's way through a test: the counterbalanced order, the answers, what is next."""

    def __init__(self, folder: str | Path, design: Design, rater: str, register: bool = True):
        self.folder = Path(folder)
        self.design = design
        self.rater = check_rater_name(rater)
        self.raters_path = self.folder / "raters.csv"
        self.responses_path = self.folder / "responses.csv"
        raters = read_raters(self.raters_path)
        if self.rater not in raters:            # a new rater takes the next slot
            slot = len(raters)
            if register:
                append_row(self.raters_path, RATER_COLUMNS, (self.rater, slot))
            raters[self.rater] = slot
        self.slot = raters[self.rater]
        self.order: list[Trial] = design.rater_order(self.slot)
        self.answers: dict[str, str] = {}
        for r in read_responses(self.responses_path, design, raters):
            if r.rater == self.rater:
                self.answers[r.trial] = r.choice

    @property
    def total(self) -> int:
        return len(self.order)

    @property
    def done(self) -> int:
        return sum(1 for t in self.order if t.id in self.answers)

    @property
    def finished(self) -> bool:
        return self.done >= self.total

    def next_index(self) -> int | None:
        """Index in `order` of the first unanswered trial, or None when all are answered."""
        for i, t in enumerate(self.order):
            if t.id not in self.answers:
                return i
        return None

    def answer(self, trial_id: str, choice: str) -> None:
        """Save the rater's choice for the trial at once (appended, fsynced)."""
        if choice not in CHOICES:
            raise BadInput(f"choice {choice!r} is not one of left, right, none")
        if trial_id not in self.design.by_id:
            raise BadInput(f"unknown trial id {trial_id!r}")
        append_row(self.responses_path, RESPONSE_COLUMNS, (self.rater, trial_id, choice))
        self.answers[trial_id] = choice
