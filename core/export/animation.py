"""Shape-key values per animation frame: a feature track resampled to the frame rate, then mapped."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from ..model import FeatureTrack
from .shapekeys import ShapeKeyMap

DECIMALS = 6
"""Values (and times) are rounded once, here, so that every writer writes the same numbers."""


@dataclass
class Animation:
    """Shape-key values at frames `frame_start + round(time · fps)`; NaN = no keyframe there."""

    fps: float
    frame_start: int
    frames: np.ndarray          # (N,) int64, consecutive
    times: np.ndarray           # (N,) seconds, (frame - frame_start) / fps
    names: tuple[str, ...]
    values: np.ndarray          # (N, K) in each key's clamp range, rounded to DECIMALS

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]

    def keyframes(self) -> dict[str, list[list]]:
        """{key name: [[frame, value], ...]} skipping frames without data."""
        out: dict[str, list[list]] = {}
        for j, name in enumerate(self.names):
            col = self.values[:, j]
            ok = np.isfinite(col)
            out[name] = [[int(f), float(v)] for f, v in zip(self.frames[ok], col[ok])]
        return out

    def document(self) -> dict:
        """The keyframe JSON document (also embedded in the Blender script)."""
        return {"fps": _num(self.fps), "frame_start": int(self.frame_start),
                "frame_end": int(self.frames[-1]) if len(self.frames) else int(self.frame_start),
                "keys": self.keyframes()}


def _num(x: float):
    """An integral float as int (25.0 → 25), else the float."""
    return int(x) if float(x).is_integer() else float(x)


def check_fps(fps: float) -> float:
    f = float(fps)
    if not (math.isfinite(f) and 0.0 < f <= 1000.0):
        raise BadInput(f"animation rate must be in (0, 1000] frames per second, got {fps!r}",
                       where="fps")
    return f


def resample(track: FeatureTrack, times: np.ndarray) -> FeatureTrack:
    """The track linearly interpolated at `times` (inside its span); NaN next to a gap stays NaN."""
    t0 = np.asarray(track.times, dtype=np.float64)
    v = np.asarray(track.values, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if len(t0) == 1:
        return FeatureTrack(track.channels, t, np.repeat(v[:1], len(t), axis=0))
    i = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(t0) - 2)
    f = np.clip((t - t0[i]) / (t0[i + 1] - t0[i]), 0.0, 1.0)[:, None]
    out = v[i] * (1.0 - f) + v[i + 1] * f
    # exactly on a sample: take it as is, even when its neighbour is missing
    out = np.where(f < 1e-9, v[i], np.where(f > 1.0 - 1e-9, v[i + 1], out))
    return FeatureTrack(track.channels, t, out)


def frame_grid(start: float, end: float, fps: float) -> np.ndarray:
    """(N,) whole frame numbers (0-based, in seconds·fps) that lie within [start, end]."""
    a = math.ceil(start * fps - 1e-6)
    b = math.floor(end * fps + 1e-6)
    if b < a:
        raise BadInput(f"the track ({start:.3f}-{end:.3f} s) is shorter than one frame at "
                       f"{fps:g} fps")
    return np.arange(a, b + 1, dtype=np.int64)


def animate(track: FeatureTrack, skmap: ShapeKeyMap, fps: float = 25.0,
            frame_start: int = 1) -> Animation:
    """Shape-key values per frame: resample the track to `fps` frames, then apply the map.

    Frame `frame_start` is time 0 (where the audio starts), so frame = frame_start + t·fps.
    """
    fps = check_fps(fps)
    if len(track.times) == 0:
        raise BadInput("the feature track is empty: nothing to export")
    skmap.check_channels(track.channels)
    n = frame_grid(float(track.times[0]), float(track.times[-1]), fps)
    times = n / fps
    same = len(times) == len(track.times) and np.allclose(times, track.times, atol=1e-6)
    src = FeatureTrack(track.channels, times, np.asarray(track.values, dtype=np.float64)) \
        if same else resample(track, times)
    _, keys = skmap.apply(src)
    values = np.stack([keys[name] for name in skmap.names], axis=1)
    return Animation(fps, int(frame_start), n + int(frame_start), np.round(times, DECIMALS),
                     skmap.names, np.round(values, DECIMALS))
