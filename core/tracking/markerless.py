"""Markerless tracking: the six points from MediaPipe FaceMesh landmarks (CPU, offline).

The model is the one inside the mediapipe wheel (0.10.14, the legacy `solutions.face_mesh`,
tracking mode, `refine_landmarks=True`); nothing is downloaded. The six points are the FaceMesh
ids of `../shared/corpus/grid-s1`: nose tip 1, chin 152, upper lip 0, lower lip 17, corners 61
(image left) and 291. QC never invents a point: damaged frames (flat decoder grey, vertical
streaks) are not given to the model and stay missing; a lost face is missing; jumps, jitter and
layout violations are flagged.

Presence: the landmark model has a second output, the face presence score (the probability that
a face fills the region it was given; below `min_tracking_confidence` MediaPipe drops the face,
which is `face_lost` here). The legacy solution does not return it, so the detector runs the
same FaceMesh graph and also observes that stream (`facelandmarkcpu__face_presence_score`). A
face largely covered scores low before it is lost; but a face covered from below, or fading
(dark, washed out), often keeps a high score while its landmarks drift, so the face's own
contrast is the second signal: the grey-level spread in the box of the six points and around
each point, against its upper quartile over the recording. One mesh is fitted to the whole
face, so a frame below either limit is flagged `low_presence` as a whole, and `<m>_conf` is
the presence score times the lower contrast share (1 at half the usual contrast or more).
"""
from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from core.errors import BadInput
from core.jobs import Job
from core.model import MARKERS, Alignment, MarkerTrack, PointStatus

from .qc import QCParams, add_flags, bilabial_flags, geometry_problems
from .video import VideoReader

LANDMARK_IDS: dict[str, int] = {"nose": 1, "chin": 152, "top": 0, "bottom": 17, "left": 61,
                                "right": 291}
MEDIAPIPE_VERSION = "0.10.14"
INSTALL_HINT = (f"install MediaPipe without its OpenCV dependency (the project uses the headless "
                f"build): pip install --no-deps mediapipe=={MEDIAPIPE_VERSION} "
                "'protobuf>=4.25.3,<5' absl-py attrs flatbuffers (./run.sh does this)")
_IDS = [LANDMARK_IDS[m] for m in MARKERS]
_GRAPH = "mediapipe/modules/face_landmark/face_landmark_front_cpu.binarypb"
_PRESENCE = "facelandmarkcpu__face_presence_score"     # the landmark model's face flag


@dataclass(frozen=True)
class MarkerlessParams:
    """Settings of the landmark tracker and of its quality checks (fractions of face scale)."""

    min_detection_confidence: float = 0.5
    min_tracking_confidence: float = 0.5
    grey_share: float = 0.02         # frames with more flat decoder grey (128±3) are damaged
    streak_blocks: int = 10          # ... or with this many vertically streaked 16×16 blocks
    jump_frac: float = 0.25          # a point moves more than this (nose-relative) in a frame
    head_jump_frac: float = 0.35     # the nose itself moves more than this in a frame
    jitter_frac: float = 0.06        # out and back again: the spike above both neighbours
    min_presence: float = 0.9        # landmark model's face presence score below this: flagged
    min_face_contrast: float = 0.35  # contrast (face box, or around a point) below this
                                     # share of its usual (upper quartile): flagged
    qc: QCParams = QCParams()


def _face_mesh_module():
    """The legacy FaceMesh solution, or BadInput saying how to install it."""
    os.environ.setdefault("GLOG_minloglevel", "2")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from mediapipe.python.solutions import face_mesh
    except ImportError as exc:
        raise BadInput(f"markerless tracking needs MediaPipe {MEDIAPIPE_VERSION}, which is not "
                       f"installed ({exc})", hint=INSTALL_HINT) from None
    return face_mesh


def available() -> bool:
    """Whether markerless tracking can run here (MediaPipe importable)."""
    try:
        _face_mesh_module()
        return True
    except BadInput:
        return False


