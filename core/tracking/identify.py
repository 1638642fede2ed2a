"""Marker identification: who is who at the start, and frame-to-frame assignment after that.

- `find_layout`: the six markers on the first clear frame from the expected face layout (nose on
  top, chin at the bottom, the lips between, the corners left and right).
- `snap_init`: a manual start (`--init`), checked and snapped to the detected blobs.
- `KalmanCV`: one constant-velocity Kalman filter per marker, run as a batch.
- `assign`: Hungarian matching (`scipy.optimize.linear_sum_assignment`) with gating.
- `flow_bridge`: pyramidal Lucas-Kanade optical flow for markers without a detection.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import cv2
import numpy as np

from core.errors import BadInput
from core.model import MARKERS

from .detect import Detections, centroid_window, to_gray

NOSE, CHIN, TOP, BOTTOM, LEFT, RIGHT = range(6)


@dataclass
class Layout:
    """Six identified markers on one frame: positions (6, 2) in MARKERS order, and a score."""

    xy: np.ndarray
    area: np.ndarray
    contrast: np.ndarray
    score: float


def _roles(pts: np.ndarray) -> np.ndarray:
    """For (K, 6, 2) point sets, the index permutation (K, 6) into MARKERS order.

    Left and right are the extreme x; the other four, top to bottom, are nose, top, bottom, chin.
    """
    k = pts.shape[0]
    ox = np.argsort(pts[:, :, 0], axis=1)
    left, right = ox[:, 0], ox[:, 5]
    mid = ox[:, 1:5]
    my = np.take_along_axis(pts[:, :, 1], mid, axis=1)
    oy = np.take_along_axis(mid, np.argsort(my, axis=1), axis=1)
    perm = np.empty((k, 6), dtype=np.intp)
    perm[:, NOSE], perm[:, TOP], perm[:, BOTTOM], perm[:, CHIN] = oy.T
    perm[:, LEFT], perm[:, RIGHT] = left, right
    return perm


def layout_score(xy: np.ndarray, area: np.ndarray | None = None,
                 contrast: np.ndarray | None = None) -> np.ndarray:
    """Badness of (K, 6, 2) candidate layouts in MARKERS order; inf where it is not a face.

    The face frame is the nose-chin line (tilts up to 30 degrees are allowed): the lip markers
    lie near it, one above the other and apart; the corners lie on a line across it, at the
    height of the lips and on either side; the mouth is 0.4-1.6 times as wide as nose-chin is
    long. All six blobs are of about the same size and brightness.
    """
    xy = np.asarray(xy, dtype=np.float64)
    n, c, t, b, l, r = (xy[:, i] for i in range(6))
    axis = c - n
    height = np.hypot(axis[:, 0], axis[:, 1])
    hs = np.maximum(height, 1e-6)
    ux, uy = axis[:, 0] / hs, axis[:, 1] / hs               # down the face
    vx, vy = uy, -ux                                          # across it (image left to right)

    def along(p):
        return (p[:, 0] - n[:, 0]) * ux + (p[:, 1] - n[:, 1]) * uy

    def across(p):
        return (p[:, 0] - n[:, 0]) * vx + (p[:, 1] - n[:, 1]) * vy

    width = np.hypot(r[:, 0] - l[:, 0], r[:, 1] - l[:, 1])
    w = np.maximum(width, 1e-6)
    at, ab, al, ar = along(t), along(b), along(l), along(r)
    xt, xb, xl, xr = across(t), across(b), across(l), across(r)
    ok = (width > 8) & (height > 8) & (uy > np.cos(np.radians(30)))
    ok &= (0.4 < width / hs) & (width / hs < 1.6)
    ok &= (at > 0.08 * height) & (ab - at > 0) & (ab < 0.92 * height)
    ok &= (ab - at) < 0.8 * w
    ok &= (np.abs(xt) < 0.12 * w) & (np.abs(xb) < 0.12 * w)          # lips on the midline
    ok &= (xl < -0.3 * w) & (xr > 0.3 * w)                           # corners on either side
    corner_tilt = np.abs(ar - al) / w                                 # corner line across the face
    ok &= corner_tilt < np.tan(np.radians(20))
    lo, hi = at - 0.3 * w, ab + 0.3 * w
    ok &= (al > lo) & (al < hi) & (ar > lo) & (ar < hi)
    score = (np.abs(xt) + np.abs(xb)) / w + corner_tilt + np.abs(0.5 * (al + ar) - 0.5 * (at + ab)) / w
    if area is not None:
        a = np.asarray(area, dtype=np.float64)
        ratio = a.max(axis=1) / np.maximum(a.min(axis=1), 1e-6)
        ok &= ratio < 2.2                                     # all markers are the same size
        radius = np.sqrt(median(a, axis=1) / np.pi)
        ok &= (ab - at) > 2.2 * radius                        # lip markers apart, not one blob
        score = score + 0.2 * np.log(ratio)
    if contrast is not None:
        cc = np.asarray(contrast, dtype=np.float64)
        ok &= cc.min(axis=1) > 0.35 * cc.max(axis=1)          # and about as bright
    return np.where(ok, score, np.inf)


def find_layout(det: Detections, max_candidates: int = 18) -> Layout | None:
    """The best six marker-like blobs in the expected face layout, or None."""
    m = det.markers()
    if len(m) < 6:
        return None
    if len(m) > max_candidates:                  # keep the strongest, roundest blobs
        order = np.argsort(-(m.relative_contrast() * np.minimum(m.roundness, 1.0)))
        m = m.select(np.sort(order[:max_candidates]))
    combos = np.array(list(combinations(range(len(m)), 6)), dtype=np.intp)
    pts = m.xy[combos]
    perm = _roles(pts)
    sel = np.take_along_axis(combos, perm, axis=1)
    scores = layout_score(m.xy[sel], m.area[sel], m.relative_contrast()[sel])
    best = int(np.argmin(scores))
    if not np.isfinite(scores[best]):
        return None
    idx = sel[best]
    return Layout(m.xy[idx].copy(), m.area[idx].copy(), m.contrast[idx].copy(),
                  float(scores[best]))


def parse_init(text: str) -> dict[str, tuple[float, float]]:
    """'nose=x,y;chin=x,y;...' into {name: (x, y)}; BadInput naming what is wrong."""
    out: dict[str, tuple[float, float]] = {}
    for part in filter(None, (p.strip() for p in str(text).split(";"))):
        name, sep, val = part.partition("=")
        name = name.strip().lower()
        if not sep or name not in MARKERS:
            raise BadInput(f"--init entry {part!r} is not marker=x,y", where="--init",
                           hint=f"markers are {', '.join(MARKERS)}")
        try:
            x, y = (float(v) for v in val.split(","))
        except ValueError:
            raise BadInput(f"--init entry {part!r}: position is not two numbers x,y",
                           where="--init") from None
        if name in out:
            raise BadInput(f"--init gives {name} twice", where="--init")
        out[name] = (x, y)
    return out


def check_init(init: dict, size: tuple[int, int]) -> np.ndarray:
    """A manual start as (6, 2) in MARKERS order; BadInput if a marker is missing or outside."""
    missing = [m for m in MARKERS if m not in init]
    if missing:
        raise BadInput(f"--init is missing marker(s): {', '.join(missing)}", where="--init",
                       hint="give all six: " + ";".join(f"{m}=x,y" for m in MARKERS))
    extra = [k for k in init if k not in MARKERS]
    if extra:
        raise BadInput(f"--init names unknown marker(s): {', '.join(map(str, extra))}",
                       where="--init")
    w, h = size
    xy = np.zeros((len(MARKERS), 2))
    for i, m in enumerate(MARKERS):
        try:
            x, y = (float(v) for v in init[m])
        except (TypeError, ValueError):
            raise BadInput(f"--init {m}: position is not two numbers", where="--init") from None
        if not (np.isfinite(x) and np.isfinite(y) and 0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise BadInput(f"--init {m}=({x:g}, {y:g}) is outside the image ({w}x{h})",
                           where="--init")
        xy[i] = (x, y)
    return xy


def median(a, axis: int | None = None):
    """np.median (same values, NaN where a row has one), without importing numpy.ma: numpy's
    own median imports its masked-array package on first use, a cost of several ms per run."""
    a = np.asarray(a, dtype=np.float64)
    if axis is None:
        a = a.ravel()
        axis = 0
    a = np.moveaxis(a, axis, -1)
    n = a.shape[-1]
    if n == 0:
        return np.full(a.shape[:-1], np.nan)[()]
    s = np.sort(a, axis=-1)
    k = n // 2
    out = s[..., k] if n % 2 else (s[..., k - 1] + s[..., k]) / 2.0
    bad = np.isnan(s[..., -1])                       # sorting puts NaN last
    if bad.any():
        out = np.where(bad, np.nan, out)
    return out[()] if np.ndim(out) == 0 else out


def linear_sum_assignment(cost) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost assignment of rows to columns, as scipy.optimize.linear_sum_assignment.

    The tracker's matrices are small (six markers, a few dozen candidates at most): they are
    solved here by the Hungarian method (shortest augmenting paths, as SciPy does), because
    importing SciPy's optimize package costs more CPU than tracking a short clip. Larger
    matrices go to SciPy. Returns (rows ascending, their columns).
    """
    a = np.asarray(cost, dtype=np.float64)
    if a.ndim != 2 or a.size > 4096 or not np.isfinite(a).all():
        from scipy.optimize import linear_sum_assignment as lsa
        return lsa(a)
    if a.shape[0] > a.shape[1]:
        c, r = _hungarian(a.T.tolist())
        order = np.argsort(r)
        return np.asarray(r, dtype=np.intp)[order], np.asarray(c, dtype=np.intp)[order]
    r, c = _hungarian(a.tolist())
    return np.asarray(r, dtype=np.intp), np.asarray(c, dtype=np.intp)


