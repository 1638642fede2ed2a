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

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def select(self, keep: np.ndarray) -> "Detections":
        """The rows where `keep` is true (a bool mask or indices)."""
        return Detections(self.xy[keep], self.area[keep], self.contrast[keep],
                          self.roundness[keep], self.marker_like[keep], self.boxes[keep], self.roi)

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
    n, _, stats, cents = cv2.connectedComponentsWithStats(bw, connectivity=8)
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
    k = np.flatnonzero(shape_ok)
    if len(k):
        win = 4 if params.unknown_size else params.window
        cx, cy, height, ok = centroids(gray, xy[k, 0], xy[k, 1], win)
        cx, cy, height, ok2 = centroids(gray, cx, cy, win)   # re-centred on the refined spot
        xy[k, 0], xy[k, 1], contrast[k] = cx, cy, height
        shape_ok[k] = ok & ok2
    marker_like = shape_ok & (contrast >= params.min_contrast)
    _dedupe(xy, area, marker_like, r)
    xy[:, 0] += ox
    xy[:, 1] += oy
    boxes[:, [0, 2]] += ox
    boxes[:, [1, 3]] += oy
    return Detections(xy, area, contrast, roundness, marker_like, boxes, roi)


def _empty(roi: Box) -> Detections:
    return Detections(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0),
                      np.zeros(0, bool), np.zeros((0, 4), int), roi)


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


_GRIDS: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def _grid(win: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Offsets of a (2 win + 5)^2 patch, its outer ring, and a disc mask over the inner window."""
    g = _GRIDS.get(win)
    if g is None:
        R = win + 2
        o = np.arange(-R, R + 1)
        yy, xx = np.meshgrid(o, o, indexing="ij")
        ring = (np.abs(yy) == R) | (np.abs(xx) == R)
        inner = yy[2:-2, 2:-2] ** 2 + xx[2:-2, 2:-2] ** 2
        disc = (inner <= (win + 0.5) ** 2).astype(np.float32)
        g = _GRIDS[win] = (yy, xx, ring, disc)
    return g


def centroids(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Half-height intensity-weighted centroids around many points at once.

    For each point the surround is the median of a one-pixel ring two pixels outside the
    (2 win + 1)^2 window; weights are grey minus (surround + half the peak height), clipped at
    zero. Returns (x, y, contrast, ok); windows that leave the image are not ok.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    yy, xx, ring, disc = _grid(win)
    R = win + 2
    gh, gw = gray.shape
    xi = np.rint(np.nan_to_num(x, nan=-1e6)).astype(np.intp)
    yi = np.rint(np.nan_to_num(y, nan=-1e6)).astype(np.intp)
    ok = (xi - R >= 0) & (yi - R >= 0) & (xi + R < gw) & (yi + R < gh)
    xi = np.clip(xi, R, max(gw - R - 1, R))
    yi = np.clip(yi, R, max(gh - R - 1, R))
    if gw < 2 * R + 1 or gh < 2 * R + 1:
        z = np.zeros(len(x))
        return x, y, z, np.zeros(len(x), bool)
    patch = gray[yi[:, None, None] + yy, xi[:, None, None] + xx]        # (K, S, S) uint8
    bg = np.median(patch[:, ring], axis=1).astype(np.float32)
    core = patch[:, 2:-2, 2:-2].astype(np.float32)
    height = core.reshape(len(x), -1).max(axis=1) - bg
    wts = core - (bg + 0.5 * height)[:, None, None]
    np.maximum(wts, 0.0, out=wts)
    wts *= disc                                 # round window: keeps teeth below a lip marker out
    s = wts.sum(axis=(1, 2))
    good = ok & (height > 1.0) & (s > 0)
    s = np.where(s > 0, s, 1.0)
    off = yy[2:-2, 2:-2]
    cy = (wts * off).sum(axis=(1, 2)) / s
    cx = (wts * off.T).sum(axis=(1, 2)) / s
    return xi + cx, yi + cy, height.astype(np.float64), good


def blob_shape(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(area above half height, contrast) of the blobs at many points: for occlusion checks."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    yy, xx, ring, disc = _grid(win)
    R = win + 2
    gh, gw = gray.shape
    if gw < 2 * R + 1 or gh < 2 * R + 1 or len(x) == 0:
        return np.zeros(len(x)), np.zeros(len(x))
    xi = np.clip(np.rint(np.nan_to_num(x, nan=R)).astype(np.intp), R, gw - R - 1)
    yi = np.clip(np.rint(np.nan_to_num(y, nan=R)).astype(np.intp), R, gh - R - 1)
    patch = gray[yi[:, None, None] + yy, xi[:, None, None] + xx]
    bg = np.median(patch[:, ring], axis=1).astype(np.float32)
    core = patch[:, 2:-2, 2:-2].astype(np.float32)
    height = core.reshape(len(x), -1).max(axis=1) - bg
    above = (core >= (bg + 0.5 * height)[:, None, None]) & (disc > 0)
    area = above.sum(axis=(1, 2)).astype(np.float64)
    return area, height.astype(np.float64)