class LandmarkDetector:
    """Detector-style interface beside the marker detector: one BGR frame in, six points out.

    Tracking mode: each call continues from the previous frame's face (call `reset()` to start
    over, e.g. after a cut or when running backwards from another frame). After each call,
    `presence` is the landmark model's face presence score for that frame (0..1; NaN when the
    model did not run, i.e. no face was detected, or this MediaPipe build does not give it).
    """

    def __init__(self, params: MarkerlessParams = MarkerlessParams()) -> None:
        self.p = params
        self._fm_mod = _face_mesh_module()
        self._mesh = None
        self._with_presence = False
        self.presence = float("nan")
        self.reset()

    def _open(self):
        """FaceMesh's own graph and settings, observing the presence score as well."""
        from mediapipe.python.solution_base import SolutionBase
        side = {"num_faces": 1, "with_attention": True, "use_prev_landmarks": True}
        params = {"facedetectionshortrangecpu__facedetectionshortrange__facedetection__"
                  "TensorsToDetectionsCalculator.min_score_thresh":
                      self.p.min_detection_confidence,
                  "facelandmarkcpu__ThresholdingCalculator.threshold":
                      self.p.min_tracking_confidence}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mesh = SolutionBase(binary_graph_path=_GRAPH, side_inputs=side,
                                    calculator_params=params,
                                    outputs=["multi_face_landmarks", _PRESENCE])
            self._with_presence = True
            return mesh
        except Exception:                     # another graph layout: landmarks only
            self._with_presence = False
            return self._fm_mod.FaceMesh(
                static_image_mode=False, max_num_faces=1, refine_landmarks=True,
                min_detection_confidence=self.p.min_detection_confidence,
                min_tracking_confidence=self.p.min_tracking_confidence)

    def reset(self) -> None:
        """Start over: the next frame is searched for a face afresh."""
        if self._mesh is not None:
            self._mesh.reset()                  # restarts the graph, keeps the loaded model
            return
        self._mesh = self._open()

    def __call__(self, frame: np.ndarray) -> np.ndarray | None:
        """(6, 2) pixel positions in MARKERS order, or None when no face is found."""
        if frame.ndim == 2:
            rgb = cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
        else:
            rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = self._mesh.process(rgb)
        score = getattr(res, _PRESENCE, None) if self._with_presence else None
        self.presence = float(score) if score is not None else float("nan")
        if not res.multi_face_landmarks:
            return None
        lm = res.multi_face_landmarks[0].landmark
        h, w = frame.shape[:2]
        return np.array([[lm[i].x * w, lm[i].y * h] for i in _IDS], dtype=np.float64)

    def close(self) -> None:
        if self._mesh is not None:
            self._mesh.close()
            self._mesh = None

    def __enter__(self) -> "LandmarkDetector":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def face_contrast(frame: np.ndarray, pts: np.ndarray) -> tuple[float, np.ndarray]:
    """The face's contrast: grey-level spread (standard deviation) in the box of the six points,
    and around each point (a square of a fifth of the nose-chin distance)."""
    h, w = frame.shape[:2]
    gray = frame if frame.ndim == 2 else None
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int) + 1
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return float("nan"), np.full(len(pts), np.nan)
    r = max(2, int(0.1 * math.hypot(*(pts[1] - pts[0]))))      # nose-chin (MARKERS order)
    bx0, by0 = max(0, x0 - r), max(0, y0 - r)
    bx1, by1 = min(w, x1 + r), min(h, y1 + r)
    crop = frame[by0:by1, bx0:bx1]
    gray = crop if crop.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(crop),
                                                    cv2.COLOR_BGR2GRAY)
    box = float(cv2.meanStdDev(gray[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0])[1][0, 0])
    each = np.full(len(pts), np.nan)
    for i, (x, y) in enumerate(pts):
        cx, cy = int(round(x)) - bx0, int(round(y)) - by0
        win = gray[max(0, cy - r):cy + r + 1, max(0, cx - r):cx + r + 1]
        if win.size >= 4:
            each[i] = float(cv2.meanStdDev(win)[1][0, 0])
    return box, each


