"""Marker detection: small bright round blobs in a region of interest, with sub-pixel centroids.

Pipeline, on a grey crop of the ROI with integer image operations only: an adaptive threshold
(local mean over about twice the marker diameter, plus a margin) that flattens skin, lips and
lighting; connected components; filters on area, size, aspect and fill (teeth are large or
elongated, specular highlights tiny); then the contrast of each blob's peak against its local
surround. Centroids are intensity-weighted over the part of the blob above half its height over
the surround (background-subtracted), computed for all candidates at once.
"""
from __future__ import annotations

import math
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
    unknown_size: bool = False      # before initialisation: radius is a guess (x0.5 to x2)

    def guess(self, radius: float) -> "DetectParams":
        """Settings for finding markers of about this radius, size not known yet."""
        return DetectParams(float(radius), self.threshold, self.min_contrast, self.min_area_frac,
                            self.max_area_frac, self.max_aspect, self.min_fill, True)

    def with_radius(self, radius: float) -> "DetectParams":
        """The same settings for markers of another radius (and a known size)."""
        return DetectParams(float(radius), self.threshold, self.min_contrast, self.min_area_frac,
                            self.max_area_frac, self.max_aspect, self.min_fill, False)

    @property
    def clipped_min_contrast(self) -> float:
        """Contrast a clipped blob (peak at the sensor's white) must reach: half the threshold.

        Over bright (over-exposed) skin a white marker cannot rise `min_contrast` above its
        surround before it clips at 255; all it can show is the headroom left, so a blob that
        reaches the white level only has to stand clearly out of the sensor noise.
        """
        return 0.5 * self.threshold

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
    clipped: np.ndarray | None = None  # (N,) bool: the peak is at the sensor's white (>= CLIP_LEVEL)

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def select(self, keep: np.ndarray) -> "Detections":
        """The rows where `keep` is true (a bool mask or indices)."""
        return Detections(self.xy[keep], self.area[keep], self.contrast[keep],
                          self.roundness[keep], self.marker_like[keep], self.boxes[keep], self.roi,
                          None if self.shift is None else self.shift[keep],
                          None if self.clipped is None else self.clipped[keep])

    def relative_contrast(self) -> np.ndarray:
        """Contrast for comparing blobs with each other: a clipped blob shows only the headroom
        its surround leaves, so it counts as bright as the brightest blob."""
        if self.clipped is None or not self.clipped.any() or len(self) == 0:
            return self.contrast
        return np.where(self.clipped, self.contrast.max(), self.contrast)

    def markers(self) -> "Detections":
        """Only the marker-like candidates."""
        return self.select(self.marker_like)


_OPEN_KERNEL = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
CLIP_LEVEL = 250
"""A grey level at or above this is the sensor's white: the peak of a blob there is clipped."""
_MARGIN_LUTS: dict[int, np.ndarray] = {}


def _margin_lut(threshold: int) -> np.ndarray:
    """Grey level a pixel must exceed, per local mean: mean + threshold, or where the mean is
    so bright that less than twice the threshold is left below white, mean + half of that."""
    lut = _MARGIN_LUTS.get(threshold)
    if lut is None:
        m = np.arange(256, dtype=np.float64)
        lut = np.minimum(255, m + np.minimum(threshold, np.floor(0.5 * (255 - m))))
        lut = _MARGIN_LUTS[threshold] = lut.astype(np.uint8)
    return lut


def peak_level(gray: np.ndarray, x: float, y: float) -> int:
    """The brightest grey level in the 3x3 pixels around (x, y) (a blob's peak)."""
    gh, gw = gray.shape
    xi = min(gw - 2, max(1, int(x + 0.5)))
    yi = min(gh - 2, max(1, int(y + 0.5)))
    return int(gray[yi - 1:yi + 2, xi - 1:xi + 2].max())


