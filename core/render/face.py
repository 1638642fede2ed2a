"""The 2-D face: drawn from six nose-relative marker positions (mm), head still, mouth moving.

Generalised from the demo's face (core/demo/render.py): proportions and colours are a
`FaceStyle`; the static head (hair, eyes, nose, neck) is drawn once per size, and each frame only
redraws the lower-face region (jaw, lips, mouth, teeth), which keeps rendering far above video rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..model import MARKERS

SHIFT = 4                               # fractional bits of OpenCV's sub-pixel drawing
_ONE = 1 << SHIFT
_IDX = {m: i for i, m in enumerate(MARKERS)}
REFERENCE_HEIGHT = 720
PX_PER_MM_720 = 2.35


@dataclass(frozen=True)
class FaceStyle:
    """Colours (BGR) and proportions (mm) of the drawn face."""

    background: tuple[int, int] = (112, 70)       # grey, top to bottom
    skin: tuple[int, int, int] = (140, 176, 226)
    skin_dark: tuple[int, int, int] = (118, 150, 200)
    hair: tuple[int, int, int] = (32, 48, 72)
    lip: tuple[int, int, int] = (88, 84, 172)
    mouth: tuple[int, int, int] = (40, 30, 48)
    teeth: tuple[int, int, int] = (178, 190, 200)
    lower_teeth: tuple[int, int, int] = (150, 162, 172)
    cloth: tuple[int, int, int] = (96, 62, 40)
    marker: tuple[int, int, int] = (255, 255, 255)
    nose_pos: tuple[float, float] = (0.5, 0.45)   # fraction of (width, height)
    upper_lip: float = 6.4                        # lip heights at the centre, markers in their middle
    lower_lip: float = 7.6
    jaw_margin: float = 10.0                      # jaw outline below the chin marker
    roi: tuple[float, float, float, float] = (-72.0, 2.0, 72.0, 140.0)  # redrawn region, mm
    px_per_mm_720: float = PX_PER_MM_720


def _poly(img: np.ndarray, pts: np.ndarray, color) -> None:
    cv2.fillPoly(img, [np.round(pts * _ONE).astype(np.int32)], color, cv2.LINE_AA, SHIFT)


def _ellipse(img: np.ndarray, centre, axes, angle: float, color, start: float = 0,
             end: float = 360) -> None:
    c = (int(round(centre[0] * _ONE)), int(round(centre[1] * _ONE)))
    ax = (max(1, int(round(axes[0] * _ONE))), max(1, int(round(axes[1] * _ONE))))
    cv2.ellipse(img, c, ax, angle, start, end, color, -1, cv2.LINE_AA, SHIFT)


class FacePainter:
    """Draws frames of one face at one image size from (6, 2) nose-relative marker mm."""

    def __init__(self, size: tuple[int, int], style: FaceStyle | None = None) -> None:
        self.w, self.h = int(size[0]), int(size[1])
        if self.w < 16 or self.h < 16:
            raise ValueError(f"image size {size} is too small")
        self.style = style or FaceStyle()
        self.s = self.style.px_per_mm_720 * self.h / REFERENCE_HEIGHT
        self.nose = np.array([self.style.nose_pos[0] * self.w, self.style.nose_pos[1] * self.h])
        yy, xx = np.mgrid[0:self.h, 0:self.w].astype(np.float32)
        cx, cy = self.nose
        r2 = ((xx - cx) / (0.8 * self.w)) ** 2 + ((yy - cy) / (0.8 * self.h)) ** 2
        gain = np.clip(1.0 - 0.22 * r2 - 0.06 * (xx - cx) / self.w, 0.6, 1.0)
        self.light = cv2.merge([(gain * 255).astype(np.uint8)] * 3)
        self.base = self._head()                       # unlit
        self.lit = cv2.GaussianBlur(cv2.multiply(self.base, self.light, scale=1.0 / 255), (3, 3), 0)
        x0, y0, x1, y1 = self.style.roi
        p0, p1 = self.px(np.array([x0, y0])), self.px(np.array([x1, y1]))
        self.roi = (max(0, int(p0[0])), max(0, int(p0[1])),
                    min(self.w, int(np.ceil(p1[0]))), min(self.h, int(np.ceil(p1[1]))))

    def px(self, mm: np.ndarray) -> np.ndarray:
        """Drawn mm (nose-relative, y down) → image pixels."""
        return self.nose + np.asarray(mm, dtype=np.float64) * self.s

    def _head(self) -> np.ndarray:
        st, s = self.style, self.s
        col = np.linspace(st.background[0], st.background[1], self.h, dtype=np.float32)[:, None]
        bg = np.repeat(np.repeat(col, self.w, axis=1)[:, :, None], 3, axis=2)
        bg[:, :, 0] += 6.0
        img = np.clip(bg, 0, 255).astype(np.uint8)
        P = self.px
        top = 105.0
        _poly(img, P(np.array([[-150, 400], [-120, top + 25], [-30, top], [30, top],
                               [120, top + 25], [150, 400]], dtype=np.float64)), st.cloth)
        _poly(img, P(np.array([[-27, 30], [27, 30], [29, 112], [-29, 112]], dtype=np.float64)),
              st.skin_dark)
        _ellipse(img, P([0, -66]), (76 * s, 62 * s), 0, st.hair)
        for side in (-1, 1):
            _ellipse(img, P([69 * side, -8]), (8 * s, 15 * s), 0, st.skin_dark)
        _ellipse(img, P([0, -22]), (68 * s, 84 * s), 0, st.skin)
        _ellipse(img, P([0, -78]), (60 * s, 28 * s), 0, st.hair)
        for side in (-1, 1):
            _ellipse(img, P([30 * side, -38]), (11 * s, 4.8 * s), 0, (170, 180, 190))
            _ellipse(img, P([30 * side, -38]), (4.2 * s, 4.2 * s), 0, (62, 78, 96))
            _ellipse(img, P([30 * side, -38]), (1.8 * s, 1.8 * s), 0, (25, 25, 30))
            _ellipse(img, P([30 * side, -50]), (12 * s, 2.2 * s), -4 * side, st.hair)
            _ellipse(img, P([5.5 * side, 2.5]), (3.2 * s, 1.7 * s), 0, (70, 92, 140))
        _poly(img, P(np.array([[-2.5, -36], [-1.0, -36], [-5.0, -3], [-6.5, -3.5]])), st.skin_dark)
        return img

    def frame(self, rel: np.ndarray, eversion: float = 0.0, markers: bool = False,
              out: np.ndarray | None = None) -> np.ndarray:
        """One BGR frame for (6, 2) nose-relative marker positions in mm; `eversion` in mm."""
        x0, y0, x1, y1 = self.roi
        img = self.lit.copy() if out is None else out
        if out is not None:
            np.copyto(img, self.lit)
        patch = self.base[y0:y1, x0:x1].copy()
        off = np.array([x0, y0], dtype=np.float64)
        self._lower_face(patch, np.asarray(rel, dtype=np.float64), float(eversion), off, markers)
        patch = cv2.multiply(patch, self.light[y0:y1, x0:x1], scale=1.0 / 255)
        img[y0:y1, x0:x1] = cv2.GaussianBlur(patch, (3, 3), 0)
        return img

    def _lower_face(self, img: np.ndarray, rel: np.ndarray, eversion: float, off: np.ndarray,
                    markers: bool) -> None:
        st, s = self.style, self.s

        def P(mm) -> np.ndarray:
            return self.nose - off + np.asarray(mm, dtype=np.float64) * s

        chin = rel[_IDX["chin"]]
        jaw_b = max(chin[1] + st.jaw_margin, 30.0)
        _ellipse(img, P([0.0, 8.0]), (57 * s, (jaw_b - 8.0) * s), 0, st.skin, 0, 180)
        T, B, L, R = (rel[_IDX[m]] for m in ("top", "bottom", "left", "right"))
        self._lips(img, T, B, L, R, float(np.clip(eversion, -0.5 * st.lower_lip, st.lower_lip)), P)
        if markers:
            r = 3.3 * self.h / 480
            for m in MARKERS:
                _ellipse(img, P(rel[_IDX[m]]), (r, r), 0, st.marker)

    def _lips(self, img, T, B, L, R, eversion: float, P) -> None:
        st = self.style
        ut, lt = st.upper_lip, st.lower_lip + eversion
        n = 25
        u = np.linspace(-1.0, 1.0, n)
        x = np.where(u < 0, T[0] + u * (T[0] - L[0]), T[0] + u * (R[0] - T[0]))
        span = max(R[0] - L[0], 1e-6)
        y0 = L[1] + (R[1] - L[1]) * (x - L[0]) / span
        y0c = L[1] + (R[1] - L[1]) * (T[0] - L[0]) / span
        f_out = (1.0 - np.abs(u) ** 2.2) ** 0.55
        f_in = (1.0 - np.abs(u) ** 2.6) ** 0.75
        bow = 0.6 * np.exp(-(u / 0.12) ** 2)
        up_out = y0 + (T[1] - ut / 2 - y0c) * f_out + bow
        up_in = y0 + (T[1] + ut / 2 - y0c) * f_in
        lo_in = np.maximum(y0 + (B[1] - lt / 2 - y0c) * f_in, up_in)
        lo_out = np.maximum(y0 + (B[1] + lt / 2 - y0c) * f_out, lo_in)

        def pix(ys: np.ndarray) -> np.ndarray:
            return P(np.stack([x, ys], axis=1))

        _poly(img, np.vstack([pix(up_out), pix(lo_out)[::-1]]), st.lip)
        h = float(lo_in[n // 2] - up_in[n // 2])
        if h * self.s > 0.4:
            _poly(img, np.vstack([pix(up_in), pix(lo_in)[::-1]]), st.mouth)
            k_up = min(0.45, 2.4 / h)
            _poly(img, np.vstack([pix(up_in), pix(up_in + k_up * (lo_in - up_in))[::-1]]), st.teeth)
            k_lo = min(0.22, 1.1 / h)
            _poly(img, np.vstack([pix(lo_in - k_lo * (lo_in - up_in)), pix(lo_in)[::-1]]),
                  st.lower_teeth)
