"""The thesis protocol (METHOD §6): fixed held-out test list, equal subsets, seeds, id lists."""
from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..errors import BadInput
from ..fileio import atomic_write_text

from ..models.registry import ALGORITHMS, NEW, THESIS

TREE_ALGORITHMS: tuple[str, ...] = THESIS
NEW_ALGORITHMS: tuple[str, ...] = NEW
BASELINES: tuple[str, ...] = ("static", "dtr")
"""Static viseme (flat per phone) and scikit-learn DecisionTreeRegressor."""
PROTOCOLS: dict[str, str] = {
    "thesis": "measured values as they are (the thesis's protocol)",
    "rest-pose": "each utterance, a test one too, minus its own rest pose (mean over its "
                 "leading silence), scaled to the median face size of the training utterances",
}
"""The protocols a final table reports; every table is labelled with one."""
ENSEMBLE_OCCUPANCY: tuple[int, ...] = (1, 2, 4, 8)
"""The occupancy (min_samples_leaf) grid of the forests' CV sweep (widened at an edge)."""

DEFAULT_OCCUPANCY = 5
DEFAULT_IMPROVEMENT = 0.005
DEFAULT_EPS_REL = 0.1
OCCUPANCY_VALUES: tuple[int, ...] = (1, 2, 3, 5, 8, 12, 20, 35, 60)
IMPROVEMENT_VALUES: tuple[float, ...] = (0.0, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.02)
TRAINING_SIZES: tuple[int, ...] = (1, 2, 3, 6, 12)
"""Training-set sizes, in subsets (the last is all of them when 12 subsets are used)."""


@dataclass
class Split:
    """A fixed test list and the rest cut into (near-)equal subsets, from a seed."""

    seed: int
    test_fraction: float
    test: list[str]
    subsets: list[list[str]]
    all_ids: list[str] = field(default_factory=list)

    @property
    def train(self) -> list[str]:
        """Every non-test id (all subsets), sorted."""
        return sorted(i for s in self.subsets for i in s)

    @property
    def n_subsets(self) -> int:
        return len(self.subsets)

    def without(self, k: int) -> list[str]:
        """Training ids of the leave-one-subset-out fold that holds out subset k."""
        return sorted(i for j, s in enumerate(self.subsets) if j != k for i in s)

    def as_dict(self) -> dict:
        return {"seed": self.seed, "test_fraction": self.test_fraction,
                "n_utterances": len(self.all_ids), "n_test": len(self.test),
                "n_train": len(self.train), "n_subsets": self.n_subsets,
                "subset_sizes": [len(s) for s in self.subsets],
                "test": list(self.test), "subsets": [list(s) for s in self.subsets]}


def sentence_key(text: str) -> str:
    """A transcript folded for comparison: case, punctuation and spacing ignored."""
    return " ".join("".join(ch if ch.isalnum() else " " for ch in text.lower()).split())


def repeat_groups(utterances) -> dict[str, str]:
    """Utterance id → group key: utterances reading the same sentence share a key (their
    folded transcript; an utterance without one is a group of its own). corpus.json's texts
    become the transcripts on import, so its repeats (`repeat_of`) land in one group."""
    out = {}
    for u in utterances:
        key = sentence_key(u.recording.transcript or "")
        out[u.recording.id] = f"text:{key}" if key else f"id:{u.recording.id}"
    return out