def bright_mask(gray: np.ndarray, params: "DetectParams") -> np.ndarray:
    """Pixels brighter than their local mean (over `params.block`) by the threshold, the
    threshold shrinking to half the headroom left where the surround is over-exposed.

    Below a local mean of 255 - 2 x threshold this is exactly OpenCV's mean adaptive threshold
    (same box mean, same borders); above it a white marker on over-exposed skin, which cannot
    rise the full threshold before clipping, still stands out.
    """
    b = params.block
    mean = cv2.blur(gray, (b, b), borderType=cv2.BORDER_REPLICATE)
    return cv2.compare(gray, cv2.LUT(mean, _margin_lut(int(params.threshold))), cv2.CMP_GT)


def to_gray(img: np.ndarray) -> np.ndarray:
    """Grey uint8 (contiguous) of a BGR or already grey (e.g. luma) image or crop."""
    if img.ndim == 2:
        return img if img.flags.c_contiguous else np.ascontiguousarray(img)
    if not img.flags.c_contiguous:          # a crop: one contiguous copy first is faster
        img = np.ascontiguousarray(img)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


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


def components(gray: np.ndarray, params: DetectParams,
               pts: list[tuple[float, float, float]] | None = None
               ) -> tuple[list[tuple], list[int]]:
    """Bright blobs of a grey crop as plain lists (crop coordinates), and the candidate indices.

    Each blob is (x, y, area, fill, x0, y0, x1, y1) with the component's own centroid; the
    candidates pass the size and shape filters and, when `pts` [(x, y, reach^2)] is given, lie
    within reach of one of those points. Plain Python, because a frame has a few dozen blobs at
    most and numpy's per-call cost would dominate.
    """
    bw = bright_mask(gray, params)
    r = params.radius
    if r >= 2.5:
        # opening drops the one-pixel rims that the local mean leaves along dark edges (mouth
        # corners), which would otherwise join a corner marker into an elongated blob; tiny
        # markers would not survive it
        bw = cv2.morphologyEx(bw, cv2.MORPH_OPEN, _OPEN_KERNEL)
    n, _, stats, cents = cv2.connectedComponentsWithStats(bw, connectivity=8, ltype=cv2.CV_16U)
    if n <= 1:
        return [], []
    if params.unknown_size:                  # a size guess: anything from half to twice it
        disc = math.pi * r * r
        amin, amax, bmax = max(4.0, 0.25 * disc), 4.0 * disc, 5 * r + 2
    else:
        disc = math.pi * r * r
        amin, amax, bmax = params.min_area_frac * disc, params.max_area_frac * disc, 2.9 * r + 2
    aspect, min_fill = params.max_aspect, params.min_fill
    rows: list[tuple] = []
    cand: list[int] = []
    for (bx, by, w, h, a), (x, y) in zip(stats[1:].tolist(), cents[1:].tolist()):
        if a < 3:                           # one- and two-pixel specks are noise
            continue
        fill = a / (w * h)
        if w > h:
            big, small = w, h
        else:
            big, small = h, w
        if amin <= a <= amax and big <= bmax and big <= aspect * small and fill >= min_fill:
            if pts is None:
                cand.append(len(rows))
            else:
                for px, py, l2 in pts:
                    if (x - px) * (x - px) + (y - py) * (y - py) <= l2:
                        cand.append(len(rows))
                        break
        rows.append((x, y, float(a), fill, bx, by, bx + w, by + h))
    return rows, cand


