"""Marker tracks in the project file: one row per frame (points as BLOBs), flags, correction log."""
from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..errors import BadInput, ProjectError
from ..model import MarkerTrack, PointStatus
from ..checks import MAX_FRAMES
from .codec import F4, F8, I1, from_blob, now, real, to_blob, unreal
from .rows import Row, one, rows

MAX_MARKERS = 1000

_STATUS_VALUES = np.array([int(s) for s in PointStatus], dtype=np.int64)

FlagsArg = Sequence[Sequence[str] | None] | Mapping[tuple[int, int], Sequence[str]] | None
"""update_points flags: one reason list (None = leave as is) per point, or {(frame, marker): reasons}."""


@dataclass(frozen=True)
class Correction:
    """One manual correction of one point, as logged (the log is oldest first)."""

    id: int
    recording: str
    frame: int
    marker: int                              # index into the track's markers
    old_xy: tuple[float, float]              # NaN = the point was missing
    new_xy: tuple[float, float]
    time: str                                # ISO 8601, UTC
    note: str = ""


def track_shape(con: sqlite3.Connection, rec_id: str) -> tuple[int, int] | None:
    """(n_frames, n_markers) of the stored track of rec_id, or None when it has none."""
    row = one(con, "marker_tracks", "SELECT recording, n_frames, n_markers FROM marker_tracks "
              "WHERE recording = ?", (rec_id,), key=("recording",))
    return None if row is None else (row.int("n_frames"), row.int("n_markers", 0, MAX_MARKERS))


def _check_status(status: np.ndarray, where: str) -> None:
    bad = ~np.isin(status, _STATUS_VALUES)
    if bad.any():
        raise BadInput(f"unknown point status {int(status[bad].flat[0])}", where=where,
                       hint=f"use core.model.PointStatus ({', '.join(s.label for s in PointStatus)})")


def _check_track(rec_id: str, track: MarkerTrack) -> tuple[int, int]:
    where = f"marker track of {rec_id!r}"
    m = len(track.markers)
    xy = np.asarray(track.xy)
    if xy.ndim != 3 or xy.shape[1:] != (m, 2):
        raise BadInput(f"xy has shape {xy.shape}, expected (frames, {m}, 2)", where=where)
    f = xy.shape[0]
    for name, arr in (("status", track.status), ("conf", track.conf)):
        if np.shape(arr) != (f, m):
            raise BadInput(f"{name} has shape {np.shape(arr)}, expected ({f}, {m})", where=where)
    if np.shape(track.times) != (f,):
        raise BadInput(f"times has shape {np.shape(track.times)}, expected ({f},)", where=where)
    _check_status(np.asarray(track.status), where)
    return f, m


def _flag_rows(rec_id: str, flags: Mapping[tuple[int, int], Sequence[str]], f: int, m: int
               ) -> list[tuple]:
    rows = []
    for (frame, marker), reasons in flags.items():
        frame, marker = int(frame), int(marker)
        if not (0 <= frame < f and -1 <= marker < m):
            raise BadInput(f"flag for frame {frame}, marker {marker} is outside the track "
                           f"({f} frames, {m} markers; marker -1 = whole frame)",
                           where=f"marker track of {rec_id!r}")
        rows.extend((rec_id, frame, marker, seq, str(r)) for seq, r in enumerate(reasons))
    return rows


def save_markers(con: sqlite3.Connection, rec_id: str, track: MarkerTrack | None) -> None:
    """Replace the whole track of rec_id (None removes it); the correction log is kept."""
    con.execute("DELETE FROM marker_tracks WHERE recording = ?", (rec_id,))  # cascades to frames
    if track is None:
        return
    f, m = _check_track(rec_id, track)
    con.execute("INSERT INTO marker_tracks (recording, n_frames, n_markers) VALUES (?, ?, ?)",
                (rec_id, f, m))
    con.executemany("INSERT INTO marker_names (recording, idx, name) VALUES (?, ?, ?)",
                    [(rec_id, i, str(n)) for i, n in enumerate(track.markers)])
    xy = np.ascontiguousarray(track.xy, dtype=F8)
    status = np.ascontiguousarray(track.status, dtype=I1)
    conf = np.ascontiguousarray(track.conf, dtype=F4)
    times = np.asarray(track.times, dtype=np.float64).tolist()
    con.executemany(
        "INSERT INTO marker_frames (recording, frame, time, xy, status, conf) "
        "VALUES (?, ?, ?, ?, ?, ?)",
        ((rec_id, i, real(times[i]), xy[i].tobytes(), status[i].tobytes(), conf[i].tobytes())
         for i in range(f)))
    con.executemany("INSERT INTO marker_flags (recording, frame, marker, seq, reason) "
                    "VALUES (?, ?, ?, ?, ?)", _flag_rows(rec_id, track.flags, f, m))


