"""The per-frame tracking step: predict, detect in the ROI, assign, bridge, check, update.

`Tracker` holds the state between frames (Kalman filters, each marker's own blob size and
contrast, the reference mouth width, the previous frame for optical flow). The engine drives it
forwards or backwards over a video; corrected points are passed in as `fixed` and trusted.
The step is written for speed (six points: plain Python for the small stuff, numpy and OpenCV
on the ROI), because tracking must cost no more than decoding the video.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.model import PointStatus

from .detect import Detections, DetectParams, blob_shape, clip_box, detect_gray, refine, to_gray
from .identify import CHIN, LEFT, NOSE, RIGHT, KalmanCV, assign, flow_bridge
from .qc import QCParams, geometry_problems, near_boxes

_AUTO, _FLAGGED, _CORRECTED, _MISSING = (int(PointStatus.AUTO), int(PointStatus.FLAGGED),
                                         int(PointStatus.CORRECTED), int(PointStatus.MISSING))


@dataclass(frozen=True)
class TrackParams:
    """Settings of the frame-to-frame tracker (px unless said otherwise)."""

    accel_sigma_frac: float = 0.04   # Kalman process noise, px/frame^2, per px of face scale
    damping: float = 0.5             # velocity decay of the Kalman model per frame
    gate_sigma: float = 4.0          # gate = gate_sigma * innovation sigma, clipped to
    gate_min_frac: float = 0.2       # [min, max] x face scale (nose-chin distance at the start);
    gate_max_frac: float = 0.35      # speech moves the jaw up to ~0.12 of it in one frame
    roi_margin: float = 6.0          # added around the predicted markers and their gates
    ema: float = 0.05                # update rate of each marker's reference size and contrast
    max_gap: int = 12                # missing runs up to this long are interpolated after tracking
    max_init_frames: int = 50        # frames searched for the first clear layout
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
        self.last = xy0.copy()                        # last output position per marker
        self.last_age = np.zeros(self.m)              # frames since `last` was set
        w = float(np.hypot(*(xy0[RIGHT] - xy0[LEFT])))
        self.ref_width = float(ref_width) if ref_width else w
        self._widths: list[float] = [] if ref_width else [w]
        gray = to_gray(frame)
        half, contrast = blob_shape(gray, xy0[:, 0], xy0[:, 1], self.win)
        self.ref_halfarea = np.maximum(half, 1.0)     # area above half height (flow check)
        self.ref_contrast = np.maximum(contrast, self.dp.min_contrast)
        self.ref_area = np.full(self.m, np.pi * radius * radius)   # thresholded blob area
        det = detect_gray(gray, (0, 0), self.dp)
        mk = np.flatnonzero(det.marker_like)
        if len(mk):
            match, _ = assign(xy0, np.full(self.m, max(2.0, radius)), det.xy[mk])
            ok = match >= 0
            self.ref_area[ok] = det.area[mk[match[ok]]]
            self.ref_contrast[ok] = det.contrast[mk[match[ok]]]
        self.prev_frame = frame
        self.prev_xy = xy0.copy()
        self._gmin = params.gate_min_frac * self.scale
        self._gmax = params.gate_max_frac * self.scale

    # ------------------------------------------------------------------------------------------
    def gates(self) -> np.ndarray:
        """(M,) gating radius of each marker for the next frame, px."""
        g = self.p.gate_sigma * self.kf.sigma()
        return np.minimum(np.maximum(g, self._gmin), self._gmax)

    def step(self, frame: np.ndarray, fixed: dict[int, np.ndarray] | None = None) -> StepResult:
        """Track one new frame; `fixed` maps marker index to a trusted (corrected) position."""
        m = self.m
        win = self.win
        q = self.p.qc
        pred = self.kf.predict().copy()
        gate = self.gates()
        if fixed:
            for i, pos in fixed.items():
                pred[i] = pos
        # ROI around the predictions and their gates
        reach = float(gate.max()) + self.p.roi_margin + 2 * win + 2
        lo = pred.min(axis=0)
        hi = pred.max(axis=0)
        x0, y0, x1, y1 = clip_box((math.floor(lo[0] - reach), math.floor(lo[1] - reach),
                                   math.ceil(hi[0] + reach) + 1, math.ceil(hi[1] + reach) + 1),
                                  self.size)
        gray = to_gray(frame[y0:y1, x0:x1])
        det = detect_gray(gray, (x0, y0), self.dp, near=pred, reach=gate)
        mk = np.flatnonzero(det.marker_like)
        cand = det.xy[mk]
        if fixed and len(cand):                      # a corrected point owns its blob
            fx = np.array(list(fixed.values()))
            dfix = np.hypot(cand[:, None, 0] - fx[None, :, 0], cand[:, None, 1] - fx[None, :, 1])
            keep = dfix.min(axis=1) > max(2.0, self.radius)
            mk, cand = mk[keep], cand[keep]
        free = [i for i in range(m) if not fixed or i not in fixed]
        match = [-1] * m
        dist = [math.inf] * m
        if free and len(cand):
            fi = np.array(free)
            mm, dd = assign(pred[fi], gate[fi], cand)
            for j, i in enumerate(free):
                match[i] = int(mm[j])
                dist[i] = float(dd[j])
        xy = np.full((m, 2), np.nan)
        status = np.full(m, _AUTO, dtype=np.int8)
        conf = np.zeros(m, dtype=np.float32)
        reasons: list[list[str]] = [[] for _ in range(m)]
        det_idx = [int(mk[match[i]]) if match[i] >= 0 else -1 for i in range(m)]
        measured = [d >= 0 for d in det_idx]
        meas_i = [i for i in range(m) if measured[i]]
        if meas_i:
            xy[meas_i] = det.xy[[det_idx[i] for i in meas_i]]

        # markers without a detection: optical flow from the previous frame, then a local check
        lost = [i for i in free if not measured[i]]
        bridged = [False] * m
        if lost:
            self._bridge(frame, lost, pred, gate, xy, bridged, reasons)
        if fixed:
            for i, pos in fixed.items():
                xy[i] = pos
                status[i] = _CORRECTED
                conf[i] = 1.0
        have = [measured[i] or bridged[i] for i in range(m)]

        # quality checks
        self._checks(det, mk, match, det_idx, pred, gate, xy, meas_i, have, free, reasons)
        for i in free:
            if not have[i]:
                status[i] = _MISSING
            elif reasons[i]:
                status[i] = _FLAGGED
        if meas_i:
            k = np.array(meas_i)
            di = np.array([det_idx[i] for i in meas_i])
            c_ratio = np.minimum(det.contrast[di] / self.ref_contrast[k], 1.0)
            a_ratio = np.minimum(det.area[di] / self.ref_area[k], 1.0)
            d_ratio = np.minimum(np.array([dist[i] for i in meas_i]) / gate[k], 1.0)
            c = np.sqrt(c_ratio * a_ratio) * (1.0 - 0.5 * d_ratio * d_ratio)
            c[status[k] == _FLAGGED] *= 0.5
            conf[k] = c
        for i in range(m):
            if bridged[i]:
                conf[i] = 0.35

        # update the filters and the reference statistics
        upd = np.array([have[i] and (not fixed or i not in fixed) for i in range(m)])
        self.kf.update(upd, xy)
        if fixed:
            for i, pos in fixed.items():
                self.kf.reset(i, pos, vel=self.kf.vel[i])
        if not upd.all():
            self.kf.vel[~upd] *= 0.5                  # lost: stop drifting
        good = [i for i in meas_i if status[i] == _AUTO]
        if good:
            a = self.p.ema
            di = [det_idx[i] for i in good]
            self.ref_contrast[good] += a * (det.contrast[di] - self.ref_contrast[good])
            self.ref_area[good] += a * (det.area[di] - self.ref_area[good])
        if len(self._widths) < 10 and measured[LEFT] and measured[RIGHT]:
            self._widths.append(float(math.hypot(*(xy[RIGHT] - xy[LEFT]))))
            self.ref_width = float(np.median(self._widths))
        ok_pos = np.isfinite(xy[:, 0])
        self.last[ok_pos] = xy[ok_pos]
        self.last_age += 1
        self.last_age[ok_pos] = 0
        self.prev_frame = frame
        self.prev_xy = np.where(ok_pos[:, None], xy, self.kf.pos)
        return StepResult(xy, status, conf, reasons)

    # ------------------------------------------------------------------------------------------
    def _bridge(self, frame, lost, pred, gate, xy, bridged, reasons) -> None:
        """Optical flow for markers that found no detection; keep it only if a marker is there."""
        lost_a = np.array(lost)
        src = self.prev_xy[lost_a]
        reach = float(gate[lost_a].max()) + 3 * self.win + 8
        bx0, by0 = np.floor(np.minimum(src.min(axis=0), pred[lost_a].min(axis=0)) - reach)
        bx1, by1 = np.ceil(np.maximum(src.max(axis=0), pred[lost_a].max(axis=0)) + reach)
        bx0, by0, bx1, by1 = clip_box((bx0, by0, bx1 + 1, by1 + 1), self.size)
        if bx1 - bx0 < 16 or by1 - by0 < 16:
            for i in lost:
                reasons[i].append("missing")
            return
        g0 = to_gray(self.prev_frame[by0:by1, bx0:bx1])
        g1 = to_gray(frame[by0:by1, bx0:bx1])
        off = np.array([bx0, by0], dtype=np.float64)
        moved, ok = flow_bridge(g0, g1, src - off)
        ok &= np.hypot(*(moved + off - pred[lost_a]).T) <= gate[lost_a] * 1.5
        cx, cy, height, ok2, _ = refine(g1, moved[:, 0], moved[:, 1], self.win)
        area, _ = blob_shape(g1, cx, cy, self.win)
        real = (ok & ok2 & (height >= 0.6 * self.ref_contrast[lost_a])
                & (area >= 0.6 * self.ref_halfarea[lost_a]))
        # a marker-shaped peak at the prediction itself? if not, something covers it
        pa, pc = blob_shape(g1, pred[lost_a, 0] - bx0, pred[lost_a, 1] - by0, self.win)
        for j, i in enumerate(lost):
            reasons[i].append("missing")
            if real[j]:
                xy[i] = (cx[j] + bx0, cy[j] + by0)
                bridged[i] = True
            elif pc[j] < 0.5 * self.ref_contrast[i] or pa[j] < 0.5 * self.ref_halfarea[i]:
                reasons[i].append("occlusion")

    def _checks(self, det: Detections, mk, match, det_idx, pred, gate, xy, meas_i, have, free,
                reasons) -> None:
        q = self.p.qc
        m = self.m
        # extra detections: marker-like blobs left over inside some marker's gate
        if len(mk) > len(meas_i):
            used = np.zeros(len(mk), bool)
            used[[match[i] for i in meas_i]] = True
            spare = det.xy[mk[~used]]
            d = np.hypot(pred[:, None, 0] - spare[None, :, 0], pred[:, None, 1] - spare[None, :, 1])
            near = (d <= gate[:, None]).any(axis=1)
            for i in free:
                if near[i] and have[i]:
                    reasons[i].append("extra_detection")
        if meas_i:
            di = [det_idx[i] for i in meas_i]
            con = det.contrast[di].tolist()
            area = det.area[di].tolist()
            shift = det.shift[di].tolist()
            suspect = []
            for j, i in enumerate(meas_i):
                if con[j] < q.low_contrast * self.ref_contrast[i]:
                    reasons[i].append("low_contrast")
                if area[j] < q.occlusion_area * self.ref_area[i]:        # partly covered
                    reasons[i].append("occlusion")
                if shift[j] > 2 * q.distractor_shift:
                    reasons[i].append("distractor")
                elif shift[j] > q.distractor_shift:
                    suspect.append(j)
            # a bright blob (teeth, a highlight) reaching into the centroid window pulls it
            if suspect:
                others = np.ones(len(det), bool)
                others[di] = False
                k = [meas_i[j] for j in suspect]
                near = near_boxes(xy[k], det.boxes[others], self.win + q.distractor_gap)
                for j, i in enumerate(k):
                    if near[j]:
                        reasons[i].append("distractor")
        # jumps beyond a physical limit
        limit = q.jump_frac * self.scale
        step = np.hypot(xy[:, 0] - self.last[:, 0], xy[:, 1] - self.last[:, 1]) / (1 + self.last_age)
        for i in np.flatnonzero(step > limit).tolist():
            if have[i]:
                reasons[i].append("jump")
        # geometry
        for i in geometry_problems(xy, self.ref_width, q):
            if have[i] and "geometry" not in reasons[i]:
                reasons[i].append("geometry")
