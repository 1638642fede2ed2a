"""Detection, identification and QC helpers of core.tracking on synthetic images."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.model import MARKERS, Alignment, Interval, MarkerTrack, PointStatus
from core.tracking.detect import DetectParams, detect, measure
from core.tracking.identify import (KalmanCV, assign, check_init, find_layout, layout_score,
                                    parse_init)
from core.tracking.qc import QCParams, bilabial_flags, geometry_problems

LAYOUT = np.array([[100.3, 60.6], [100.8, 150.2], [99.6, 95.4], [100.2, 108.7],
                   [62.45, 102.1], [138.7, 101.6]])   # nose, chin, top, bottom, left, right


def _disc_image(centres, r=3.4, size=(200, 200), skin=150, peak=250, ss=8):
    """Grey image with anti-aliased discs (supersampled) at sub-pixel centres."""
    w, h = size
    img = np.full((h, w), float(skin))
    for cx, cy in centres:
        x0, y0 = int(cx) - 6, int(cy) - 6
        ys, xs = np.mgrid[0:13 * ss, 0:13 * ss]
        px = x0 + (xs + 0.5) / ss - 0.5
        py = y0 + (ys + 0.5) / ss - 0.5
        inside = ((px - cx) ** 2 + (py - cy) ** 2 <= r * r).astype(float)
        cover = inside.reshape(13, ss, 13, ss).mean(axis=(1, 3))
        patch = img[y0:y0 + 13, x0:x0 + 13]
        img[y0:y0 + 13, x0:x0 + 13] = patch + cover * (peak - patch)
    return img


def _bgr(grey):
    g = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    return np.repeat(g[:, :, None], 3, axis=2)


def test_subpixel_centroids_of_discs():
    rng = np.random.default_rng(0)
    centres = [(30 + 35 * (k % 5) + rng.random(), 30 + 45 * (k // 5) + rng.random())
               for k in range(15)]
    img = _bgr(_disc_image(centres) + rng.normal(0, 2.0, (200, 200)))
    det = detect(img, None, DetectParams(radius=3.4)).markers()
    assert len(det) == 15
    d = np.hypot(det.xy[:, None, 0] - np.array(centres)[None, :, 0],
                 det.xy[:, None, 1] - np.array(centres)[None, :, 1]).min(axis=0)
    assert np.median(d) < 0.1 and d.max() < 0.25


def test_teeth_and_highlights_are_rejected_and_do_not_pull_the_centroid():
    grey = _disc_image([(100.4, 80.3), (60.0, 150.0)])
    grey[87:93, 70:130] = 240          # teeth: a bright bar below the lip marker
    grey[150, 100] = 255               # a specular highlight: one bright pixel
    grey[20:40, 20:22] = 250           # a thin bright edge
    det = detect(_bgr(grey), None, DetectParams(radius=3.4))
    m = det.markers()
    assert len(m) == 2
    top = m.xy[np.argmin(m.xy[:, 1])]
    assert np.hypot(top[0] - 100.4, top[1] - 80.3) < 0.25
    assert len(det) > len(m)           # the bar was seen, as a distractor


def test_measure_follows_a_blob_from_a_poor_start():
    grey = _disc_image([(80.3, 70.7)])
    x, y, h, ok, shift, area = measure(grey.astype(np.uint8), [83.2], [68.6], 4, iters=4)
    assert ok[0] and abs(x[0] - 80.3) < 0.15 and abs(y[0] - 70.7) < 0.15
    assert h[0] > 80 and area[0] > 20 and shift[0] < 0.1


def test_find_layout_picks_the_face_among_distractors():
    pts = list(LAYOUT) + [(20.0, 20.0), (180.0, 30.0), (150.0, 180.0)]
    det = detect(_bgr(_disc_image(pts)), None, DetectParams(unknown_size=True))
    lay = find_layout(det)
    assert lay is not None
    assert np.abs(lay.xy - LAYOUT).max() < 0.3


def test_layout_score_rejects_non_faces():
    good = LAYOUT[None]
    assert np.isfinite(layout_score(good))[0]
    swapped = LAYOUT.copy()
    swapped[[2, 3]] = swapped[[3, 2]]                    # top below bottom
    sideways = LAYOUT.copy()
    sideways[3, 0] += 30                                 # lips not above one another
    flat = LAYOUT.copy()
    flat[5, 1] += 40                                     # corners not across the face
    assert np.isinf(layout_score(np.stack([swapped, sideways, flat]))).all()


def test_parse_and_check_init():
    text = ";".join(f"{m}={x},{y}" for m, (x, y) in zip(MARKERS, LAYOUT))
    init = parse_init(text)
    assert np.allclose(check_init(init, (200, 200)), LAYOUT)
    with pytest.raises(BadInput, match="missing marker.*right"):
        check_init({k: v for k, v in init.items() if k != "right"}, (200, 200))
    with pytest.raises(BadInput, match="outside the image"):
        check_init({**init, "chin": (100.0, 250.0)}, (200, 200))
    with pytest.raises(BadInput, match="not marker=x,y"):
        parse_init("nose=1,2;lip=3,4")
    with pytest.raises(BadInput, match="two numbers"):
        parse_init("nose=1;chin=2,3")


def test_kalman_follows_constant_motion():
    kf = KalmanCV(np.array([[0.0, 0.0]]), accel_sigma=1.0, damping=1.0)
    for k in range(1, 20):
        kf.predict()
        kf.update(0, 2.0 * k, -1.0 * k)
    p = kf.predict()[0]
    assert abs(p[0] - 40.0) < 0.3 and abs(p[1] + 20.0) < 0.3


def test_assign_respects_gates_and_identity():
    pred = np.array([[0.0, 0.0], [10.0, 0.0]])
    cand = np.array([[9.0, 0.5], [0.6, 0.0], [50.0, 50.0]])
    match, dist = assign(pred, np.array([3.0, 3.0]), cand)
    assert match.tolist() == [1, 0] and dist.max() < 1.2
    match, _ = assign(pred, np.array([3.0, 3.0]), cand[2:])
    assert match.tolist() == [-1, -1]


def test_geometry_problems_name_the_markers():
    p = QCParams()
    assert geometry_problems(LAYOUT, 76.0, p) == []
    bad = LAYOUT.copy()
    bad[4, 0] = 110.0                                     # left corner right of the lips
    assert set(geometry_problems(bad, 76.0, p)) >= {4}
    wide = LAYOUT.copy()
    wide[5, 0] += 120                                     # mouth far too wide
    assert {4, 5} <= set(geometry_problems(wide, 76.0, p))


def test_bilabial_open_is_flagged_only_where_the_lips_stay_apart():
    n = 50
    track = MarkerTrack.empty(n, 25.0)
    track.xy[:] = LAYOUT
    track.status[:] = PointStatus.AUTO
    gap = np.full(n, 14.0)
    gap[10:15] = 2.0                    # closes for the first /b/
    gap[30:35] = 13.0                   # stays open during the /m/
    gap[40:45] = 25.0                   # wide open elsewhere sets the range
    track.xy[:, 3, 1] = track.xy[:, 2, 1] + gap
    ali = Alignment(phones=[Interval(0.0, 0.4, "sil"), Interval(0.4, 0.6, "b"),
                            Interval(0.6, 1.2, "a"), Interval(1.2, 1.4, "m"),
                            Interval(1.4, 2.0, "a")])
    flags = bilabial_flags(track, ali)
    frames = sorted(f for (f, m) in flags)
    assert frames == list(range(30, 35))
    assert all(m == -1 and r == ["bilabial_open"] for (f, m), r in flags.items())
