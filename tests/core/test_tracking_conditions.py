"""The marker tracker on demo conditions it was not tuned on: never confident and wrong."""
from __future__ import annotations

import dataclasses

import numpy as np

from core.demo.conditions import CONDITIONS, Condition, clip_markers, make_clip
from core.demo.render import render_video
from core.model import PointStatus
from core.tracking import track_video
from core.tracking.review import review_frames

TOP, BOTTOM = 2, 3


def _score(video, truth):
    t = track_video(video).track
    err = np.hypot(*(t.xy - truth).transpose(2, 0, 1))
    err = np.where(np.isfinite(err), err, np.inf)
    return t, err


def test_two_markers_on_one_blob_are_never_auto(tmp_path):
    """Collapse: the lower-lip marker runs onto the upper-lip marker's blob and back."""
    cond = Condition("collapse", size=(640, 360))
    _t, xy, _ev = clip_markers(cond, n_frames=40)
    xy = xy.copy()
    k = np.clip(1.0 - np.abs(np.arange(40) - 22) / 6.0, 0.0, 1.0)   # frames 17-27, peak at 22
    xy[:, BOTTOM] = xy[:, BOTTOM] + k[:, None] * (xy[:, TOP] - xy[:, BOTTOM])
    video = tmp_path / "collapse.avi"
    render_video(xy, (640, 360), 25.0, video, "MJPG", seed=1)
    track, err = _score(video, xy)
    merged = np.flatnonzero(np.hypot(*(xy[:, TOP] - xy[:, BOTTOM]).T) < 3.0)
    assert len(merged) >= 3
    for f in merged:
        both_auto = (track.status[f, [TOP, BOTTOM]] == PointStatus.AUTO).all()
        assert not both_auto, f"frame {f}: two markers on one blob, both auto"
        assert review_frames(track)[f]
    # the reason is shown where the two blobs meet (on the frames they are one blob, the
    # lower-lip marker may instead be missing: it is not placed on the other marker's blob)
    touching = np.flatnonzero(np.hypot(*(xy[:, TOP] - xy[:, BOTTOM]).T) < 2 * 2.5)
    assert any("collapse" in track.flags.get((int(f), m), []) for f in touching
               for m in (TOP, BOTTOM))
    # never confident and wrong, and every frame > 3 px off is in the review queue
    assert not ((track.status == PointStatus.AUTO) & (err > 3.0)).any()
    bad = err.max(axis=1) > 3.0
    assert review_frames(track)[bad].all()
    # after the merge the two markers are told apart again
    assert np.nanmax(err[32:, [TOP, BOTTOM]]) < 1.0


def test_bright_teeth_open_mouth_is_never_confident_and_wrong(tmp_path):
    base = next(c for c in CONDITIONS if c.name == "teeth-open-wide")
    for seed in (0, 1):
        cond = dataclasses.replace(base, size=(960, 540), seed=seed)
        video, xy, _ev = make_clip(cond, tmp_path / str(seed), n_frames=50)
        track, err = _score(video, xy)
        assert not ((track.status == PointStatus.AUTO) & (err > 3.0)).any()
        bad = err.max(axis=1) > 3.0
        assert review_frames(track)[bad].all()
        assert np.median(err[np.isfinite(err)]) < 0.15
