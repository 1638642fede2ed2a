"""The A/B test design (METHOD §8): every pair of conditions per sentence, in both orders.

For each sentence and each unordered pair {A, B} of conditions there are two trials, (A, B)
and (B, A), so every pair appears equally often in each order and every condition equally
often on each side. The trials are split into two halves: the first holds one order of every
(pair, sentence), the second its mirror. In the first half the orders follow a regular
tournament (each condition left as often as right per sentence when the number of conditions
is odd; over every two sentences when it is even), flipped on every other sentence.

Counterbalancing across raters: rater slot k sees the half (k mod 2) first, so half of the
raters meet each order of a (pair, sentence) first, and both halves rotated by the same shift
(k // 2 · stride mod L, stride coprime to the half's length L): over 2L slots every trial
takes every serial position exactly once, a Latin square. `trials.csv` lists the first half
then the second, each half in a seeded random order; `rater_order` is computed from it (a
trials.csv made by hand, without mirrored halves, is still read, analysed and rated).
"""
from __future__ import annotations

import csv
import io
import math
import random
import re
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Sequence

from ..errors import BadInput

TRIAL_COLUMNS = ("trial", "left", "right", "sentence")
ORIGINAL = "original"
"""The condition of the face driven by the measured channels."""
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+\-]{0,63}$")


@dataclass(frozen=True)
class Trial:
    """One comparison: the stimulus of `left` beside that of `right`, both saying `sentence`."""

    id: str
    left: str
    right: str
    sentence: str

    @property
    def pair(self) -> tuple[str, str]:
        """The two conditions, sorted (the same for both orders)."""
        return (self.left, self.right) if self.left < self.right else (self.right, self.left)

    @property
    def key(self) -> tuple[tuple[str, str], str]:
        """(pair, sentence): what the two mirrored trials share."""
        return self.pair, self.sentence