def make_split(ids: Iterable[str], test_fraction: float = 0.1, n_subsets: int = 12,
               seed: int = 0, groups: dict[str, str] | None = None) -> Split:
    """Hold out round(fraction·N) ids at random (seeded), cut the rest into n_subsets subsets.

    `groups` (id → key, see `repeat_groups`) keeps the ids of one key together: a repeated
    sentence is never on both sides of the split, nor in two subsets. The ids are sorted
    first, so the split depends only on the ids, the groups and the seed. Without repeats it is
    the plain split: the first subsets get one more id when the rest does not divide evenly.
    """
    ids = sorted(set(ids))
    n = len(ids)
    if not 0.0 < test_fraction < 1.0:
        raise BadInput(f"test fraction {test_fraction} is not between 0 and 1")
    n_test = max(1, int(round(test_fraction * n)))
    if n_subsets < 1:
        raise BadInput(f"{n_subsets} subsets: need at least 1")
    if n - n_test < n_subsets:
        raise BadInput(f"{n} utterances leave {n - n_test} for training after holding out "
                       f"{n_test}: too few for {n_subsets} subsets",
                       hint="use fewer subsets or more utterances")
    keys = {i: (groups or {}).get(i, f"id:{i}") for i in ids}
    members: dict[str, list[str]] = {}
    for i in ids:                            # a group sits where its first (sorted) id sits
        members.setdefault(keys[i], []).append(i)
    units = [members[keys[i]] for i in ids if members[keys[i]][0] == i]
    rng = np.random.default_rng(seed)
    order = [units[i] for i in rng.permutation(len(units))]
    test: list[str] = []
    rest: list[list[str]] = []
    for g in order:
        if len(test) < n_test and len(test) + len(g) <= n_test:
            test += g
        else:
            rest.append(g)
    n_rest = sum(len(g) for g in rest)
    if len(rest) < n_subsets:
        raise BadInput(f"{len(rest)} sentence groups left for training: too few for "
                       f"{n_subsets} subsets", hint="use fewer subsets")
    sizes = [len(a) for a in np.array_split(np.arange(n_rest), n_subsets)]
    subsets: list[list[str]] = [[] for _ in range(n_subsets)]
    k = 0
    for j, g in enumerate(rest):
        left = len(rest) - j                 # groups still to place, this one included
        while k < n_subsets - 1 and (len(subsets[k]) >= sizes[k] or
                                     left <= n_subsets - 1 - k) and subsets[k]:
            k += 1
        subsets[k] += g
    return Split(seed, float(test_fraction), sorted(test), [sorted(s) for s in subsets], ids)


def task_seed(base: int, *key) -> int:
    """A deterministic 31-bit seed for one task, independent of the order tasks run in."""
    text = json.dumps([int(base), [str(k) for k in key]])
    return zlib.crc32(text.encode("utf-8")) & 0x7FFFFFFF


def training_groups(n_subsets: int, size: int) -> list[list[int]]:
    """Disjoint groups of `size` consecutive subsets (n_subsets // size of them)."""
    if size < 1 or size > n_subsets:
        return []
    return [list(range(g * size, (g + 1) * size)) for g in range(n_subsets // size)]


def training_sizes(n_subsets: int, sizes: Sequence[int] = TRAINING_SIZES) -> list[int]:
    """The sizes (in subsets) of the curve: those ≤ n_subsets, and always all subsets."""
    out = sorted({s for s in sizes if 1 <= s < n_subsets} | {n_subsets})
    return out


# ---------------------------------------------------------------------------------------------
# id lists

def read_ids(path: str | Path, known: Iterable[str] | None = None) -> list[str]:
    """Ids from a text file, one a line (blank lines and # comments skipped; commas allowed).

    Unknown ids (not in `known`) are a BadInput naming the line; an empty list is one too.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"cannot read the id list: {exc.strerror or exc}", file=str(path)) from exc
    except UnicodeDecodeError as exc:
        raise BadInput("the id list is not UTF-8 text (a binary file?)", file=str(path),
                       where=f"byte {exc.start}", hint="one utterance id per line") from exc
    known_set = set(known) if known is not None else None
    out: list[str] = []
    for ln, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        for tok in (t.strip() for t in line.replace(",", " ").split()):
            if not tok:
                continue
            if known_set is not None and tok not in known_set:
                raise BadInput(f"unknown utterance id {tok!r}", file=str(path), where=f"line {ln}",
                               hint="ids are the file stems of the corpus (see `visemelab info`)")
            if tok not in out:
                out.append(tok)
    if not out:
        raise BadInput("the id list is empty", file=str(path),
                       hint="one utterance id per line")
    return out


def write_ids(path: str | Path, ids: Iterable[str]) -> None:
    """Write ids one a line (atomically)."""
    atomic_write_text(path, "".join(f"{i}\n" for i in ids))