def _hungarian(a: list[list[float]]) -> tuple[list[int], list[int]]:
    """Rows 0..n-1 of an n x m cost list (n <= m) matched to distinct columns at least cost."""
    n = len(a)
    m = len(a[0]) if n else 0
    if n == 0 or m == 0:
        return [], []
    inf = math.inf
    u = [0.0] * (n + 1)
    v = [0.0] * (m + 1)
    p = [0] * (m + 1)                   # p[j]: row (1-based) matched to column j, 0 = none
    way = [0] * (m + 1)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv = [inf] * (m + 1)
        used = [False] * (m + 1)
        while True:
            used[j0] = True
            i0 = p[j0]
            row = a[i0 - 1]
            ui = u[i0]
            delta = inf
            j1 = 0
            for j in range(1, m + 1):
                if not used[j]:
                    cur = row[j - 1] - ui - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
    pairs = sorted((p[j] - 1, j - 1) for j in range(1, m + 1) if p[j])
    return [r for r, _ in pairs], [c for _, c in pairs]


def snap_init(xy: np.ndarray, det: Detections, frame: np.ndarray, win: int,
              snap_radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Move each manual point to the nearest marker-like blob within snap_radius.

    Points with no blob nearby are refined in place (a faint marker) or kept as given.
    Returns (xy, area (NaN where unknown), found mask).
    """
    out = np.array(xy, dtype=np.float64)
    area = np.full(len(out), np.nan)
    found = np.zeros(len(out), bool)
    m = det.markers()
    used: set[int] = set()
    if len(m):
        d = np.hypot(out[:, None, 0] - m.xy[None, :, 0], out[:, None, 1] - m.xy[None, :, 1])
        rows, cols = linear_sum_assignment(np.where(d <= snap_radius, d, 1e6))
        for i, j in zip(rows, cols):
            if d[i, j] <= snap_radius:
                out[i] = m.xy[j]
                area[i] = m.area[j]
                found[i] = True
                used.add(j)
    gray = to_gray(frame)
    for i in np.flatnonzero(~found):
        c = centroid_window(gray, out[i, 0], out[i, 1], win)
        if c is not None and np.hypot(c[0] - out[i, 0], c[1] - out[i, 1]) < snap_radius:
            out[i] = c[:2]
    return out, area, found


class KalmanCV:
    """Constant-velocity Kalman filters for M points (x and y share one covariance).

    `damping` < 1 makes the velocity decay between frames (F = [[1, d], [0, d]]): speech motion at
    video rates reverses often, and a damped prediction overshoots less. Six points per frame:
    the state is kept in plain lists (position, velocity, covariance p00, p01, p11 per point),
    which is several times quicker than numpy on arrays this small.
    """

    def __init__(self, xy, accel_sigma: float = 3.0, meas_sigma: float = 0.25,
                 init_vel_sigma: float = 3.0, damping: float = 0.5) -> None:
        pts = np.asarray(xy, dtype=np.float64).tolist()
        m = len(pts)
        self.d = float(damping)
        self.x = [p[0] for p in pts]
        self.y = [p[1] for p in pts]
        self.vx = [0.0] * m
        self.vy = [0.0] * m
        self.R = meas_sigma ** 2
        self.p00 = [self.R] * m
        self.p01 = [0.0] * m
        self.p11 = [init_vel_sigma ** 2] * m
        q = accel_sigma ** 2
        self.q00, self.q01, self.q11 = 0.25 * q, 0.5 * q, q

    @property
    def pos(self) -> np.ndarray:
        """(M, 2) current positions."""
        return np.column_stack([self.x, self.y])

    @property
    def vel(self) -> np.ndarray:
        """(M, 2) current velocities, px/frame."""
        return np.column_stack([self.vx, self.vy])

    def predict(self) -> list[tuple[float, float]]:
        """Advance one frame; returns the predicted positions."""
        d = self.d
        dd = d * d
        d2 = 2 * d
        q00, q01, q11 = self.q00, self.q01, self.q11
        x, y, vx, vy = self.x, self.y, self.vx, self.vy
        p00, p01, p11 = self.p00, self.p01, self.p11
        for i in range(len(x)):
            a = vx[i] * d
            b = vy[i] * d
            vx[i] = a
            vy[i] = b
            x[i] += a
            y[i] += b
            c = dd * p11[i]
            e = p01[i]
            p00[i] += d2 * e + c + q00
            p01[i] = d * e + c + q01
            p11[i] = c + q11
        return list(zip(x, y))

    def sigma(self) -> list[float]:
        """Innovation standard deviation of each point, px."""
        return [math.sqrt(p + self.R) for p in self.p00]

    def update(self, i: int, zx: float, zy: float) -> None:
        """Correct point i with a measured position."""
        s = self.p00[i] + self.R
        k0 = self.p00[i] / s
        k1 = self.p01[i] / s
        nx = zx - self.x[i]
        ny = zy - self.y[i]
        self.x[i] += k0 * nx
        self.y[i] += k0 * ny
        self.vx[i] += k1 * nx
        self.vy[i] += k1 * ny
        p01 = self.p01[i]
        self.p11[i] -= k1 * p01
        self.p01[i] = (1 - k0) * p01
        self.p00[i] = (1 - k0) * self.p00[i]

    def update_many(self, idx: list[int], xy: list) -> None:
        """update(i, *xy[i]) for every i in idx (one call for the whole frame)."""
        R = self.R
        x, y, vx, vy = self.x, self.y, self.vx, self.vy
        p00, p01, p11 = self.p00, self.p01, self.p11
        for i in idx:
            zx, zy = xy[i]
            a = p00[i]
            b = p01[i]
            s = a + R
            k0 = a / s
            k1 = b / s
            nx = zx - x[i]
            ny = zy - y[i]
            x[i] += k0 * nx
            y[i] += k0 * ny
            vx[i] += k1 * nx
            vy[i] += k1 * ny
            p11[i] -= k1 * b
            p01[i] = (1 - k0) * b
            p00[i] = (1 - k0) * a

    def damp(self, i: int, factor: float) -> None:
        """Slow point i down (it was not seen: stop it drifting away)."""
        self.vx[i] *= factor
        self.vy[i] *= factor

    def reset(self, i: int, xy, vel=None, vel_sigma: float = 3.0) -> None:
        """Put point i at xy (a correction), optionally with a velocity."""
        self.x[i], self.y[i] = float(xy[0]), float(xy[1])
        self.vx[i], self.vy[i] = (0.0, 0.0) if vel is None else (float(vel[0]), float(vel[1]))
        self.p00[i] = self.R
        self.p01[i] = 0.0
        self.p11[i] = vel_sigma ** 2


def assign(pred: np.ndarray, gate: np.ndarray, cand: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching of predictions (M, 2) to candidates (N, 2) within per-point gates.

    Returns (match (M,) candidate index or -1, distance (M,) to the match or inf).
    """
    m = len(pred)
    match = np.full(m, -1, dtype=np.intp)
    dist = np.full(m, np.inf)
    if len(cand) == 0:
        return match, dist
    d = np.hypot(pred[:, None, 0] - cand[None, :, 0], pred[:, None, 1] - cand[None, :, 1])
    valid = d <= gate[:, None]                  # NaN distances compare False
    per_row = valid.sum(axis=1)
    if per_row.max() == 0:
        return match, dist
    if per_row.max() == 1 and valid.sum(axis=0).max() <= 1:   # unambiguous: no search needed
        rows, cols = np.nonzero(valid)
        match[rows] = cols
        dist[rows] = d[rows, cols]
        return match, dist
    cost = np.where(valid, (d / gate[:, None]) ** 2, 1e6)
    rows, cols = linear_sum_assignment(cost)
    ok = valid[rows, cols]
    match[rows[ok]] = cols[ok]
    dist[rows[ok]] = d[rows[ok], cols[ok]]
    return match, dist


_LK = dict(winSize=(15, 15), maxLevel=2,
           criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03))


def flow_bridge(prev_gray: np.ndarray, gray: np.ndarray, pts: np.ndarray,
                max_fb_error: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Lucas-Kanade flow of pts (K, 2) from prev_gray to gray, with a forward-backward check.

    Both images share one coordinate frame. Returns (new points (K, 2), ok (K,)).
    """
    if len(pts) == 0:
        return pts.copy(), np.zeros(0, bool)
    p0 = np.ascontiguousarray(pts, dtype=np.float32).reshape(-1, 1, 2)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev_gray, gray, p0, None, **_LK)
    p0b, st2, _ = cv2.calcOpticalFlowPyrLK(gray, prev_gray, p1, None, **_LK)
    fb = np.linalg.norm((p0b - p0).reshape(-1, 2), axis=1)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < max_fb_error)
    return p1.reshape(-1, 2).astype(np.float64), ok
