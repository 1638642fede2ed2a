"""Marker detection: small bright round blobs in a region of interest, with sub-pixel centroids.

Pipeline, on a grey crop of the ROI with integer image operations only: an adaptive threshold
(local mean over about twice the marker diameter, plus a margin) that flattens skin, lips and
lighting; connected components; filters on area, size, aspect and fill (teeth are large or
elongated, specular highlights tiny); then the contrast of each blob's peak against its local
surround. Centroids are intensity-weighted over the part of the blob above half its height over
the surround (background-subtracted), computed for all candidates at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

Box = tuple[int, int, int, int]   # x0, y0, x1, y1 (x1, y1 exclusive)


@dataclass(frozen=True)
class DetectParams:
    """Detection settings; sizes scale with the marker radius (estimated at initialisation)."""

    radius: float = 3.5             # expected marker radius in px
    threshold: int = 22             # grey levels above the local mean to count as bright
    min_contrast: float = 35.0      # blob peak minus its surround, grey levels
    min_area_frac: float = 0.55     # of pi r^2 (r from the thresholded area at initialisation)
    max_area_frac: float = 2.4
    max_aspect: float = 1.9
    min_fill: float = 0.42          # area / bounding-box area
    unknown_size: bool = False      # before initialisation: accept a wide size range

    def with_radius(self, radius: float) -> "DetectParams":
        """The same settings for markers of another radius (and a known size)."""
        return DetectParams(float(radius), self.threshold, self.min_contrast, self.min_area_frac,
                            self.max_area_frac, self.max_aspect, self.min_fill, False)

    @property
    def block(self) -> int:
        """Block size of the local-mean threshold: about twice the marker diameter, odd."""
        return int(2 * np.ceil(2.2 * self.radius) + 1)

    @property
    def window(self) -> int:
        """Half-size of the centroid window."""
        return max(2, int(round(1.2 * self.radius)))


@dataclass
class Detections:
    """Bright blobs found in one frame, in image coordinates.

    `marker_like` rows are marker candidates; the others are bright distractors (teeth,
    highlights, merged blobs), kept with their boxes so quality control can see them.
    """

    xy: np.ndarray                  # (N, 2) sub-pixel centroids
    area: np.ndarray                # (N,) thresholded px
    contrast: np.ndarray            # (N,) peak minus surround, grey levels (0 if not measured)
    roundness: np.ndarray           # (N,) bounding-box fill relative to a disc's, ~1 for a disc
    marker_like: np.ndarray         # (N,) bool
    boxes: np.ndarray               # (N, 4) x0, y0, x1, y1
    roi: Box = (0, 0, 0, 0)
    shift: np.ndarray | None = None  # (N,) centroid shift between two window sizes (see centroids)

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def select(self, keep: np.ndarray) -> "Detections":
        """The rows where `keep` is true (a bool mask or indices)."""
        return Detections(self.xy[keep], self.area[keep], self.contrast[keep],
                          self.roundness[keep], self.marker_like[keep], self.boxes[keep], self.roi,
                          None if self.shift is None else self.shift[keep])

    def markers(self) -> "Detections":
        """Only the marker-like candidates."""
        return self.select(self.marker_like)


_OPEN_KERNEL = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def to_gray(img: np.ndarray) -> np.ndarray:
    """Grey uint8 of a BGR (or already grey) image or crop."""
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def clip_box(box: Box, size: tuple[int, int]) -> Box:
    """`box` clipped to an image of size (width, height)."""
    w, h = size
    x0, y0, x1, y1 = box
    return (max(0, int(x0)), max(0, int(y0)), min(w, int(x1)), min(h, int(y1)))


def detect(frame: np.ndarray, roi: Box | None = None,
           params: DetectParams = DetectParams()) -> Detections:
    """Bright blobs inside `roi` (default: the whole frame) of a BGR frame."""
    h, w = frame.shape[:2]
    x0, y0, x1, y1 = clip_box(roi or (0, 0, w, h), (w, h))
    return detect_gray(to_gray(frame[y0:y1, x0:x1]), (x0, y0), params)


def detect_gray(gray: np.ndarray, origin: tuple[int, int],
                params: DetectParams = DetectParams()) -> Detections:
    """As detect(), on a grey crop whose top-left pixel is at `origin` in the image."""
    ox, oy = origin
    gh, gw = gray.shape
    roi = (ox, oy, ox + gw, oy + gh)
    if gh < 8 or gw < 8:
        return _empty(roi)
    bw = cv2.adaptiveThreshold(gray, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY,
                               params.block, -params.threshold)
    # opening drops the one-pixel rims that the local mean leaves along dark edges (mouth
    # corners), which would otherwise join a corner marker into an elongated blob
    bw = cv2.morphologyEx(bw, cv2.MORPH_OPEN, _OPEN_KERNEL)
    n, _, stats, cents = cv2.connectedComponentsWithStats(bw, connectivity=8, ltype=cv2.CV_16U)
    if n <= 1:
        return _empty(roi)
    stats = stats[1:]
    keep = stats[:, 4] >= 3                 # one- and two-pixel specks are noise
    if not keep.any():
        return _empty(roi)
    stats = stats[keep]
    xy = cents[1:][keep].astype(np.float64)
    area = stats[:, 4].astype(np.float64)
    bwid = stats[:, 2]
    bhei = stats[:, 3]
    r = params.radius
    if params.unknown_size:
        size_ok = (area >= 6) & (area <= 300) & (np.maximum(bwid, bhei) <= 24)
    else:
        disc = np.pi * r * r
        size_ok = ((area >= params.min_area_frac * disc) & (area <= params.max_area_frac * disc)
                   & (np.maximum(bwid, bhei) <= 2.9 * r + 2))
    boxes = np.stack([stats[:, 0], stats[:, 1], stats[:, 0] + bwid, stats[:, 1] + bhei], axis=1)
    aspect = np.maximum(bwid, bhei) / np.maximum(np.minimum(bwid, bhei), 1)
    fill = area / (bwid * bhei)
    roundness = fill / (np.pi / 4)
    shape_ok = size_ok & (aspect <= params.max_aspect) & (fill >= params.min_fill)
    contrast = np.zeros(len(area))
    shift = np.zeros(len(area))
    k = np.flatnonzero(shape_ok)
    if len(k):
        win = 4 if params.unknown_size else params.window
        cx, cy, height, ok, sh = refine(gray, xy[k, 0], xy[k, 1], win)
        xy[k, 0], xy[k, 1], contrast[k], shift[k] = cx, cy, height, sh
        shape_ok[k] = ok
    marker_like = shape_ok & (contrast >= params.min_contrast)
    _dedupe(xy, area, marker_like, r)
    xy[:, 0] += ox
    xy[:, 1] += oy
    boxes[:, [0, 2]] += ox
    boxes[:, [1, 3]] += oy
    return Detections(xy, area, contrast, roundness, marker_like, boxes, roi, shift)


def _empty(roi: Box) -> Detections:
    return Detections(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0),
                      np.zeros(0, bool), np.zeros((0, 4), int), roi, np.zeros(0))


def _dedupe(xy: np.ndarray, area: np.ndarray, marker_like: np.ndarray, r: float) -> None:
    """Candidates that refined onto the same spot (fragments of one blob): keep the largest."""
    k = np.flatnonzero(marker_like)
    if len(k) < 2:
        return
    d = np.hypot(xy[k, 0][:, None] - xy[k, 0][None], xy[k, 1][:, None] - xy[k, 1][None])
    np.fill_diagonal(d, np.inf)
    for a, b in np.argwhere(d < max(r, 2.0)):
        if a < b and marker_like[k[a]] and marker_like[k[b]]:
            marker_like[k[a] if area[k[a]] < area[k[b]] else k[b]] = False


@dataclass(frozen=True)
class _Grid:
    """Flat offsets of a (2 win + 5)^2 patch: its outer ring, inner window and disc weights."""

    R: int
    dy: np.ndarray          # (S*S,) row offsets
    dx: np.ndarray          # (S*S,) column offsets
    ring: np.ndarray        # indices into the patch of the one-pixel outer ring
    core: np.ndarray        # indices of the inner (2 win + 1)^2 window
    disc: np.ndarray        # (W*W,) float32 1 inside the round window, else 0
    cy: np.ndarray          # (W*W,) float32 row offsets of the core
    cx: np.ndarray          # (W*W,) float32 column offsets of the core
    inner: np.ndarray       # (W*W, 3) float32 [1, x, y] inside a disc one pixel smaller


_GRIDS: dict[int, _Grid] = {}


def _grid(win: int) -> _Grid:
    g = _GRIDS.get(win)
    if g is None:
        R = win + 2
        o = np.arange(-R, R + 1)
        yy, xx = np.meshgrid(o, o, indexing="ij")
        yy, xx = yy.ravel(), xx.ravel()
        ring = np.flatnonzero((np.abs(yy) == R) | (np.abs(xx) == R))
        core = np.flatnonzero((np.abs(yy) <= win) & (np.abs(xx) <= win))
        r2 = yy[core] ** 2 + xx[core] ** 2
        disc = (r2 <= (win + 0.5) ** 2).astype(np.float32)
        small = (r2 <= (win - 0.5) ** 2).astype(np.float32)
        inner = np.stack([small, small * xx[core], small * yy[core]], axis=1).astype(np.float32)
        g = _GRIDS[win] = _Grid(R, yy, xx, ring, core, disc, yy[core].astype(np.float32),
                                xx[core].astype(np.float32), inner)
    return g


def _patches(gray: np.ndarray, x: np.ndarray, y: np.ndarray, g: _Grid
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(patches (K, S*S) uint8, centre columns, centre rows, inside-image mask)."""
    gh, gw = gray.shape
    R = g.R
    xi = np.floor(x + 0.5).astype(np.intp)
    yi = np.floor(y + 0.5).astype(np.intp)
    ok = (xi >= R) & (yi >= R) & (xi < gw - R) & (yi < gh - R)
    if not ok.all():
        xi = np.minimum(np.maximum(xi, R), gw - R - 1)
        yi = np.minimum(np.maximum(yi, R), gh - R - 1)
    if not gray.flags.c_contiguous:
        gray = np.ascontiguousarray(gray)
    flat = gray.reshape(-1)
    idx = (yi * gw + xi)[:, None] + (g.dy * gw + g.dx)[None, :]
    return flat[idx], xi, yi, ok


