"""The per-frame tracking step: predict, detect in the ROI, assign, bridge, check, update.

`Tracker` holds the state between frames (Kalman filters, each marker's own blob size and
contrast, the reference mouth width, the previous frame for optical flow). The engine drives it
forwards or backwards over a video; corrected points are passed in as `fixed` and trusted.

Tracking must cost no more than decoding the video, so the step is written for speed: OpenCV and
one vectorised centroid pass on the ROI, and plain Python for the six points (numpy's per-call
cost on arrays of six would dominate).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.model import PointStatus

from .detect import (
    CLIP_LEVEL,
    DetectParams,
    blob_shape,
    clip_box,
    components,
    measure,
    measure_lists,
    peak_level,
    refine,
    to_gray,
)
from .candidates import box_near, dedupe, gated_match
from .identify import CHIN, LEFT, NOSE, RIGHT, KalmanCV, flow_bridge, median
from .qc import QCParams, geometry_problems

_AUTO, _FLAGGED, _CORRECTED, _MISSING = (int(PointStatus.AUTO), int(PointStatus.FLAGGED),
                                         int(PointStatus.CORRECTED), int(PointStatus.MISSING))
_NAN = float("nan")
_NO_CLIP = (False,) * 64         # no marker clipped (the fast path measures no peaks)


@dataclass(frozen=True)
class TrackParams:
    """Settings of the frame-to-frame tracker (px unless said otherwise)."""

    accel_sigma_frac: float = 0.04   # Kalman process noise, px/frame^2, per px of face scale
    damping: float = 0.5             # velocity decay of the Kalman model per frame
    gate_sigma: float = 4.0          # gate = gate_sigma * innovation sigma, clipped to
    gate_min_frac: float = 0.17      # [min, max] x face scale (nose-chin distance at the start);
    gate_max_frac: float = 0.35      # speech moves the jaw up to ~0.12 of it in one frame
    roi_margin: float = 0.0          # added around the predicted markers and their gates
    ema: float = 0.05                # update rate of each marker's reference size and contrast
    max_gap: int = 12                # missing runs up to this long are interpolated after tracking
    max_init_frames: int = 50        # frames searched for the first clear layout
    full_every: int = 8              # full detection at least every this many frames
    detect: DetectParams = field(default_factory=DetectParams)
    qc: QCParams = field(default_factory=QCParams)


@dataclass
class StepResult:
    """One frame's outcome for every marker."""

    xy: np.ndarray                   # (M, 2), NaN where missing
    status: np.ndarray               # (M,) int8 PointStatus
    conf: np.ndarray                 # (M,) float32
    reasons: list[list[str]]         # per marker


