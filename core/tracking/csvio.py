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

from core.errors import BadInput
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
    """A track from a track CSV or a corpus markers.csv (one row per frame, frames 0..N-1)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"cannot read: {exc.strerror or exc}", file=str(path)) from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise BadInput("empty file", file=str(path))
    head = [h.strip() for h in rows[0]]
    need = ["frame", "time"] + [f"{m}_{a}" for m in MARKERS for a in "xy"]
    missing = [c for c in need if c not in head]
    if missing:
        raise BadInput(f"missing column(s): {', '.join(missing)}", file=str(path), where="line 1")
    col = {h: i for i, h in enumerate(head)}
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    n = max((int(r[col["frame"]]) for r in body), default=-1) + 1
    track = MarkerTrack.empty(n, fps)
    for k, r in enumerate(body, start=2):
        try:
            f = int(r[col["frame"]])
            track.times[f] = float(r[col["time"]])
            for i, m in enumerate(MARKERS):
                xs, ys = r[col[f"{m}_x"]].strip(), r[col[f"{m}_y"]].strip()
                if xs and ys:
                    track.xy[f, i] = (float(xs), float(ys))
                    track.status[f, i] = PointStatus.AUTO
                    track.conf[f, i] = 1.0
                if f"{m}_status" in col and r[col[f"{m}_status"]].strip():
                    track.status[f, i] = PointStatus.parse(r[col[f"{m}_status"]])
                if f"{m}_conf" in col and r[col[f"{m}_conf"]].strip():
                    track.conf[f, i] = float(r[col[f"{m}_conf"]])
        except (ValueError, IndexError, KeyError) as exc:
            raise BadInput(f"bad value ({exc})", file=str(path), where=f"line {k}") from None
    bad = ~np.isfinite(track.xy).all(axis=2) & (track.status != PointStatus.MISSING)
    track.status[bad] = PointStatus.MISSING
    return track
