"""Demo video: a simple face with six white markers drawn exactly at given sub-pixel positions.

The face (skin, hair, eyes, nose, lips with a mouth that opens and shows teeth) is derived from
the markers themselves, so `render_video` works for any marker track. Markers are anti-aliased
discs with analytic pixel coverage (pixel centres at integer coordinates, as in OpenCV), so the
centre of each drawn disc is the given position to well under 0.1 px.
"""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from ..errors import BadInput
from ..model import MARKERS
from .face import FaceGeometry

Codec = Literal["MJPG", "mp4v"]
EXTENSIONS: dict[str, str] = {"MJPG": ".avi", "mp4v": ".mp4"}
"""Container extension per supported codec."""

SHIFT = 4                      # fractional bits for OpenCV drawing
_ONE = 1 << SHIFT
BG_TOP, BG_BOTTOM = 112, 70    # grey background, top to bottom
SKIN = (140, 176, 226)         # BGR
SKIN_DARK = (118, 150, 200)
HAIR = (32, 48, 72)
LIP = (88, 84, 172)
MOUTH = (40, 30, 48)
TEETH = (178, 190, 200)        # light but well below the white of the markers
CLOTH = (96, 62, 40)
HAND = (86, 116, 168)
NOISE_SD, NOISE_FRAMES = 2.0, 6
FINGER = (4.0, 16.0, 4.5)      # mm: half-width, half-length, how far the tip reaches past the marker


def _pt(p: np.ndarray) -> tuple[int, int]:
    return int(round(p[0] * _ONE)), int(round(p[1] * _ONE))


def _poly(img: np.ndarray, pts: np.ndarray, color) -> None:
    cv2.fillPoly(img, [np.round(pts * _ONE).astype(np.int32)], color, cv2.LINE_AA, SHIFT)


def _ellipse(img: np.ndarray, centre: np.ndarray, axes, angle_deg: float, color) -> None:
    ax = (max(1, int(round(axes[0] * _ONE))), max(1, int(round(axes[1] * _ONE))))
    cv2.ellipse(img, _pt(centre), ax, angle_deg, 0, 360, color, -1, cv2.LINE_AA, SHIFT)


@lru_cache(maxsize=2)
def _light_and_noise(w: int, h: int) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Lighting gain map (vignette, light from the left) and a bank of sensor-noise frames."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = 0.5 * w, 0.45 * h
    r2 = ((xx - cx) / (0.8 * w)) ** 2 + ((yy - cy) / (0.8 * h)) ** 2
    gain = np.clip(1.0 - 0.22 * r2 - 0.06 * (xx - cx) / w, 0.6, 1.0)
    light = cv2.merge([(gain * 255).astype(np.uint8)] * 3)
    rng = np.random.default_rng(12345)
    bank = []
    for _ in range(NOISE_FRAMES):
        n = rng.standard_normal((h, w, 3), dtype=np.float32) * NOISE_SD
        bank.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))
    return light, bank


