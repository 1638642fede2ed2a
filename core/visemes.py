"""Dynamic visemes (METHOD §3): triphones, overlapping 3-phone segments, 10-point resampling."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .errors import BadInput
from .jobs import Job
from .model import N_POINTS, SILENCE, FeatureTrack, Interval, Triviseme, Utterance, VisemeDB


@dataclass
class Triphone:
    """A centre phone with its neighbours; edge neighbours are zero-length `sil`."""

    index: int
    left: Interval
    centre: Interval
    right: Interval

    @property
    def labels(self) -> tuple[str, str, str]:
        return (self.left.label, self.centre.label, self.right.label)

    @property
    def times(self) -> tuple[float, float, float, float]:
        return (self.left.start, self.centre.start, self.centre.end, self.right.end)


def triphones(phones: Sequence[Interval]) -> list[Triphone]:
    """One triphone per phone; the missing neighbour at each edge is `sil` with zero length."""
    out = []
    n = len(phones)
    for i, p in enumerate(phones):
        left = phones[i - 1] if i > 0 else Interval(p.start, p.start, SILENCE)
        right = phones[i + 1] if i < n - 1 else Interval(p.end, p.end, SILENCE)
        out.append(Triphone(i, left, p, right))
    return out


def sample_instants(start: float, end: float, n: int = N_POINTS) -> np.ndarray:
    """n instants evenly spaced from start to end, both included."""
    return np.linspace(start, end, n)


def resample_segment(track: FeatureTrack, start: float, end: float, tolerance: float,
                     n: int = N_POINTS) -> np.ndarray | None:
    """(C, n) trajectory of every channel over [start, end], or None if data is missing there.

    Linear interpolation of the frame samples. Instants up to `tolerance` beyond the track's
    ends take the edge value; further out, or touching a NaN sample, the segment is rejected.
    """
    t = track.times
    if len(t) == 0 or start < t[0] - tolerance or end > t[-1] + tolerance:
        return None
    lo = max(int(np.searchsorted(t, start, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, end, side="left")) + 1, len(t))
    if np.isnan(track.values[lo:hi]).any():
        return None
    inst = sample_instants(start, end, n)
    return np.stack([np.interp(inst, t, track.values[:, c]) for c in range(track.values.shape[1])])


@dataclass
class BuildReport:
    """What building the database did: counts, and every left-out segment with its reason."""

    n_utterances: int = 0
    n_phones: int = 0
    n_trivisemes: int = 0
    skipped_missing_data: int = 0
    skipped_past_end: int = 0
    utterances_without_data: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def segment_utterance(utt_id: str, phones: Sequence[Interval], track: FeatureTrack,
                      report: BuildReport | None = None, fps: float | None = None
                      ) -> list[Triviseme]:
    """Cut one utterance into trivisemes; left-out segments are counted in the report."""
    report = report if report is not None else BuildReport()
    if fps is None:
        fps = 1.0 / float(np.median(np.diff(track.times))) if len(track.times) > 1 else 25.0
    tol = 1.5 / fps
    out = []
    for tp in triphones(phones):
        start, _, _, end = tp.times
        traj = resample_segment(track, start, end, tol)
        if traj is None:
            past = len(track.times) == 0 or end > track.times[-1] + tol or start < track.times[0] - tol
            if past:
                report.skipped_past_end += 1
                report.problems.append(f"{utt_id}: {tp.centre.label} at {tp.centre.start:.3f}-"
                                       f"{tp.centre.end:.3f} s: segment runs past the end of the "
                                       f"track ({track.end:.3f} s); left out")
            else:
                report.skipped_missing_data += 1
                report.problems.append(f"{utt_id}: {tp.centre.label} at {tp.centre.start:.3f}-"
                                       f"{tp.centre.end:.3f} s: missing samples in the track; left out")
            continue
        out.append(Triviseme(utt_id, tp.index, *tp.labels, times=tp.times, traj=traj))
    return out


def build_database(utterances: Iterable[Utterance], channels: tuple[str, ...] | None = None,
                   job: Job | None = None) -> tuple[VisemeDB, BuildReport]:
    """Build the viseme database from utterances that have an alignment and a feature track."""
    utts = list(utterances)
    job = job or Job()
    report = BuildReport()
    items: list[Triviseme] = []
    chosen = channels
    for k, u in enumerate(utts):
        job.step(k, len(utts), f"segmenting {u.recording.id}")
        if u.alignment is None or u.features is None:
            report.utterances_without_data.append(u.recording.id)
            continue
        track = u.features
        if chosen is None:
            chosen = track.channels
        missing = [c for c in chosen if c not in track.channels]
        if missing:
            raise BadInput(f"feature track lacks channel(s) {missing}", file=u.recording.id)
        if track.channels != tuple(chosen):
            idx = [track.channels.index(c) for c in chosen]
            track = FeatureTrack(tuple(chosen), track.times, track.values[:, idx])
        report.n_utterances += 1
        report.n_phones += len(u.alignment.phones)
        items.extend(segment_utterance(u.recording.id, u.alignment.phones, track, report,
                                       fps=u.recording.fps or None))
    job.step(len(utts), len(utts), "database built")
    report.n_trivisemes = len(items)
    return VisemeDB(tuple(chosen or ()), items), report


@dataclass
class Coverage:
    """How well the database covers the phone inventory and its contexts."""

    phone_counts: dict[str, int]
    triphone_counts: dict[str, int]           # "l-c+r" → count
    unseen_phones: list[str]                  # inventory phones never seen as a centre
    unseen_left_contexts: dict[str, list[str]]   # centre → inventory phones never seen on its left
    unseen_right_contexts: dict[str, list[str]]

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def triphone_key(l: str, c: str, r: str) -> str:
    """HTK-style name of a triphone, `l-c+r`."""
    return f"{l}-{c}+{r}"


def coverage(db: VisemeDB, inventory: Sequence[str]) -> Coverage:
    """Counts per phone and per triphone, and which phones and contexts are missing."""
    pc = Counter(t.centre for t in db.items)
    tc = Counter(triphone_key(*t.triphone) for t in db.items)
    lefts: dict[str, set[str]] = {}
    rights: dict[str, set[str]] = {}
    for t in db.items:
        lefts.setdefault(t.centre, set()).add(t.left)
        rights.setdefault(t.centre, set()).add(t.right)
    inv = sorted(set(inventory))
    return Coverage(
        phone_counts=dict(sorted(pc.items())),
        triphone_counts=dict(sorted(tc.items())),
        unseen_phones=[p for p in inv if p not in pc],
        unseen_left_contexts={c: [p for p in inv if p not in lefts[c]] for c in sorted(lefts)},
        unseen_right_contexts={c: [p for p in inv if p not in rights[c]] for c in sorted(rights)},
    )
