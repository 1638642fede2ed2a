"""Side-by-side video: the recording | the face driven by the measured channels | the face driven
by each synthesised model, titled, with the phone labels scrolling under them."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import SILENCE, FeatureTrack, Interval, MarkerTrack
from .mp4 import fps_fraction
from .rig import RestGeometry, markers_from_channels, sample_channels
from .face import FacePainter
from .video import encode_frames, frame_times, load_audio_source

TITLE_H, STRIP_H = 30, 64
WINDOW_S = 1.2                       # the phone strip shows t ± this many seconds
STRIP_BG, BOX, BOX_NOW, TEXT = (34, 34, 38), (70, 70, 78), (60, 120, 200), (235, 235, 235)


class VideoPanel:
    """Frames of a recorded video at given times, letterboxed to the panel size (sequential)."""

    def __init__(self, path: str | Path, size: tuple[int, int]) -> None:
        self.path = Path(path)
        self.cap = cv2.VideoCapture(str(self.path))
        if not self.cap.isOpened():
            raise BadInput("cannot open the recording's video", file=self.path)
        self.fps = self.cap.get(cv2.CAP_PROP_FPS) or 25.0
        self.size = size
        self._index, self._frame = -1, None

    def frame(self, t: float) -> np.ndarray:
        want = max(0, int(round(t * self.fps)))
        while self._index < want:
            ok, img = self.cap.read()
            if not ok:
                break
            self._index += 1
            self._frame = img
        if self._frame is None:
            return np.zeros((self.size[1], self.size[0], 3), np.uint8)
        return letterbox(self._frame, self.size)

    def close(self) -> None:
        self.cap.release()


def letterbox(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """`img` scaled to fit (w, h), centred on black."""
    w, h = size
    ih, iw = img.shape[:2]
    k = min(w / iw, h / ih)
    nw, nh = max(1, int(round(iw * k))), max(1, int(round(ih * k)))
    out = np.zeros((h, w, 3), np.uint8)
    x0, y0 = (w - nw) // 2, (h - nh) // 2
    out[y0:y0 + nh, x0:x0 + nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
    return out


class FacePanel:
    """A face driven by a feature track, drawn at the panel size with a shared rest geometry."""

    def __init__(self, track: FeatureTrack, size: tuple[int, int], rest: RestGeometry) -> None:
        self.track, self.rest = track, rest
        self.painter = FacePainter(size)

    def frames(self, times: np.ndarray):
        rel, ev = markers_from_channels(sample_channels(self.track, times), self.rest)
        return (self.painter.frame(rel[k], ev[k]) for k in range(len(times)))


@dataclass
class Panel:
    """One column of the side-by-side: its title and what it shows."""

    title: str
    source: object                   # VideoPanel | FacePanel


def phone_strip(phones: Sequence[Interval], t: float, width: int, height: int = STRIP_H
                ) -> np.ndarray:
    """The phones around time t as labelled boxes, the current one highlighted, a cursor at t."""
    img = np.full((height, width, 3), STRIP_BG, np.uint8)
    px_s = width / (2 * WINDOW_S)
    cx = width // 2
    y0, y1 = 12, height - 14
    for p in phones:
        if p.end < t - WINDOW_S or p.start > t + WINDOW_S:
            continue
        a = int(round(cx + (p.start - t) * px_s))
        b = int(round(cx + (p.end - t) * px_s))
        now = p.start <= t < p.end
        if p.label != SILENCE or now:
            cv2.rectangle(img, (a + 1, y0), (b - 1, y1), BOX_NOW if now else BOX, -1)
        label = p.label if (p.label != SILENCE or now) else ""
        if label and b - a > 6:
            scale = 0.55 if b - a > 24 else 0.4
            (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
            cv2.putText(img, label, ((a + b - tw) // 2, (y0 + y1 + th) // 2),
                        cv2.FONT_HERSHEY_SIMPLEX, scale, TEXT, 1, cv2.LINE_AA)
    cv2.line(img, (cx, 4), (cx, height - 4), (80, 200, 255), 1)
    cv2.putText(img, f"{t:6.2f} s", (6, height - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.38, TEXT, 1,
                cv2.LINE_AA)
    return img


def _title_bar(title: str, width: int) -> np.ndarray:
    img = np.full((TITLE_H, width, 3), STRIP_BG, np.uint8)
    (tw, _), _ = cv2.getTextSize(title, cv2.FONT_HERSHEY_SIMPLEX, 0.55, 1)
    cv2.putText(img, title, (max(4, (width - tw) // 2), 21), cv2.FONT_HERSHEY_SIMPLEX, 0.55,
                TEXT, 1, cv2.LINE_AA)
    return img


def shared_rest(measured: FeatureTrack | None, synthesised: Sequence[FeatureTrack],
                markers: MarkerTrack | None = None) -> RestGeometry:
    """One rest geometry for every face panel (so they are drawn at the same scale)."""
    if markers is not None:
        try:
            return RestGeometry.from_markers(markers, measured)
        except BadInput:
            pass
    if measured is not None:
        return RestGeometry.from_channels(measured)
    if not synthesised:
        raise BadInput("nothing to show: no measured or synthesised track")
    return RestGeometry.from_channels(synthesised[0])


def render_side_by_side(out_path: str | Path, *, phones: Sequence[Interval],
                        measured: FeatureTrack | None = None,
                        synthesised: Sequence[tuple[str, FeatureTrack]] = (),
                        video: str | Path | None = None, markers: MarkerTrack | None = None,
                        audio=None, fps: float = 25.0, panel_size: tuple[int, int] = (480, 360),
                        job: Job | None = None) -> Path:
    """Write the side-by-side MP4: recording | measured face | each model's face, phones below."""
    fps_fraction(fps)
    w, h = int(panel_size[0]), int(panel_size[1])
    if w % 2 or h % 2 or w < 64 or h < 48:
        raise BadInput(f"panel size {w}×{h} must be even and at least 64×48")
    rest = shared_rest(measured, [t for _, t in synthesised], markers)
    panels: list[Panel] = []
    if video is not None:
        panels.append(Panel("recording", VideoPanel(video, (w, h))))
    if measured is not None:
        panels.append(Panel("measured", FacePanel(measured, (w, h), rest)))
    panels += [Panel(name, FacePanel(tr, (w, h), rest)) for name, tr in synthesised]
    if not panels:
        raise BadInput("nothing to show: give a video, a measured track or a model's track")
    samples = load_audio_source(audio)
    ends = [tr.end for _, tr in synthesised] + ([measured.end] if measured is not None else [])
    ends += [phones[-1].end] if phones else []
    if samples is not None:
        ends.append(samples[0].shape[1] / samples[1])
    times = frame_times(max(ends or [0.0]), fps)
    width = w * len(panels)
    header = np.hstack([_title_bar(p.title, w) for p in panels])
    streams = [p.source.frames(times) if isinstance(p.source, FacePanel) else None for p in panels]
    canvas = np.zeros((TITLE_H + h + STRIP_H, width, 3), np.uint8)
    canvas[:TITLE_H] = header

    def frames():
        for t in times:
            for i, p in enumerate(panels):
                img = next(streams[i]) if streams[i] is not None else p.source.frame(t)
                canvas[TITLE_H:TITLE_H + h, i * w:(i + 1) * w] = img
            canvas[TITLE_H + h:] = phone_strip(phones, float(t), width)
            yield canvas

    try:
        return encode_frames(out_path, (width, canvas.shape[0]), fps, samples, frames(), len(times),
                             job=job, label="rendering side by side")
    finally:
        for p in panels:
            if isinstance(p.source, VideoPanel):
                p.source.close()
