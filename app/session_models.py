"""Qt-side state of the open recording: current frame, selected marker, its track and its frames.

The track here is a read copy of what the store holds; it is refreshed when the store says the
markers changed, so every view shows what SQLite has. Edits never go through this object: they
are commands (`app/commands/`) that write to the store.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QObject, Signal

from core.errors import BadInput
from core.model import MarkerTrack, PointStatus, Recording
from core.frame_cache import FrameCache
from core.tracking.review import next_in_queue, review_frames, review_rows
from widgets.flag_list import FlagRow
from widgets.recordings_list import RecordingRow


@dataclass
class Staged:
    """A marker position shown while the mouse is still held (not yet in the store)."""

    frame: int
    marker: int
    xy: tuple[float, float]


class RecordingSession(QObject):
    """The open recording; emits what changed so views redraw only that."""

    sigRecordingChanged = Signal(str)        # id of the recording now open ("" for none)
    sigFrameChanged = Signal(int)            # current frame index
    sigSelectedMarkerChanged = Signal(int)   # selected marker index (-1 none)
    sigTrackChanged = Signal(object)         # list of frames that changed, or None for all
    sigStagedChanged = Signal()              # a drag in progress moved

    def __init__(self, ctx, parent: QObject | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.rec_id: str = ""
        self.recording: Recording | None = None
        self.track: MarkerTrack | None = None
        self.frame: int = 0
        self.selected: int = -1
        self.staged: Staged | None = None
        self.frames: FrameCache | None = None
        self.reader = None
        self.media_error: str = ""
        ctx.sigMarkersChanged.connect(self._on_markers_changed)
        ctx.sigProjectChanged.connect(self._on_project_changed)
        ctx.sigMediaChanged.connect(self._on_media_changed)

    # ---- opening ------------------------------------------------------------------------------
    def set_recording(self, rec_id: str | None) -> None:
        """Open recording `rec_id` (None/"" closes), keeping frame 0 and marker selection."""
        rec_id = rec_id or ""
        if rec_id == self.rec_id and (self.recording is not None or not rec_id):
            return
        self._close_media()
        project = self.ctx.project
        self.rec_id = rec_id
        self.staged = None
        self.recording = project.recording(rec_id) if (project and rec_id) else None
        self.track = project.load_markers(rec_id) if (project and rec_id) else None
        self.frame = 0
        if self.track is not None and self.selected >= len(self.track.markers):
            self.selected = -1
        if self.selected < 0 and self.track is not None and len(self.track.markers):
            self.selected = min(2, len(self.track.markers) - 1)   # "top" lip: the busiest
        self._open_media()
        self.sigRecordingChanged.emit(self.rec_id)
        self.sigTrackChanged.emit(None)
        self.sigFrameChanged.emit(self.frame)
        self.sigSelectedMarkerChanged.emit(self.selected)

    def _open_media(self) -> None:
        self.media_error = ""
        project = self.ctx.project
        if project is None or not self.rec_id or self.recording is None:
            return
        if not self.recording.video:
            self.media_error = "no video"
            return
        try:
            path = project.media_path(self.rec_id, "video")
        except BadInput as exc:      # a stored path that leaves the project: never followed
            self.media_error = str(exc)
            return
        if path is None or not path.exists():
            self.media_error = f"media missing: {self.recording.video}"
            return
        try:
            from core.tracking import VideoReader
            self.reader = VideoReader(path)
            # a second reader decodes forward in the background, so later seeks are cache hits
            self.frames = FrameCache(self.reader, background_reader=VideoReader(path))
            self.frames.start_prefill(self.frame)
        except Exception as exc:  # unreadable video: show the tracks without frames
            self.reader, self.frames = None, None
            self.media_error = f"cannot read video: {exc}"

    def _close_media(self) -> None:
        if self.frames is not None:
            self.frames.close()
        if self.reader is not None:
            (getattr(self.reader, "release", None) or getattr(self.reader, "close"))()
        self.frames = self.reader = None

    def close(self) -> None:
        self._close_media()
        self.rec_id, self.recording, self.track = "", None, None

    # ---- navigation ---------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        if self.track is not None:
            return self.track.n_frames
        if self.frames is not None:
            return self.frames.n_frames
        return int(self.recording.n_frames) if self.recording else 0

    @property
    def fps(self) -> float:
        if self.recording is not None and self.recording.fps:
            return float(self.recording.fps)
        return 25.0

    def time_of(self, frame: int) -> float:
        if self.track is not None and 0 <= frame < self.track.n_frames:
            return float(self.track.times[frame])
        return frame / self.fps

    def set_frame(self, frame: int) -> None:
        """Go to `frame`, clamped to the recording."""
        n = self.n_frames
        frame = int(min(max(int(frame), 0), max(n - 1, 0)))
        if frame != self.frame:
            self.frame = frame
            self.staged = None
            self.sigFrameChanged.emit(frame)

    def step(self, delta: int) -> None:
        self.set_frame(self.frame + delta)

    def select_marker(self, index: int) -> None:
        if self.track is None or not (0 <= index < len(self.track.markers)):
            return
        if index != self.selected:
            self.selected = int(index)
            self.sigSelectedMarkerChanged.emit(self.selected)

    def image(self, frame: int | None = None) -> np.ndarray | None:
        """Decoded BGR frame (cached), or None when there is no readable video."""
        if self.frames is None:
            return None
        f = self.frame if frame is None else int(frame)
        if not (0 <= f < self.frames.n_frames):
            return None
        try:
            return self.frames.get(f)
        except Exception as exc:
            self.media_error = f"cannot decode frame {f}: {exc}"
            return None

    # ---- flags --------------------------------------------------------------------------------
    def flagged_frames(self) -> list[int]:
        """Frames in the review queue (core.tracking.review), in order."""
        if self.track is None:
            return []
        return [int(f) for f in np.flatnonzero(review_frames(self.track))]

    def flag_rows(self) -> list[FlagRow]:
        """The review queue as the flag list shows it: every reason, per marker."""
        if self.track is None:
            return []
        t = self.track
        return [FlagRow(r.frame, r.time, tuple(t.markers[m] for m in r.markers),
                        tuple(f"{who}: {', '.join(rs)}" for who, rs in r.reasons))
                for r in review_rows(t)]

    def next_flagged(self, direction: int) -> int | None:
        """The next (direction +1) or previous (-1) frame of the review queue."""
        if self.track is None:
            return None
        return next_in_queue(self.track, self.frame, direction)

    # ---- staging a drag -----------------------------------------------------------------------
    def stage(self, marker: int, xy: tuple[float, float]) -> None:
        """Show `marker` at `xy` on the current frame until the drag is committed."""
        self.staged = Staged(self.frame, int(marker), (float(xy[0]), float(xy[1])))
        self.sigStagedChanged.emit()

    def clear_staged(self) -> None:
        if self.staged is not None:
            self.staged = None
            self.sigStagedChanged.emit()

    def points(self, frame: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Positions (M, 2) and statuses (M,) to draw at `frame`, with any staged move applied."""
        t = self.track
        f = self.frame if frame is None else int(frame)
        if t is None or not (0 <= f < t.n_frames):
            return np.zeros((0, 2)), np.zeros(0, dtype=np.int8)
        xy, st = t.xy[f].copy(), t.status[f].copy()
        if self.staged is not None and self.staged.frame == f:
            xy[self.staged.marker] = self.staged.xy
        return xy, st

    # ---- store events -------------------------------------------------------------------------
    def _on_markers_changed(self, rec_id: str, frames) -> None:
        if rec_id != self.rec_id or self.ctx.project is None:
            return
        self.track = self.ctx.project.load_markers(rec_id)
        self.staged = None
        if self.track is not None and self.selected < 0 and len(self.track.markers):
            self.selected = 0
            self.sigSelectedMarkerChanged.emit(0)
        self.sigTrackChanged.emit(None if frames is None else list(frames))

    def _on_media_changed(self, rec_id: str) -> None:
        if rec_id == self.rec_id:
            keep = self.frame
            self._close_media()
            self.recording = self.ctx.project.recording(rec_id) if self.ctx.project else None
            self._open_media()
            self.sigRecordingChanged.emit(self.rec_id)
            self.sigFrameChanged.emit(min(keep, max(self.n_frames - 1, 0)))

    def _on_project_changed(self) -> None:
        self._close_media()
        self.rec_id, self.recording, self.track, self.frame = "", None, None, 0
        self.staged = None
        self.sigRecordingChanged.emit("")
        self.sigTrackChanged.emit(None)


