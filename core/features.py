"""Markers → feature channels (METHOD §1): everything relative to the nose, seven channels."""
from __future__ import annotations

from typing import Callable

import numpy as np

from .errors import BadInput
from .model import CHANNELS, FeatureTrack, MarkerTrack


def _rel(track: MarkerTrack, marker: str, axis: int) -> np.ndarray:
    m = track.marker_index(marker)
    n = track.marker_index("nose")
    return track.xy[:, m, axis] - track.xy[:, n, axis]


def _dist(track: MarkerTrack, a: str, b: str) -> np.ndarray:
    d = track.xy[:, track.marker_index(a)] - track.xy[:, track.marker_index(b)]
    return np.hypot(d[:, 0], d[:, 1])


CHANNEL_DEFINITIONS: dict[str, Callable[[MarkerTrack], np.ndarray]] = {
    "top_y": lambda t: _rel(t, "top", 1),
    "bottom_y": lambda t: _rel(t, "bottom", 1),
    "chin_y": lambda t: _rel(t, "chin", 1),
    "left_x": lambda t: _rel(t, "left", 0),
    "right_x": lambda t: _rel(t, "right", 0),
    "width": lambda t: _dist(t, "left", "right"),
    "roll": lambda t: _dist(t, "bottom", "chin"),
}
"""How each named channel is computed from a marker track; add entries for new channels."""


def features_from_markers(track: MarkerTrack, channels: tuple[str, ...] = CHANNELS) -> FeatureTrack:
    """Compute the feature channels of a marker track; a missing marker gives NaN, never a guess."""
    unknown = [c for c in channels if c not in CHANNEL_DEFINITIONS]
    if unknown:
        raise BadInput(f"unknown channel(s) {unknown}; known: {sorted(CHANNEL_DEFINITIONS)}")
    try:
        cols = [CHANNEL_DEFINITIONS[c](track) for c in channels]
    except ValueError as exc:  # marker missing from the track's marker set
        raise BadInput(f"marker track lacks a marker the channels need: {exc}") from exc
    values = np.stack(cols, axis=1).astype(np.float64) if cols else np.zeros((track.n_frames, 0))
    return FeatureTrack(tuple(channels), np.asarray(track.times, dtype=np.float64), values)
