"""Markerless tracking (MediaPipe FaceMesh): grid-s1 reproduced, damaged frames missing, no face
is bad input, corrections kept on re-track, and the method checks refuse what does not fit."""
from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from app.cli import run
from core.errors import BadInput
from core.model import MARKERS, PointStatus
from core.tracking import retrack
from core.tracking.csvio import read_track_csv
from core.tracking.markerless import (LandmarkDetector, available, damaged, retrack_markerless,
                                      track_markerless)
from core.tracking.method import check_fits, has_markers, worse_than
from core.tracking.review import review_frames

pytestmark = pytest.mark.skipif(not available(), reason="MediaPipe is not installed")

# bbizzn: its first 12 frames decode as flat grey (damaged MPEG), withheld in markers.csv
GRID_IDS = ["bbaf2n", "bgbb2p", "bbizzn"]


def _ref(grid_dir, vid):
    data = np.atleast_2d(np.genfromtxt(grid_dir / f"{vid}.markers.csv", delimiter=",",
                                       skip_header=1))
    return data[:, 2:14].reshape(-1, 6, 2)


def test_markerless_reproduces_grid_s1_landmarks(grid_dir):
    errs = []
    for vid in GRID_IDS:
        res = track_markerless(grid_dir / f"{vid}.mpg")
        ref = _ref(grid_dir, vid)
        xy = res.track.xy
        assert len(xy) == len(ref) == 75
        # the same frames have points (damaged ones are missing on both sides, never invented)
        assert (np.isfinite(xy).all(axis=(1, 2)) == np.isfinite(ref).all(axis=(1, 2))).all()
        ok = np.isfinite(ref).all(axis=(1, 2))
        errs.append(np.hypot(*(xy[ok] - ref[ok]).transpose(2, 0, 1)).ravel())
        assert res.report.init == "markerless"
    e = np.concatenate(errs)
    assert np.median(e) <= 0.5 and np.percentile(e, 95) <= 1.5


def test_damaged_frames_are_missing_and_in_the_queue(grid_dir):
    res = track_markerless(grid_dir / "bbizzn.mpg")
    t = res.track
    assert (t.status[:12] == PointStatus.MISSING).all() and np.isnan(t.xy[:12]).all()
    assert all(t.flags[(f, i)] == ["damaged_frame"] for f in range(12) for i in range(6))
    assert review_frames(t)[:12].all()
    assert res.report.flags_by_reason["damaged_frame"] == 72


def test_grey_and_streaked_frames_are_damaged():
    clean = (np.random.default_rng(0).random((288, 360, 3)) * 255).astype(np.uint8)
    assert not damaged(clean)
    grey = clean.copy()
    grey[:40] = 128
    assert damaged(grey)
    streaked = clean.copy()
    streaked[:64, :] = clean[:1, :]                    # rows repeated: no vertical change
    assert damaged(streaked)


def _plain_video(path, n=20, size=(320, 240)):
    w, h = size
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    yy, xx = np.mgrid[0:h, 0:w]
    for f in range(n):
        img = np.stack([(xx + f) % 256, yy % 256, (xx + yy) % 256], axis=2).astype(np.uint8)
        out.write(img)
    out.release()
    return path


def test_no_face_is_bad_input_exit_2(tmp_path, capsys):
    video = _plain_video(tmp_path / "wall.avi")
    with pytest.raises(BadInput, match="no face found in"):
        track_markerless(video)
    out = tmp_path / "o.csv"
    assert run(["track", str(video), "--markerless", "-o", str(out)]) == 2
    assert f"no face found in {video}" in capsys.readouterr().err
    assert not out.exists()


def test_cli_markerless_writes_the_marker_columns(grid_dir, tmp_path):
    out = tmp_path / "bbaf2n.csv"
    assert run(["track", str(grid_dir / "bbaf2n.mpg"), "--markerless", "-o", str(out),
                "--quiet"]) == 0
    head = next(csv.reader(open(out, newline="")))
    assert head[2:14] == [f"{m}_{a}" for m in MARKERS for a in ("x", "y")]
    assert head[14:] == [f"{m}_{k}" for m in MARKERS for k in ("status", "conf")]
    t = read_track_csv(out)
    ref = _ref(grid_dir, "bbaf2n")
    assert np.nanmax(np.abs(t.xy - ref)) < 0.01


def test_markerless_retrack_keeps_corrections(grid_dir):
    video = grid_dir / "bbaf2n.mpg"
    t = track_markerless(video).track
    t.xy[30, 3] += (4.0, -2.0)
    t.status[30, 3] = PointStatus.CORRECTED
    t.xy[50, 0] = (1.0, 1.0)                             # garbage the re-track must replace
    new = retrack_markerless(video, t, 30, "forward")
    np.testing.assert_array_equal(new.xy[30, 3], t.xy[30, 3])
    assert new.status[30, 3] == PointStatus.CORRECTED
    ref = _ref(grid_dir, "bbaf2n")
    assert np.hypot(*(new.xy[50, 0] - ref[50, 0])) < 1.0
    np.testing.assert_array_equal(new.xy[:30], t.xy[:30])   # before the correction: untouched


