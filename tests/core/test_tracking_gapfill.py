"""interpolate_gaps: the shape fill (a marker predicted from the markers seen beside it) and
its fall-backs to the temporal fill."""
from __future__ import annotations

import numpy as np

from core.model import MarkerTrack, PointStatus
from core.tracking import interpolate_gaps
from core.tracking.engine import MIN_SHAPE_FRAMES, natural_cubic

NOSE, CHIN, TOP, BOTTOM, LEFT, RIGHT = range(6)


def _face(n: int = 90, seed: int = 0) -> np.ndarray:
    """(n, 6, 2) positions: head motion, a fast jaw (chin and lower lip move rigidly
    together), an upper lip and lip corners with motions of their own, 0.02 px noise."""
    t = np.arange(n, dtype=np.float64)
    head = np.column_stack([300 + 6 * np.sin(0.05 * t), 200 + 4 * np.sin(0.07 * t + 1)])
    jaw = 9 * np.sin(0.6 * t)                                 # several px per frame
    lip = 2 * np.sin(0.23 * t + 0.5)
    wide = 3 * np.sin(0.17 * t + 2)
    off = np.zeros((n, 6, 2))
    off[:, CHIN] = np.column_stack([np.zeros(n), 90 + jaw])
    off[:, BOTTOM] = off[:, CHIN] + (0.0, -35.0)              # rigid with the chin
    off[:, TOP] = np.column_stack([np.zeros(n), 40 + lip])
    off[:, LEFT] = np.column_stack([-28 - wide, 48 + 0.3 * jaw])
    off[:, RIGHT] = np.column_stack([28 + wide, 48 + 0.3 * jaw])
    rng = np.random.default_rng(seed)
    return head[:, None] + off + rng.normal(0, 0.02, off.shape)


def _track(xy: np.ndarray) -> MarkerTrack:
    tr = MarkerTrack.empty(len(xy), 25.0)
    tr.xy[:] = xy
    tr.status[:] = PointStatus.AUTO
    return tr


def _hide(tr: MarkerTrack, frames, m: int) -> None:
    tr.xy[frames, m] = np.nan
    tr.status[frames, m] = PointStatus.MISSING


def _temporal(xy: np.ndarray, m: int, a: int, b: int) -> np.ndarray:
    """Today's temporal fill of frames a..b-1: a natural cubic through 3 known points a side."""
    xs = np.r_[a - 3:a, b:b + 3]
    return natural_cubic(xs, xy[xs, m], np.arange(a, b))


def test_a_marker_moving_with_another_is_filled_from_it():
    truth = _face()
    tr = _track(truth)
    gap = np.arange(33, 39)                                   # the jaw's turn, mid-motion
    _hide(tr, gap, BOTTOM)
    tr.flags[(35, BOTTOM)] = ["occlusion"]
    out = interpolate_gaps(tr, max_gap=8)
    shape_err = np.hypot(*(out.xy[gap, BOTTOM] - truth[gap, BOTTOM]).T)
    time_err = np.hypot(*(_temporal(tr.xy, BOTTOM, 33, 39) - truth[gap, BOTTOM]).T)
    assert time_err.max() > 3.0                               # the cubic in time is far off
    assert shape_err.max() < 0.2
    assert (out.status[gap, BOTTOM] == PointStatus.INTERPOLATED).all()   # still in the queue
    assert out.flags[(35, BOTTOM)] == ["occlusion"] and out.flags[(33, BOTTOM)] == ["missing"]
    others = [m for m in range(6) if m != BOTTOM]
    assert np.array_equal(out.xy[:, others], tr.xy[:, others])


def test_too_few_co_visible_frames_fall_back_to_the_temporal_fill():
    truth = _face()
    tr = _track(truth)
    seen = np.arange(25, 47)                                  # the others only near the gap
    for m in (NOSE, CHIN, TOP, LEFT, RIGHT):
        _hide(tr, np.setdiff1d(np.arange(len(truth)), seen), m)
    gap = np.arange(33, 39)
    _hide(tr, gap, BOTTOM)
    assert len(seen) - len(gap) < MIN_SHAPE_FRAMES
    out = interpolate_gaps(tr, frames=gap, max_gap=8)
    assert np.allclose(out.xy[gap, BOTTOM], _temporal(tr.xy, BOTTOM, 33, 39))
    assert (out.status[gap, BOTTOM] == PointStatus.INTERPOLATED).all()


def test_a_marker_moving_on_its_own_keeps_the_temporal_fill():
    truth = _face()
    t = np.arange(len(truth), dtype=np.float64)
    rng = np.random.default_rng(3)
    truth[:, TOP] = (310 + 0.5 * t + 3 * np.sin(0.05 * t))[:, None] * (1, 0) \
        + (0, 150) + rng.normal(0, 0.3, (len(t), 2))          # smooth, unrelated to the face
    tr = _track(truth)
    gap = np.arange(50, 54)
    _hide(tr, gap, TOP)
    out = interpolate_gaps(tr, max_gap=8)
    assert np.allclose(out.xy[gap, TOP], _temporal(tr.xy, TOP, 50, 54))   # validation chose time


def test_corrected_points_are_never_changed_and_anchor_the_shape_fill():
    truth = _face()
    tr = _track(truth)
    tr.xy[32, BOTTOM] = truth[32, BOTTOM] + (0.4, -0.3)       # a person's correction
    tr.status[32, BOTTOM] = PointStatus.CORRECTED
    tr.xy[35, CHIN] = truth[35, CHIN] + (0.2, 0.1)            # one of the predictors, corrected
    tr.status[35, CHIN] = PointStatus.CORRECTED
    tr.xy[33:39, BOTTOM] += (0.0, 15.0)                        # wrong and flagged
    tr.status[33:39, BOTTOM] = PointStatus.FLAGGED
    tr.flags.update({(f, BOTTOM): ["jump"] for f in range(33, 39)})
    kept = interpolate_gaps(tr)                                # whole track: flagged are kept
    assert np.array_equal(kept.xy, tr.xy) and np.array_equal(kept.status, tr.status)
    out = interpolate_gaps(tr, frames=range(30, 40))           # chosen frames: replaced
    assert (out.status[33:39, BOTTOM] == PointStatus.INTERPOLATED).all()
    assert np.abs(out.xy[33:39, BOTTOM] - truth[33:39, BOTTOM]).max() < 0.6
    for f, m in ((32, BOTTOM), (35, CHIN)):
        assert out.status[f, m] == PointStatus.CORRECTED
        assert np.array_equal(out.xy[f, m], tr.xy[f, m])
    assert out.flags[(34, BOTTOM)] == ["jump"]
