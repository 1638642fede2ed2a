"""Tracks as CSV: the corpus `<id>.markers.csv` columns, then `<marker>_status`, `<marker>_conf`.

    frame,time,nose_x,nose_y,...,right_y,nose_status,nose_conf,...,right_status,right_conf

Missing positions are empty cells; statuses are the PointStatus labels (auto, flagged,
corrected, interpolated, missing). A plain `<id>.markers.csv` (no status columns) reads too.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from core.model import MARKERS, MarkerTrack, PointStatus


def header(markers: tuple[str, ...] = MARKERS) -> list[str]:
    """The column names of a track CSV."""
    cols = ["frame", "time"]
    for m in markers:
        cols += [f"{m}_x", f"{m}_y"]
    for m in markers:
        cols += [f"{m}_status", f"{m}_conf"]
    return cols


def track_to_csv(track: MarkerTrack, frames=None) -> str:
    """CSV text of the given frames (default: all) of a track."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header(track.markers))
    rows = range(track.n_frames) if frames is None else frames
    labels = {int(s): s.label for s in PointStatus}
    for f in rows:
        row: list[str] = [str(int(f)), f"{float(track.times[f]):.4f}"]
        for x, y in track.xy[f].tolist():
            if math.isfinite(x) and math.isfinite(y):
                row += [f"{x:.3f}", f"{y:.3f}"]
            else:
                row += ["", ""]
        for s, c in zip(track.status[f].tolist(), track.conf[f].tolist()):
            row += [labels.get(int(s), "missing"), f"{c:.3f}"]
        w.writerow(row)
    return out.getvalue()


def read_track_csv(path: str | Path, fps: float = 25.0) -> MarkerTrack:
    """A track from a track CSV or a corpus markers.csv, one row per frame at its frame number.

    Read by the one marker-CSV reader (`core.importers.csvio`, same checks and error format);
    frames the file skips (e.g. a `--start` range) are MISSING, at times frame / fps.
    """
    from core.importers.csvio import read_markers_table  # (the importers: only when reading)
    frames, rows = read_markers_table(path)
    if np.array_equal(frames, np.arange(len(frames))):
        return rows
    n = int(frames[-1]) + 1 if len(frames) else 0
    track = MarkerTrack.empty(n, fps, rows.markers)
    track.times[frames] = rows.times
    track.xy[frames], track.status[frames], track.conf[frames] = rows.xy, rows.status, rows.conf
    return track