def test_marker_methods_refuse_a_markerless_video(grid_dir, vtl_dir):
    grid = grid_dir / "bbaf2n.mpg"
    assert not has_markers(grid) and has_markers(vtl_dir / "A_s1_0000.mp4")
    with pytest.raises(BadInput, match="no face markers found"):
        check_fits(grid, "markers")
    assert check_fits(grid, "markerless") is None
    assert "Track the landmarks anyway" in check_fits(vtl_dir / "A_s1_0000.mp4", "markerless")
    # the engine itself refuses to follow bright spots of a face without markers
    t = track_markerless(grid).track
    with pytest.raises(BadInput, match="no face markers found near the tracked points"):
        retrack(grid, t, 0)


def test_worse_than_compares_the_review_queue(grid_dir):
    t = track_markerless(grid_dir / "bbaf2n.mpg").track
    bad = t.copy()
    bad.status[10:40] = PointStatus.FLAGGED
    assert worse_than(t, t) is None
    assert "to review" in worse_than(t, bad)
    assert worse_than(bad, t) is None


def _doctored(grid_dir, tmp_path, edit) -> tuple:
    """bbaf2n with frames 20..39 changed by edit(img, k) (MJPG, nearly lossless); the path and
    the landmark reference of the untouched video."""
    cap = cv2.VideoCapture(str(grid_dir / "bbaf2n.mpg"))
    out = tmp_path / "doctored.avi"
    wr = None
    k = 0
    while True:
        ok, img = cap.read()
        if not ok:
            break
        if wr is None:
            wr = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"MJPG"), 25.0,
                                 (img.shape[1], img.shape[0]))
        wr.write(edit(img, k) if 20 <= k < 40 else img)
        k += 1
    wr.release()
    return out, _ref(grid_dir, "bbaf2n")


def _cover(img, k):                       # a skin-coloured hand rising over the mouth and chin
    h, w = img.shape[:2]
    img = img.copy()
    top = int(h * (0.95 - 0.5 * (k - 19) / 20))
    cv2.rectangle(img, (int(0.3 * w), top), (int(0.75 * w), h), (90, 120, 170), -1)
    return img


def _fade(img, k):                        # the light goes out
    return (img * (1.0 - (k - 19) / 21)).astype(np.uint8)


@pytest.mark.parametrize("edit", [_cover, _fade], ids=["covered", "faded"])
def test_low_presence_frames_are_flagged_never_auto(grid_dir, tmp_path, edit):
    video, ref = _doctored(grid_dir, tmp_path, edit)
    res = track_markerless(video)
    t = res.track
    err = np.hypot(*(t.xy - ref).transpose(2, 0, 1))              # NaN where missing
    auto = t.status == PointStatus.AUTO
    # a point off by more than 2 px is never auto; every doctored frame that is far gone
    # is in the review queue, as low presence (or missing: face lost)
    assert not (auto & (err > 2.0)).any()
    low = [f for f in range(75) if any("low_presence" in t.flags.get((f, i), []) or
                                       "face_lost" in t.flags.get((f, i), []) for i in range(6))]
    assert set(low) <= set(range(20, 41)) and len(low) >= 5
    assert review_frames(t)[low].all()
    assert all(t.status[f, i] in (PointStatus.FLAGGED, PointStatus.MISSING)
               for f in low for i in range(6))
    # confidence follows presence: the flagged frames score below the clean ones
    assert t.conf[low].max() <= 0.5 < t.conf[:15].min()
    assert res.report.flags_by_reason.get("low_presence", 0) > 0


def test_detector_reports_the_models_presence_score(grid_dir):
    cap = cv2.VideoCapture(str(grid_dir / "bbaf2n.mpg"))
    ok, frame = cap.read()
    cap.release()
    with LandmarkDetector() as det:
        assert det(frame) is not None and 0.9 <= det.presence <= 1.0
        h, w = frame.shape[:2]
        hand = frame.copy()                       # a hand over nose and mouth
        cv2.rectangle(hand, (int(0.3 * w), int(0.35 * h)), (int(0.75 * w), int(0.8 * h)),
                      (90, 120, 170), -1)
        scores = []
        for _ in range(3):
            det(hand)
            scores.append(det.presence)
        seen = [s for s in scores if np.isfinite(s)]    # NaN: the face was dropped (lost)
        assert len(seen) < len(scores) or min(seen) < 0.9
        det.reset()
        assert det(np.zeros_like(frame)) is None and np.isnan(det.presence)
