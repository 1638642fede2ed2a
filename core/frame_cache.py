"""An LRU cache of decoded video frames with read-ahead and background prefill (no Qt).

Seeking in a compressed video costs more than decoding forward (OpenCV decodes from a key
frame at least 16 frames back; see core/tracking/video.py), decoding forward is fast (1–4 ms a
720p frame). So after a recording opens, a background thread decodes forward from the current
frame into the cache (up to `max_bytes`), using its own reader so the GUI thread never waits for
it; sequential play reads a few frames ahead. A seek that misses the cache decodes on the
caller's reader; stepping back from there has the background reader decode the frames before
it in one forward pass (given a background reader), so the next steps back are cache hits.

Readers are anything with `.n_frames` and `.frame(i) -> np.ndarray`; each is used under its own
lock only, so a reader that is not thread-safe (cv2.VideoCapture) is fine.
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
    """Decoded frames by index, kept up to `max_bytes`; `get(i)` after `get(i-1)` reads ahead.

    `background_reader` (optional, a second reader of the same video, owned by the cache and
    released on close) lets prefill and read-ahead run without blocking `get()`.
    """

    def __init__(self, reader: FrameSource, max_bytes: int = 320 * 2**20, read_ahead: int = 8,
                 background_reader: FrameSource | None = None, read_back: int | None = None):
        self.reader = reader
        self.max_bytes = int(max_bytes)
        self.read_ahead = int(read_ahead)
        self.read_back = self.read_ahead if read_back is None else int(read_back)
        self._bg = background_reader
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()          # guards self.reader
        self._bg_lock = threading.Lock() if background_reader is not None else self._lock
        self._cache_lock = threading.Lock()    # guards _frames/_bytes
        self._last = -2
        self._wanted: list[int] = []
        self._prefill: list[int] = []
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

    def _store(self, i: int, img: np.ndarray, evict: bool = True) -> bool:
        """Keep frame i; without `evict`, only if it fits (prefill never pushes frames out)."""
        with self._cache_lock:
            if i in self._frames:
                return True
            if not evict and self._bytes + img.nbytes > self.max_bytes:
                return False
            self._frames[i] = img
            self._bytes += img.nbytes
            while self._bytes > self.max_bytes and len(self._frames) > 1:
                _, old = self._frames.popitem(last=False)
                self._bytes -= old.nbytes
            return True

    def get(self, i: int) -> np.ndarray:
        """Frame i (BGR); decoded now unless cached.

        Stepping forward schedules read-ahead; stepping back (i after i + 1) has the background
        reader decode the `read_back` frames before i, in one forward pass.
        """
        i = int(i)
        img = self._lookup(i)
        if img is None:
            self.misses += 1
            with self._lock:
                img = self._lookup(i)
                if img is None:
                    img = self.reader.frame(i)
                    self._store(i, img)
        else:
            self.hits += 1
        n = self.n_frames
        if self.read_ahead > 0 and i == self._last + 1:
            self._schedule(range(i + 1, min(i + 1 + self.read_ahead, n)))
        elif self.read_back > 0 and i == self._last - 1 and self._bg is not None:
            # one seek, then decoding forward, beats a seek per frame (only with a reader of
            # its own: on the shared one it would hold up the next get())
            self._schedule(range(max(i - self.read_back, 0), i))
        self._last = i
        return img

    def contains(self, i: int) -> bool:
        with self._cache_lock:
            return i in self._frames

    @property
    def n_cached(self) -> int:
        with self._cache_lock:
            return len(self._frames)

    def clear(self) -> None:
        with self._cache_lock:
            self._frames.clear()
            self._bytes = 0

    def start_prefill(self, around: int = 0) -> None:
        """Decode forward from `around` to the end, then the frames before it, while they fit."""
        n = self.n_frames
        around = int(min(max(around, 0), max(n - 1, 0)))
        order = list(range(around, n)) + list(range(0, around))
        with self._wake:
            self._prefill = [f for f in order if not self.contains(f)]
        self._ensure_thread()

    def idle(self) -> bool:
        """True when no read-ahead or prefill work is pending."""
        with self._wake:
            return not self._wanted and not self._prefill

    def _schedule(self, frames) -> None:
        want = [f for f in frames if not self.contains(f)]
        if not want:
            return
        with self._wake:
            self._wanted = want
        self._ensure_thread()

    def _ensure_thread(self) -> None:
        with self._wake:
            if self._thread is None and not self._stop:
                self._thread = threading.Thread(target=self._run, name="frame-cache",
                                                daemon=True)
                self._thread.start()
            self._wake.notify()

    def _run(self) -> None:
        reader = self._bg if self._bg is not None else self.reader
        while True:
            with self._wake:
                while not self._wanted and not self._prefill and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                prefill = not self._wanted
                i = self._prefill.pop(0) if prefill else self._wanted.pop(0)
            if self.contains(i):
                continue
            try:
                with self._bg_lock:
                    img = reader.frame(i)
            except Exception:  # a bad frame is reported when it is asked for, not here
                continue
            if not self._store(i, img, evict=not prefill) and prefill:
                with self._wake:
                    self._prefill = []     # full: stop prefilling, keep what is there

    def close(self) -> None:
        """Stop the thread, drop the frames, release the background reader (not `reader`)."""
        with self._wake:
            self._stop = True
            self._wanted, self._prefill = [], []
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._bg is not None:
            release = getattr(self._bg, "release", None) or getattr(self._bg, "close", None)
            if release is not None:
                release()
            self._bg = None
        self.clear()
