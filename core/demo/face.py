"""Demo face: the 2-D geometry that maps articulation to the six marker positions in pixels."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import MARKERS

REFERENCE_HEIGHT = 720
PX_PER_MM_720 = 2.35
MARKER_RADIUS_720 = 5.0


@dataclass(frozen=True)
class FaceGeometry:
    """Face proportions in mm relative to the nose marker (y down), and the pixel scale."""

    size: tuple[int, int]                 # (width, height) of the image
    px_per_mm: float
    marker_radius: float                  # px
    nose_pos: tuple[float, float] = (0.5, 0.45)   # fraction of (width, height)
    top0: float = 18.5                    # upper-lip marker below the nose, lips at rest
    closed_gap: float = 7.0               # top→bottom marker distance with the lips closed
    upper_lip: float = 6.4                # upper-lip height at the centre (marker in its middle)
    lower_lip: float = 7.6
    upper_share: float = 0.28             # share of the lip opening taken by the upper lip
    chin0: float = 52.0                   # chin marker below the nose, jaw at rest
    half_width: float = 23.0              # mouth half-width at rest
    spread_gain: float = 0.14             # relative widening at full spread
    round_gain: float = 0.24              # relative narrowing at full protrusion
    asym: float = 0.02                    # left/right asymmetry of the corners
    head_shift_720: float = 3.0           # px amplitude of the slow head translation at 720p
    head_rot_deg: float = 1.4
    jitter_720: float = 0.18              # px sd of the per-frame marker jitter at 720p

    @classmethod
    def for_size(cls, size: tuple[int, int]) -> "FaceGeometry":
        """The face scaled to an image of `size` = (width, height)."""
        k = float(size[1]) / REFERENCE_HEIGHT
        return cls(size=(int(size[0]), int(size[1])), px_per_mm=PX_PER_MM_720 * k,
                   marker_radius=MARKER_RADIUS_720 * k)

    @property
    def scale(self) -> float:
        """Image height relative to 720 px."""
        return self.size[1] / REFERENCE_HEIGHT


def relative_markers(artic: np.ndarray, geo: FaceGeometry) -> np.ndarray:
    """(T, 6, 2) marker offsets from the nose in mm (no head motion) for (T, 4) articulation."""
    jaw, ap, prot, spread = (artic[:, i] for i in range(4))
    n = len(jaw)
    rel = np.zeros((n, len(MARKERS), 2))
    top_y = geo.top0 - geo.upper_share * ap
    bottom_y = geo.top0 + geo.closed_gap + (1.0 - geo.upper_share) * ap
    hw = geo.half_width * (1.0 + geo.spread_gain * spread - geo.round_gain * prot) + 0.05 * ap
    corner_y = geo.top0 + 0.5 * geo.closed_gap + 0.42 * (1.0 - geo.upper_share) * ap - 0.6
    idx = {m: i for i, m in enumerate(MARKERS)}
    rel[:, idx["chin"]] = np.stack([0.15 * np.ones(n), geo.chin0 + jaw], axis=1)
    rel[:, idx["top"]] = np.stack([0.1 * np.ones(n), top_y], axis=1)
    rel[:, idx["bottom"]] = np.stack([0.1 + 0.02 * jaw, bottom_y], axis=1)
    rel[:, idx["left"]] = np.stack([-hw * (1.0 + geo.asym), corner_y + 0.3], axis=1)
    rel[:, idx["right"]] = np.stack([hw * (1.0 - geo.asym), corner_y], axis=1)
    return rel


def head_motion(times: np.ndarray, geo: FaceGeometry, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
    """Slow head motion: (T, 2) nose position in px and (T,) roll angle in radians."""
    t = np.asarray(times, dtype=np.float64)
    base = np.array([geo.nose_pos[0] * geo.size[0], geo.nose_pos[1] * geo.size[1]])
    amp = geo.head_shift_720 * geo.scale

    def wander(a: float) -> np.ndarray:
        f = rng.uniform(0.12, 0.6, 2)
        ph = rng.uniform(0, 2 * np.pi, 2)
        w = rng.uniform(0.4, 1.0, 2)
        s = (w[:, None] * np.sin(2 * np.pi * f[:, None] * t[None, :] + ph[:, None])).sum(axis=0)
        return a * s / w.sum()

    nose = base[None, :] + np.stack([wander(amp), wander(0.7 * amp)], axis=1)
    angle = np.deg2rad(wander(geo.head_rot_deg))
    return nose, angle


def markers_from_articulation(artic: np.ndarray, times: np.ndarray, geo: FaceGeometry,
                              rng: np.random.Generator) -> np.ndarray:
    """(T, 6, 2) marker positions in image pixels: face offsets, head roll and shift, jitter."""
    rel = relative_markers(artic, geo) * geo.px_per_mm
    nose, angle = head_motion(times, geo, rng)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x = c * rel[:, :, 0] - s * rel[:, :, 1]
    y = s * rel[:, :, 0] + c * rel[:, :, 1]
    xy = np.stack([x, y], axis=2) + nose[:, None, :]
    xy += rng.normal(0.0, geo.jitter_720 * geo.scale, xy.shape)
    return xy
