"""Robust video reading: seek by frame index, sequential reads without re-seeking, container times.

`VideoReader` wraps `cv2.VideoCapture` so that callers (the tracker, the GUI's frame view) can ask
for frame *i* and get exactly frame *i*: sequential requests are plain reads, forward jumps are
grabs while that is cheaper than a seek, and other jumps are seeks that are verified against the
frame's container timestamp (MPEG-1 seeks, for example, can land a few frames off). A truncated
or corrupt file is readable up to its last good frame; `stopped_at` then says where reading failed.

What a seek costs: OpenCV's FFmpeg backend seeks to the key frame at or before i - 16 and decodes
every frame from there to i, so even in an intra-only stream (MJPG, every frame a key frame) a
seek decodes 17 frames. The reader therefore learns the key frames once (a scan of the packets,
no decoding) and grabs forward whenever that decodes fewer frames than a seek would. For JPEG
streams (MJPG), colour readers go further: they read the compressed packets (seeking among
packets decodes nothing) and decode only the frame asked for, with OpenCV's JPEG decoder, so a
random seek costs one decode. That decoder's pixels differ from FFmpeg's by a few grey levels at
edges (different IDCT and chroma upsampling); the reader uses it only after checking that frame
0 decodes to the same picture, and uses it for every frame, so a frame does not depend on how
it was reached. Luma readers (the tracker) always decode with FFmpeg.
"""
from __future__ import annotations

import math
import os
from collections import OrderedDict
from pathlib import Path
from typing import Iterator

# FFmpeg prints one line per damaged macroblock on stderr; the reader reports damage itself.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from core.errors import BadInput  # noqa: E402
from core.videofile import (DEFAULT_FPS, check_opened, check_video_path,  # noqa: E402
                            container_fps, no_readable_frame)

_SEEK_BACKOFF = (0, 12, 48, 200)
_PREROLL = 16              # OpenCV seeks to the key frame at or before target - 16, decodes on
_SEEK_OVERHEAD = 2         # a seek's fixed cost (flush, demuxer seek), in decoded frames
_KEY_SCAN = 3000           # packets scanned for key frames (beyond: the largest gap seen)
_PACKET_SKIP = 64          # JPEG packets: forward jumps up to this are packet reads, not seeks
_LUMA_FIRST = frozenset({"I420", "IYUV", "YV12", "Y42B", "422P", "444P", "Y41B", "NV12",
                         "NV21", "Y800", "GREY"})
"""Decoder pixel formats (FourCC) whose raw frame starts with the full-size 8-bit luma plane."""


