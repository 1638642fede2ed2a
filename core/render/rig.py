"""Channels → markers: the six nose-relative marker positions from the seven channels and a rest geometry.

The seven channels fix five marker coordinates directly (top/bottom/chin y, left/right x); the
other five (top/bottom/chin x, the corners' y) are unobserved. `RestGeometry` supplies them,
derived from the data: from a marker track when there is one (medians of the unobserved
coordinates), else from the channels themselves (corners on the lip mid-line, chin x from
`roll`). `width` is fused with the corners' x and `roll` drives the lower lip's eversion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from ..model import CHANNELS, MARKERS, FeatureTrack, MarkerTrack

CHIN_MM = 52.0
"""Nose-to-chin distance at rest of the drawn face, in mm: the scale every face is drawn at."""

_IDX = {m: i for i, m in enumerate(MARKERS)}


@dataclass(frozen=True)
class RestGeometry:
    """What the channels do not observe, in source units (the data's pixels, nose-relative, y down)."""

    px_per_mm: float                 # source pixels per drawn mm (from the rest nose-to-chin distance)
    top_x: float = 0.0
    bottom_x: float = 0.0
    chin_x: float = 0.0
    corner_dy: float = 0.0           # corners' y below the mid-line of top and bottom
    corner_tilt: float = 0.0         # right corner's y minus left corner's y
    eversion0: float = 0.0           # rest value of roll − |chin − bottom| (lip eversion)

    @classmethod
    def from_channels(cls, track: FeatureTrack) -> "RestGeometry":
        """A rest geometry from the channels alone (no marker track known)."""
        v = channel_matrix(track)
        chin_y, bottom_y, roll = v[:, 2], v[:, 1], v[:, 6]
        scale = _scale(chin_y)
        dx = np.sqrt(np.clip(roll ** 2 - (chin_y - bottom_y) ** 2, 0.0, None))
        chin_x = float(np.nanmedian(dx)) if np.isfinite(dx).any() else 0.0
        return cls(px_per_mm=scale, chin_x=chin_x,
                   eversion0=_median(roll - np.hypot(chin_x, chin_y - bottom_y)))

    @classmethod
    def from_markers(cls, markers: MarkerTrack, track: FeatureTrack | None = None) -> "RestGeometry":
        """A rest geometry from a marker track: medians of its unobserved coordinates."""
        missing = [m for m in MARKERS if m not in markers.markers]
        if missing:
            raise BadInput(f"the marker track lacks {', '.join(missing)}",
                           hint=f"a face needs the markers {', '.join(MARKERS)}")
        xy = markers.xy
        rel = xy - xy[:, [markers.marker_index("nose")], :]

        def col(m: str, axis: int) -> np.ndarray:
            return rel[:, markers.marker_index(m), axis]

        mid = 0.5 * (col("top", 1) + col("bottom", 1))
        ly, ry = col("left", 1), col("right", 1)
        chin_x = _median(col("chin", 0))
        bottom_x = _median(col("bottom", 0))
        ev = np.nan
        if track is not None and "roll" in track.channels:
            roll = np.interp(markers.times, track.times, track.channel("roll"))
            ev = _median(roll - np.hypot(chin_x - bottom_x, col("chin", 1) - col("bottom", 1)))
        return cls(px_per_mm=_scale(col("chin", 1)), top_x=_median(col("top", 0)),
                   bottom_x=bottom_x, chin_x=chin_x,
                   corner_dy=_median(0.5 * (ly + ry) - mid), corner_tilt=_median(ry - ly),
                   eversion0=0.0 if not np.isfinite(ev) else ev)

    def to_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


def _median(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=np.float64)
    return float(np.nanmedian(a)) if np.isfinite(a).any() else 0.0


def _scale(chin_y: np.ndarray) -> float:
    c = _median(chin_y)
    if not np.isfinite(c) or c <= 0:
        raise BadInput("cannot tell the face's size: chin_y is not positive (chin below the nose)",
                       hint="channels are nose-relative image coordinates with y pointing down")
    return c / CHIN_MM


def channel_matrix(track: FeatureTrack) -> np.ndarray:
    """(T, 7) the seven channels of METHOD §1 in their order; gaps filled by linear interpolation."""
    missing = [c for c in CHANNELS if c not in track.channels]
    if missing:
        raise BadInput(f"the track lacks the channel(s) {', '.join(missing)}",
                       hint=f"a face is driven by the seven channels {', '.join(CHANNELS)}")
    t = np.asarray(track.times, dtype=np.float64)
    if len(t) == 0:
        raise BadInput("the track has no samples")
    cols = []
    for c in CHANNELS:
        x = np.asarray(track.channel(c), dtype=np.float64)
        ok = np.isfinite(x)
        if not ok.any():
            raise BadInput(f"channel {c} has no finite value", hint="nothing to draw")
        cols.append(x if ok.all() else np.interp(t, t[ok], x[ok]))
    return np.stack(cols, axis=1)


def sample_channels(track: FeatureTrack, times: np.ndarray) -> np.ndarray:
    """(N, 7) the seven channels at `times` (linear; held flat beyond the ends)."""
    v = channel_matrix(track)
    t = np.asarray(track.times, dtype=np.float64)
    return np.stack([np.interp(times, t, v[:, i]) for i in range(v.shape[1])], axis=1)


def markers_from_channels(values: np.ndarray, rest: RestGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6, 2) nose-relative marker positions in drawn mm, and (N,) lower-lip eversion in mm.

    `values` is (N, 7) in CHANNELS order and source units.
    """
    v = np.asarray(values, dtype=np.float64) / rest.px_per_mm
    top_y, bottom_y, chin_y, left_x, right_x, width, roll = (v[:, i] for i in range(7))
    s = 1.0 / rest.px_per_mm
    n = len(v)
    # the corners' x: their spread fused with the width channel (each model predicts both)
    centre = 0.5 * (left_x + right_x)
    half = 0.25 * ((right_x - left_x) + width)
    mid = 0.5 * (top_y + bottom_y) + rest.corner_dy * s
    rel = np.zeros((n, len(MARKERS), 2))
    rel[:, _IDX["top"]] = np.stack([np.full(n, rest.top_x * s), top_y], axis=1)
    rel[:, _IDX["bottom"]] = np.stack([np.full(n, rest.bottom_x * s), bottom_y], axis=1)
    rel[:, _IDX["chin"]] = np.stack([np.full(n, rest.chin_x * s), chin_y], axis=1)
    tilt = 0.5 * rest.corner_tilt * s
    rel[:, _IDX["left"]] = np.stack([centre - half, mid - tilt], axis=1)
    rel[:, _IDX["right"]] = np.stack([centre + half, mid + tilt], axis=1)
    gap = np.hypot((rest.chin_x - rest.bottom_x) * s, chin_y - bottom_y)
    eversion = roll - gap - rest.eversion0 * s
    return rel, eversion


def markers_from_track(markers: MarkerTrack, times: np.ndarray, rest: RestGeometry
                       ) -> np.ndarray:
    """(N, 6, 2) nose-relative marker positions in drawn mm at `times`, from a marker track."""
    idx = [markers.marker_index(m) for m in MARKERS]
    xy = markers.xy[:, idx, :]
    rel = (xy - xy[:, [0], :]) / rest.px_per_mm
    t = np.asarray(markers.times, dtype=np.float64)
    out = np.empty((len(times), len(MARKERS), 2))
    for m in range(len(MARKERS)):
        for a in range(2):
            x = rel[:, m, a]
            ok = np.isfinite(x)
            if not ok.any():
                raise BadInput(f"marker {MARKERS[m]} is never tracked", hint="nothing to draw")
            out[:, m, a] = np.interp(times, t[ok], x[ok])
    return out
