"""VideoReader: frame-accurate seeking, container times, damaged and empty files."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from core.errors import BadInput
from core.tracking.video import VideoReader
from video_helpers import CountingCapture


def _frame(i: int, w: int = 160, h: int = 120) -> np.ndarray:
    """A frame that says which it is: a white square whose position encodes i."""
    img = np.full((h, w, 3), 60, np.uint8)
    x, y = 8 + (i * 7) % (w - 24), 8 + (i * 3) % (h - 24)
    img[y:y + 12, x:x + 12] = 255
    return img


def _which(img: np.ndarray, n: int) -> int:
    g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    errs = [np.abs(g.astype(int) - cv2.cvtColor(_frame(i), cv2.COLOR_BGR2GRAY)).mean()
            for i in range(n)]
    return int(np.argmin(errs))


@pytest.fixture(scope="module")
def avi(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "count.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (160, 120))
    for i in range(40):
        w.write(_frame(i))
    w.release()
    return path


def test_random_access_returns_the_frame_asked_for(avi):
    r = VideoReader(avi, cache_size=4)
    assert (r.n_frames, r.fps, r.size) == (40, 25.0, (160, 120))
    for i in [0, 39, 5, 6, 7, 30, 2, 2, 38, 1, 20, 19]:
        assert _which(r.frame(i), 40) == i
    assert np.allclose(r.times, np.arange(40) / 25.0)
    assert r.times_source == "container"


def test_sequential_reads_do_not_seek(avi):
    r = VideoReader(avi, cache_size=0)
    r._cap = spy = CountingCapture(r._cap)
    got = [(i, _which(img, 40)) for i, img in r.iter_frames(0, 12)]
    assert got == [(i, i) for i in range(12)]
    for i in range(12, 20):                       # frame(i) after frame(i - 1): plain reads
        assert _which(r.frame(i), 40) == i
    assert _which(r.frame(30), 40) == 30          # a short jump forward is grabbed, not seeked
    assert spy.seeks == 0
    assert _which(r.frame(2), 40) == 2            # going back needs one
    assert spy.seeks >= 1


def test_luma_frames_are_grey_and_in_step(avi):
    r = VideoReader(avi, cache_size=0, luma=True)
    assert r.luma
    img = r.frame(17)
    assert img.ndim == 2 and img.shape == (120, 160)
    assert _which(img, 40) == 17
    assert [_which(f, 40) for _, f in r.iter_frames(18, 21)] == [18, 19, 20]


def test_truncated_file_reads_up_to_its_last_good_frame(avi, tmp_path):
    data = avi.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    r = VideoReader(cut, cache_size=0)
    n = sum(1 for _ in r.iter_frames())
    assert 5 < n < 40
    assert r.stopped_at == n and r.n_frames == n and r.n_frames_claimed == 40
    with pytest.raises(BadInput, match="outside the video"):
        r.frame(n + 1)


@pytest.mark.parametrize("content", [b"", b"not a video at all" * 100])
def test_empty_or_junk_file_is_bad_input(tmp_path, content):
    p = tmp_path / "bad.mp4"
    p.write_bytes(content)
    with pytest.raises(BadInput) as exc:
        VideoReader(p)
    assert "bad.mp4" in str(exc.value)


def test_zero_frame_video_is_bad_input(tmp_path):
    p = tmp_path / "none.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    w.release()
    with pytest.raises(BadInput):
        VideoReader(p)


def test_missing_file(tmp_path):
    with pytest.raises(BadInput, match="not found"):
        VideoReader(tmp_path / "nope.mp4")


def test_inexact_container_seeks_are_corrected(realdata):
    """MPEG-1 seeks land a few frames off; the reader still returns the frame asked for."""
    path = realdata / "grid_corpus_samples" / "lipnet_samples" / "bbaf2n.mpg"
    cap = cv2.VideoCapture(str(path))
    seq = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        seq.append(img)
    r = VideoReader(path, cache_size=0)
    assert r.n_frames == len(seq) == 75
    for i in [50, 10, 70, 3, 33]:
        assert np.array_equal(r.frame(i), seq[i]), i
