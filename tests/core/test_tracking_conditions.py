"""The marker tracker on demo conditions it was not tuned on: never confident and wrong."""
from __future__ import annotations

import dataclasses

import numpy as np

from core.demo.conditions import CONDITIONS, Condition, clip_markers, make_clip
from core.demo.render import render_video
from core.model import MARKERS, PointStatus
from core.tracking import track_video
from core.tracking.review import point_reasons, review_frames, review_points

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


def _covered(events, shape):
    """(F, 6) masks: the marker each finger was put on (hidden), every marker a finger touches."""
    hidden = np.zeros(shape, bool)
    touched = np.zeros(shape, bool)
    for ev in events["occlusions"]:
        hidden[ev["frames"], MARKERS.index(ev["marker"])] = True
    for f, m in events["covered"]:
        touched[f, MARKERS.index(m)] = True
    return hidden, touched


def test_a_finger_hides_its_marker_and_flags_nothing_else(tmp_path):
    """Fingers over the lip and corner markers: the hidden marker is missing or interpolated
    (in the review queue) on every frame of the finger, never placed on the finger's edge, and
    the frames without a finger are not flagged because of it."""
    base = next(c for c in CONDITIONS if c.name == "fingers")
    placed_under_finger = clean_flagged = clean = 0
    for seed in (0, 1, 2):
        cond = dataclasses.replace(base, size=(640, 360), seed=seed)
        video, xy, events = make_clip(cond, tmp_path / str(seed), n_frames=50)
        track, err = _score(video, xy)
        hidden, touched = _covered(events, err.shape)
        assert hidden.sum() == 12 and (touched & ~hidden).any()   # a finger covers a neighbour
        st = track.status
        in_queue = review_points(track)
        # the covered marker: never placed, always in the queue, with a reason
        assert np.isin(st[hidden], (PointStatus.MISSING, PointStatus.INTERPOLATED)).all()
        assert in_queue[hidden].all()
        for f, m in zip(*np.nonzero(hidden)):
            assert point_reasons(track, int(f), int(m))
        # a touched neighbour is placed only where it really is (not on the finger's edge)
        placed = np.isin(st, (PointStatus.AUTO, PointStatus.FLAGGED))
        placed_under_finger += int((touched & placed & (err > 1.5)).sum())
        # never confident and wrong; every frame more than 3 px off is in the queue
        assert not ((st == PointStatus.AUTO) & (err > 3.0)).any()
        assert review_frames(track)[err.max(axis=1) > 3.0].all()
        # frames no finger touches, all points within 1 px: not in the queue
        good = (err.max(axis=1) <= 1.0) & ~touched.any(axis=1)
        clean += int(good.sum())
        clean_flagged += int((good & review_frames(track)).sum())
    assert placed_under_finger == 0
    assert clean > 100 and clean_flagged == 0


def test_overexposed_face_is_tracked(tmp_path):
    """Gain 1.35: the skin is near white and the markers clip at 255, a dozen grey levels above
    it. The detector's threshold follows the headroom the surround leaves, so the face is found
    and tracked, accurately and without a flood of flags."""
    base = next(c for c in CONDITIONS if c.name == "bright-gain")
    assert base.gain >= 1.35
    for seed in (0, 1):                  # at 720p, the condition's size (its markers are 5 px)
        cond = dataclasses.replace(base, seed=seed)
        video, xy, _ev = make_clip(cond, tmp_path / str(seed), n_frames=40)
        track, err = _score(video, xy)
        assert np.median(err) < 0.15
        assert np.percentile(err, 99) < 1.0
        assert not ((track.status == PointStatus.AUTO) & (err > 3.0)).any()
        assert review_frames(track).mean() <= 0.05


def test_a_hidden_marker_does_not_jump_onto_a_lip_glint(tmp_path):
    """Fingers and marker-like glints on the lips together: while a finger hides a lip marker,
    the glint beside it (seen there while the marker was visible) is not taken for it."""
    for seed in (0, 1, 2):
        cond = Condition("fingers-glints", occlusions=3, speculars=0.95, round_glints=True,
                         seed=seed)
        video, xy, events = make_clip(cond, tmp_path / str(seed), n_frames=50)
        track, err = _score(video, xy)
        hidden, _touched = _covered(events, err.shape)
        assert np.isin(track.status[hidden], (PointStatus.MISSING,
                                              PointStatus.INTERPOLATED)).all()
        assert not ((track.status == PointStatus.AUTO) & (err > 3.0)).any()
        assert review_frames(track)[err.max(axis=1) > 3.0].all()
