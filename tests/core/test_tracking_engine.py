"""track_video / retrack / interpolate_gaps against ground truth (vtl-speaker-a) and edge cases."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.errors import BadInput
from core.model import MARKERS, MarkerTrack, PointStatus
from core.tracking import interpolate_gaps, retrack, track_video
from core.tracking.qc import flagged_frames


REPO = Path(__file__).resolve().parents[2]


def _eval_module():
    spec = importlib.util.spec_from_file_location("eval_tracking",
                                                  REPO / "benchmarks" / "eval_tracking.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _truth(vtl_dir, vid):
    return _eval_module().read_truth(vtl_dir / f"{vid}.markers.csv")


# A_s1_0058: the nose marker is occluded by a finger (frames 13-16); A_s1_0000 has a lighting
# flicker; A_s1_0014 opens the mouth wide (corner markers next to the dark mouth, teeth).
EVAL_IDS = ["A_s1_0000", "A_s1_0014", "A_s1_0021", "A_s1_0058"]


def test_accuracy_and_flags_meet_the_targets(vtl_dir):
    ev = _eval_module()
    events = [json.loads((vtl_dir / f"{i}.events.json").read_text()) for i in EVAL_IDS]
    assert sum(len(e["occlusions"]) for e in events) >= 1
    rows, tot = ev.evaluate([vtl_dir / f"{i}.mp4" for i in EVAL_IDS])
    assert tot["median_px"] <= 0.3
    assert tot["p99_px"] <= 1.5
    assert tot["recall"] == 1.0                      # every frame > 3 px off is flagged
    assert tot["status_flag_rate"] <= 0.02           # clean frames with a flagged point
    # Clean frames in the review queue: at most 2 % on the videos with no occlusion. On the
    # occluded one (A_s1_0058, 6 of 59 frames), frames whose hidden marker was filled within
    # 1 px add to them: a point that was not observed stays in the queue.
    free = [r for r in rows if not r["occlusions"]]
    assert sum(r["good_flagged"] for r in free) <= 0.02 * sum(r["good_frames"] for r in free)
    for r in rows:
        assert r["good_flagged"] <= r["good_status_flagged"] + r["good_unobserved"]
    assert tot["occlusion_events"] == tot["occlusion_events_flagged"] >= 1
    for r in rows:
        for o in r["occlusions"]:                    # occluded marker: flagged, then filled
            assert "occlusion" in o["reasons"] or "missing" in o["reasons"]
            assert set(o["status"]) <= {int(PointStatus.FLAGGED), int(PointStatus.INTERPOLATED),
                                        int(PointStatus.MISSING)}


def test_report_and_times(vtl_dir):
    res = track_video(vtl_dir / "A_s1_0058.mp4")
    rep = res.report
    assert rep.frames_read == rep.frames_total == res.track.n_frames == 59
    assert rep.stopped_at is None and rep.init == "auto"
    assert rep.times_source == "container"
    assert np.allclose(res.track.times, np.arange(59) / 25.0)
    assert rep.flags_by_reason.get("occlusion", 0) >= 4
    assert rep.flagged_frames == int(flagged_frames(res.track).sum())


def test_manual_start_and_a_range(vtl_dir):
    truth = _truth(vtl_dir, "A_s1_0021")
    init = {m: tuple(truth[10, i] + 1.5) for i, m in enumerate(MARKERS)}   # a bit off: snapped
    res = track_video(vtl_dir / "A_s1_0021.mp4", init=init, start=10, end=30)
    tr = res.track
    assert res.report.init == "manual" and (res.report.start, res.report.end) == (10, 30)
    assert (tr.status[:10] == PointStatus.MISSING).all()
    assert (tr.status[30:] == PointStatus.MISSING).all()
    err = np.hypot(*(tr.xy[10:30] - truth[10:30]).transpose(2, 0, 1))
    assert np.median(err) < 0.3 and err.max() < 1.5


def test_correction_resumes_tracking_and_is_never_overwritten(vtl_dir):
    video = vtl_dir / "A_s1_0030.mp4"
    truth = _truth(vtl_dir, "A_s1_0030")
    good = track_video(video).track
    top = MARKERS.index("top")
    bottom = MARKERS.index("bottom")
    # the tracker "went wrong" from frame 20 on: the top point sits 7 px low (on the teeth)
    wrong = good.copy()
    wrong.xy[20:, top, 1] += 7.0
    # a person corrects frame 20, and also (deliberately 0.6 px off) the bottom lip on frame 35
    fixed = wrong.copy()
    fixed.xy[20, top] = truth[20, top]
    fixed.status[20, top] = PointStatus.CORRECTED
    fixed.xy[35, bottom] = truth[35, bottom] + (0.6, 0.0)
    fixed.status[35, bottom] = PointStatus.CORRECTED
    out = retrack(video, fixed, 20, direction="forward")
    # the corrections are untouched
    assert np.array_equal(out.xy[20, top], truth[20, top])
    assert np.array_equal(out.xy[35, bottom], truth[35, bottom] + (0.6, 0.0))
    assert out.status[20, top] == out.status[35, bottom] == PointStatus.CORRECTED
    # the wrong point is tracked again from the correction on
    err = np.hypot(*(out.xy[21:, top] - truth[21:, top]).T)
    assert err.max() < 1.0 and np.median(err) < 0.3
    # frames before the correction are left as they were
    assert np.array_equal(out.xy[:20], fixed.xy[:20], equal_nan=True)
    # the input track is not modified
    assert np.array_equal(fixed.xy[25, top], wrong.xy[25, top])


def test_backward_retrack(vtl_dir):
    video = vtl_dir / "A_s1_0030.mp4"
    truth = _truth(vtl_dir, "A_s1_0030")
    good = track_video(video).track
    left = MARKERS.index("left")
    wrong = good.copy()
    wrong.xy[:25, left, 0] -= 6.0
    wrong.xy[25, left] = truth[25, left]
    wrong.status[25, left] = PointStatus.CORRECTED
    out = retrack(video, wrong, 25, direction="backward")
    err = np.hypot(*(out.xy[:25, left] - truth[:25, left]).T)
    assert err.max() < 1.0
    assert np.array_equal(out.xy[25:], wrong.xy[25:], equal_nan=True)


def test_interpolate_gaps():
    tr = MarkerTrack.empty(20, 25.0)
    t = np.arange(20.0)
    tr.xy[:, :, 0] = 100 + 2 * t[:, None]
    tr.xy[:, :, 1] = 50 + 0.1 * t[:, None] ** 2
    tr.status[:] = PointStatus.AUTO
    truth = tr.xy.copy()
    tr.xy[5:9, 2] = np.nan                       # an interior gap
    tr.status[5:9, 2] = PointStatus.MISSING
    tr.flags[(6, 2)] = ["occlusion"]
    tr.xy[:3, 4] = np.nan                        # a gap at the start: nothing to anchor it
    tr.status[:3, 4] = PointStatus.MISSING
    tr.xy[10:19, 0] = np.nan                     # a long gap
    tr.status[10:19, 0] = PointStatus.MISSING
    out = interpolate_gaps(tr, max_gap=6)
    assert (out.status[5:9, 2] == PointStatus.INTERPOLATED).all()
    assert np.abs(out.xy[5:9, 2] - truth[5:9, 2]).max() < 0.05      # smooth motion: cubic
    assert out.flags[(6, 2)] == ["occlusion"] and out.flags[(5, 2)] == ["missing"]
    assert (out.status[:3, 4] == PointStatus.MISSING).all()
    assert (out.status[10:19, 0] == PointStatus.MISSING).all()       # longer than max_gap
    assert (tr.status[5:9, 2] == PointStatus.MISSING).all()          # input unchanged
    only = interpolate_gaps(tr, frames=[12])                          # just the gap at 12
    assert (only.status[10:19, 0] == PointStatus.INTERPOLATED).all()
    assert (only.status[5:9, 2] == PointStatus.MISSING).all()


def test_interpolating_chosen_frames_replaces_flagged_points_but_not_corrections():
    tr = MarkerTrack.empty(12, 25.0)
    tr.xy[:, :, 0] = 10.0 * np.arange(12)[:, None]
    tr.xy[:, :, 1] = 5.0
    tr.status[:] = PointStatus.AUTO
    tr.xy[4:8, 1, 1] = 40.0                       # four wrong, flagged points
    tr.status[4:8, 1] = PointStatus.FLAGGED
    tr.flags.update({(f, 1): ["jump"] for f in range(4, 8)})
    tr.xy[6, 1] = (61.0, 5.5)                     # ... one of them corrected by hand
    tr.status[6, 1] = PointStatus.CORRECTED
    auto = interpolate_gaps(tr)                   # whole track: flagged points are kept
    assert (auto.status[4:8, 1] == tr.status[4:8, 1]).all()
    out = interpolate_gaps(tr, frames=range(4, 8))
    assert out.status[[4, 5, 7], 1].tolist() == [PointStatus.INTERPOLATED] * 3
    assert np.allclose(out.xy[[4, 5], 1, 0], [40.0, 50.0], atol=1.0)   # the correction anchors
    assert np.abs(out.xy[[4, 5, 7], 1, 1] - 5.0).max() < 0.6
    assert out.status[6, 1] == PointStatus.CORRECTED and tuple(out.xy[6, 1]) == (61.0, 5.5)
    assert out.flags[(4, 1)] == ["jump"]


def test_truncated_video_is_tracked_to_its_last_frame(vtl_dir, tmp_path):
    cap = cv2.VideoCapture(str(vtl_dir / "A_s1_0000.mp4"))
    avi = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(avi), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
    w.set(cv2.VIDEOWRITER_PROP_QUALITY, 95)
    for _ in range(40):
        w.write(cap.read()[1])
    w.release()
    data = avi.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    res = track_video(cut)
    rep = res.report
    assert rep.stopped_at is not None and 10 < rep.stopped_at < 40
    assert res.track.n_frames == rep.stopped_at == rep.end
    assert rep.frames_claimed == 40
    assert any("ends early" in wmsg for wmsg in rep.warnings)
    err = np.hypot(*(res.track.xy - _truth(vtl_dir, "A_s1_0000")[:rep.end]).transpose(2, 0, 1))
    assert np.median(err) < 0.3


def test_video_without_markers_is_refused(realdata):
    clip = realdata / "grid_corpus_samples" / "lipnet_samples" / "bbaf2n.mpg"
    with pytest.raises(BadInput, match="no face markers"):
        track_video(clip)


def test_bad_range_and_init(vtl_dir):
    video = vtl_dir / "A_s1_0000.mp4"
    with pytest.raises(BadInput, match="outside the video"):
        track_video(video, start=500)
    with pytest.raises(BadInput, match="missing marker"):
        track_video(video, init={"nose": (300.0, 200.0)})


def test_frames_before_the_first_clear_one_are_tracked_backwards(vtl_dir, tmp_path):
    """The nose is covered on frames 0-3: the start is found on frame 4, then 0-3 backwards."""
    truth = _truth(vtl_dir, "A_s1_0000")
    cap = cv2.VideoCapture(str(vtl_dir / "A_s1_0000.mp4"))
    avi = tmp_path / "covered.avi"
    w = cv2.VideoWriter(str(avi), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
    w.set(cv2.VIDEOWRITER_PROP_QUALITY, 95)
    for f in range(30):
        img = cap.read()[1]
        if f < 4:
            x, y = np.rint(truth[f, 0]).astype(int)
            img[y - 7:y + 8, x - 7:x + 8] = img[y - 7:y + 8, x - 30:x - 15]   # skin over it
        w.write(img)
    w.release()
    res = track_video(avi)
    tr = res.track
    assert res.report.init_frame == 4 and res.report.frames_read == 30
    nose = MARKERS.index("nose")
    for f in range(4):
        assert "missing" in tr.flags.get((f, nose), [])
        others = [i for i in range(6) if i != nose]
        err = np.hypot(*(tr.xy[f, others] - truth[f, others]).T)
        assert err.max() < 0.6
    err = np.hypot(*(tr.xy[4:] - truth[4:30]).transpose(2, 0, 1))
    assert np.median(err) < 0.3
