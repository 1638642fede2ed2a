"""Test conditions for the marker tracker: demo clips of faces it was not tuned on, with truth.

Each `Condition` varies one or more things the tracker meets in the field: face geometry, skin
and lip colour, lighting and gain, resolution, marker size, a mouth that opens wide and shows
bright teeth, motion blur, compression (MJPG, MPEG-4 part 2, MPEG-1, H.264), head motion,
fingers over markers and specular highlights on the lips. `make_clip` renders one clip and
returns its true marker positions; `CONDITIONS` is the set `benchmarks/eval_tracking.py
--conditions` reports on. The defaults of the demo corpus are unchanged by this module.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import BadInput
from ..model import MARKERS
from .coarticulation import articulate
from .face import FaceGeometry, markers_from_articulation
from .render import FINGER, _Painter
from .speech import plan_utterance

CODECS: dict[str, tuple[str, str]] = {"MJPG": ("MJPG", ".avi"), "mp4v": ("mp4v", ".mp4"),
                                      "MPEG1": ("PIM1", ".mpg"), "H264": ("libx264", ".mp4")}
"""Codec name -> (fourcc or PyAV encoder, extension)."""


@dataclass(frozen=True)
class Condition:
    """One recording condition; every field's default is the demo corpus's own."""

    name: str
    size: tuple[int, int] = (1280, 720)
    codec: str = "MJPG"
    geometry: dict = field(default_factory=dict)    # FaceGeometry overrides (mm)
    marker_scale: float = 1.0                        # marker radius × this
    skin: tuple[int, int, int] | None = None         # BGR
    lip: tuple[int, int, int] | None = None
    teeth: tuple[int, int, int] | None = None        # bright teeth: (235, 240, 242)
    gain: float = 1.0                                # overall exposure
    flicker: float = 0.0                             # per-frame gain noise (sd)
    open_wide: float = 0.0                           # extra lip opening (mm) at open vowels
    motion_blur: float = 0.0                         # px, vertical smear of every frame
    head_motion: float = 1.0                         # × the demo's head translation and roll
    occlusions: int = 0                              # fingers over a marker, 4 frames each
    speculars: float = 0.0                           # highlights on the lips: brightness 0..1
    round_glints: bool = False                       # ... small round ones, near the markers
    seed: int = 0


CONDITIONS: tuple[Condition, ...] = (
    Condition("baseline"),
    Condition("geometry", geometry={"top0": 15.5, "closed_gap": 9.0, "half_width": 27.0,
                                    "chin0": 58.0, "upper_lip": 5.2, "lower_lip": 9.0}),
    Condition("dark-skin", skin=(62, 88, 120), lip=(60, 62, 110)),
    Condition("pale-red-lips", skin=(178, 200, 236), lip=(70, 60, 200)),
    Condition("dim-gain", gain=0.6, flicker=0.05),
    Condition("bright-gain", gain=1.35),
    Condition("small-360x288", size=(360, 288), codec="MPEG1"),
    Condition("full-hd", size=(1920, 1080)),
    Condition("small-markers", marker_scale=0.6),
    Condition("big-markers", marker_scale=1.5),
    Condition("teeth-open-wide", open_wide=9.0, teeth=(235, 240, 242)),
    Condition("motion-blur", motion_blur=4.0, head_motion=3.0),
    Condition("mpeg4", codec="mp4v"),
    Condition("h264", codec="H264"),
    Condition("head-motion", head_motion=4.0),
    Condition("fingers", occlusions=3),
    Condition("speculars", speculars=0.9),
    Condition("round-glints", speculars=0.95, round_glints=True),
)

COMBINATIONS: tuple[Condition, ...] = (
    Condition("fingers+glints", occlusions=3, speculars=0.95, round_glints=True),
    Condition("fingers+gain1.3", occlusions=3, gain=1.3),
    Condition("fingers+360", occlusions=3, size=(640, 360)),
    Condition("fingers+teeth", occlusions=3, open_wide=9.0, teeth=(235, 240, 242)),
    Condition("fingers+dim", occlusions=3, gain=0.6, flicker=0.05),
    Condition("fingers+blur", occlusions=3, motion_blur=4.0, head_motion=3.0),
    Condition("teeth+gain1.35", open_wide=9.0, teeth=(235, 240, 242), gain=1.35),
    Condition("dark+gain1.35", skin=(62, 88, 120), lip=(60, 62, 110), gain=1.35),
    Condition("pale+gain1.3", skin=(178, 200, 236), lip=(70, 60, 200), gain=1.3),
    Condition("fingers5", occlusions=5),
)
"""Harder mixtures of the conditions (fingers with glints, blur, teeth; over-exposed colours):
not targets, a check that the tracker fails safe (`eval_tracking.py --combinations`)."""


class _ConditionPainter(_Painter):
    """The demo painter with a condition's colours, teeth, highlights, gain and blur."""

    def __init__(self, cond: Condition, size, first, geo: FaceGeometry) -> None:
        if cond.skin is not None:
            self.SKIN = cond.skin
            self.SKIN_DARK = tuple(int(0.85 * v) for v in cond.skin)
        if cond.lip is not None:
            self.LIP = cond.lip
        if cond.teeth is not None:
            self.TEETH = cond.teeth
        super().__init__(size, first, geo)
        self.cond = cond

    def _lips(self, img, T, B, L, R, P) -> None:
        super()._lips(img, T, B, L, R, P)
        if self.cond.speculars > 0:               # glints on the lips, away from the markers
            v = int(150 + 105 * self.cond.speculars)
            s = self.s
            if self.cond.round_glints:            # marker-like spots a few radii away
                r = 0.8 * self.geo.marker_radius / s
                spots = ((-4.2 * r, T[1] + 0.4), (4.5 * r, B[1] - 0.3), (-5.0 * r, B[1] + 0.6))
                axes = (r * s, r * s)
            else:
                spots = ((-9.0, T[1] - 1.0), (8.0, B[1] + 1.5), (-14.0, B[1] - 0.5))
                axes = (2.2 * s, 0.9 * s)
            for dx, y in spots:
                c = P(T[0] + dx, y)
                cv2.ellipse(img, (int(round(c[0])), int(round(c[1]))),
                            (max(1, int(axes[0])), max(1, int(axes[1]))), 0, 0, 360,
                            (v, v, v), -1, cv2.LINE_AA)

    def frame(self, xy, k, occluded, gain, rng):
        c = self.cond
        g = c.gain * (1.0 + (rng.normal(0.0, c.flicker) if c.flicker else 0.0)) * (gain or 1.0)
        img = super().frame(xy, k, occluded, None if abs(g - 1.0) < 1e-9 else g, rng)
        if c.motion_blur > 0:
            n = max(3, int(round(c.motion_blur)) | 1)
            kern = np.zeros((n, n), np.float32)
            kern[:, n // 2] = 1.0 / n
            img = cv2.filter2D(img, -1, kern)
        return img


def _geometry(cond: Condition) -> FaceGeometry:
    geo = FaceGeometry.for_size(cond.size)
    over = dict(cond.geometry)
    over["marker_radius"] = geo.marker_radius * cond.marker_scale
    over["head_shift_720"] = geo.head_shift_720 * cond.head_motion
    over["head_rot_deg"] = geo.head_rot_deg * cond.head_motion
    return dataclasses.replace(geo, **over)


def clip_markers(cond: Condition, n_frames: int | None = None, fps: float = 25.0
                 ) -> tuple[np.ndarray, np.ndarray, dict]:
    """(times, (F, 6, 2) true positions, events) of a condition's clip."""
    geo = _geometry(cond)
    rng = np.random.default_rng([cond.seed, 91])
    plan = plan_utterance(np.random.default_rng([cond.seed, 90]), with_audio=False, fps=fps)
    n = n_frames or int(np.floor(plan.duration * fps + 1e-6)) + 1
    times = np.arange(n) / float(fps)
    artic = articulate(plan.phones, times, rng, np.ones(4))
    if cond.open_wide:                          # open vowels open much wider: teeth show
        ap = artic[:, 1]
        artic[:, 1] = ap + cond.open_wide * np.clip(ap / max(ap.max(), 1e-6), 0, 1) ** 2
        artic[:, 0] += 0.5 * cond.open_wide * np.clip(ap / max(ap.max(), 1e-6), 0, 1) ** 2
    xy = markers_from_articulation(artic, times, geo, rng)
    w, h = cond.size
    xy[:, :, 0] = np.clip(xy[:, :, 0], 0, w - 1)
    xy[:, :, 1] = np.clip(xy[:, :, 1], 0, h - 1)
    events: dict = {"occlusions": []}
    for j in range(cond.occlusions):
        f0 = int(rng.integers(5, max(6, n - 10)))
        m = ["top", "bottom", "left", "right", "nose"][j % 5]
        events["occlusions"].append({"marker": m, "frames": list(range(f0, min(n, f0 + 4))),
                                     "angle": float(rng.uniform(-0.8, 0.8))})
    xy = np.round(xy, 3)
    events["covered"] = covered_points(xy, events["occlusions"], geo)
    return times, xy, events


def covered_points(xy: np.ndarray, occlusions: list[dict], geo: FaceGeometry
                   ) -> list[list]:
    """[frame, marker] of every marker a finger touches, not only the one it was put on.

    A finger (render.FINGER: an ellipse from past the marker towards the hand) over the upper
    lip often covers the lower-lip marker too, or part of a corner. A marker counts as touched
    when any part of its disc, grown by a pixel of blur, lies under the finger: its position
    cannot be measured there, so the evaluation does not count it as a visible point.
    """
    s = geo.px_per_mm
    half_w, half_l, tip = FINGER[0] * s, FINGER[1] * s, FINGER[2] * s
    reach = geo.marker_radius + 1.0
    ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    ring = np.concatenate([[[0.0, 0.0]], np.stack([np.cos(ang), np.sin(ang)], 1) * reach,
                           np.stack([np.cos(ang), np.sin(ang)], 1) * 0.5 * reach])
    out: set[tuple[int, str]] = set()
    for ev in occlusions:
        a = float(ev["angle"])
        u = np.array([np.sin(a), np.cos(a)])           # along the finger, towards the hand
        v = np.array([np.cos(a), -np.sin(a)])
        for f in ev["frames"]:
            centre = xy[f, MARKERS.index(ev["marker"])] + (half_l - tip) * u
            for m, name in enumerate(MARKERS):
                d = xy[f, m] + ring - centre
                if (((d @ v) / half_w) ** 2 + ((d @ u) / half_l) ** 2 <= 1.0).any():
                    out.add((int(f), name))
    return [[f, m] for f, m in sorted(out)]


def make_clip(cond: Condition, out_dir: str | Path, n_frames: int | None = None,
              fps: float = 25.0) -> tuple[Path, np.ndarray, dict]:
    """Render a condition's clip into out_dir; (video path, true positions, events)."""
    if cond.codec not in CODECS:
        raise BadInput(f"unknown codec {cond.codec!r}", hint=f"use one of {', '.join(CODECS)}")
    times, xy, events = clip_markers(cond, n_frames, fps)
    occl: dict[int, list[tuple[int, float]]] = {}
    for ev in events["occlusions"]:
        for f in ev["frames"]:
            occl.setdefault(f, []).append((MARKERS.index(ev["marker"]), ev["angle"]))
    geo = _geometry(cond)
    painter = _ConditionPainter(cond, cond.size, xy[0], geo)
    rng = np.random.default_rng([cond.seed, 7])
    fourcc, ext = CODECS[cond.codec]
    path = Path(out_dir) / f"{cond.name}{ext}"
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = (painter.frame(xy[k], k, occl.get(k, []), None, rng) for k in range(len(xy)))
    if cond.codec == "H264":
        _write_av(path, frames, cond.size, fps)
    else:
        wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps), cond.size)
        if not wr.isOpened():
            raise BadInput(f"OpenCV cannot write {cond.codec} video", file=str(path))
        try:
            for img in frames:
                wr.write(img)
        finally:
            wr.release()
    return path, xy, events


def _write_av(path: Path, frames, size, fps: float) -> None:
    """H.264 through PyAV (OpenCV's headless build has no H.264 encoder)."""
    try:
        import av
    except ImportError:
        raise BadInput("H.264 clips need PyAV (pip install av)") from None
    with av.open(str(path), "w") as box:
        st = box.add_stream("libx264", rate=int(round(fps)))
        st.width, st.height = size
        st.pix_fmt = "yuv420p"
        st.options = {"crf": "23", "preset": "veryfast"}
        for img in frames:
            for pkt in st.encode(av.VideoFrame.from_ndarray(img, format="bgr24")):
                box.mux(pkt)
        for pkt in st.encode():
            box.mux(pkt)