def load_markers(con: sqlite3.Connection, rec_id: str) -> MarkerTrack | None:
    """The stored track of rec_id, or None."""
    shape = track_shape(con, rec_id)
    if shape is None:
        return None
    f, m = shape
    names = tuple(r.text("name") for r in rows(
        con, "marker_names", "SELECT recording, idx, name FROM marker_names WHERE recording = ? "
        "ORDER BY idx", (rec_id,), key=("recording", "idx")))
    frames = list(rows(con, "marker_frames", "SELECT recording, frame, time, xy, status, conf "
                       "FROM marker_frames WHERE recording = ? ORDER BY frame", (rec_id,),
                       key=("recording", "frame")))
    if len(frames) != f or len(names) != m:
        raise ProjectError(f"the marker track of {rec_id!r} is damaged in the project file "
                           f"({len(frames)} of {f} frames, {len(names)} of {m} marker names)")
    times = np.array([unreal(r.time("time", nullable=True)) for r in frames], dtype=np.float64)
    xy, status, conf = (b"".join(blobs) for blobs in zip(*(_point_blobs(r, m) for r in frames))) \
        if frames else (b"", b"", b"")
    track = MarkerTrack(
        markers=names, times=times,
        xy=from_blob(xy, F8, (f, m, 2), np.float64),
        status=from_blob(status, I1, (f, m), np.int8),
        conf=from_blob(conf, F4, (f, m), np.float32))
    _check_points(frames, track.xy, track.status)
    for r in rows(con, "marker_flags", "SELECT recording, frame, marker, seq, reason FROM "
                  "marker_flags WHERE recording = ? ORDER BY frame, marker, seq", (rec_id,),
                  key=("recording", "frame", "marker", "seq")):
        frame, marker = r.int("frame", 0, max(f - 1, 0)), r.int("marker", -1, m - 1)
        track.flags.setdefault((frame, marker), []).append(r.text("reason"))
    return track


def _point_blobs(r: Row, m: int) -> tuple[bytes, bytes, bytes]:
    """The xy, status and conf BLOBs of one marker_frames row, of the lengths m markers need."""
    return r.blob("xy", 16 * m), r.blob("status", m), r.blob("conf", 4 * m)


def _check_points(frames: list[Row], xy: np.ndarray, status: np.ndarray) -> None:
    """CorruptRow naming the first frame row with an unknown status or an infinite coordinate."""
    bad = ~np.isin(status, _STATUS_VALUES).all(axis=-1)
    if bad.any():
        raise frames[int(np.flatnonzero(bad)[0])].fail("status", "holds an unknown point status")
    bad = np.isinf(xy).reshape(len(xy), -1).any(axis=1)
    if bad.any():
        raise frames[int(np.flatnonzero(bad)[0])].fail("xy", "holds an infinite coordinate")