class Tracker:
    """Frame-to-frame state of the six markers."""

    def __init__(self, xy0: np.ndarray, frame: np.ndarray, radius: float,
                 params: TrackParams = TrackParams(), ref_width: float | None = None) -> None:
        self.p = params
        self.dp = params.detect.with_radius(radius)
        self.win = self.dp.window
        self.radius = float(radius)
        self.size = (frame.shape[1], frame.shape[0])
        xy0 = np.asarray(xy0, dtype=np.float64)
        self.m = len(xy0)
        self.scale = max(float(np.hypot(*(xy0[CHIN] - xy0[NOSE]))), 8.0)
        self.kf = KalmanCV(xy0, accel_sigma=params.accel_sigma_frac * self.scale,
                           damping=params.damping)
        self.last = xy0.tolist()                      # last output position per marker
        self.last_age = [0] * self.m                  # frames since `last` was set
        w = float(np.hypot(*(xy0[RIGHT] - xy0[LEFT])))
        self.ref_width = float(ref_width) if ref_width else w
        self._widths: list[float] = [] if ref_width else [w]
        gray = to_gray(frame)
        _, _, contrast, _, _, half = measure(gray, xy0[:, 0], xy0[:, 1], self.win)
        # each marker's own look: contrast and area above half height, updated as it goes
        self.ref_halfarea = np.maximum(half, 1.0).tolist()
        # (at least the detector's minimum; a clipped marker on over-exposed skin: its own)
        floor = np.array([self.dp.clipped_min_contrast if peak_level(gray, x, y) >= CLIP_LEVEL
                          else self.dp.min_contrast for x, y in xy0.tolist()])
        self.ref_contrast = np.maximum(contrast, floor).tolist()
        # and its peak grey level: a white marker is the brightest thing around it, while skin
        # between a finger and a shadow, or a lip highlight, can stand out as much but peaks lower
        self.ref_peak = [float(peak_level(gray, x, y)) for x, y in xy0.tolist()]
        self._peaks: list[float] | None = None
        self._rc_top = max(self.ref_contrast)         # the most contrasted marker's (per frame)
        self._clipped: list[bool] | None = None       # per marker, set by _detect for _finish
        self._near: list[list[tuple[float, float, int]]] = [[] for _ in range(self.m)]
        self._steps = 0                               # frames stepped
        self._pred: list[tuple[float, float]] = []    # this frame's predictions (_detect)
        self.prev_frame = frame
        self.prev_xy = xy0.tolist()
        self._gmin = params.gate_min_frac * self.scale
        self._gmax = params.gate_max_frac * self.scale
        self._clean = False                           # last frame all AUTO: fast path allowed
        self._since_full = 0
        # a marker's half-height blob is round (variance ratio ~1-1.3; up to ~1.8 when the
        # window is only a few px); beyond this something bright (teeth, a highlight, another
        # marker) has joined it and pulls the centroid
        self._elong = 2.0 if self.win > 3 else 2.6
        # the shift between the two centroid windows is noisier when they hold a dozen pixels
        self._shift = params.qc.distractor_shift * max(1.0, 3.0 / self.win)

    # ------------------------------------------------------------------------------------------
    def gates(self) -> list[float]:
        """Gating radius of each marker for the next frame, px."""
        k, lo, hi = self.p.gate_sigma, self._gmin, self._gmax
        out = []
        for s in self.kf.sigma():
            g = k * s
            out.append(lo if g < lo else hi if g > hi else g)
        return out

    def step(self, frame: np.ndarray, fixed: dict[int, np.ndarray] | None = None) -> StepResult:
        """Track one new frame; `fixed` maps marker index to a trusted (corrected) position."""
        self._steps += 1
        pred = self.kf.predict()
        gate = self.gates()
        if fixed:
            for i, pos in fixed.items():
                pred[i] = (float(pos[0]), float(pos[1]))
        if not fixed and self._clean and self._since_full < self.p.full_every:
            out = self._follow(frame, pred, gate)
            if out is not None:
                self._since_full += 1
                return self._finish(frame, pred, gate, None, *out)
        self._since_full = 0
        return self._finish(frame, pred, gate, fixed, *self._detect(frame, pred, gate, fixed))

    def _follow(self, frame, pred, gate):
        """Fast path: follow every marker from its prediction by a mean shift, no detection.

        Returns the per-marker measurements, or None as soon as one marker does not look like
        itself (then the frame goes through full detection and assignment).
        """
        win = self.win
        pad = win + 8                            # the window (win + 2) and a little room to move
        px = [p[0] for p in pred]
        py = [p[1] for p in pred]
        w, h = self.size
        x0 = max(0, math.floor(min(px) - pad))
        y0 = max(0, math.floor(min(py) - pad))
        x1 = min(w, math.ceil(max(px) + pad) + 1)
        y1 = min(h, math.ceil(max(py) + pad) + 1)
        el: list[float] = []
        if frame.ndim == 2 and frame.flags.c_contiguous:    # luma: measure in place
            xs, ys, hh, ok, sh, ar = measure_lists(frame, px, py, win, 4, 1.0, (x0, y0, x1, y1),
                                                   shape=el)
        else:
            gray = to_gray(frame[y0:y1, x0:x1])
            xs, ys, hh, ok, sh, ar = measure_lists(gray, [v - x0 for v in px],
                                                   [v - y0 for v in py], win, 4, 1.0, shape=el)
            xs = [v + x0 for v in xs]
            ys = [v + y0 for v in ys]
        if not all(ok) or max(sh) > self._shift or max(el) > self._elong:
            return None
        rc, ra = self.ref_contrast, self.ref_halfarea
        m = self.m
        dist = []
        for i in range(m):
            if not (0.6 * rc[i] <= hh[i] <= 1.8 * rc[i] and 0.65 * ra[i] <= ar[i] <= 1.6 * ra[i]):
                return None
            d = math.hypot(xs[i] - px[i], ys[i] - py[i])
            if d > gate[i]:
                return None
            dist.append(d)
        lim = (2 * self.radius) ** 2
        for i in range(m):
            xi, yi = xs[i], ys[i]
            for j in range(i + 1, m):
                if (xi - xs[j]) ** 2 + (yi - ys[j]) ** 2 < lim:
                    return None                  # two markers on one blob
        return ([[a, b] for a, b in zip(xs, ys)], [True] * m, [False] * m, hh, ar, dist,
                [[] for _ in range(m)])

    def _detect(self, frame, pred, gate, fixed):
        """Full path: detect blobs in the ROI, assign them, bridge the missing ones by flow."""
        m = self.m
        win = self.win
        r = self.radius
        q = self.p.qc
        self._rc_top = max(self.ref_contrast)
        # ROI: each prediction's gate, plus room for a candidate's centroid window
        pad = r + win + 3 + self.p.roi_margin
        x0 = math.floor(min(p[0] - g for p, g in zip(pred, gate)) - pad)
        y0 = math.floor(min(p[1] - g for p, g in zip(pred, gate)) - pad)
        x1 = math.ceil(max(p[0] + g for p, g in zip(pred, gate)) + pad) + 1
        y1 = math.ceil(max(p[1] + g for p, g in zip(pred, gate)) + pad) + 1
        x0, y0, x1, y1 = clip_box((x0, y0, x1, y1), self.size)
        gray = to_gray(frame[y0:y1, x0:x1])
        pts = [(px - x0, py - y0, (g + r) * (g + r)) for (px, py), g in zip(pred, gate)]
        rows, cand = components(gray, self.dp, pts)
        # sub-pixel centroids of the candidates (image coordinates)
        cands: list[list[float]] = []       # [x, y, contrast, shift, row, half-height area]
        if cand:
            el: list[float] = []
            cx, cy, hh, ok, sh, ar = measure_lists(gray, [rows[j][0] for j in cand],
                                                   [rows[j][1] for j in cand], win, shape=el)
            min_c = self.dp.min_contrast
            clip_c = self.dp.clipped_min_contrast
            for x, y, h, o, s_, a_, j, e in zip(cx, cy, hh, ok, sh, ar, cand, el):
                if not o or h < clip_c:
                    continue
                # a peak at the sensor's white (as white markers usually are): its contrast is
                # only the headroom its surround leaves, not evidence of what it is
                peak = peak_level(gray, x, y)
                clipped = peak >= CLIP_LEVEL
                if h >= min_c or clipped:
                    cands.append([x + x0, y + y0, h, s_, j, a_, e, clipped, peak])
            if len(cands) > 1:
                cands = dedupe(cands, rows, max(r, 2.0))
        if fixed and cands:                  # a corrected point owns its blob
            lim = max(2.0, r) ** 2
            cands = [c for c in cands if all((c[0] - p[0]) ** 2 + (c[1] - p[1]) ** 2 > lim
                                             for p in fixed.values())]
        free = [i for i in range(m) if not fixed or i not in fixed]
        self._pred = pred
        match, dist = gated_match(pred, gate, cands, free, self._looks)
        xy = [[_NAN, _NAN] for _ in range(m)]
        reasons: list[list[str]] = [[] for _ in range(m)]
        contrast = [0.0] * m
        area = [0.0] * m
        clipped = self._clipped = [False] * m
        peaks = self._peaks = [-1.0] * m
        for i in free:
            j = match[i]
            if j >= 0:
                c = cands[j]
                xy[i] = [c[0], c[1]]
                contrast[i] = c[2]
                area[i] = c[5]
                clipped[i] = c[7]
                peaks[i] = c[8]
        measured = [match[i] >= 0 for i in range(m)]
        lost = [i for i in free if match[i] < 0]
        rescue = [i for i in lost if self.last_age[i] == 0]
        if rescue:                           # seen a frame ago: merged into a bigger blob?
            self._rescue(gray, (x0, y0), rescue, pred, gate, xy, measured, contrast, area,
                         dist, reasons)
            lost = [i for i in lost if not measured[i]]
        bridged = [False] * m
        if lost:
            self._bridge(frame, lost, pred, gate, xy, bridged, reasons)
        # checks that need the detections: extra blobs in a gate, distractors
        used = set(j for j in match if j >= 0)
        spare = [c for j, c in enumerate(cands) if j not in used]
        self._remember_neighbours(xy, match, spare)
        for i in free:
            if not (measured[i] or bridged[i]):
                continue
            px, py = pred[i]
            g2 = gate[i] * gate[i]
            if measured[i]:
                # ambiguous only if another blob that could be this marker is about as close
                # to the prediction as the one taken (a lip highlight well beyond it is not)
                lim = 2.0 * dist[i] + 2.0 * r
                g2 = min(g2, lim * lim)
                if any((c[0] - px) ** 2 + (c[1] - py) ** 2 <= g2 and self._looks(i, c)
                       for c in spare):
                    reasons[i].append("extra_detection")
            elif any((c[0] - px) ** 2 + (c[1] - py) ** 2 <= g2 for c in spare):
                reasons[i].append("extra_detection")
            if match[i] >= 0:
                c = cands[match[i]]
                if c[6] > self._elong and "distractor" not in reasons[i]:
                    reasons[i].append("distractor")  # not round: something bright joins it
                if c[3] > 2 * self._shift or (
                        c[3] > self._shift and box_near(rows, c[4], c[0] - x0, c[1] - y0,
                                                         win + q.distractor_gap)):
                    reasons[i].append("distractor")  # teeth or a highlight pulls the centroid
        return xy, measured, bridged, contrast, area, dist, reasons

    def _finish(self, frame, pred, gate, fixed, xy, measured, bridged, contrast, area, dist,
                reasons) -> StepResult:
        """Checks common to both paths, status and confidence, then the state update."""
        m = self.m
        q = self.p.qc
        status = [_AUTO] * m
        conf = [0.0] * m
        if fixed:
            for i, pos in fixed.items():
                xy[i] = [float(pos[0]), float(pos[1])]
                status[i] = _CORRECTED
                conf[i] = 1.0
        rc, ra = self.ref_contrast, self.ref_halfarea
        last, age = self.last, self.last_age
        low_c, occ_a, merged_a = q.low_contrast, q.occlusion_area, q.merged_area
        limit = q.jump_frac * self.scale
        gmin = self._gmin
        have = [a or b for a, b in zip(measured, bridged)]
        clipped = self._clipped or _NO_CLIP                # set by _detect only
        peaks = self._peaks
        self._clipped = self._peaks = None
        for i in range(m):
            r = reasons[i]
            if measured[i]:
                if contrast[i] < low_c * rc[i] and not clipped[i]:
                    r.append("low_contrast")
                if area[i] < occ_a * ra[i]:                  # partly covered
                    r.append("occlusion")
                elif area[i] > merged_a * ra[i] and "distractor" not in r:
                    r.append("distractor")   # grown: something bright touches it
            if have[i]:
                lx, ly = last[i]
                if math.hypot(xy[i][0] - lx, xy[i][1] - ly) > limit * (1 + age[i]):
                    r.append("jump")
                elif age[i] and dist[i] > gmin:
                    r.append("jump")        # found again, far from where it was lost
        for i in geometry_problems(xy, self.ref_width, q):
            if have[i] and "geometry" not in reasons[i]:
                reasons[i].append("geometry")
        self._credible(xy, have, measured, bridged, dist, reasons, status)
        self._collapse(xy, have, measured, bridged, dist, pred, reasons, status)
        # status and confidence, then the filters and the reference statistics
        kf = self.kf
        ema = self.p.ema
        clean = True
        seen = []                                   # markers whose filter takes this position
        face = self._face_step(xy, measured) if not all(have) else (0.0, 0.0)
        for i in range(m):
            if status[i] == _CORRECTED:
                kf.reset(i, xy[i], vel=(kf.vx[i], kf.vy[i]))
                last[i] = xy[i]
                age[i] = 0
                clean = False
                continue
            if not have[i]:
                status[i] = _MISSING
                # a hidden marker is looked for where it was last seen, moved with the face:
                # its own velocity (perhaps from a bad last measurement) would carry the
                # prediction away until the marker, back in view, lay outside every gate
                bx, by = (last[i][0], last[i][1]) if age[i] == 0 else (kf.x[i], kf.y[i])
                kf.x[i] = bx + face[0]
                kf.y[i] = by + face[1]
                kf.vx[i] = kf.vy[i] = 0.0
                age[i] += 1
                clean = False
                continue
            if bridged[i]:
                status[i] = _FLAGGED
                conf[i] = 0.35
                clean = False
            else:
                c = contrast[i] / rc[i]
                a_ = area[i] / ra[i]
                d_ = dist[i] / gate[i]
                if c > 1.0:
                    c = 1.0
                if a_ > 1.0:
                    a_ = 1.0
                if d_ > 1.0:
                    d_ = 1.0
                cf = math.sqrt(c * a_) * (1.0 - 0.5 * d_ * d_)
                if reasons[i]:
                    status[i] = _FLAGGED
                    cf *= 0.5
                    clean = False
                else:
                    rc[i] += ema * (contrast[i] - rc[i])
                    ra[i] += ema * (area[i] - ra[i])
                    if peaks and peaks[i] >= 0:
                        self.ref_peak[i] += ema * (peaks[i] - self.ref_peak[i])
                conf[i] = cf
            seen.append(i)
            last[i] = xy[i]
            age[i] = 0
        kf.update_many(seen, xy)
        if len(self._widths) < 10 and measured[LEFT] and measured[RIGHT]:
            self._widths.append(math.hypot(xy[RIGHT][0] - xy[LEFT][0],
                                           xy[RIGHT][1] - xy[LEFT][1]))
            self.ref_width = float(median(self._widths))
        self.prev_frame = frame
        self.prev_xy = [xy[i] if have[i] or status[i] == _CORRECTED else [kf.x[i], kf.y[i]]
                        for i in range(m)]
        self._clean = clean
        return StepResult(np.array(xy), np.array(status, dtype=np.int8),
                          np.array(conf, dtype=np.float32), reasons)

    def _face_step(self, xy, measured) -> tuple[float, float]:
        """How the face moved since the last frame: the median step of the markers measured
        on both frames (none if fewer than two)."""
        prev, age = self.prev_xy, self.last_age
        steps = [(xy[i][0] - prev[i][0], xy[i][1] - prev[i][1]) for i in range(self.m)
                 if measured[i] and age[i] == 0]
        k = len(steps)
        if k < 2:
            return 0.0, 0.0
        sx = sorted(v[0] for v in steps)
        sy = sorted(v[1] for v in steps)
        return 0.5 * (sx[(k - 1) // 2] + sx[k // 2]), 0.5 * (sy[(k - 1) // 2] + sy[k // 2])

    def _credible(self, xy, have, measured, bridged, dist, reasons, status) -> None:
        """Unplace the points whose position is not evidence of the marker (they become missing,
        so they are interpolated and stay in the review queue, and the filter does not follow).

        - A jump (faster than a face moves) is some other blob; a blob smaller or fainter than
          the marker's own (`occlusion`, `low_contrast`) is a marker partly covered, whose
          centroid lies on the visible part, or the edge of what covers it.
        - A point carried by optical flow only is kept unless it jumped or left the layout.
        - A marker that was not seen on the previous frame (covered by a finger, lost) is found
          again only on a blob that looks like it on its own: its size and contrast, alone in
          its gate, in the layout, no farther than a frame's speech movement (`jump`) from
          where it was hidden (the prediction: where it was last seen, moved with the face),
          and not where a blob beside it was while it was visible (`_remember_neighbours`).
          A bright neighbour pulling its centroid (`distractor`) is kept and flagged if it is
          close to that prediction. Anything else (the finger's edge, a partly uncovered
          marker, a lip highlight) is not placed: it stays missing, in the review queue.
        """
        if not any(reasons):
            return
        age = self.last_age
        for i in range(self.m):
            r = reasons[i]
            if not (have[i] and r) or status[i] == _CORRECTED:
                continue
            if bridged[i]:
                drop = "jump" in r or "geometry" in r
            elif age[i]:
                # a bright neighbour pulling the centroid is allowed close to where the marker
                # was hidden (as in _rescue), not farther
                drop = r != ["distractor"] or dist[i] > 0.5 * self._gmin
            else:                               # partly hidden, or some other blob
                drop = "jump" in r or "occlusion" in r or "low_contrast" in r
            if drop:
                have[i] = measured[i] = bridged[i] = False
                xy[i] = [_NAN, _NAN]
                if "missing" not in r:
                    r.insert(0, "missing")

    def _collapse(self, xy, have, measured, bridged, dist, pred, reasons, status) -> None:
        """Two markers on one blob are never both right: the one farther from its prediction
        loses its position (missing, so the filter does not follow the other marker's blob),
        and both are flagged `collapse`."""
        lim = (1.5 * self.radius) ** 2
        m = self.m
        for i in range(m):
            for j in range(i + 1, m):
                if not (have[i] and have[j]):
                    continue
                if (xy[i][0] - xy[j][0]) ** 2 + (xy[i][1] - xy[j][1]) ** 2 >= lim:
                    continue
                if status[i] == _CORRECTED and status[j] == _CORRECTED:
                    continue
                di = math.hypot(xy[i][0] - pred[i][0], xy[i][1] - pred[i][1])
                dj = math.hypot(xy[j][0] - pred[j][0], xy[j][1] - pred[j][1])
                lose = j if (di <= dj or status[i] == _CORRECTED) and status[j] != _CORRECTED \
                    else i
                for k in (i, j):
                    if "collapse" not in reasons[k]:
                        reasons[k].append("collapse")
                have[lose] = measured[lose] = bridged[lose] = False
                xy[lose] = [_NAN, _NAN]

    def _rescue(self, gray, origin, lost, pred, gate, xy, measured, contrast, area, dist,
                reasons) -> None:
        """Follow lost markers from their predictions by mean shift; keep what looks like them.

        This finds a marker that the threshold joined to a neighbouring bright blob (teeth at
        low resolution): it is measured, and flagged as a distractor if the neighbour pulls
        its centroid. Only for markers seen on the previous frame, and only close to their
        prediction: a marker that is gone (covered) must not wander onto the teeth.
        """
        x0, y0 = origin
        cx, cy, hh, ok, sh, ar = measure(gray, [pred[i][0] - x0 for i in lost],
                                         [pred[i][1] - y0 for i in lost], self.win, iters=4,
                                         settle=1.0)
        lim = (2 * self.radius) ** 2
        for j, i in enumerate(lost):
            if not ok[j]:
                continue
            x, y = float(cx[j]) + x0, float(cy[j]) + y0
            c = [x, y, float(hh[j]), float(sh[j]), -1, float(ar[j])]
            d = math.hypot(x - pred[i][0], y - pred[i][1])
            rc, ra = self.ref_contrast[i], self.ref_halfarea[i]
            # a bright neighbour in the surround (teeth below an upper-lip marker at low
            # resolution) lowers the measured contrast: accept down to the QC's own limit
            clip = peak_level(gray, float(cx[j]), float(cy[j])) >= CLIP_LEVEL
            if not ((self.p.qc.low_contrast * rc <= c[2] or (
                        clip and c[2] >= self.dp.clipped_min_contrast))
                    and c[2] <= 1.8 * max(rc, self._rc_top)
                    and 0.65 * ra <= c[5] <= 1.5 * ra and d <= 0.5 * self._gmin):
                continue
            if any(measured[k] and (xy[k][0] - x) ** 2 + (xy[k][1] - y) ** 2 < lim
                   for k in range(self.m) if k != i):
                continue                     # that blob is another marker's
            xy[i] = [x, y]
            measured[i] = True
            contrast[i], area[i], dist[i] = c[2], c[5], d
            self._clipped[i] = clip
            if c[3] > self._shift:
                reasons[i].append("distractor")

    def _remember_neighbours(self, xy, match, spare) -> None:
        """For each marker seen here, the offsets of the marker-like blobs beside it (3 marker
        radii to a gate away) that are no marker (lip highlights, glints), each remembered for
        four full detections after it was last seen there. When the marker is
        covered they are still there, where they were relative to it, and `_looks` does not
        take them for it: the marker is missing instead of jumping onto a highlight."""
        if not spare:
            return
        reach = (self._gmax + self.radius) ** 2
        close = (3.0 * self.radius) ** 2           # nearer ones touch it: extra_detection
        same = (2.0 * self.radius) ** 2
        now = self._steps
        keep = 4 * self.p.full_every                # frames a neighbour is remembered unseen
        for i in range(self.m):
            if match[i] < 0 or self.last_age[i]:
                continue
            x, y = xy[i]
            new = [(c[0] - x, c[1] - y, now) for c in spare
                   if close < (c[0] - x) ** 2 + (c[1] - y) ** 2 <= reach
                   and self._looks(i, c, False)]
            # a frame that misses one (a finger over it) does not forget it at once
            old = [o for o in self._near[i] if now - o[2] <= keep
                   and all((o[0] - a) ** 2 + (o[1] - b) ** 2 >= same for a, b, _ in new)]
            self._near[i] = new + old

    def _looks(self, i: int, c: list[float], beside: bool = True) -> bool:
        """Whether candidate c = [x, y, contrast, shift, row, area] could be marker i.

        Size is the marker's own; contrast must reach 0.4 of its own, but may exceed it as far
        as 2.5 times the most contrasted marker's: a lip marker's contrast is measured against
        the median of its surround, which jumps when the lip edge (bright skin on one side, lip
        on the other) crosses it, so a marker can be three times as contrasted as when it was
        first seen, while nothing brighter than every marker is a marker. A clipped candidate
        (its peak at the sensor's white, over-exposed surround) passed the detector's clipped
        contrast and is judged by its size: its contrast only says how bright its surround is.
        Its peak must come within half its contrast of the marker's own peak level.
        """
        rc, ra = self.ref_contrast[i], self.ref_halfarea[i]
        if not ((0.4 * rc <= c[2] or c[7]) and c[2] <= 2.5 * self._rc_top
                and 0.45 * ra <= c[5] <= 1.6 * ra and c[8] >= self.ref_peak[i] - 0.5 * rc):
            return False
        if beside and self._near[i]:        # not a blob that was beside it while it was seen
            px, py = self._pred[i]
            lim = (2.0 * self.radius) ** 2
            for ox, oy, _ in self._near[i]:
                if (c[0] - px - ox) ** 2 + (c[1] - py - oy) ** 2 < lim:
                    return False
        return True

    # ------------------------------------------------------------------------------------------
    def _bridge(self, frame, lost, pred, gate, xy, bridged, reasons) -> None:
        """Optical flow for markers that found no detection; keep it only if a marker is there."""
        idx = np.array(lost)
        src = np.array(self.prev_xy)[idx]
        prd = np.array(pred)[idx]
        gts = np.array(gate)[idx]
        reach = float(gts.max()) + 3 * self.win + 8
        bx0, by0 = np.floor(np.minimum(src.min(axis=0), prd.min(axis=0)) - reach)
        bx1, by1 = np.ceil(np.maximum(src.max(axis=0), prd.max(axis=0)) + reach)
        bx0, by0, bx1, by1 = clip_box((bx0, by0, bx1 + 1, by1 + 1), self.size)
        if bx1 - bx0 < 16 or by1 - by0 < 16:
            for i in lost:
                reasons[i].append("missing")
            return
        g0 = to_gray(self.prev_frame[by0:by1, bx0:bx1])
        g1 = to_gray(frame[by0:by1, bx0:bx1])
        off = np.array([bx0, by0], dtype=np.float64)
        moved, ok = flow_bridge(g0, g1, src - off)
        ok &= np.hypot(*(moved + off - prd).T) <= gts * 1.5
        cx, cy, height, ok2, _ = refine(g1, moved[:, 0], moved[:, 1], self.win)
        area, _ = blob_shape(g1, cx, cy, self.win)
        ref_c = np.array(self.ref_contrast)[idx]
        ref_h = np.array(self.ref_halfarea)[idx]
        # flow carries a position forward from where the marker was seen on the previous frame
        # (measured or bridged); it cannot start from the filter's guess for a hidden marker
        seen = np.array([self.last_age[i] == 0 for i in lost])
        real = seen & ok & ok2 & (height >= 0.6 * ref_c) & (area >= 0.6 * ref_h)
        # a marker-shaped peak at the prediction itself? if not, something covers it
        pa, pc = blob_shape(g1, prd[:, 0] - bx0, prd[:, 1] - by0, self.win)
        for j, i in enumerate(lost):
            reasons[i].append("missing")
            if real[j]:
                xy[i] = [float(cx[j] + bx0), float(cy[j] + by0)]
                bridged[i] = True
            elif pc[j] < 0.5 * ref_c[j] or pa[j] < 0.5 * ref_h[j]:
                reasons[i].append("occlusion")