def damaged(frame: np.ndarray, p: MarkerlessParams = MarkerlessParams()) -> bool:
    """Whether a decoded frame is damaged: flat decoder grey, or vertically streaked blocks.

    Grey: more than `grey_share` of the pixels within 128±3 in every channel. Streaks: at
    least `streak_blocks` 16×16 blocks with no change down the block but change across it.
    """
    lo, hi = (125,) * 3, (131,) * 3
    if frame.ndim == 2:
        grey = cv2.inRange(frame, 125, 131)
        gray = frame
    else:
        grey = cv2.inRange(frame, lo, hi)
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if cv2.countNonZero(grey) > p.grey_share * grey.size:
        return True
    h, w = gray.shape[:2]
    hb, wb = h // 16, w // 16
    if hb == 0 or wb == 0:
        return False
    g = gray[:hb * 16, :wb * 16]
    dv = np.zeros(g.shape, np.float32)
    dh = np.zeros(g.shape, np.float32)
    dv[1:] = cv2.absdiff(g[1:], g[:-1])
    dh[:, 1:] = cv2.absdiff(g[:, 1:], g[:, :-1])
    dv[::16] = 0                                     # only changes inside a block count
    dh[:, ::16] = 0
    bv = cv2.resize(dv, (wb, hb), interpolation=cv2.INTER_AREA)
    bh = cv2.resize(dh, (wb, hb), interpolation=cv2.INTER_AREA)
    return int(((bv == 0) & (bh >= 2.0)).sum()) >= p.streak_blocks


def presence_qc(track: MarkerTrack, looks: dict[int, tuple], p: MarkerlessParams) -> None:
    """Confidence from presence and face contrast; `low_presence` flags (in place).

    `looks` maps frame -> (presence score, face contrast, (6,) contrast around each point) of
    the frames just measured. Contrasts are judged against their upper quartile over those
    frames (a point's own, for the points); a NaN score (not given by this MediaPipe build)
    counts as 1.
    A frame is flagged as a whole: the score is below `min_presence`, or the face box or one
    point's surround has less than `min_face_contrast` of its usual contrast. Confidence is
    the score times the lower contrast share (1 at half the usual contrast or more).
    """
    if not looks:
        return
    box = np.array([v[1] for v in looks.values()], dtype=np.float64)
    each = np.array([v[2] for v in looks.values()], dtype=np.float64)
    # the usual contrast: the upper quartile over the frames measured (a median would sink
    # when a good part of the recording is covered)
    ref = float(np.nanpercentile(box, 75)) if np.isfinite(box).any() else float("nan")
    ref_each = np.array([np.nanpercentile(c, 75) if np.isfinite(c).any() else np.nan
                         for c in each.T])
    for f, (score, contrast, local) in looks.items():
        auto = np.flatnonzero(track.status[f] == PointStatus.AUTO)
        if len(auto) == 0:
            continue
        s = 1.0 if not np.isfinite(score) else float(score)
        share = contrast / ref if np.isfinite(contrast) and ref > 0 else 1.0
        own = np.where(np.isfinite(local) & (ref_each > 0), local / np.where(ref_each > 0,
                                                                            ref_each, 1.0), 1.0)
        seen = np.minimum(share, own)
        track.conf[f, auto] = (s * np.minimum(1.0, seen[auto] / 0.5)).astype(np.float32)
        # one mesh is fitted to the whole face: where part of it is covered or the face has
        # faded, none of its points is trusted
        if s < p.min_presence or seen[auto].min() < p.min_face_contrast:
            add_flags(track, {(f, int(i)): ["low_presence"] for i in auto})


