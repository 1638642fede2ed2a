"""Seeking cost and exactness of VideoReader (JPEG packets, key frames) and the fast tracker kernel."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import core.tracking.video as video_mod
from core.tracking.detect import measure, measure_lists
from core.tracking.identify import KalmanCV
from core.tracking.video import VideoReader
from video_helpers import CountingCapture


def _frame(i: int, w: int = 160, h: int = 120) -> np.ndarray:
    """A frame that says which it is: a white square whose position encodes i, on texture."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.repeat((60 + 20 * np.sin(xx / 7.0) * np.cos(yy / 5.0)).astype(np.uint8)[..., None],
                    3, axis=2)
    x, y = 8 + (i * 7) % (w - 24), 8 + (i * 3) % (h - 24)
    img[y:y + 12, x:x + 12] = (255, 200, 150)
    return img


def _which(img: np.ndarray, n: int) -> int:
    g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    errs = [np.abs(g.astype(int) - cv2.cvtColor(_frame(i), cv2.COLOR_BGR2GRAY)).mean()
            for i in range(n)]
    return int(np.argmin(errs))


def _write(path, fourcc: str, n: int):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, (160, 120))
    for i in range(n):
        w.write(_frame(i))
    w.release()
    return path


@pytest.fixture(scope="module")
def mjpg(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("seek") / "count.avi", "MJPG", 60)


@pytest.fixture(scope="module")
def mp4v(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("seek") / "count.mp4", "mp4v", 120)


def test_mjpg_colour_reader_decodes_one_packet_per_seek(mjpg, monkeypatch):
    r = VideoReader(mjpg, cache_size=0)
    assert r.jpeg and r.intra_only and r.key_gap == 1 and r.fourcc == "MJPG"
    seq = [img.copy() for _, img in r.iter_frames()]
    assert [_which(f, 60) for f in seq] == list(range(60))
    decodes = []
    real = video_mod._decode_jpeg
    monkeypatch.setattr(video_mod, "_decode_jpeg", lambda p: decodes.append(1) or real(p))
    order = [50, 3, 40, 41, 7, 59, 0, 30, 12]
    for i in order:                      # each a seek or a skip over packets: one decode each
        assert np.array_equal(r.frame(i), seq[i]), i
    assert len(decodes) == len(order)
    # the JPEG decoder's pixels are FFmpeg's within a few grey levels
    ff = VideoReader(mjpg, cache_size=0, jpeg_packets=False)
    assert not ff.jpeg
    assert cv2.absdiff(ff.frame(30), seq[30]).mean() < 2.0
    assert np.allclose(r.times[:60], np.arange(60) / 25.0)


def test_luma_readers_decode_with_ffmpeg(mjpg):
    r = VideoReader(mjpg, cache_size=0, luma=True)
    assert r.luma and not r.jpeg
    assert _which(r.frame(33), 60) == 33 and _which(r.frame(5), 60) == 5


def test_inter_codec_grabs_forward_only_while_cheaper_than_a_seek(mp4v):
    cap = cv2.VideoCapture(str(mp4v))
    seq = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        seq.append(img)
    r = VideoReader(mp4v, cache_size=0)
    assert not r.jpeg and not r.intra_only and r.key_gap == 12 and len(seq) == r.n_frames == 120
    r._cap = spy = CountingCapture(r._cap)
    assert np.array_equal(r.frame(10), seq[10]) and spy.seeks == 0
    assert np.array_equal(r.frame(25), seq[25]) and spy.seeks == 0   # 15 ahead: < 17 decodes
    # 40 ahead: a seek decodes 70 - 48 + 1 frames (+ its overhead), fewer than 40
    assert np.array_equal(r.frame(65), seq[65]) and spy.seeks == 1
    # 20 ahead of 72: the seek would decode from key frame 72 (at or before 92 - 16): grab
    assert np.array_equal(r.frame(72), seq[72]) and spy.seeks == 1
    assert np.array_equal(r.frame(92), seq[92]) and spy.seeks == 1
    for i in [5, 119, 60, 61, 13, 100]:   # backwards and far: seeks, verified by timestamp
        assert np.array_equal(r.frame(i), seq[i]), i


def test_measure_lists_is_measure_and_a_box_is_a_crop():
    rng = np.random.default_rng(1)
    h, w = 90, 120
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.full((h, w), 60.0)
    pts = [(30.3, 30.7), (60.2, 40.1), (90.8, 50.5), (45.5, 70.2)]
    for px, py in pts:
        img += 150 * np.exp(-((xx - px) ** 2 + (yy - py) ** 2) / 8.0)
    gray = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    xs = [p[0] + rng.uniform(-2.5, 2.5) for p in pts]
    ys = [p[1] + rng.uniform(-2.5, 2.5) for p in pts]
    arrays = measure(gray, xs, ys, 4, iters=4, settle=1.0)
    lists = measure_lists(gray, xs, ys, 4, 4, 1.0)
    for a, b in zip(arrays, lists):
        assert np.array_equal(a, np.asarray(b, dtype=a.dtype))
    assert np.all(np.hypot(arrays[0] - [p[0] for p in pts], arrays[1] - [p[1] for p in pts]) < 0.2)
    x0, y0, x1, y1 = 20, 22, 100, 80
    crop = measure_lists(np.ascontiguousarray(gray[y0:y1, x0:x1]), [v - x0 for v in xs],
                         [v - y0 for v in ys], 4, 4, 1.0)
    boxed = measure_lists(gray, xs, ys, 4, 4, 1.0, (x0, y0, x1, y1))
    assert np.allclose(np.add(crop[0], x0), boxed[0], atol=1e-9)
    assert np.allclose(np.add(crop[1], y0), boxed[1], atol=1e-9)
    assert crop[2:] == boxed[2:]
    assert boxed[3] == [True, True, True, True]
    edge = measure_lists(gray, [x0 + 2.0], [40.0], 4, 1, 1.0, (x0, y0, x1, y1))
    assert edge[3] == [False]                         # the window would leave the box


def test_kalman_update_many_is_update_one_by_one():
    xy = np.array([[10.0, 20.0], [30.0, 40.0], [50.0, 60.0]])
    a, b = KalmanCV(xy, accel_sigma=2.0), KalmanCV(xy, accel_sigma=2.0)
    z = [[11.0, 19.5], [30.2, 41.0], [49.0, 60.5]]
    for _ in range(3):
        a.predict()
        b.predict()
        for i in (0, 2):
            a.update(i, *z[i])
        b.update_many([0, 2], z)
    for name in ("x", "y", "vx", "vy", "p00", "p01", "p11"):
        assert getattr(a, name) == getattr(b, name), name
