"""The data model: typed dataclasses that every layer passes around (numpy arrays inside)."""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

MARKERS: tuple[str, ...] = ("nose", "chin", "top", "bottom", "left", "right")
"""The six face markers, in the column order of `<id>.markers.csv`."""

CHANNELS: tuple[str, ...] = ("top_y", "bottom_y", "chin_y", "left_x", "right_x", "width", "roll")
"""The seven feature channels of METHOD §1 (the thesis's TBCLRWr), in this order."""

SILENCE = "sil"
N_POINTS = 10
"""Points per resampled triviseme trajectory (METHOD §3)."""


class PointStatus(IntEnum):
    """Status of one tracked point in one frame."""

    AUTO = 0
    FLAGGED = 1
    CORRECTED = 2
    INTERPOLATED = 3
    MISSING = 4

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, text: str) -> "PointStatus":
        return cls[text.strip().upper()]


@dataclass
class Recording:
    """One utterance: its media (paths relative to the project folder) and basic timing."""

    id: str
    video: str | None = None
    audio: str | None = None
    fps: float = 25.0
    n_frames: int = 0
    duration: float = 0.0
    transcript: str = ""
    source: str = ""          # what it was imported from, e.g. "corpus", "mocha", "haskins", "xrmb"
    frame_size: tuple[int, int] | None = None  # (width, height) of the video, if any


@dataclass
class MarkerTrack:
    """Tracked marker positions: frames × markers × (x, y), with status and confidence per point.

    Missing positions are NaN. `flags` maps (frame, marker index) to the reasons a point was
    flagged; marker index -1 means the whole frame.
    """

    markers: tuple[str, ...]
    times: np.ndarray                       # (F,) seconds
    xy: np.ndarray                          # (F, M, 2) float64 pixels, y down
    status: np.ndarray                      # (F, M) int8 PointStatus
    conf: np.ndarray                        # (F, M) float32 in [0, 1]
    flags: dict[tuple[int, int], list[str]] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.xy.shape[0])

    @classmethod
    def empty(cls, n_frames: int, fps: float, markers: tuple[str, ...] = MARKERS) -> "MarkerTrack":
        """A track of n_frames with every point missing."""
        m = len(markers)
        return cls(markers=tuple(markers), times=np.arange(n_frames) / float(fps),
                   xy=np.full((n_frames, m, 2), np.nan),
                   status=np.full((n_frames, m), PointStatus.MISSING, dtype=np.int8),
                   conf=np.zeros((n_frames, m), dtype=np.float32))

    def copy(self) -> "MarkerTrack":
        return MarkerTrack(self.markers, self.times.copy(), self.xy.copy(), self.status.copy(),
                           self.conf.copy(), {k: list(v) for k, v in self.flags.items()})

    def marker_index(self, name: str) -> int:
        return self.markers.index(name)


@dataclass
class FeatureTrack:
    """Feature channels over time (METHOD §1 or an EMA corpus's own channels); NaN = no data."""

    channels: tuple[str, ...]
    times: np.ndarray                       # (T,) seconds, increasing
    values: np.ndarray                      # (T, C) float64

    def channel(self, name: str) -> np.ndarray:
        return self.values[:, self.channels.index(name)]

    @property
    def end(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


@dataclass
class Interval:
    """One labelled interval of a tier."""

    start: float
    end: float
    label: str

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class Tier:
    """A TextGrid tier kept as read, so tiers the user did not touch are written back unchanged.

    For an interval tier `entries` holds (start, end, label); for a point tier (time, label).
    """

    name: str
    kind: str                               # "interval" or "point"
    entries: list[tuple]
    xmin: float | None = None               # the tier's own domain; None = the TextGrid's
    xmax: float | None = None


@dataclass
class Alignment:
    """Phones (X-SAMPA, silences normalised to `sil`) and words over [xmin, xmax]."""

    phones: list[Interval]
    words: list[Interval] = field(default_factory=list)
    xmin: float = 0.0
    xmax: float = 0.0
    phone_tier: str = "phones"
    word_tier: str = "words"
    other_tiers: list[Tier] = field(default_factory=list)   # in file order, untouched

    def labels(self) -> list[str]:
        return [p.label for p in self.phones]


@dataclass
class Utterance:
    """Everything known about one recording, as passed between importers, store and algorithms."""

    recording: Recording
    alignment: Alignment | None = None
    markers: MarkerTrack | None = None
    features: FeatureTrack | None = None


@dataclass
class Triviseme:
    """One dynamic viseme: a triphone's segment and its 10-point trajectory per channel."""

    utterance: str
    index: int                              # index of the centre phone in the utterance
    left: str
    centre: str
    right: str
    times: tuple[float, float, float, float]  # start of left, start of centre, end of centre, end of right
    traj: np.ndarray                        # (C, N_POINTS) float64

    @property
    def duration(self) -> float:
        return self.times[3] - self.times[0]

    @property
    def triphone(self) -> tuple[str, str, str]:
        return (self.left, self.centre, self.right)


@dataclass
class VisemeDB:
    """The dynamic-viseme database: trivisemes of many utterances over one channel set."""

    channels: tuple[str, ...]
    items: list[Triviseme]

    def __len__(self) -> int:
        return len(self.items)

    def trajectories(self, channel: str | int) -> np.ndarray:
        """(N, N_POINTS) trajectories of one channel."""
        c = channel if isinstance(channel, int) else self.channels.index(channel)
        if not self.items:
            return np.zeros((0, N_POINTS))
        return np.stack([t.traj[c] for t in self.items])

    def triphones(self) -> list[tuple[str, str, str]]:
        return [t.triphone for t in self.items]

    def subset(self, utterance_ids) -> "VisemeDB":
        """The trivisemes of the given utterances only, in database order."""
        keep = set(utterance_ids)
        return VisemeDB(self.channels, [t for t in self.items if t.utterance in keep])

    def utterance_ids(self) -> list[str]:
        seen: dict[str, None] = {}
        for t in self.items:
            seen.setdefault(t.utterance, None)
        return list(seen)