class _Painter:
    """Draws one frame of the face from its six marker positions.

    The colours are class attributes so that a subclass (core/demo/conditions.py) can vary them.
    """

    SKIN, SKIN_DARK, HAIR, LIP, MOUTH, TEETH, HAND = SKIN, SKIN_DARK, HAIR, LIP, MOUTH, TEETH, HAND

    def __init__(self, size: tuple[int, int], first: np.ndarray,
                 geo: FaceGeometry | None = None) -> None:
        self.w, self.h = size
        self.geo = geo or FaceGeometry.for_size(size)
        self.s = self.geo.px_per_mm
        self.background = self._background(first)
        self.light, self.noise = _light_and_noise(self.w, self.h)
        self.blur = 0.45 * self.geo.scale + 0.25

    def _background(self, first: np.ndarray) -> np.ndarray:
        col = np.linspace(BG_TOP, BG_BOTTOM, self.h, dtype=np.float32)[:, None]
        bg = np.repeat(np.repeat(col, self.w, axis=1)[:, :, None], 3, axis=2)
        bg[:, :, 0] += 6.0  # a slightly cool grey
        img = np.clip(bg, 0, 255).astype(np.uint8)
        nose = first[MARKERS.index("nose")]
        s = self.s
        top = nose[1] + 105 * s
        body = np.array([[nose[0] - 150 * s, self.h + 5], [nose[0] - 120 * s, top + 25 * s],
                         [nose[0] - 30 * s, top], [nose[0] + 30 * s, top],
                         [nose[0] + 120 * s, top + 25 * s], [nose[0] + 150 * s, self.h + 5]])
        _poly(img, body, CLOTH)
        return img

    def frame(self, xy: np.ndarray, k: int, occluded: list[tuple[int, float]],
              gain: float | None, rng: np.random.Generator) -> np.ndarray:
        img = self.background.copy()
        s = self.s
        nose, chin, top, bottom, left, right = (xy[MARKERS.index(m)] for m in MARKERS)
        d = right - left
        ang = float(np.arctan2(d[1], d[0]))
        c, sn = np.cos(ang), np.sin(ang)
        rot = np.array([[c, -sn], [sn, c]])

        def P(x: float, y: float) -> np.ndarray:   # head frame (mm from the nose) → pixels
            return nose + rot @ (np.array([x, y]) * s)

        def local(p: np.ndarray) -> np.ndarray:     # pixels → head frame mm
            return rot.T @ (p - nose) / s

        deg = np.degrees(ang)
        chin_l = local(chin)
        # neck, hair, face, jaw
        _poly(img, np.array([P(-27, 30), P(27, 30), P(29, 112), P(-29, 112)]), self.SKIN_DARK)
        _ellipse(img, P(0, -66), (76 * s, 62 * s), deg, self.HAIR)
        _ellipse(img, P(-69, -8), (8 * s, 15 * s), deg, self.SKIN_DARK)
        _ellipse(img, P(69, -8), (8 * s, 15 * s), deg, self.SKIN_DARK)
        _ellipse(img, P(0, -22), (68 * s, 84 * s), deg, self.SKIN)
        jaw_b = max(chin_l[1] + 10.0, 30.0)
        _ellipse(img, P(0, 8), (57 * s, (jaw_b - 8) * s), deg, self.SKIN)
        _ellipse(img, P(0, -78), (60 * s, 28 * s), deg, self.HAIR)
        # eyes and brows
        for side in (-1, 1):
            _ellipse(img, P(30 * side, -38), (11 * s, 4.8 * s), deg, (170, 180, 190))
            _ellipse(img, P(30 * side, -38), (4.2 * s, 4.2 * s), 0, (62, 78, 96))
            _ellipse(img, P(30 * side, -38), (1.8 * s, 1.8 * s), 0, (25, 25, 30))
            _ellipse(img, P(30 * side, -50), (12 * s, 2.2 * s), deg - 4 * side, self.HAIR)
            _ellipse(img, P(5.5 * side, 2.5), (3.2 * s, 1.7 * s), deg, (70, 92, 140))
        _poly(img, np.array([P(-2.5, -36), P(-1.0, -36), P(-5.0, -3), P(-6.5, -3.5)]),
              self.SKIN_DARK)
        self._lips(img, local(top), local(bottom), local(left), local(right), P)
        for x, y in xy:
            self._marker(img, x, y)
        for m, angle in occluded:
            p = xy[m]
            centre = p + (FINGER[1] - FINGER[2]) * s * np.array([np.sin(angle), np.cos(angle)])
            _ellipse(img, centre, (FINGER[0] * s, FINGER[1] * s), -np.degrees(angle), self.HAND)
        img = cv2.multiply(img, self.light, scale=1.0 / 255)
        img = cv2.GaussianBlur(img, (0, 0), self.blur)
        if gain is not None:
            img = cv2.convertScaleAbs(img, alpha=gain)
        pos, neg = self.noise[int(rng.integers(len(self.noise)))]
        img = cv2.subtract(cv2.add(img, pos), neg)
        return img

    def _lips(self, img, T, B, L, R, P) -> None:
        geo = self.geo
        ut, lt = geo.upper_lip, geo.lower_lip
        n = 25
        u = np.linspace(-1.0, 1.0, n)
        x = np.where(u < 0, T[0] + u * (T[0] - L[0]), T[0] + u * (R[0] - T[0]))
        y0 = L[1] + (R[1] - L[1]) * (x - L[0]) / max(R[0] - L[0], 1e-6)
        y0c = L[1] + (R[1] - L[1]) * (T[0] - L[0]) / max(R[0] - L[0], 1e-6)
        f_out = (1.0 - np.abs(u) ** 2.2) ** 0.55
        f_in = (1.0 - np.abs(u) ** 2.6) ** 0.75
        bow = 0.6 * np.exp(-(u / 0.12) ** 2)  # a hint of Cupid's bow
        up_out = y0 + (T[1] - ut / 2 - y0c) * f_out + bow
        up_in = y0 + (T[1] + ut / 2 - y0c) * f_in
        lo_in = y0 + (B[1] - lt / 2 - y0c) * f_in
        lo_in = np.maximum(lo_in, up_in)
        lo_out = y0 + (B[1] + lt / 2 - y0c) * f_out

        def pix(ys: np.ndarray) -> np.ndarray:
            return np.array([P(a, b) for a, b in zip(x, ys)])

        _poly(img, np.vstack([pix(up_out), pix(lo_out)[::-1]]), self.LIP)
        h = float(lo_in[n // 2] - up_in[n // 2])
        if h * self.s > 0.4:
            _poly(img, np.vstack([pix(up_in), pix(lo_in)[::-1]]), self.MOUTH)
            k_up = min(0.45, 2.4 / h)
            _poly(img, np.vstack([pix(up_in), pix(up_in + k_up * (lo_in - up_in))[::-1]]),
                  self.TEETH)
            k_lo = min(0.22, 1.1 / h)
            _poly(img, np.vstack([pix(lo_in - k_lo * (lo_in - up_in)), pix(lo_in)[::-1]]),
                  (150, 162, 172))

    def _marker(self, img: np.ndarray, x: float, y: float) -> None:
        """A white disc of the geometry's radius centred exactly at (x, y), analytic coverage."""
        r = self.geo.marker_radius
        x0, y0 = int(np.floor(x - r - 1)), int(np.floor(y - r - 1))
        x1, y1 = int(np.ceil(x + r + 1)) + 1, int(np.ceil(y + r + 1)) + 1
        if x1 <= 0 or y1 <= 0 or x0 >= self.w or y0 >= self.h:
            return
        xa, ya = max(x0, 0), max(y0, 0)
        xb, yb = min(x1, self.w), min(y1, self.h)
        yy, xx = np.mgrid[ya:yb, xa:xb]
        dist = np.hypot(xx - x, yy - y)
        a = np.clip(r + 0.5 - dist, 0.0, 1.0)[:, :, None]
        patch = img[ya:yb, xa:xb].astype(np.float32)
        img[ya:yb, xa:xb] = np.round(patch * (1.0 - a) + 255.0 * a).astype(np.uint8)


def video_path(out_dir: str | Path, utt_id: str, codec: str) -> Path:
    """Where the video of an utterance goes for a codec."""
    if codec not in EXTENSIONS:
        raise BadInput(f"unknown codec {codec!r}", hint=f"use one of {', '.join(EXTENSIONS)}")
    return Path(out_dir) / f"{utt_id}{EXTENSIONS[codec]}"


def render_video(markers_xy: np.ndarray, size: tuple[int, int], fps: float, path: str | Path,
                 codec: Codec = "MJPG", seed: int = 0, events: dict | None = None) -> dict:
    """Render (F, 6, 2) marker positions (MARKERS order, px) as a face video; returns file info.

    `events` (as in `<id>.events.json`): `occlusions` [{marker, frames, angle}] draw a finger
    over a marker on those frames (angle: radians from straight down to where the hand is);
    `flicker` [{frames, gain}] scales the brightness.
    """
    xy = np.asarray(markers_xy, dtype=np.float64)
    if xy.ndim != 3 or xy.shape[1:] != (len(MARKERS), 2) or len(xy) == 0:
        raise BadInput(f"marker array has shape {xy.shape}; expected (frames, {len(MARKERS)}, 2)")
    if not np.isfinite(xy).all():
        raise BadInput("marker positions contain NaN or infinite values")
    if codec not in EXTENSIONS:
        raise BadInput(f"unknown codec {codec!r}", hint=f"use one of {', '.join(EXTENSIONS)}")
    w, h = int(size[0]), int(size[1])
    path = Path(path)
    occl: dict[int, list[tuple[int, float]]] = {}
    flick: dict[int, float] = {}
    for ev in (events or {}).get("occlusions", []):
        for f in ev["frames"]:
            occl.setdefault(int(f), []).append((MARKERS.index(ev["marker"]),
                                                float(ev.get("angle", 0.0))))
    for ev in (events or {}).get("flicker", []):
        for f in ev["frames"]:
            flick[int(f)] = float(ev["gain"])
    painter = _Painter((w, h), xy[0])
    rng = np.random.default_rng([seed, 7])
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), float(fps), (w, h))
    if not writer.isOpened():
        raise BadInput(f"OpenCV cannot write {codec} video", file=path,
                       hint="try the other codec (MJPG .avi or mp4v .mp4)")
    try:
        if codec == "MJPG":
            writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 92)
        for k in range(len(xy)):
            writer.write(painter.frame(xy[k], k, occl.get(k, []), flick.get(k), rng))
    finally:
        writer.release()
    return {"file": path.name, "codec": codec, "frames_written": int(len(xy)),
            "frame_size": [w, h], "bytes": os.path.getsize(path) if path.exists() else 0}