def detect_gray(gray: np.ndarray, origin: tuple[int, int],
                params: DetectParams = DetectParams(), near: np.ndarray | None = None,
                reach: np.ndarray | float | None = None) -> Detections:
    """As detect(), on a grey crop whose top-left pixel is at `origin` in the image.

    With `near` (M, 2 image px) and `reach` (px, per point or one value), only blobs within
    reach of some point are measured as marker candidates (the tracker's gates); the others are
    kept as unmeasured bright blobs, which is all quality control needs of them.
    """
    ox, oy = origin
    gh, gw = gray.shape
    roi = (ox, oy, ox + gw, oy + gh)
    if gh < 8 or gw < 8:
        return _empty(roi)
    r = params.radius
    pts = None
    if near is not None and len(near):
        lim = np.broadcast_to(np.asarray(reach, dtype=np.float64) + r, (len(near),))
        pts = [(px - ox, py - oy, li * li) for (px, py), li in zip(np.asarray(near).tolist(),
                                                                    lim.tolist())]
    rows, k = components(gray, params, pts)
    if not rows:
        return _empty(roi)
    xy = np.array([row[:2] for row in rows], dtype=np.float64)
    area = np.array([row[2] for row in rows])
    contrast = np.zeros(len(rows))
    shift = np.zeros(len(rows))
    marker_like = np.zeros(len(rows), bool)
    clipped = np.zeros(len(rows), bool)
    if k:
        cx, cy, height, ok, sh = centroids(gray, xy[k, 0], xy[k, 1], params.window, True)
        xy[k, 0] = cx
        xy[k, 1] = cy
        contrast[k] = height
        shift[k] = sh
        clipped[k] = [peak_level(gray, a, b) >= CLIP_LEVEL
                      for a, b in zip(cx.tolist(), cy.tolist())]
        marker_like[k] = ok & ((height >= params.min_contrast) | (
            clipped[k] & (height >= params.clipped_min_contrast)))
        if len(k) > 1:
            _dedupe(xy, area, marker_like, r)
    xy[:, 0] += ox
    xy[:, 1] += oy
    boxes = np.array([row[4:8] for row in rows], dtype=np.intp)
    boxes[:, [0, 2]] += ox
    boxes[:, [1, 3]] += oy
    roundness = np.array([row[3] for row in rows]) / (math.pi / 4)
    return Detections(xy, area, contrast, roundness, marker_like, boxes, roi, shift, clipped)


def _empty(roi: Box) -> Detections:
    return Detections(np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros(0),
                      np.zeros(0, bool), np.zeros((0, 4), int), roi, np.zeros(0),
                      np.zeros(0, bool))


def _dedupe(xy: np.ndarray, area: np.ndarray, marker_like: np.ndarray, r: float) -> None:
    """Candidates that refined onto the same spot (fragments of one blob): keep the largest."""
    k = np.flatnonzero(marker_like).tolist()
    if len(k) < 2:
        return
    p = xy[k].tolist()
    a = area[k].tolist()
    lim = max(r, 2.0) ** 2
    for u in range(len(k)):
        for v in range(u + 1, len(k)):
            if (p[u][0] - p[v][0]) ** 2 + (p[u][1] - p[v][1]) ** 2 < lim:
                marker_like[k[u] if a[u] < a[v] else k[v]] = False


@dataclass(frozen=True)
class _Grid:
    """Offsets of the centroid window for one window size and image width.

    The patch around a point is (2 win + 5)^2: its outer one-pixel ring gives the surround, the
    inner (2 win + 1)^2 window the weights. `moments` maps window weights to
    [sum, sum x, sum y] over the round window and the same over a disc one pixel smaller.
    `both` is the ring's offsets then the window's (one gather for both).
    """

    R: int
    ring: np.ndarray        # flat offsets of the ring
    core: np.ndarray        # flat offsets of the inner window
    moments: np.ndarray     # (W*W, 9) float32
    disc: np.ndarray        # (W*W,) bool inside the round window
    both: np.ndarray        # (len(ring) + len(core),) ring then core offsets
    disc_f: np.ndarray      # (W*W,) float32 1.0 inside the round window


@dataclass(frozen=True)
class _Template:
    """The width-independent part of a _Grid: patch offsets as (dy, dx)."""

    R: int
    ring_yx: tuple[np.ndarray, np.ndarray]
    core_yx: tuple[np.ndarray, np.ndarray]
    moments: np.ndarray
    disc: np.ndarray


