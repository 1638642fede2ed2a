"""The import's probe and the tracker's reader refuse the same files alike and agree on fps."""
from __future__ import annotations

import math

import pytest

from core.errors import BadInput
from core.importers.media import probe_video
from core.tracking.video import VideoReader
from core.videofile import DEFAULT_FPS, sane_fps


@pytest.mark.parametrize("kind", ["missing", "folder", "empty", "garbage"])
def test_probe_and_reader_refuse_a_bad_file_with_one_message(tmp_path, kind):
    path = tmp_path / "v.avi"
    if kind == "folder":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(b"\x00garbage" * 500)
    messages = []
    for open_video in (probe_video, VideoReader):
        with pytest.raises(BadInput) as e:
            open_video(path)
        messages.append(str(e.value))
    assert messages[0] == messages[1] and "v.avi" in messages[0]


def test_one_fps_rule():
    assert sane_fps(29.97) == 29.97 and sane_fps(1000.0) == 1000.0
    for bad in (0.0, None, math.nan, math.inf, 0.5, 90000.0, "x"):
        assert sane_fps(bad) == DEFAULT_FPS and sane_fps(bad, None) is None


def test_probe_and_reader_agree_on_a_real_video(demo_corpus):
    video = next(demo_corpus.glob("*.avi"))
    info = probe_video(video)
    with VideoReader(video) as r:
        assert (info.fps, info.size) == (r.fps, r.size) and r.fps_from_container