def landmark_qc(track: MarkerTrack, frames: np.ndarray, p: MarkerlessParams,
                looks: dict[int, tuple] | None = None) -> None:
    """Flag low presence, jumps, jitter and layout violations of landmark points in `frames`
    (in place); `looks` (frame -> presence score and contrasts) as in presence_qc()."""
    presence_qc(track, looks or {}, p)
    xy = track.xy
    ok = np.isfinite(xy).all(axis=2) & (track.status != PointStatus.MISSING)
    nose, chin = MARKERS.index("nose"), MARKERS.index("chin")
    have = ok[:, nose] & ok[:, chin]
    if not have.any():
        return
    scale = float(np.median(np.hypot(*(xy[have, chin] - xy[have, nose]).T)))
    left, right = MARKERS.index("left"), MARKERS.index("right")
    wok = ok[:, left] & ok[:, right]
    ref_w = float(np.median(np.hypot(*(xy[wok, right] - xy[wok, left]).T))) if wok.any() else 0
    rel = xy - xy[:, nose:nose + 1]
    sel = set(int(f) for f in frames)
    for f in sorted(sel):
        if f < 1:
            continue
        for i in range(len(track.markers)):
            if not (ok[f, i] and ok[f - 1, i]):
                continue
            reasons = []
            if i == nose:
                d = math.hypot(*(xy[f, i] - xy[f - 1, i]))
                if d > p.head_jump_frac * scale:
                    reasons.append("jump")
            elif math.hypot(*(rel[f, i] - rel[f - 1, i])) > p.jump_frac * scale:
                reasons.append("jump")
            if f + 1 < track.n_frames and ok[f + 1, i]:
                mid = 0.5 * (rel[f - 1, i] + rel[f + 1, i])
                spike = math.hypot(*(rel[f, i] - mid))
                span = math.hypot(*(rel[f + 1, i] - rel[f - 1, i]))
                if spike > p.jitter_frac * scale and spike > span:
                    reasons.append("jitter")
            if reasons:
                add_flags(track, {(f, i): reasons})
    for f in sorted(sel):
        if ok[f].all():
            for i in geometry_problems(xy[f], ref_w, p.qc):
                add_flags(track, {(f, i): ["geometry"]})
    for (f, i), reasons in track.flags.items():
        if f in sel and i >= 0 and reasons and track.status[f, i] == PointStatus.AUTO:
            track.status[f, i] = PointStatus.FLAGGED
            track.conf[f, i] = np.float32(min(0.5, float(track.conf[f, i])))


def _run(det: LandmarkDetector, reader: VideoReader, track: MarkerTrack, frames, p,
         job: Job | None, done0: int, total: int, keep_corrected: bool = False,
         looks: dict[int, tuple] | None = None) -> int:
    """Landmarks for `frames` (an iterator of (index, frame)) into `track`; frames processed.

    `looks` (if given) receives frame -> (presence score, contrasts) of the frames with a face,
    for presence_qc()."""
    n = 0
    corrected = PointStatus.CORRECTED
    for f, frame in frames:
        keep = (track.status[f] == corrected) if keep_corrected else np.zeros(6, bool)
        todo = np.flatnonzero(~keep)
        for i in todo:
            track.flags.pop((f, int(i)), None)
        if damaged(frame, p):
            pts, why = None, "damaged_frame"
            det.reset()                      # the face is not followed across damage
        else:
            pts, why = det(frame), "face_lost"
        if pts is None:
            track.xy[f, todo] = np.nan
            track.status[f, todo] = PointStatus.MISSING
            track.conf[f, todo] = 0.0
            for i in todo:
                track.flags[(f, int(i))] = [why]
        else:
            track.xy[f, todo] = pts[todo]
            track.status[f, todo] = PointStatus.AUTO
            track.conf[f, todo] = 1.0
            if looks is not None:
                looks[f] = (det.presence, *face_contrast(frame, pts))
        n += 1
        if job is not None and n % 10 == 0:
            job.step(done0 + n, total, f"landmarks of frame {f}")
    return n


def _frames_of(reader: VideoReader, a: int, b: int, backward: bool):
    from .engine import _frames
    return _frames(reader, a, b, backward)