_TEMPLATES: dict[int, _Template] = {}
_GRIDS: dict[tuple[int, int], _Grid] = {}


def _template(win: int) -> _Template:
    t = _TEMPLATES.get(win)
    if t is None:
        R = win + 2
        o = np.arange(-R, R + 1)
        yy, xx = np.meshgrid(o, o, indexing="ij")
        yy, xx = yy.ravel(), xx.ravel()
        ring = (np.abs(yy) == R) | (np.abs(xx) == R)
        inside = (np.abs(yy) <= win) & (np.abs(xx) <= win)
        cy, cx = yy[inside], xx[inside]
        r2 = cy ** 2 + cx ** 2
        disc = r2 <= (win + 0.5) ** 2
        small = r2 <= (win - 0.5) ** 2
        mom = np.stack([disc, disc * cx, disc * cy, small, small * cx, small * cy,
                        disc * cx * cx, disc * cy * cy, disc * cx * cy],
                       axis=1).astype(np.float32)   # the last three: the blob's shape
        t = _TEMPLATES[win] = _Template(R, (yy[ring], xx[ring]), (cy, cx), mom, disc)
    return t


def _grid(win: int, width: int) -> _Grid:
    g = _GRIDS.get((win, width))
    if g is None:
        if len(_GRIDS) > 512:                  # ROI widths vary from frame to frame
            _GRIDS.clear()
        t = _template(win)
        ring = (t.ring_yx[0] * width + t.ring_yx[1]).astype(np.intp)
        core = (t.core_yx[0] * width + t.core_yx[1]).astype(np.intp)
        g = _GRIDS[(win, width)] = _Grid(t.R, ring, core, t.moments, t.disc,
                                         np.concatenate([ring, core]),
                                         t.disc.astype(np.float32))
    return g


def _window_moments(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int):
    """Shared core of centroids(): (xi, yi, ok, bg, height, moments (K, 6), core values)."""
    gh, gw = gray.shape
    if not gray.flags.c_contiguous:
        gray = np.ascontiguousarray(gray)
    g = _grid(win, gw)
    R = g.R
    xi = np.rint(x).astype(np.intp)
    yi = np.rint(y).astype(np.intp)
    ok = (xi >= R) & (yi >= R) & (xi < gw - R) & (yi < gh - R)
    if not ok.all():
        np.clip(xi, R, gw - R - 1, out=xi)
        np.clip(yi, R, gh - R - 1, out=yi)
    base = (yi * gw + xi)[:, None]
    flat = gray.reshape(-1)
    ring = flat[base + g.ring]
    mid = ring.shape[1] // 2
    bg = np.partition(ring, mid, axis=1)[:, mid].astype(np.float32)
    core = flat[base + g.core].astype(np.float32)
    height = core.max(axis=1) - bg
    wts = core - (bg + 0.5 * height)[:, None]
    np.maximum(wts, 0.0, out=wts)
    return xi, yi, ok, bg, height, wts @ g.moments, core


