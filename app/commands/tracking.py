"""Undoable edits of marker tracks: move (drag), nudge, accept, and whole-track replacement."""
from __future__ import annotations

import numpy as np
from PySide6.QtGui import QUndoCommand

from core.model import MarkerTrack, PointStatus
from core.tracking.review import acceptable_points

from . import CommandId


def _point(track: MarkerTrack, frame: int, marker: int):
    return (tuple(float(v) for v in track.xy[frame, marker]), int(track.status[frame, marker]),
            float(track.conf[frame, marker]))


def _same_xy(a, b) -> bool:
    return all((np.isnan(p) and np.isnan(q)) or p == q for p, q in zip(a, b))


class MoveMarker(QUndoCommand):
    """Put one marker at a new position in one frame: status CORRECTED, confidence 1, logged.

    Undo restores the old position, status and confidence and logs the undo (the correction log
    is a history; entries are never deleted).
    """

    def __init__(self, project, rec_id: str, track: MarkerTrack, frame: int, marker: int,
                 new_xy: tuple[float, float], nudge: bool = False):
        name = track.markers[marker]
        super().__init__(f"{'Nudge' if nudge else 'Move'} {name} at frame {frame + 1}")
        self.project, self.rec_id = project, rec_id
        self.frame, self.marker, self.name = int(frame), int(marker), name
        self.old_xy, self.old_status, self.old_conf = _point(track, frame, marker)
        self.new_xy = (float(new_xy[0]), float(new_xy[1]))
        self.nudge = nudge
        self._done_once = False

    def _write(self, xy, status, conf) -> None:
        self.project.update_points(self.rec_id, np.array([self.frame]), np.array([self.marker]),
                                   np.array([xy], dtype=float), np.array([status], dtype=np.int8),
                                   np.array([conf], dtype=np.float32))

    def redo(self) -> None:
        with self.project.transaction():
            self._write(self.new_xy, PointStatus.CORRECTED, 1.0)
            self.project.log_correction(self.rec_id, self.frame, self.marker, self.old_xy,
                                        self.new_xy, note="redo" if self._done_once else
                                        ("nudge" if self.nudge else "drag"))
        self._done_once = True

    def undo(self) -> None:
        with self.project.transaction():
            self._write(self.old_xy, self.old_status, self.old_conf)
            self.project.log_correction(self.rec_id, self.frame, self.marker, self.new_xy,
                                        self.old_xy, note="undo")

    def id(self) -> int:
        return int(CommandId.NUDGE_MARKER) if self.nudge else -1

    def mergeWith(self, other: QUndoCommand) -> bool:
        """Consecutive nudges of the same marker in the same frame are one undo step."""
        if not (isinstance(other, MoveMarker) and self.nudge and other.nudge
                and other.project is self.project and other.rec_id == self.rec_id
                and other.frame == self.frame and other.marker == self.marker):
            return False
        self.new_xy = other.new_xy
        return True


class AcceptPoints(QUndoCommand):
    """The user confirms a frame's queued points as right: they become CORRECTED (protected).

    Which points: `core.tracking.review.acceptable_points` (flagged and interpolated ones, and
    every placed point when a frame-level flag is pending); missing points need a position.
    """

    def __init__(self, project, rec_id: str, track: MarkerTrack, frame: int,
                 markers: list[int] | None = None):
        flagged = acceptable_points(track, frame)
        self.markers = flagged if markers is None else [m for m in markers if m in flagged]
        super().__init__(f"Accept frame {frame + 1}")
        self.project, self.rec_id, self.frame = project, rec_id, int(frame)
        self.old = [_point(track, frame, m) for m in self.markers]

    @property
    def empty(self) -> bool:
        return not self.markers

    def _write(self, status: list[int], conf: list[float]) -> None:
        n = len(self.markers)
        self.project.update_points(self.rec_id, np.full(n, self.frame), np.array(self.markers),
                                   np.array([o[0] for o in self.old], dtype=float).reshape(n, 2),
                                   np.array(status, dtype=np.int8),
                                   np.array(conf, dtype=np.float32))

    def redo(self) -> None:
        if self.empty:
            return
        with self.project.transaction():
            self._write([PointStatus.CORRECTED] * len(self.markers), [1.0] * len(self.markers))
            for m, (xy, _s, _c) in zip(self.markers, self.old):
                self.project.log_correction(self.rec_id, self.frame, m, xy, xy, note="accepted")

    def undo(self) -> None:
        if self.empty:
            return
        with self.project.transaction():
            self._write([o[1] for o in self.old], [o[2] for o in self.old])
            for m, (xy, _s, _c) in zip(self.markers, self.old):
                self.project.log_correction(self.rec_id, self.frame, m, xy, xy,
                                            note="undo accepted")


class ReplaceTrack(QUndoCommand):
    """Swap a recording's whole track (re-track, interpolate, first tracking); undo swaps back.

    `old` None means the recording had no track: undo removes the track again.
    """

    def __init__(self, project, rec_id: str, old: MarkerTrack | None, new: MarkerTrack,
                 text: str):
        super().__init__(text)
        self.project, self.rec_id = project, rec_id
        self.old = None if old is None else old.copy()
        self.new = new.copy()

    def redo(self) -> None:
        self.project.save_markers(self.rec_id, self.new)

    def undo(self) -> None:
        self.project.save_markers(self.rec_id, self.old)


class Group(QUndoCommand):
    """Several commands as one undo step (kept as Python objects, redone in order, undone back)."""

    def __init__(self, text: str, commands: list[QUndoCommand]):
        super().__init__(text)
        self.commands = list(commands)

    def redo(self) -> None:
        for c in self.commands:
            c.redo()

    def undo(self) -> None:
        for c in reversed(self.commands):
            c.undo()


def changed_frames(old: MarkerTrack, new: MarkerTrack) -> list[int]:
    """Frames where any position or status differs between two tracks of the same length."""
    n = min(old.n_frames, new.n_frames)
    a, b = old.xy[:n], new.xy[:n]
    diff_xy = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    diff = diff_xy.any(axis=(1, 2)) | (old.status[:n] != new.status[:n]).any(axis=1)
    out = [int(f) for f in np.flatnonzero(diff)]
    return out + list(range(n, max(old.n_frames, new.n_frames)))


class SetTrackingMethod(QUndoCommand):
    """Choose a recording's tracking method (markers | markerless); undo restores the old one."""

    def __init__(self, project, rec_id: str, method: str):
        super().__init__(f"Tracking method of {rec_id}: {method}")
        self.project, self.rec_id, self.method = project, rec_id, method
        self.old = project.tracking_method(rec_id)

    def redo(self) -> None:
        self.project.set_tracking_method(self.rec_id, self.method)

    def undo(self) -> None:
        self.project.set_tracking_method(self.rec_id, self.old)
