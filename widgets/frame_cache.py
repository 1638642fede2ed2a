"""An LRU cache of decoded video frames with read-ahead on sequential play (no Qt).

The reader is anything with `.n_frames` and `.frame(i) -> np.ndarray`; it is only ever used under
one lock, so a reader that is not thread-safe (cv2.VideoCapture) is fine.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Protocol

import numpy as np


class FrameSource(Protocol):
    n_frames: int

    def frame(self, i: int) -> np.ndarray: ...


class FrameCache:
    """Decoded frames by index, kept up to `max_bytes`; `get(i)` after `get(i-1)` reads ahead."""

    def __init__(self, reader: FrameSource, max_bytes: int = 256 * 2**20, read_ahead: int = 8):
        self.reader = reader
        self.max_bytes = int(max_bytes)
        self.read_ahead = int(read_ahead)
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()          # guards the reader
        self._cache_lock = threading.Lock()    # guards _frames/_bytes
        self._last = -2
        self._wanted: list[int] = []
        self._wake = threading.Condition()
        self._stop = False
        self._thread: threading.Thread | None = None
        self.hits = 0
        self.misses = 0

    @property
    def n_frames(self) -> int:
        return int(self.reader.n_frames)

    def _lookup(self, i: int) -> np.ndarray | None:
        with self._cache_lock:
            img = self._frames.get(i)
            if img is not None:
                self._frames.move_to_end(i)
            return img

    def _store(self, i: int, img: np.ndarray) -> None:
        with self._cache_lock:
            if i in self._frames:
                return
            self._frames[i] = img
            self._bytes += img.nbytes
            while self._bytes > self.max_bytes and len(self._frames) > 1:
                _, old = self._frames.popitem(last=False)
                self._bytes -= old.nbytes

    def _decode(self, i: int) -> np.ndarray:
        with self._lock:
            img = self._lookup(i)   # the read-ahead thread may have just decoded it
            if img is None:
                img = self.reader.frame(i)
                self._store(i, img)
            return img

    def get(self, i: int) -> np.ndarray:
        """Frame i (BGR); decoded now unless cached. Sequential access schedules read-ahead."""
        i = int(i)
        img = self._lookup(i)
        if img is None:
            self.misses += 1
            img = self._decode(i)
        else:
            self.hits += 1
        if self.read_ahead > 0 and i == self._last + 1:
            self._schedule(range(i + 1, min(i + 1 + self.read_ahead, self.n_frames)))
        self._last = i
        return img

    def contains(self, i: int) -> bool:
        with self._cache_lock:
            return i in self._frames

    def clear(self) -> None:
        with self._cache_lock:
            self._frames.clear()
            self._bytes = 0

    def _schedule(self, frames) -> None:
        want = [f for f in frames if not self.contains(f)]
        if not want:
            return
        with self._wake:
            self._wanted = want
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="frame-read-ahead",
                                                daemon=True)
                self._thread.start()
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._wanted and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                i = self._wanted.pop(0)
            if not self.contains(i):
                try:
                    self._decode(i)
                except Exception:  # a bad frame is reported when it is asked for, not here
                    pass

    def close(self) -> None:
        """Stop the read-ahead thread and drop the frames (the reader is the caller's)."""
        with self._wake:
            self._stop = True
            self._wanted = []
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.clear()