def update_points(con: sqlite3.Connection, rec_id: str, frames, marker_idx, xy, status, conf,
                  flags: FlagsArg = None) -> list[int]:
    """Overwrite the given points only (and their flags if given); return the frames touched."""
    where = f"update of the marker track of {rec_id!r}"
    shape = track_shape(con, rec_id)
    if shape is None:
        raise BadInput(f"recording {rec_id!r} has no marker track to update", where=where,
                       hint="save_markers() a whole track first")
    f, m = shape
    fr = np.asarray(frames, dtype=np.int64).reshape(-1)
    mk = np.asarray(marker_idx, dtype=np.int64).reshape(-1)
    pts = np.asarray(xy, dtype=np.float64)
    st = np.asarray(status, dtype=np.int64).reshape(-1)
    cf = np.asarray(conf, dtype=np.float32).reshape(-1)
    n = len(fr)
    if pts.shape != (n, 2) or not (len(mk) == len(st) == len(cf) == n):
        raise BadInput(f"frames ({n}), marker_idx ({len(mk)}), xy {pts.shape}, status ({len(st)}) "
                       f"and conf ({len(cf)}) must be of one length N, xy of shape (N, 2)",
                       where=where)
    bad = np.flatnonzero((fr < 0) | (fr >= f) | (mk < 0) | (mk >= m))
    if len(bad):
        i = int(bad[0])
        raise BadInput(f"point {i} (frame {fr[i]}, marker {mk[i]}) is outside the track "
                       f"({f} frames, {m} markers)", where=where)
    _check_status(st, where)
    touched: dict[int, list[np.ndarray]] = {}
    select = ("SELECT recording, frame, xy, status, conf FROM marker_frames WHERE recording = ? "
              "AND frame = ?")
    for frame in np.unique(fr).tolist():
        row = one(con, "marker_frames", select, (rec_id, frame), key=("recording", "frame"))
        if row is None:
            raise ProjectError(f"the marker track of {rec_id!r} has no row for frame {frame}")
        bxy, bst, bcf = _point_blobs(row, m)
        _check_points([row], from_blob(bxy, F8, (1, m, 2), np.float64),
                      from_blob(bst, I1, (1, m), np.int8))
        touched[frame] = [from_blob(bxy, F8, (m, 2), np.float64),
                          from_blob(bst, I1, (m,), np.int8), from_blob(bcf, F4, (m,), np.float32)]
    for i in range(n):  # in order, so the last of repeated points wins
        a = touched[int(fr[i])]
        a[0][mk[i]] = pts[i]
        a[1][mk[i]] = st[i]
        a[2][mk[i]] = cf[i]
    con.executemany(
        "UPDATE marker_frames SET xy = ?, status = ?, conf = ? WHERE recording = ? AND frame = ?",
        [(to_blob(a[0], F8), to_blob(a[1], I1), to_blob(a[2], F4), rec_id, frame)
         for frame, a in touched.items()])
    if flags is not None:
        if isinstance(flags, Mapping):
            items = {(int(k[0]), int(k[1])): list(v) for k, v in flags.items()}
        else:
            if len(flags) != n:
                raise BadInput(f"flags has {len(flags)} entries for {n} points", where=where)
            items = {(int(fr[i]), int(mk[i])): list(r) for i, r in enumerate(flags) if r is not None}
        rows = _flag_rows(rec_id, items, f, m)
        con.executemany("DELETE FROM marker_flags WHERE recording = ? AND frame = ? AND marker = ?",
                        [(rec_id, k[0], k[1]) for k in items])
        con.executemany("INSERT INTO marker_flags (recording, frame, marker, seq, reason) "
                        "VALUES (?, ?, ?, ?, ?)", rows)
        touched.update({k[0]: [] for k in items})
    return sorted(touched)


def marker_index(con: sqlite3.Connection, rec_id: str, marker: int | str) -> int:
    """The index of a marker given by index or name, checked against the stored track."""
    shape = track_shape(con, rec_id)
    if isinstance(marker, str):
        row = one(con, "marker_names", "SELECT recording, idx FROM marker_names WHERE recording = ? "
                  "AND name = ?", (rec_id, marker), key=("recording", "idx"))
        if row is None:
            raise BadInput(f"recording {rec_id!r} has no marker {marker!r}")
        return row.int("idx", 0, MAX_MARKERS)
    marker = int(marker)
    if marker < 0 or (shape is not None and marker >= shape[1]):
        raise BadInput(f"marker index {marker} is outside the track of {rec_id!r}")
    return marker


def log_correction(con: sqlite3.Connection, rec_id: str, frame: int, marker: int | str,
                   old_xy, new_xy, note: str = "") -> Correction:
    """Append one correction to the log of rec_id."""
    mi = marker_index(con, rec_id, marker)
    shape = track_shape(con, rec_id)
    if int(frame) < 0 or (shape is not None and int(frame) >= shape[0]):
        raise BadInput(f"frame {frame} is outside the track of {rec_id!r}")
    ox, oy = (float(v) for v in np.asarray(old_xy, dtype=np.float64).reshape(2))
    nx, ny = (float(v) for v in np.asarray(new_xy, dtype=np.float64).reshape(2))
    stamp = now()
    cur = con.execute(
        "INSERT INTO corrections (recording, frame, marker, old_x, old_y, new_x, new_y, time, note) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (rec_id, int(frame), mi, real(ox), real(oy), real(nx), real(ny), stamp, str(note)))
    return Correction(int(cur.lastrowid), rec_id, int(frame), mi, (ox, oy), (nx, ny), stamp,
                      str(note))


def corrections(con: sqlite3.Connection, rec_id: str) -> list[Correction]:
    """The correction log of rec_id, oldest first."""
    def xy(r: Row, a: str, b: str) -> tuple[float, float]:
        return unreal(r.real(a, nullable=True)), unreal(r.real(b, nullable=True))
    return [Correction(r.int("id", 0, 2 ** 63 - 1), rec_id, r.int("frame"),
                       r.int("marker", -1, MAX_MARKERS), xy(r, "old_x", "old_y"),
                       xy(r, "new_x", "new_y"), r.text("time"), r.text("note"))
            for r in rows(con, "corrections", "SELECT id, frame, marker, old_x, old_y, new_x, new_y, "
                          "time, note FROM corrections WHERE recording = ? ORDER BY id", (rec_id,),
                          key=("id",))]
