"""Shared by the render tests: a rest face whose jaw and lower lip open over a time span."""
from __future__ import annotations

import numpy as np

from core.model import CHANNELS, FeatureTrack

REST = {"top_y": 29.0, "bottom_y": 42.0, "chin_y": 82.0, "left_x": -37.0, "right_x": 36.0,
        "width": 73.0, "roll": 40.0}


def make_track(duration: float = 2.0, rate: float = 100.0, open_at: tuple[float, float] = (0.8, 1.2),
               amount: float = 14.0) -> FeatureTrack:
    """A rest face whose jaw and lower lip open by `amount` px between the two times."""
    t = np.arange(int(duration * rate) + 1) / rate
    v = np.tile([REST[c] for c in CHANNELS], (len(t), 1)).astype(float)
    on = (t >= open_at[0]) & (t < open_at[1])
    v[on, CHANNELS.index("bottom_y")] += amount
    v[on, CHANNELS.index("chin_y")] += 0.7 * amount
    return FeatureTrack(CHANNELS, t, v)