def centroids(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int, with_shift: bool = False
              ) -> tuple[np.ndarray, ...]:
    """Half-height intensity-weighted centroids around many (finite) points at once.

    For each point the surround is the median of a one-pixel ring two pixels outside the
    window; weights are grey minus (surround + half the peak height), clipped at zero, over a
    round window of radius win + 0.5 (round, so teeth below a lip marker stay out). Returns
    (x, y, contrast, ok); windows that leave the image (or too faint blobs) are not ok. With
    `with_shift`, also the distance between this centroid and the one over a disc one pixel
    smaller: a bright neighbour (teeth, a highlight) reaching into the window pulls them apart.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = len(x)
    gh, gw = gray.shape
    if n == 0 or gw < 2 * win + 5 or gh < 2 * win + 5:
        out = (x.copy(), y.copy(), np.zeros(n), np.zeros(n, bool))
        return out + (np.zeros(n),) if with_shift else out
    xi, yi, ok, _, height, mom, _ = _window_moments(gray, x, y, win)
    s = mom[:, 0]
    good = ok & (height > 1.0) & (s > 0)
    s = np.where(s > 0, s, 1.0)
    cx = mom[:, 1] / s
    cy = mom[:, 2] / s
    out = (xi + cx, yi + cy, height.astype(np.float64), good)
    if not with_shift:
        return out
    s2 = np.where(mom[:, 3] > 0, mom[:, 3], 1.0)
    shift = np.hypot(mom[:, 4] / s2 - cx, mom[:, 5] / s2 - cy)
    return out + (shift,)


def measure(gray: np.ndarray, x, y, win: int, iters: int = 1, settle: float = 0.5
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, contrast, ok, shift and half-height area of blobs at many (finite) points.

    With iters > 1 the window is re-centred on the centroid (a mean shift onto the nearest
    blob) until every centroid lies within `settle` px of its window's centre (the round
    window is a pixel wider than a marker's bright core, so up to 1 px off-centre is still
    unbiased), at most `iters` passes. The half-height area is the number of pixels of the
    round window above surround + half the peak height. See measure_lists() for plain lists.
    """
    xs, ys, hh, ok, shift, area = measure_lists(gray, [float(v) for v in x],
                                                [float(v) for v in y], win, iters, settle)
    return (np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64),
            np.array(hh, dtype=np.float64), np.array(ok, dtype=bool),
            np.array(shift, dtype=np.float64), np.array(area, dtype=np.float64))


_floor = math.floor
_hypot = math.hypot


def measure_lists(gray: np.ndarray, xs: list[float], ys: list[float], win: int,
                  iters: int = 1, settle: float = 0.5, box: Box | None = None,
                  shape: list[float] | None = None
                  ) -> tuple[list[float], list[float], list[float], list[bool], list[float],
                             list[float]]:
    """measure() on plain lists of floats, returning lists: the tracker's per-frame kernel.

    One gather of each point's patch (ring and window together) and a handful of numpy calls
    per pass; the per-point bookkeeping is plain Python, which beats numpy on six points.
    With `box` (x0, y0, x1, y1 inside `gray`), windows are kept inside that box as if `gray`
    were cropped to it (same results, in `gray`'s coordinates, without the copy).
    """
    n = len(xs)
    gh, gw = gray.shape
    bx0, by0, bx1, by1 = box if box is not None else (0, 0, gw, gh)
    if n == 0 or bx1 - bx0 < 2 * win + 5 or by1 - by0 < 2 * win + 5:
        return list(xs), list(ys), [0.0] * n, [False] * n, [0.0] * n, [0.0] * n
    if not gray.flags.c_contiguous:
        gray = np.ascontiguousarray(gray)
    g = _grid(win, gw)
    R = g.R
    nr = len(g.ring)
    mid = nr // 2
    offs = g.both
    moments = g.moments
    flat = gray.reshape(-1)
    lx, ly = bx0 + R, by0 + R
    hx, hy = bx1 - R - 1, by1 - R - 1
    lo = -settle
    inside = True
    xc = yc = off = mom = bg = mx = wts = None
    for _ in range(max(1, iters)):
        xc = [_floor(v + 0.5) for v in xs]
        yc = [_floor(v + 0.5) for v in ys]
        inside = lx <= min(xc) and max(xc) <= hx and ly <= min(yc) and max(yc) <= hy
        if not inside:                      # windows that leave the image: clip, not ok
            xi, yi = xc, yc
            xc = [lx if a < lx else hx if a > hx else a for a in xi]
            yc = [ly if b < ly else hy if b > hy else b for b in yi]
        patch = flat[np.add.outer([b * gw + a for a, b in zip(xc, yc)], offs)]
        ring = patch[:, :nr].copy()
        ring.partition(mid, axis=1)
        bg = ring[:, mid]
        wts = patch[:, nr:].astype(np.float32)
        mx = wts.max(axis=1)
        # weights above half height: grey - (surround + (peak - surround) / 2), clipped at 0
        np.subtract(wts, ((mx + bg) * 0.5)[:, None], out=wts)
        np.maximum(wts, 0.0, out=wts)
        mom = (wts @ moments).tolist()
        xs = []
        ys = []
        off = []
        done = True
        for m, a, b in zip(mom, xc, yc):
            s = m[0]
            if s > 0:
                ox = m[1] / s
                oy = m[2] / s
                if done and not (lo <= ox <= settle and lo <= oy <= settle):
                    done = False
            else:
                ox = oy = 0.0
            off.append((ox, oy))
            xs.append(a + ox)
            ys.append(b + oy)
        if done:
            break
    area = (np.sign(wts) @ g.disc_f).tolist()      # weights are >= 0: count the positive
    hl = (mx - bg).tolist()
    if inside:
        ok = [h > 1.0 and m[0] > 0 for h, m in zip(hl, mom)]
    else:
        ok = [a == c and b == d and h > 1.0 and m[0] > 0
              for a, c, b, d, h, m in zip(xi, xc, yi, yc, hl, mom)]
    shift = [_hypot(m[4] / m[3] - o[0], m[5] / m[3] - o[1]) if m[3] > 0 else 0.0
             for m, o in zip(mom, off)]
    if shape is not None:
        shape[:] = [elongation(m, o) for m, o in zip(mom, off)]
    return xs, ys, hl, ok, shift, [float(v) for v in area]


