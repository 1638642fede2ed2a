"""The per-frame tracking step: predict, detect in the ROI, assign, bridge, check, update.

`Tracker` holds the state between frames (Kalman filters, each marker's own blob size and
contrast, the reference mouth width, the previous frame for optical flow). The engine drives it
forwards or backwards over a video; corrected points are passed in as `fixed` and trusted.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.model import PointStatus

from .detect import DetectParams, Detections, blob_shape, clip_box, detect_gray, refine, to_gray
from .identify import CHIN, LEFT, NOSE, RIGHT, KalmanCV, assign, flow_bridge
from .qc import QCParams, geometry_problems, near_boxes


@dataclass(frozen=True)
class TrackParams:
    """Settings of the frame-to-frame tracker (px unless said otherwise)."""

    accel_sigma_frac: float = 0.04   # Kalman process noise, px/frame^2, per px of face scale
    damping: float = 0.5             # velocity decay of the Kalman model per frame
    gate_sigma: float = 4.0          # gate = gate_sigma * innovation sigma, clipped to
    gate_min_frac: float = 0.2       # [min, max] x face scale (nose-chin distance at the start);
    gate_max_frac: float = 0.35      # speech moves the jaw up to ~0.12 of it in one frame
    roi_margin: float = 12.0         # added around the predicted markers and their gates
    ema: float = 0.05                # update rate of each marker's reference size and contrast
    max_gap: int = 12                # missing runs up to this long are interpolated after tracking
    max_init_frames: int = 50        # frames searched for the first clear layout
    detect: DetectParams = DetectParams()
    qc: QCParams = QCParams()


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
        self.scale = max(float(np.hypot(*(xy0[CHIN] - xy0[NOSE]))), 8.0)
        self.kf = KalmanCV(xy0, accel_sigma=params.accel_sigma_frac * self.scale,
                           damping=params.damping)
        self.last = xy0.copy()                        # last output position per marker
        self.last_age = np.zeros(len(xy0), int)       # frames since `last` was set
        w = float(np.hypot(*(xy0[RIGHT] - xy0[LEFT])))
        self.ref_width = float(ref_width) if ref_width else w
        self._widths: list[float] = [] if ref_width else [w]
        gray = to_gray(frame)
        half, contrast = blob_shape(gray, xy0[:, 0], xy0[:, 1], self.win)
        self.ref_halfarea = np.maximum(half, 1.0)      # area above half height (flow check)
        self.ref_contrast = np.maximum(contrast, self.dp.min_contrast)
        self.ref_area = np.full(len(xy0), np.pi * radius * radius)   # thresholded blob area
        det = detect_gray(gray, (0, 0), self.dp)
        mk = np.flatnonzero(det.marker_like)
        if len(mk):
            match, _ = assign(xy0, np.full(len(xy0), max(2.0, radius)), det.xy[mk])
            ok = match >= 0
            self.ref_area[ok] = det.area[mk[match[ok]]]
            self.ref_contrast[ok] = det.contrast[mk[match[ok]]]
        self.prev_frame = frame
        self.prev_xy = xy0.copy()

    # ------------------------------------------------------------------------------------------
    def gates(self) -> np.ndarray:
        g = self.p.gate_sigma * self.kf.sigma()
        return np.clip(g, self.p.gate_min_frac * self.scale, self.p.gate_max_frac * self.scale)

    def step(self, frame: np.ndarray, fixed: dict[int, np.ndarray] | None = None) -> StepResult:
        """Track one new frame; `fixed` maps marker index to a trusted (corrected) position."""
        fixed = fixed or {}
        m = len(self.last)
        pred = self.kf.predict().copy()
        gate = self.gates()
        for i, xy in fixed.items():
            pred[i] = xy
        # ROI around the predictions and their gates
        reach = float(gate.max()) + self.p.roi_margin + 2 * self.win
        x0, y0 = np.floor(pred.min(axis=0) - reach)
        x1, y1 = np.ceil(pred.max(axis=0) + reach)
        x0, y0, x1, y1 = clip_box((x0, y0, x1 + 1, y1 + 1), self.size)
        gray = to_gray(frame[y0:y1, x0:x1])
        det = detect_gray(gray, (x0, y0), self.dp)
        mk = np.flatnonzero(det.marker_like)
        cand = det.xy[mk]
        free = np.ones(m, bool)
        for i in fixed:
            free[i] = False
        if fixed and len(cand):
            fx = np.array(list(fixed.values()))
            dfix = np.hypot(cand[:, None, 0] - fx[None, :, 0], cand[:, None, 1] - fx[None, :, 1])
            keep = dfix.min(axis=1) > max(2.0, self.radius)
            mk, cand = mk[keep], cand[keep]
        fi = np.flatnonzero(free)
        match = np.full(m, -1, dtype=np.intp)
        dist = np.full(m, np.inf)
        if len(fi):
            mm, dd = assign(pred[fi], gate[fi], cand)
            match[fi], dist[fi] = mm, dd
        measured = match >= 0
        xy = np.full((m, 2), np.nan)
        xy[measured] = cand[match[measured]]
        status = np.full(m, PointStatus.AUTO, dtype=np.int8)
        conf = np.zeros(m, dtype=np.float32)
        reasons: list[list[str]] = [[] for _ in range(m)]
        det_idx = np.full(m, -1, dtype=np.intp)
        det_idx[measured] = mk[match[measured]]

        # markers without a detection: optical flow from the previous frame, then a local check
        lost = np.flatnonzero(~measured & free)
        bridged = np.zeros(m, bool)
        if len(lost):
            self._bridge(frame, gray, (x0, y0), lost, pred, gate, xy, bridged, reasons)

        for i, pos in fixed.items():
            xy[i] = pos
            status[i] = PointStatus.CORRECTED
            conf[i] = 1.0

        # quality checks on the points we have
        have = measured | bridged
        self._checks(det, mk, match, det_idx, pred, gate, dist, xy, measured, have, reasons,
                     gray, (x0, y0))
        for i in range(m):
            if not free[i]:
                continue
            if not have[i]:
                status[i] = PointStatus.MISSING
                conf[i] = 0.0
            elif reasons[i]:
                status[i] = PointStatus.FLAGGED
        # confidence of the measured points
        if measured.any():
            k = np.flatnonzero(measured)
            c_ratio = np.minimum(det.contrast[det_idx[k]] / self.ref_contrast[k], 1.0)
            a_ratio = np.minimum(det.area[det_idx[k]] / self.ref_area[k], 1.0)
            d_ratio = np.minimum(dist[k] / gate[k], 1.0)
            c = np.sqrt(c_ratio) * np.sqrt(a_ratio) * (1.0 - 0.5 * d_ratio ** 2)
            flagged = status[k] == PointStatus.FLAGGED
            conf[k] = np.where(flagged, 0.5 * c, c).astype(np.float32)
        conf[bridged] = 0.35

        # update the filters and the reference statistics
        upd = have.copy()
        z = np.where(upd[:, None], xy, 0.0)
        self.kf.update(upd & free, z)
        for i, pos in fixed.items():
            self.kf.reset(i, pos, vel=self.kf.vel[i])
        self.kf.vel[~upd & free] *= 0.5                       # lost: stop drifting
        good = measured & (status == PointStatus.AUTO)
        if good.any():
            a = self.p.ema
            k = np.flatnonzero(good)
            self.ref_contrast[k] += a * (det.contrast[det_idx[k]] - self.ref_contrast[k])
            self.ref_area[k] += a * (det.area[det_idx[k]] - self.ref_area[k])
        if len(self._widths) < 10 and measured[LEFT] and measured[RIGHT]:
            self._widths.append(float(np.hypot(*(xy[RIGHT] - xy[LEFT]))))
            self.ref_width = float(np.median(self._widths))
        ok_pos = np.isfinite(xy[:, 0])
        self.last[ok_pos] = xy[ok_pos]
        self.last_age[ok_pos] = 0
        self.last_age[~ok_pos] += 1
        self.prev_frame = frame
        self.prev_xy = np.where(ok_pos[:, None], xy, self.kf.pos)
        return StepResult(xy, status, conf, reasons)

    # ------------------------------------------------------------------------------------------
    def _bridge(self, frame, gray, origin, lost, pred, gate, xy, bridged, reasons) -> None:
        """Optical flow for markers that found no detection; keep it only if a marker is there."""
        ox, oy = origin
        src = self.prev_xy[lost]
        reach = float(gate[lost].max()) + 3 * self.win + 8
        bx0, by0 = np.floor(np.minimum(src.min(axis=0), pred[lost].min(axis=0)) - reach)
        bx1, by1 = np.ceil(np.maximum(src.max(axis=0), pred[lost].max(axis=0)) + reach)
        bx0, by0, bx1, by1 = clip_box((bx0, by0, bx1 + 1, by1 + 1), self.size)
        if bx1 - bx0 < 16 or by1 - by0 < 16:
            for i in lost:
                reasons[i].append("missing")
            return
        g0 = to_gray(self.prev_frame[by0:by1, bx0:bx1])
        g1 = to_gray(frame[by0:by1, bx0:bx1])
        off = np.array([bx0, by0], dtype=np.float64)
        moved, ok = flow_bridge(g0, g1, src - off)
        moved += off
        ok &= np.hypot(*(moved - pred[lost]).T) <= gate[lost] * 1.5
        cx, cy, height, ok2, _ = refine(g1, moved[:, 0] - bx0, moved[:, 1] - by0, self.win)
        area, _ = blob_shape(g1, cx, cy, self.win)
        real = (ok & ok2 & (height >= 0.6 * self.ref_contrast[lost])
                & (area >= 0.6 * self.ref_halfarea[lost]))
        # where is a marker-shaped peak at the prediction itself? (for the occlusion reason)
        pa, pc = blob_shape(g1, pred[lost, 0] - bx0, pred[lost, 1] - by0, self.win)
        for j, i in enumerate(lost):
            reasons[i].append("missing")
            if real[j]:
                xy[i] = (cx[j] + bx0, cy[j] + by0)
                bridged[i] = True
            elif pc[j] < 0.5 * self.ref_contrast[i] or pa[j] < 0.5 * self.ref_halfarea[i]:
                reasons[i].append("occlusion")

    def _checks(self, det: Detections, mk, match, det_idx, pred, gate, dist, xy, measured, have,
                reasons, gray, origin) -> None:
        q = self.p.qc
        m = len(xy)
        # extra detections: marker-like blobs left over inside some marker's gate
        used = np.zeros(len(mk), bool)
        used[match[measured]] = True
        spare = det.xy[mk[~used]]
        if len(spare):
            d = np.hypot(pred[:, None, 0] - spare[None, :, 0], pred[:, None, 1] - spare[None, :, 1])
            near = (d <= gate[:, None]).any(axis=1)
            for i in np.flatnonzero(near & have):
                reasons[i].append("extra_detection")
        # contrast and occlusion (partly covered markers shrink)
        k = np.flatnonzero(measured)
        if len(k):
            con = det.contrast[det_idx[k]]
            area = det.area[det_idx[k]]
            for j, i in enumerate(k):
                if con[j] < q.low_contrast * self.ref_contrast[i]:
                    reasons[i].append("low_contrast")
                if area[j] < q.occlusion_area * self.ref_area[i]:
                    reasons[i].append("occlusion")
            # distractors: other bright blobs (teeth, highlights) reaching into the centroid
            # window pull the centroid; the window-size shift says by how much
            shift = det.shift[det_idx[k]]
            others = np.ones(len(det), bool)
            others[det_idx[k]] = False
            near = near_boxes(xy[k], det.boxes[others], self.win + q.distractor_gap)
            bad = (near & (shift > q.distractor_shift)) | (shift > 2 * q.distractor_shift)
            for j in np.flatnonzero(bad):
                reasons[k[j]].append("distractor")
        # jumps beyond a physical limit
        limit = q.jump_frac * self.scale
        step = np.hypot(*(xy - self.last).T) / (1 + self.last_age)
        for i in np.flatnonzero(have & (step > limit)):
            reasons[i].append("jump")
        # geometry
        pos = np.where(have[:, None], xy, np.nan)
        for i in geometry_problems(pos, self.ref_width, q):
            if have[i] and "geometry" not in reasons[i]:
                reasons[i].append("geometry")