def recording_rows(project, cache: dict | None = None) -> list[RecordingRow]:
    """Status rows of every recording of `project` (tracked, % flagged/corrected, aligned, in DB).

    `cache` maps rec_id → (tracked, n, pct_flagged, pct_corrected) so that a change to one
    recording's markers does not reload every track; drop a key to refresh it.
    """
    cache = {} if cache is None else cache
    try:
        db = project.load_viseme_db()
        in_db = set(db.utterance_ids()) if db is not None else set()
    except Exception:
        in_db = set()
    missing = {rid for rid, kind, _rel in project.missing_media() if kind == "video"}
    rows = []
    for rec in project.recordings():
        if rec.id not in cache:
            t = project.load_markers(rec.id)
            if t is None or t.n_frames == 0 or (t.status == PointStatus.MISSING).all():
                cache[rec.id] = (False, rec.n_frames, 0.0, 0.0)
            else:
                n = t.n_frames
                fl = float(review_frames(t).mean() * 100)
                co = float((t.status == PointStatus.CORRECTED).any(1).mean() * 100)
                cache[rec.id] = (True, n, fl, co)
        tracked, n, fl, co = cache[rec.id]
        try:
            aligned = project.load_alignment(rec.id) is not None
        except Exception:
            aligned = False
        rows.append(RecordingRow(rec.id, n or rec.n_frames, tracked, fl, co, aligned,
                                 rec.id in in_db, rec.id in missing, bool(rec.video)))
    return rows
