"""FrameCache: stepping back after a seek has the background reader decode the frames before it."""
from __future__ import annotations

import threading

import numpy as np

from core.frame_cache import FrameCache


class _Reader:
    def __init__(self, n=100):
        self.n_frames = n
        self.reads: list[int] = []

    def frame(self, i):
        self.reads.append(i)
        return np.full((4, 4, 3), i % 256, np.uint8)


def _wait(cond, timeout=2.0) -> bool:
    ev = threading.Event()
    for _ in range(int(timeout / 0.01)):
        if cond():
            return True
        ev.wait(0.01)
    return cond()


def test_stepping_back_reads_back_in_one_forward_pass():
    fg, bg = _Reader(), _Reader()
    cache = FrameCache(fg, read_ahead=4, background_reader=bg, read_back=6)
    try:
        assert cache.get(50)[0, 0, 0] == 50          # a seek: decoded now, nothing scheduled
        assert fg.reads == [50] and bg.reads == []
        assert cache.get(49)[0, 0, 0] == 49          # one step back: 43..48 in the background
        assert _wait(lambda: all(cache.contains(f) for f in range(43, 49)))
        assert bg.reads == list(range(43, 49))       # in order: one seek, then decoding on
        hits = cache.hits
        for f in range(48, 42, -1):                  # the next steps back are hits
            assert cache.get(f)[0, 0, 0] == f
        assert cache.hits == hits + 6 and fg.reads == [50, 49]
    finally:
        cache.close()


def test_no_read_back_on_the_callers_reader():
    fg = _Reader()
    cache = FrameCache(fg, read_ahead=4)             # no background reader of its own
    try:
        cache.get(50)
        cache.get(49)
        assert not _wait(lambda: len(fg.reads) > 2, timeout=0.2)
        assert fg.reads == [50, 49]
    finally:
        cache.close()