def check_condition_name(name: str, where: str | None = None) -> str:
    """A condition name as written in trials.csv; BadInput unless it is a plain short name."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise BadInput(f"condition name {name!r} is not usable: letters, digits, '.', '_', '+' "
                       f"and '-' only, at most 64, starting with a letter or digit", where=where)
    return name


@dataclass
class Design:
    """The trials in file order (first half, then the mirrored second half)."""

    trials: list[Trial]

    def __post_init__(self) -> None:
        self.by_id = {t.id: t for t in self.trials}

    @property
    def half_length(self) -> int:
        return len(self.trials) // 2

    def half(self, k: int) -> list[Trial]:
        """The trials of half k (0 or 1): file order splits them (see `check`)."""
        n = self.half_length
        return self.trials[:n] if k == 0 else self.trials[n:]

    @property
    def mirrored(self) -> bool:
        """Whether the halves are as `make_design` writes them (the second mirrors the first)."""
        try:
            self.check()
        except BadInput:
            return False
        return True

    @property
    def n_slots(self) -> int:
        """Rater slots after which the counterbalancing repeats (2 × half length)."""
        return 2 * max(self.half_length, 1)

    @property
    def conditions(self) -> list[str]:
        seen: dict[str, None] = {}
        for t in self.trials:
            seen.setdefault(t.left)
            seen.setdefault(t.right)
        return sorted(seen)

    @property
    def sentences(self) -> list[str]:
        return list(dict.fromkeys(t.sentence for t in self.trials))

    @property
    def pairs(self) -> list[tuple[str, str]]:
        return sorted({t.pair for t in self.trials})

    def rater_order(self, slot: int) -> list[Trial]:
        """The presentation order for rater slot `slot` (see the module docstring)."""
        n = self.half_length
        if n == 0:
            return list(self.trials)
        k = int(slot) % self.n_slots
        shift = ((k // 2) * _stride(n)) % n
        if not self.mirrored:               # a hand-made trials.csv: rotate the whole list
            m = len(self.trials)
            return _rotate(list(self.trials), (k * _stride(m)) % m)
        first, second = (0, 1) if k % 2 == 0 else (1, 0)
        return _rotate(self.half(first), shift) + _rotate(self.half(second), shift)

    def check(self, file: str | None = None) -> None:
        """BadInput unless the trials form a design: mirrored halves, both orders of each pair."""
        n = self.half_length
        if not self.trials or len(self.trials) != 2 * n:
            raise BadInput("a test needs an even, non-zero number of trials", file=file,
                           hint=f"found {len(self.trials)}")
        first = {(t.left, t.right, t.sentence) for t in self.half(0)}
        for i, t in enumerate(self.half(1), start=n + 2):
            if (t.right, t.left, t.sentence) not in first:
                raise BadInput(f"trial {t.id} has no mirrored trial ({t.right} left, {t.left} "
                               f"right, {t.sentence}) in the first half", file=file,
                               where=f"row {i}", hint="trials.csv was edited; make the test again")


def _rotate(items: list, shift: int) -> list:
    return items[shift:] + items[:shift]


def _stride(n: int) -> int:
    """The integer coprime to n nearest to n·0.618 (spreads successive rotations apart)."""
    if n <= 2:
        return 1
    target = n * (math.sqrt(5) - 1) / 2
    best = min((s for s in range(1, n) if math.gcd(s, n) == 1),
               key=lambda s: (abs(s - target), s))
    return best


def _left_first(i: int, j: int, k: int, flip: bool) -> bool:
    """Whether condition i (< j) is on the left in the first half: a regular tournament."""
    d = (j - i) % k
    base = d < k / 2 or (d == k / 2 and i < k / 2)
    return base != flip


def make_design(conditions: Sequence[str], sentences: Sequence[str], seed: int = 0) -> Design:
    """Both orders of every pair of conditions for every sentence, halves shuffled with `seed`."""
    conds = [check_condition_name(c) for c in conditions]
    if len(conds) < 2:
        raise BadInput(f"an A/B test needs at least two conditions, got {len(conds)}",
                       hint="give two or more models, or one model and --original")
    dup = sorted({c for c in conds if conds.count(c) > 1})
    if dup:
        raise BadInput(f"condition name(s) given twice: {', '.join(dup)}")
    sents = [str(s) for s in sentences]
    if not sents:
        raise BadInput("an A/B test needs at least one sentence")
    if len(set(sents)) != len(sents):
        raise BadInput("a sentence is given twice")
    for s in sents:
        if not s or any(ch in s for ch in ",\"\r\n") or s != s.strip():
            raise BadInput(f"sentence id {s!r} cannot be written to trials.csv")
    rng = random.Random(seed)
    order = conds[:]
    rng.shuffle(order)                      # which condition is which vertex of the tournament
    k = len(order)
    first: list[tuple[str, str, str]] = []
    for s_idx, sent in enumerate(sents):
        for i, j in combinations(range(k), 2):
            a, b = order[i], order[j]
            first.append((a, b, sent) if _left_first(i, j, k, s_idx % 2 == 1) else (b, a, sent))
    second = [(b, a, s) for a, b, s in first]
    rng.shuffle(first)
    rng.shuffle(second)
    n = len(first) + len(second)
    width = len(str(n))
    trials = [Trial(f"t{i + 1:0{width}d}", a, b, s)
              for i, (a, b, s) in enumerate(first + second)]
    return Design(trials)


# ---- trials.csv ------------------------------------------------------------------------------

def trials_csv_text(design: Design) -> str:
    """trials.csv: header `trial,left,right,sentence`, one trial a row, in file order."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRIAL_COLUMNS)
    for t in design.trials:
        w.writerow((t.id, t.left, t.right, t.sentence))
    return buf.getvalue()


def write_trials(design: Design, path: str | Path) -> None:
    """Write trials.csv atomically."""
    from ..fileio import atomic_write_text
    atomic_write_text(path, trials_csv_text(design))


def read_trials(path: str | Path) -> Design:
    """Read and check trials.csv; BadInput naming the row of anything wrong."""
    from .csvcheck import read_table
    rows = read_table(path, TRIAL_COLUMNS, what="trials file")
    trials: list[Trial] = []
    seen: dict[str, int] = {}
    for line, row in rows:
        where = f"row {line}"
        tid = row["trial"]
        if not tid:
            raise BadInput("empty trial id", file=str(path), where=where)
        if tid in seen:
            raise BadInput(f"trial id {tid!r} repeats row {seen[tid]}", file=str(path), where=where)
        seen[tid] = line
        for col in ("left", "right"):
            try:
                check_condition_name(row[col])
            except BadInput as exc:
                raise BadInput(exc.message, file=str(path), where=f"{where}, column {col}") from None
        if row["left"] == row["right"]:
            raise BadInput(f"left and right are the same condition ({row['left']})",
                           file=str(path), where=where)
        if not row["sentence"]:
            raise BadInput("empty sentence", file=str(path), where=where)
        trials.append(Trial(tid, row["left"], row["right"], row["sentence"]))
    if not trials:
        raise BadInput("the trials file has no trials", file=str(path))
    return Design(trials)
