"""Face videos: a feature or marker track → an H.264 MP4 of the drawn face, audio muxed in."""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from ..errors import BadInput
from ..fileio import atomic_path
from ..jobs import Job
from ..model import FeatureTrack, MarkerTrack
from .face import FacePainter, FaceStyle
from .mp4 import Mp4Writer, fps_fraction, read_audio
from .rig import RestGeometry, markers_from_channels, markers_from_track, sample_channels

PROGRESS_EVERY = 25


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Presentation times k / fps of the frames covering [0, duration]."""
    n = max(1, int(math.floor(duration * fps + 1e-6)) + 1)
    return np.arange(n) / float(fps)


def _duration(end: float, audio: tuple[np.ndarray, int] | None) -> float:
    if audio is None:
        return end
    return max(end, audio[0].shape[1] / audio[1])


class ChannelFace:
    """A face driven by a feature track: frames at given times (drawn mm from the channels)."""

    def __init__(self, track: FeatureTrack, size: tuple[int, int],
                 rest: RestGeometry | None = None, style: FaceStyle | None = None,
                 markers: bool = False) -> None:
        self.track = track
        self.rest = rest or RestGeometry.from_channels(track)
        self.painter = FacePainter(size, style)
        self.markers = markers

    def geometry(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 6, 2) marker mm and (N,) eversion at `times`."""
        return markers_from_channels(sample_channels(self.track, times), self.rest)

    def frames(self, times: np.ndarray):
        """Yield one BGR frame per time."""
        rel, ev = self.geometry(np.asarray(times, dtype=np.float64))
        buf = None
        for k in range(len(rel)):
            buf = self.painter.frame(rel[k], ev[k], self.markers, out=None)
            yield buf


class MarkerFace(ChannelFace):
    """A face driven by a six-marker track (head motion removed: nose-relative)."""

    def __init__(self, markers: MarkerTrack, size: tuple[int, int],
                 rest: RestGeometry | None = None, style: FaceStyle | None = None,
                 show_markers: bool = False) -> None:
        self.track = markers
        self.rest = rest or RestGeometry.from_markers(markers)
        self.painter = FacePainter(size, style)
        self.markers = show_markers

    def geometry(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return markers_from_track(self.track, times, self.rest), np.zeros(len(times))


def _title(img: np.ndarray, text: str) -> None:
    scale = img.shape[0] / 480 * 0.7
    cv2.putText(img, text, (int(12 * scale / 0.7), int(30 * scale / 0.7)),
                cv2.FONT_HERSHEY_SIMPLEX, scale, (240, 240, 240), max(1, int(2 * scale)),
                cv2.LINE_AA)


def load_audio_source(audio) -> tuple[np.ndarray, int] | None:
    """(channels, samples) float32 and rate from a file path or an in-memory (samples, rate)."""
    if audio is None:
        return None
    if isinstance(audio, tuple):
        samples, rate = audio
        raw = np.asarray(samples)
        x = raw.astype(np.float32) / (32768.0 if raw.dtype.kind in "iu" else 1.0)
        x = x.reshape(1, -1) if x.ndim == 1 else x
        if x.shape[1] == 0:
            raise BadInput("the audio holds no samples")
        return x, int(rate)
    return read_audio(audio)


def write_face_video(face: ChannelFace, end: float, out_path: str | Path, *, fps: float = 25.0,
                     audio=None, title: str | None = None, job: Job | None = None) -> Path:
    """Render `face` from 0 to `end` s (or the audio's end) to an MP4, atomically.

    `audio` is a file path or (samples, rate) with int16 or float samples."""
    fps_fraction(fps)
    samples = load_audio_source(audio)
    times = frame_times(_duration(end, samples), fps)
    size = (face.painter.w, face.painter.h)

    def frames():
        for img in face.frames(times):
            if title:
                _title(img, title)
            yield img

    return encode_frames(out_path, size, fps, samples, frames(), len(times), job=job)


def encode_frames(out_path: str | Path, size: tuple[int, int], fps: float, samples, frames,
                  n_frames: int, *, job: Job | None = None, label: str = "rendering") -> Path:
    """Encode an iterable of BGR frames (and the audio `samples`) to an MP4 at `out_path`, atomically."""
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        writer = Mp4Writer(tmp, size, fps, samples)
        try:
            for k, img in enumerate(frames):
                writer.write(img)
                if job is not None and k % PROGRESS_EVERY == 0:
                    job.step(k, n_frames, label)
            writer.close()
        except BaseException:
            writer.abort()
            raise
    if job is not None:
        job.step(n_frames, n_frames, "rendered")
    return out_path


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = int(size[0]), int(size[1])
    except (TypeError, ValueError, IndexError):
        raise BadInput(f"video size {size!r} is not (width, height)") from None
    if w % 2 or h % 2 or w < 16 or h < 16 or w > 7680 or h > 4320:
        raise BadInput(f"video size {w}×{h} must be even, at least 16×16 and at most 7680×4320")
    return w, h


def render_channels_video(track: FeatureTrack, out_path: str | Path, *, fps: float = 25.0,
                          audio: str | Path | None = None, size: tuple[int, int] = (640, 480),
                          title: str | None = None, job: Job | None = None,
                          rest: RestGeometry | None = None) -> Path:
    """One face driven by the track's seven channels → H.264 MP4 (audio muxed when given)."""
    face = ChannelFace(track, _check_size(size), rest=rest)
    return write_face_video(face, track.end, out_path, fps=fps, audio=audio, title=title, job=job)


def render_markers_video(markers: MarkerTrack, out_path: str | Path, *, fps: float = 25.0,
                         audio: str | Path | None = None, size: tuple[int, int] = (640, 480),
                         title: str | None = None, job: Job | None = None,
                         show_markers: bool = True) -> Path:
    """One face driven by a six-marker track (nose-relative) → H.264 MP4."""
    face = MarkerFace(markers, _check_size(size), show_markers=show_markers)
    end = float(markers.times[-1]) if len(markers.times) else 0.0
    return write_face_video(face, end, out_path, fps=fps, audio=audio, title=title, job=job)