def elongation(m, off) -> float:
    """Variance ratio (major / minor axis) of a window's half-height weights: about 1 for a
    round marker, large when something bright (teeth, a highlight, another marker) joins it."""
    s = m[0]
    if s <= 0:
        return 1.0
    ox, oy = off
    vxx = m[6] / s - ox * ox
    vyy = m[7] / s - oy * oy
    vxy = m[8] / s - ox * oy
    tr = 0.5 * (vxx + vyy)
    d = math.sqrt(max(0.0, 0.25 * (vxx - vyy) ** 2 + vxy * vxy))
    lo = tr - d
    return (tr + d) / lo if lo > 1e-6 else 99.0


def centroid_window(gray: np.ndarray, x: float, y: float, win: int
                    ) -> tuple[float, float, float] | None:
    """One centroid (see centroids()): (x, y, contrast), or None."""
    cx, cy, h, ok = centroids(gray, np.array([x]), np.array([y]), win)
    if not ok[0]:
        return None
    return float(cx[0]), float(cy[0]), float(h[0])


def refine(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """centroids() with shift, repeated once for the points that moved off their window centre."""
    cx, cy, h, ok, sh = centroids(gray, x, y, win, True)
    again = ok & ((np.abs(cx - np.floor(x + 0.5)) > 0.75) | (np.abs(cy - np.floor(y + 0.5)) > 0.75))
    if again.any():
        k = np.flatnonzero(again)
        cx2, cy2, h2, ok2, sh2 = centroids(gray, cx[k], cy[k], win, True)
        cx[k], cy[k], h[k], sh[k] = cx2, cy2, h2, sh2
        ok[k] = ok2
    return cx, cy, h, ok, sh


def blob_shape(gray: np.ndarray, x: np.ndarray, y: np.ndarray, win: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(area above half height inside the round window, contrast) at many points."""
    x = np.nan_to_num(np.asarray(x, dtype=np.float64))
    y = np.nan_to_num(np.asarray(y, dtype=np.float64))
    gh, gw = gray.shape
    if len(x) == 0 or gw < 2 * win + 5 or gh < 2 * win + 5:
        return np.zeros(len(x)), np.zeros(len(x))
    _, _, _, bg, height, _, core = _window_moments(gray, x, y, win)
    g = _grid(win, gw)
    above = (core >= (bg + 0.5 * height)[:, None]) & g.disc
    return above.sum(axis=1).astype(np.float64), height.astype(np.float64)