def track_markerless(path: str | Path, start: int = 0, end: int | None = None,
                     job: Job | None = None, alignment: Alignment | None = None,
                     params: MarkerlessParams | None = None):
    """Track the six points of a face without markers through frames start..end-1.

    Returns a TrackResult like `track_video`. BadInput when MediaPipe is missing, for bad
    ranges, and when no face is found in any frame ("no face found in VIDEO").
    """
    from .engine import TrackReport, TrackResult, _summarise
    t0 = time.perf_counter()
    p = params or MarkerlessParams()
    det = LandmarkDetector(p)
    reader = VideoReader(path, cache_size=2)
    try:
        n = reader.n_frames
        start = int(start)
        end = n if end is None else min(int(end), n)
        if not 0 <= start < n:
            raise BadInput(f"--start {start} is outside the video (0..{n - 1})", file=str(path))
        if end <= start:
            raise BadInput(f"--end {end} must be after --start {start}", file=str(path))
        track = MarkerTrack.empty(n, reader.fps)
        looks: dict[int, tuple] = {}
        done = _run(det, reader, track, _frames_of(reader, start, end, False), p, job, 0,
                    end - start, looks=looks)
        n = reader.n_frames                       # the file may have ended early
        end = min(end, n)
        track = _trim(track, reader)
        seen = np.isfinite(track.xy[start:end]).all(axis=2).any(axis=1)
        if not seen.any():
            raise BadInput(f"no face found in {path}", file=str(path),
                           hint="markerless tracking needs a frontal face in view")
        landmark_qc(track, np.arange(start, end), p, {f: v for f, v in looks.items() if f < n})
        if alignment is not None:
            add_flags(track, bilabial_flags(track, alignment, p.qc))
        report = TrackReport(video=str(path), frames_total=n,
                             frames_claimed=reader.n_frames_claimed,
                             frames_read=done, start=start, end=end,
                             stopped_at=reader.stopped_at, stop_reason=reader.stop_reason,
                             init="markerless", init_frame=int(start + np.argmax(seen)),
                             fps=reader.fps, size=reader.size, times_source=reader.times_source)
        if reader.stopped_at is not None:
            report.warnings.append(f"video ends early: frame {reader.stopped_at} could not be "
                                   f"read ({reader.stop_reason})")
        lost = 1.0 - float(seen.mean())
        if lost > 0.2:
            report.warnings.append(f"no face on {100 * lost:.0f} % of the frames; check the "
                                   "frames to review")
        _summarise(report, track, start, end)
        report.seconds = round(time.perf_counter() - t0, 3)
        if job is not None:
            job.step(end - start, end - start, "tracking done")
        return TrackResult(track, report)
    finally:
        det.close()
        reader.release()


def _trim(track: MarkerTrack, reader: VideoReader) -> MarkerTrack:
    n = reader.n_frames
    if track.n_frames != n:
        track = MarkerTrack(track.markers, track.times[:n], track.xy[:n], track.status[:n],
                            track.conf[:n], {k: v for k, v in track.flags.items() if k[0] < n})
    track.times = np.asarray(reader.times[:n], dtype=np.float64)
    return track


def retrack_markerless(video_path: str | Path, track: MarkerTrack, from_frame: int,
                       direction: str = "forward", job: Job | None = None,
                       params: MarkerlessParams | None = None,
                       until: int | None = None) -> MarkerTrack:
    """Landmarks again from `from_frame` on (forward, backward or both); CORRECTED points kept.

    The landmark model does not take positions in, so a correction does not steer it: the
    corrected points stay as they are, and the other points are measured afresh.
    """
    if direction not in ("forward", "backward", "both"):
        raise BadInput(f"direction must be forward, backward or both, not {direction!r}")
    if tuple(track.markers) != MARKERS:
        raise BadInput("markerless tracking gives the six standard points; this track has "
                       f"markers {', '.join(track.markers)}")
    p = params or MarkerlessParams()
    out = track.copy()
    reader = VideoReader(video_path, cache_size=2)
    det = LandmarkDetector(p)
    try:
        n = min(reader.n_frames, out.n_frames)
        f = int(from_frame)
        if not 0 <= f < n:
            raise BadInput(f"frame {f} is outside the track (0..{n - 1})", file=str(video_path))
        spans = []
        if direction in ("forward", "both"):
            b = n if until is None or direction == "both" else min(n, int(until) + 1)
            spans.append((f, b, False))
        if direction in ("backward", "both"):
            a = 0 if until is None or direction == "both" else max(0, int(until))
            spans.append((a, f + 1, True))
        total = sum(b - a for a, b, _ in spans)
        done = 0
        looks: dict[int, tuple] = {}
        for a, b, backward in spans:
            if b > a:
                det.reset()
                done += _run(det, reader, out, _frames_of(reader, a, b, backward), p, job,
                             done, total, keep_corrected=True, looks=looks)
        lo = min(s[0] for s in spans)
        hi = max(s[1] for s in spans)
        landmark_qc(out, np.arange(lo, hi), p, looks)
        if job is not None:
            job.step(total, total, "retracking done")
        return out
    finally:
        det.close()
        reader.release()
