"""Which tracking method fits a recording (markers | markerless), and one entry point for each.

A recording's method is stored in the project (`Project.set_tracking_method`); without one it is
guessed from the video (six white markers in the expected layout, or not). A re-track whose
method does not fit the video is refused (markers on a markerless video) or needs a yes
(landmarks over a marker track), and a result that is worse than the track it would replace is
never applied without asking (`worse_than`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from core.errors import BadInput
from core.jobs import Job
from core.model import MarkerTrack, PointStatus

from .review import review_frames

METHODS: tuple[str, ...] = ("markers", "markerless")


def has_markers(video: str | Path, probes: int = 8) -> bool:
    """Whether the video shows six face markers in the expected layout (on a quarter of the
    frames sampled evenly, at least one)."""
    from .detect import detect
    from .engine import _RADII
    from .identify import find_layout
    from .tracker import TrackParams
    from .video import VideoReader
    p = TrackParams().detect
    with VideoReader(video, cache_size=0, luma=True) as reader:
        n = reader.n_frames
        idx = sorted(set(np.linspace(0, max(n - 1, 0), min(probes, n)).round().astype(int)))
        hits = 0
        for i in idx:
            frame = reader.frame(int(i))
            if any(find_layout(detect(frame, None, p.guess(r))) is not None for r in _RADII):
                hits += 1
    return hits >= max(1, len(idx) // 4)


def method_of(project, rec_id: str) -> tuple[str, bool]:
    """(method, stored): the recording's stored method, else the one its video suggests."""
    stored = project.tracking_method(rec_id)
    if stored in METHODS:
        return stored, True
    video = project.media_path(rec_id, "video")
    if video is None or not Path(video).exists():
        return "markers", False
    return ("markers" if has_markers(video) else "markerless"), False


def check_fits(video: str | Path, method: str) -> str | None:
    """Refuse (BadInput) a marker track of a video without markers; for markerless tracking of
    a video with markers, return the question to ask first (None: nothing to ask)."""
    if method not in METHODS:
        raise BadInput(f"tracking method must be markers or markerless, not {method!r}")
    markers = has_markers(video)
    if method == "markers" and not markers:
        raise BadInput(f"no face markers found in {Path(video).name}: this video has no white "
                       "face markers, so marker tracking would follow other bright spots",
                       file=str(video), hint="set the recording's tracking method to "
                       "markerless (Tracking workspace, Method) to track its face landmarks")
    if method == "markerless" and markers:
        return (f"{Path(video).name} shows face markers. Markerless tracking puts the points on "
                "face landmarks, which are not where the painted markers are. Track the "
                "landmarks anyway?")
    return None


def track_with(method: str, video: str | Path, job: Job | None = None, **kw):
    """track_video or track_markerless; a TrackResult."""
    if method == "markerless":
        from .markerless import track_markerless
        return track_markerless(video, job=job, **kw)
    from .engine import track_video
    return track_video(video, job=job, **kw)


def retrack_with(method: str, video: str | Path, track: MarkerTrack, frame: int,
                 direction: str = "forward", job: Job | None = None) -> MarkerTrack:
    """retrack or retrack_markerless (CORRECTED points are never changed by either)."""
    if method == "markerless":
        from .markerless import retrack_markerless
        return retrack_markerless(video, track, frame, direction=direction, job=job)
    from .engine import retrack
    return retrack(video, track, frame, direction=direction, job=job)


def worse_than(old: MarkerTrack | None, new: MarkerTrack, slack: float = 0.05) -> str | None:
    """Why `new` is worse than `old` (more of its frames in the review queue), or None."""
    if old is None or old.n_frames == 0 or (old.status == PointStatus.MISSING).all():
        return None
    a = float(review_frames(old).mean())
    b = float(review_frames(new).mean())
    if b > a + slack:
        return (f"the new track has {100 * b:.0f} % of its frames to review, the current one "
                f"{100 * a:.0f} %")
    return None


def corpus_method(folder: str | Path) -> str | None:
    """The tracking method a corpus folder's `corpus.json` implies: "markerless" when its
    points came from face landmarks (a `landmarks` entry, as in grid-s1), "markers" when it
    describes painted markers (`marker_radius_px`, as the demo corpora), else None."""
    import json
    try:
        meta = json.loads((Path(folder) / "corpus.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict):
        return None
    if "landmarks" in meta:
        return "markerless"
    if "marker_radius_px" in meta:
        return "markers"
    return None


def set_corpus_method(project, folder: str | Path) -> str | None:
    """On import: give the folder's recordings that have a video and no stored method the
    method its corpus.json implies; returns that method (None: left to the video's guess)."""
    method = corpus_method(folder)
    if method is None:
        return None
    with project.transaction():
        for rec in project.recordings():
            video = project.media_path(rec.id, "video") if rec.video else None
            if (video is not None and Path(video).resolve().parent == Path(folder).resolve()
                    and project.tracking_method(rec.id) is None):
                project.set_tracking_method(rec.id, method)
    return method