def centroids(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int, with_shift: bool = False
              ) -> tuple[np.ndarray, ...]:
    """Half-height intensity-weighted centroids around many points at once.

    For each point the surround is the median of a one-pixel ring two pixels outside the
    window; weights are grey minus (surround + half the peak height), clipped at zero, over a
    round window of radius win + 0.5. Returns (x, y, contrast, ok); windows that leave the
    image (or too faint blobs) are not ok. With `with_shift`, also the distance between this
    centroid and the one over a disc one pixel smaller: a bright neighbour (teeth, a highlight)
    reaching into the window pulls the two apart.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = len(x)
    g = _grid(win)
    gh, gw = gray.shape
    if n == 0 or gw < 2 * g.R + 1 or gh < 2 * g.R + 1:
        out = (x.copy(), y.copy(), np.zeros(n), np.zeros(n, bool))
        return out + (np.zeros(n),) if with_shift else out
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.all():
        x = np.where(finite, x, 0.0)
        y = np.where(finite, y, 0.0)
    patch, xi, yi, ok = _patches(gray, x, y, g)
    ring = patch[:, g.ring]
    mid = ring.shape[1] // 2
    bg = np.partition(ring, mid, axis=1)[:, mid].astype(np.float32)
    core = patch[:, g.core].astype(np.float32)
    height = core.max(axis=1) - bg
    wts = core - (bg + 0.5 * height)[:, None]
    np.maximum(wts, 0.0, out=wts)
    wts *= g.disc                               # round window: keeps teeth below a lip marker out
    s = wts.sum(axis=1)
    good = ok & finite & (height > 1.0) & (s > 0)
    s[s <= 0] = 1.0
    cx = (wts @ g.cx) / s
    cy = (wts @ g.cy) / s
    out = (xi + cx, yi + cy, height.astype(np.float64), good)
    if not with_shift:
        return out
    m = wts @ g.inner
    m0 = np.where(m[:, 0] > 0, m[:, 0], 1.0)
    shift = np.hypot(m[:, 1] / m0 - cx, m[:, 2] / m0 - cy)
    return out + (np.where(m[:, 0] > 0, shift, 0.0),)


def centroid_window(gray: np.ndarray, x: float, y: float, win: int
                    ) -> tuple[float, float, float] | None:
    """One centroid (see centroids()): (x, y, contrast), or None."""
    cx, cy, h, ok = centroids(gray, np.array([x]), np.array([y]), win)
    if not ok[0]:
        return None
    return float(cx[0]), float(cy[0]), float(h[0])


def refine(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """centroids() with shift, repeated once for the points whose nearest pixel moved."""
    cx, cy, h, ok, sh = centroids(gray, x, y, win, True)
    again = ok & ((np.floor(cx + 0.5) != np.floor(x + 0.5))
                  | (np.floor(cy + 0.5) != np.floor(y + 0.5)))
    if again.any():
        k = np.flatnonzero(again)
        cx2, cy2, h2, ok2, sh2 = centroids(gray, cx[k], cy[k], win, True)
        cx[k], cy[k], h[k], sh[k] = cx2, cy2, h2, sh2
        ok[k] = ok2
    return cx, cy, h, ok, sh


def blob_shape(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(area above half height inside the round window, contrast) at many points."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    g = _grid(win)
    gh, gw = gray.shape
    if len(x) == 0 or gw < 2 * g.R + 1 or gh < 2 * g.R + 1:
        return np.zeros(len(x)), np.zeros(len(x))
    x = np.nan_to_num(x)
    y = np.nan_to_num(y)
    patch, _, _, _ = _patches(gray, x, y, g)
    ring = patch[:, g.ring]
    mid = ring.shape[1] // 2
    bg = np.partition(ring, mid, axis=1)[:, mid].astype(np.float32)
    core = patch[:, g.core].astype(np.float32)
    height = core.max(axis=1) - bg
    above = (core >= (bg + 0.5 * height)[:, None]) & (g.disc > 0)
    return above.sum(axis=1).astype(np.float64), height.astype(np.float64)
