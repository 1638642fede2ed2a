"""H.264 MP4 writing with the audio muxed in, through PyAV (FFmpeg bundled; no ffmpeg binary)."""
from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import BadInput

AUDIO_RATES = (8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000, 64000, 88200, 96000)
"""Sample rates the AAC encoder accepts; other rates are resampled to 48 kHz."""


def _av():
    try:
        import av
    except ImportError:                     # pragma: no cover - pinned dependency
        raise BadInput("writing MP4 needs PyAV", hint="pip install av") from None
    return av


def fps_fraction(fps: float) -> Fraction:
    """The frame rate as an exact fraction (29.97 → 30000/1001)."""
    if not np.isfinite(fps) or fps <= 0 or fps > 240:
        raise BadInput(f"frame rate {fps} is not in (0, 240] frames/s")
    return Fraction(float(fps)).limit_denominator(1001)


def read_audio(path: str | Path) -> tuple[np.ndarray, int]:
    """(channels, samples) float32 audio and its rate, from any file FFmpeg reads."""
    av = _av()
    path = Path(path)
    if not path.is_file():
        raise BadInput("the audio file does not exist", file=path)
    try:
        with av.open(str(path)) as c:
            if not c.streams.audio:
                raise BadInput("the file has no audio stream", file=path)
            s = c.streams.audio[0]
            rs = av.AudioResampler(format="fltp", layout="mono" if s.channels == 1 else "stereo")
            chunks = [f.to_ndarray() for fr in c.decode(s) for f in rs.resample(fr)]
            chunks += [f.to_ndarray() for f in rs.resample(None)]
            rate = s.rate
    except BadInput:
        raise
    except Exception as exc:                # FFmpeg's errors: damaged or not audio at all
        raise BadInput(f"cannot read the audio: {exc}", file=path) from None
    if not chunks:
        raise BadInput("the audio file holds no samples", file=path)
    return np.concatenate(chunks, axis=1).astype(np.float32), int(rate)


class Mp4Writer:
    """Writes BGR frames as H.264 (yuv420p) at a fixed rate, plus optional AAC audio from t = 0."""

    def __init__(self, path: str | Path, size: tuple[int, int], fps: float,
                 audio: tuple[np.ndarray, int] | None = None, crf: int = 20,
                 preset: str = "superfast") -> None:
        av = _av()
        w, h = int(size[0]), int(size[1])
        if w % 2 or h % 2 or w < 16 or h < 16:
            raise BadInput(f"video size {w}×{h} must be even and at least 16×16 (H.264, yuv420p)")
        self.size = (w, h)
        self.rate = fps_fraction(fps)
        self._c = av.open(str(path), mode="w", format="mp4")
        try:
            self._v = self._c.add_stream("libx264", rate=self.rate)
            self._v.width, self._v.height, self._v.pix_fmt = w, h, "yuv420p"
            self._v.codec_context.time_base = 1 / self.rate
            self._v.options = {"crf": str(crf), "preset": preset, "tune": "zerolatency"}
            self._a = None
            self._audio = audio
            if audio is not None:
                samples, rate = audio
                out_rate = rate if rate in AUDIO_RATES else 48000
                layout = "mono" if samples.shape[0] == 1 else "stereo"
                self._a = self._c.add_stream("aac", rate=out_rate, layout=layout)
                self._a_in = (np.ascontiguousarray(samples[:2], dtype=np.float32), rate, layout)
        except Exception:
            self._c.close()
            raise
        self._n = 0
        self._av = av

    def write(self, bgr: np.ndarray) -> None:
        """Append one frame (H, W, 3) uint8 BGR; it is shown at t = index / fps."""
        frame = self._av.VideoFrame.from_ndarray(bgr, format="bgr24")
        frame.pts = self._n
        self._n += 1
        for p in self._v.encode(frame):
            self._c.mux(p)

    @property
    def frames_written(self) -> int:
        return self._n

    def _write_audio(self) -> None:
        samples, rate, layout = self._a_in
        fr = self._av.AudioFrame.from_ndarray(samples, format="fltp", layout=layout)
        fr.sample_rate = rate
        fr.pts = 0
        fr.time_base = Fraction(1, rate)
        if rate != self._a.rate:
            rs = self._av.AudioResampler(format="fltp", layout=layout, rate=self._a.rate)
            frames = rs.resample(fr) + rs.resample(None)
        else:
            frames = [fr]
        for f in frames + [None]:
            for p in self._a.encode(f):
                self._c.mux(p)

    def close(self) -> None:
        """Flush the encoders and finish the file."""
        try:
            for p in self._v.encode(None):
                self._c.mux(p)
            if self._a is not None:
                self._write_audio()
        finally:
            self._c.close()

    def abort(self) -> None:
        """Close without flushing (the caller removes the file)."""
        try:
            self._c.close()
        except Exception:                   # noqa: BLE001 - best effort on the error path
            pass


def probe(path: str | Path) -> dict:
    """What an MP4 holds: codecs, frame count, fps and durations of its streams (seconds)."""
    av = _av()
    with av.open(str(path)) as c:
        out: dict = {"streams": [s.type for s in c.streams]}
        if c.streams.video:
            v = c.streams.video[0]
            n = sum(1 for p in c.demux(v) if p.size)
            out.update(video_codec=v.codec_context.name, frames=n, fps=float(v.average_rate),
                       width=v.width, height=v.height,
                       video_duration=float(v.duration * v.time_base) if v.duration else n / float(v.average_rate))
        if c.streams.audio:
            a = c.streams.audio[0]
            out.update(audio_codec=a.codec_context.name, audio_rate=a.rate,
                       audio_duration=float(a.duration * a.time_base) if a.duration else None)
    return out


def read_frames(path: str | Path) -> np.ndarray:
    """(F, H, W, 3) BGR frames of a video file (for tests and checks; loads all)."""
    av = _av()
    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="bgr24") for f in c.decode(video=0)])