class VideoReader:
    """Frame-accurate random and sequential access to one video file.

    Attributes: `path`, `n_frames` (frames known readable; shrinks if the file ends early),
    `n_frames_claimed` (what the container says), `fps`, `size` (width, height), `times` (seconds
    per frame, from the container's timestamps once read, else index / fps), `stopped_at` (first
    unreadable frame index, or None) and `stop_reason`.
    """

    decode_threads: int | None = None
    """FFmpeg decoding threads for new readers (None: OpenCV's default, one per core)."""

    def __init__(self, path: str | Path, cache_size: int = 16, luma: bool = False,
                 jpeg_packets: bool = True) -> None:
        """Open `path`; BadInput if it is missing, empty or unreadable.

        With `luma`, frames are the decoder's luma plane (2-D uint8, no colour conversion), which
        is all the tracker needs and much cheaper; it falls back to BGR frames where the
        decoder's native format is not planar YUV (`self.luma` says which). With `jpeg_packets`
        (colour readers only), a JPEG stream is decoded from its packets (see the module
        docstring; `self.jpeg` says whether that is in use).
        """
        self.path = Path(path)
        self.luma = False
        self.jpeg = False
        self._quiet = False         # raw-luma captures: keep OpenCV's format warning quiet
        self._keys: np.ndarray | None = None      # key frame (packet) indices, once scanned
        self._key_gap = 0                         # largest distance between key frames seen
        self._key_scanned = 0                     # packets the key frame scan looked at
        check_video_path(self.path)
        direct = self._open_luma_direct() if luma else None
        self._cap = direct[0] if direct else self._open()
        check_opened(self._cap, self.path)
        code = int(self._cap.get(cv2.CAP_PROP_FOURCC) or 0)
        self.fourcc = "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4)).strip("\0 ")
        fps = container_fps(self._cap, fallback=None)
        self.fps = fps if fps is not None else DEFAULT_FPS
        self.fps_from_container = fps is not None
        claimed = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.n_frames_claimed = max(claimed, 0)
        self.stopped_at: int | None = None
        self.stop_reason = ""
        self._cur = -1          # index of the frame last grabbed (decoded) by the capture
        self._t0: float | None = None
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._times_ms = np.full(max(self.n_frames_claimed, 1), np.nan)
        self.cache_size = int(cache_size)
        self.n_frames = self.n_frames_claimed if self.n_frames_claimed > 0 else 1 << 30
        if direct:                          # frame 0 is read: the luma plane
            first = direct[1]
            self.luma = True
            self._cur = 0
            self._record_time(0)
        else:
            first = self._goto_and_read(0)
        if first is None:
            self.release()
            raise no_readable_frame(self.path)
        h, w = first.shape[:2]
        self.size = (int(w), int(h))
        if luma and not direct:
            first = self._try_luma(first)
        elif jpeg_packets:
            first = self._try_jpeg(first)
        self._remember(0, first)
        if self.n_frames_claimed <= 0:      # container does not say: count by reading once
            self.scan()

    # ----- public API -------------------------------------------------------------------------
    @property
    def times(self) -> np.ndarray:
        """(n_frames,) seconds: container timestamps where read and sane, else index / fps."""
        n = self.n_frames
        nominal = np.arange(n) / self.fps
        ms = self._times_ms[:n]
        if len(ms) < n:
            ms = np.concatenate([ms, np.full(n - len(ms), np.nan)])
        known = np.isfinite(ms)
        if not known.any() or not self._container_times_sane(ms[known]):
            return nominal
        t = nominal.copy()
        t0 = self._t0 or 0.0
        t[known] = (ms[known] - t0) / 1000.0
        # frames not read yet: continue from the nearest known time at the nominal rate
        if not known.all():
            idx = np.flatnonzero(known)
            last = np.searchsorted(idx, np.arange(n), side="right") - 1
            last = np.clip(last, 0, len(idx) - 1)
            anchor = idx[last]
            t[~known] = t[anchor[~known]] + (np.arange(n)[~known] - anchor[~known]) / self.fps
        return t

    @property
    def times_source(self) -> str:
        """'container' when the frame times come from the file's timestamps, else 'nominal'."""
        ms = self._times_ms[: self.n_frames]
        known = ms[np.isfinite(ms)]
        return "container" if len(known) and self._container_times_sane(known) else "nominal"

    @property
    def intra_only(self) -> bool:
        """Whether every frame is a key frame (from a scan of the packets; MJPG, for one)."""
        self._key_frames()
        return self.jpeg or self._key_gap == 1

    @property
    def key_gap(self) -> int:
        """Largest distance between key frames among the scanned packets (1: intra-only)."""
        self._key_frames()
        return 1 if self.jpeg else self._key_gap

    def frame(self, i: int) -> np.ndarray:
        """Frame `i` (BGR uint8, read-only: copy before drawing on it)."""
        i = int(i)
        if i < 0 or i >= self.n_frames:
            raise BadInput(f"frame {i} is outside the video (0..{self.n_frames - 1})",
                           file=str(self.path), where=f"frame {i}")
        hit = self._cache.get(i)
        if hit is not None:
            self._cache.move_to_end(i)
            return hit
        img = self._goto_and_read(i)
        if img is None:
            raise BadInput(f"frame {i} cannot be read (file ends or is damaged at frame "
                           f"{self.stopped_at})", file=str(self.path), where=f"frame {i}")
        self._remember(i, img)
        return img

    def iter_frames(self, start: int = 0, end: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """Yield (index, frame) for start <= index < end, sequentially; stops early at damage."""
        end = self.n_frames if end is None else min(int(end), self.n_frames)
        i = max(int(start), 0)
        if i >= end:
            return
        img = self.frame(i)
        yield i, img
        i += 1
        while i < end:
            hit = self._cache.get(i) if self._cache else None
            if hit is not None and self._cur != i - 1:
                img = hit
            elif self._cur == i - 1:              # the common case: a plain sequential read
                ok, img = self._read()
                if not ok or img is None:
                    self._mark_end(i, "read failed")
                    return
                self._cur = i
                self._record_time(i)
                if self.cache_size:
                    self._remember(i, img)
            else:
                img = self._goto_and_read(i)
                if img is None:
                    return
                if self.cache_size:
                    self._remember(i, img)
            yield i, img
            i += 1

    def read_range(self, start: int, end: int) -> list[np.ndarray]:
        """Frames start..end-1 as a list (one seek, then sequential reads); for backward passes."""
        return [img for _, img in self.iter_frames(start, end)]

    def scan(self) -> int:
        """Read the rest of the file once (grab only) to learn its true length and timestamps."""
        if self.stopped_at is not None or self._cur + 1 >= self.n_frames:
            return self.n_frames
        limit = self.n_frames_claimed + 1000 if self.n_frames_claimed > 0 else 1 << 30
        while self._cur + 1 < limit and self._grab():
            pass
        self._mark_end(self._cur + 1, "read failed")
        return self.n_frames

    def release(self) -> None:
        """Close the file."""
        if self._cap is not None:
            self._cap.release()

    close = release

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __len__(self) -> int:
        return self.n_frames

    # ----- internals --------------------------------------------------------------------------
    def _open(self, luma: bool | None = None, packets: bool | None = None) -> cv2.VideoCapture:
        luma = self.luma if luma is None else luma
        if self.jpeg if packets is None else packets:        # compressed packets, no decoding
            return cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG, [cv2.CAP_PROP_FORMAT, -1])
        params: list[int] = []
        if self.decode_threads:
            params += [cv2.CAP_PROP_N_THREADS, int(self.decode_threads)]
        if not luma:
            return cv2.VideoCapture(str(self.path), cv2.CAP_ANY, params)
        params += [cv2.CAP_PROP_CONVERT_RGB, 0]
        self._quiet = True
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # "use at own risk"
        try:
            return cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG, params)
        finally:
            cv2.utils.logging.setLogLevel(level)

    def _open_luma_direct(self) -> tuple[cv2.VideoCapture, np.ndarray] | None:
        """(raw capture, frame 0) when the decoder's pixel format starts with a full-size 8-bit
        luma plane (planar or semi-planar YUV, grey), else None.

        Raw frames of such a format are that plane; the reader then needs no colour capture to
        compare with (`_try_luma`), which saves opening and decoding the file twice.
        """
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        cap = None
        try:
            cap = self._open(luma=True)
            code = int(cap.get(cv2.CAP_PROP_CODEC_PIXEL_FORMAT) or 0) if cap.isOpened() else 0
            fmt = "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4))
            if fmt in _LUMA_FIRST:
                w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
                h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
                ok, y = cap.read()
                if (ok and y is not None and y.ndim == 2 and y.shape == (h, w)
                        and y.dtype == np.uint8 and w > 0 and h > 0):
                    return cap, y
        except cv2.error:
            pass
        finally:
            cv2.utils.logging.setLogLevel(level)
        if cap is not None:
            cap.release()
        self._quiet = False
        return None

    def _try_luma(self, first_bgr: np.ndarray) -> np.ndarray:
        """Switch to raw luma frames if the decoder gives planar YUV; check against frame 0."""
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            cap = self._open(luma=True)
            ok, y = cap.read() if cap.isOpened() else (False, None)
        finally:
            cv2.utils.logging.setLogLevel(level)
        w, h = self.size
        if not ok or y is None or y.ndim != 2 or y.shape != (h, w) or y.dtype != np.uint8:
            cap.release()
            self._quiet = False
            return first_bgr
        gray = cv2.cvtColor(first_bgr[::4, ::4], cv2.COLOR_BGR2GRAY).astype(np.float64).ravel()
        yy = y[::4, ::4].astype(np.float64).ravel()          # a sample is enough to tell
        if gray.std() > 1 and yy.std() > 1 and np.corrcoef(gray, yy)[0, 1] < 0.98:
            cap.release()                       # not the luma plane after all
            self._quiet = False
            return first_bgr
        self._cap.release()
        self._cap = cap
        self.luma = True
        self._cur = 0
        self._cache.clear()
        self._remember(0, y)
        return y

    def _try_jpeg(self, first_bgr: np.ndarray) -> np.ndarray:
        """Switch to decoding JPEG packets if the stream is JPEG and frame 0 decodes the same."""
        if self.fourcc.upper() not in ("MJPG", "JPEG", "AVRN", "MJPA", "LJPG", "DMB1"):
            return first_bgr
        cap = self._open(packets=True)
        try:
            ok = cap.isOpened() and cap.grab()
            key = ok and cap.get(cv2.CAP_PROP_LRF_HAS_KEY_FRAME) != 0
            ok, pkt = cap.retrieve() if key else (False, None)
            img = _decode_jpeg(pkt) if ok else None
        except cv2.error:
            img = None
        if (img is None or img.shape != first_bgr.shape
                or cv2.absdiff(img, first_bgr).mean() > 2.0):     # not the same picture
            cap.release()
            return first_bgr
        self._cap.release()
        self._cap = cap
        self.jpeg = True
        self._cur = 0
        self._record_time(0)
        return img

    def _key_frames(self) -> np.ndarray:
        """Indices of the key frames among the first packets (scanned once, nothing decoded)."""
        if self._keys is None:
            keys: list[int] = []
            cap = self._open(packets=True)
            try:
                k = 0
                while k < _KEY_SCAN and cap.isOpened() and cap.grab():
                    if cap.get(cv2.CAP_PROP_LRF_HAS_KEY_FRAME) != 0:
                        keys.append(k)
                    k += 1
            except cv2.error:
                keys = []
            finally:
                cap.release()
            if keys:
                self._keys = np.array(keys, dtype=np.int64)
                self._key_gap = int(np.diff(np.append(self._keys, k)).max())
                self._key_scanned = k
            else:                 # no packet flags to go by: grab up to ~50 frames forward
                self._keys = np.zeros(1, dtype=np.int64)
                self._key_gap = 32
                self._key_scanned = 0
        return self._keys

    def _seek_cost(self, i: int) -> int:
        """Frames a seek to frame i decodes: from the key frame at or before i - 16, to i."""
        if self.jpeg:
            return 1
        keys = self._key_frames()
        start = max(i - _PREROLL, 0)
        if start < self._key_scanned:
            key = int(keys[np.searchsorted(keys, start, side="right") - 1])
        else:                                # beyond the scan: assume the worst gap seen
            key = start - self._key_gap + 1
        return i - max(key, 0) + 1 + _SEEK_OVERHEAD

    def _remember(self, i: int, img: np.ndarray) -> None:
        if self.cache_size <= 0:
            return
        img.flags.writeable = False
        self._cache[i] = img
        self._cache.move_to_end(i)
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)

    def _record_time(self, i: int) -> None:
        ms = self._cap.get(cv2.CAP_PROP_POS_MSEC)
        if i >= len(self._times_ms):
            grow = np.full(max(i + 1, 2 * len(self._times_ms)) - len(self._times_ms), np.nan)
            self._times_ms = np.concatenate([self._times_ms, grow])
        self._times_ms[i] = ms
        if i == 0 and math.isfinite(ms):
            self._t0 = ms

    def _container_times_sane(self, ms: np.ndarray) -> bool:
        if len(ms) < 2:
            return bool(len(ms) == 1 and np.isfinite(ms).all())
        d = np.diff(ms) / 1000.0
        period = 1.0 / self.fps
        return bool(np.all(d > 0.2 * period) and np.all(d < 5.0 * period))

    def _mark_end(self, i: int, reason: str) -> None:
        """Reading failed at frame i: from now on the video has i frames."""
        if i >= self.n_frames:
            return
        self.n_frames = max(i, 1)
        if 0 < self.n_frames_claimed and i < self.n_frames_claimed:
            self.stopped_at = i
            self.stop_reason = reason
        for k in [k for k in self._cache if k >= self.n_frames]:
            del self._cache[k]

    def _read(self) -> tuple[bool, np.ndarray | None]:
        """The next frame; a raw-luma capture warns about its format, so it reads quietly."""
        if self.jpeg:
            if not self._cap.grab():
                return False, None
            return self._retrieve()
        if not self._quiet:
            return self._cap.read()
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            return self._cap.read()
        finally:
            cv2.utils.logging.setLogLevel(level)

    def _grab(self) -> bool:
        """Decode the next frame (without converting it); keeps the index and times in step."""
        if not self._cap.grab():
            return False
        self._cur += 1
        self._record_time(self._cur)
        return True

    def _expected_ms(self, i: int) -> float:
        if i < len(self._times_ms) and np.isfinite(self._times_ms[i]):
            return float(self._times_ms[i])
        return (self._t0 or 0.0) + 1000.0 * i / self.fps

    def _grab_to(self, i: int) -> bool:
        """Make frame i the grabbed frame: grab forward when close, else seek and verify."""
        if i == self._cur:
            return True
        ahead = i - self._cur
        if ahead > 0 and (ahead <= _PACKET_SKIP if self.jpeg else
                          ahead <= _PREROLL + 1 or ahead < self._seek_cost(i)):
            return self._grab_forward(i)         # decoding on is cheaper than a seek
        period_ms = 1000.0 / self.fps
        for back in _SEEK_BACKOFF:
            target = max(i - back, 0)
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, target)
            if not self._cap.grab():
                continue
            got_ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
            landed = target
            if np.isfinite(got_ms):
                landed = int(round((got_ms - (self._t0 or 0.0)) / period_ms))
                if abs(got_ms - self._expected_ms(landed)) > 0.5 * period_ms:
                    continue            # variable rate or odd timestamps: cannot verify here
            if landed > i or landed < 0:
                continue
            self._cur = landed
            self._record_time(landed)
            return self._grab_forward(i)
        # last resort: reopen and grab every frame from the start
        self._cap.release()
        self._cap = self._open()
        self._cur = -1
        return self._grab_forward(i)

    def _grab_forward(self, i: int) -> bool:
        while self._cur < i:
            if not self._grab():
                self._mark_end(self._cur + 1, "read failed")
                return False
        return True

    def _goto_and_read(self, i: int) -> np.ndarray | None:
        if not self._grab_to(i):
            return None
        ok, img = self._retrieve()
        if not ok or img is None:
            self._mark_end(i, "frame could not be decoded")
            return None
        return img

    def _retrieve(self) -> tuple[bool, np.ndarray | None]:
        """Decode the grabbed frame (a JPEG packet, a raw-luma frame quietly, or plain BGR)."""
        if self.jpeg:
            ok, pkt = self._cap.retrieve()
            img = _decode_jpeg(pkt) if ok else None
            return img is not None, img
        if not self._quiet:
            return self._cap.retrieve()
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            return self._cap.retrieve()
        finally:
            cv2.utils.logging.setLogLevel(level)


def _decode_jpeg(pkt: np.ndarray | None) -> np.ndarray | None:
    """A BGR image from one JPEG packet, or None if it is not a whole JPEG."""
    if pkt is None or pkt.size < 4:
        return None
    data = pkt.reshape(-1)
    if data[0] != 0xFF or data[1] != 0xD8:          # no SOI marker: not a JPEG
        return None
    try:
        return cv2.imdecode(data, cv2.IMREAD_COLOR)
    except cv2.error:
        return None
