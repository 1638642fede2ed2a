"""Readers for the corpus CSV files (`<id>.features.csv`, `<id>.markers.csv`), strict and precise.

Formats (exactly those of ../shared/corpus):
- features: `time,top_y,bottom_y,chin_y,left_x,right_x,width,roll` (extra channel columns are kept);
- markers: `frame,time,nose_x,nose_y,...,right_x,right_y` (one x/y pair per marker), optionally
  followed by `<marker>_status,<marker>_conf` (a tracker's CSV; see core/tracking/csvio.py).
This is the one reader of marker CSVs: the tracker's `read_track_csv` uses it too.
An empty cell is a missing value (NaN); anything else that is not a number is an error naming the
file, the row and the column.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from ..checks import MAX_FRAMES, MAX_TIME_S, rate_problem, short, strict_float, time_problem
from ..errors import BadInput
from ..model import CHANNELS, MARKERS, FeatureTrack, MarkerTrack, PointStatus

FEATURE_HEADER: tuple[str, ...] = ("time",) + CHANNELS
MARKER_HEADER: tuple[str, ...] = ("frame", "time") + tuple(f"{m}_{a}" for m in MARKERS for a in "xy")


def read_bytes(path: str | Path, what: str = "file") -> bytes:
    """The bytes of an input file; BadInput for a missing, unreadable or empty one."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BadInput(f"{what} not found", file=path) from None
    except OSError as exc:
        raise BadInput(f"cannot read {what}: {exc.strerror or exc}", file=path) from None
    if not raw.strip():
        raise BadInput(f"{what} is empty", file=path)
    return raw


def read_text(path: str | Path, what: str = "file") -> str:
    """The text of a small input file; BadInput for a missing, empty, binary or undecodable one."""
    path = Path(path)
    raw = read_bytes(path, what)
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            text = raw.decode("utf-16")
        except UnicodeDecodeError:
            raise BadInput(f"{what} is not valid UTF-16 text", file=path) from None
        if not text.strip():
            raise BadInput(f"{what} is empty (only a byte-order mark or blanks)", file=path)
        return text
    if b"\x00" in raw[:4096]:
        raise BadInput(f"{what} is a binary file, not text", file=path,
                       hint="expected a comma-separated text file" if "CSV" in what
                       else "expected a text file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise BadInput(f"{what} is not UTF-8 text (bad byte at offset {exc.start})", file=path,
                       hint="is this a binary file?") from None
    if not text.strip():
        raise BadInput(f"{what} is empty (only a byte-order mark or blanks)", file=path)
    return text


def _table(path: Path, required: tuple[str, ...], what: str,
           parser: Callable[[str], Callable[[str], float] | None] | None = None
           ) -> tuple[list[str], np.ndarray]:
    """Header and float matrix of a CSV; empty cells → NaN; errors name file, row and column.

    `parser(column)` may give a function turning that column's non-empty text into a number
    (raising ValueError or KeyError for bad text), e.g. for status labels."""
    text = read_text(path, what)
    lines = text.splitlines()
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in required if c not in header]
    if missing:
        first = lines[0].strip()
        sep = next((d for d in (";", "\t", "|") if d in first and "," not in first), None)
        hint = f"expected the columns {','.join(required)}"
        if sep is not None:
            hint = f"the columns are separated by {sep!r}, not commas; {hint}"
        elif '"' in first or "'" in first:
            hint = f"write the header without quotes; {hint}"
        raise BadInput(f"missing column(s) {', '.join(missing)} (the header is {first[:80]!r})",
                       file=path, where="header (row 1)", hint=hint)
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise BadInput(f"duplicate column(s) {', '.join(dup)}", file=path, where="header (row 1)")
    width = len(header)
    parse_of = [parser(h) if parser is not None else None for h in header]
    rows: list[list[float]] = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != width:
            raise BadInput(f"{len(cells)} cells where the header has {width}", file=path,
                           where=f"row {k}", hint="a truncated or malformed line")
        vals = []
        for j, cell in enumerate(cells):
            s = cell.strip()
            if not s:
                vals.append(np.nan)
                continue
            parse = parse_of[j]
            try:
                v = strict_float(s) if parse is None else parse(s)
            except (ValueError, KeyError):
                what_cell = "non-numeric cell" if parse is None else "unknown value"
                raise BadInput(f"{what_cell} {short(s)}", file=path,
                               where=f"row {k}, column {header[j]}") from None
            if np.isinf(v):
                raise BadInput(f"infinite value {s!r}", file=path, where=f"row {k}, column {header[j]}")
            vals.append(v)
        rows.append(vals)
    if not rows:
        raise BadInput(f"{what} has a header but no data rows", file=path)
    return header, np.asarray(rows, dtype=np.float64)


def _check_times(path: Path, times: np.ndarray) -> None:
    bad = np.flatnonzero(np.isnan(times))
    if bad.size:
        raise BadInput("empty time cell", file=path, where=f"row {int(bad[0]) + 2}, column time")
    bad = np.flatnonzero(np.abs(times) > MAX_TIME_S)
    if bad.size:
        k = int(bad[0])
        raise BadInput(time_problem(float(times[k])) or "absurd time", file=path,
                       where=f"row {k + 2}, column time")
    if times.size > 1:
        d = np.diff(times)
        bad = np.flatnonzero(d <= 0)
        if bad.size:
            k = int(bad[0])
            raise BadInput(f"times do not increase ({times[k]:g} then {times[k + 1]:g})", file=path,
                           where=f"row {k + 3}, column time")


def read_features_csv(path: str | Path) -> FeatureTrack:
    """`<id>.features.csv` → FeatureTrack (channels in file order after `time`; NaN = missing)."""
    path = Path(path)
    header, data = _table(path, FEATURE_HEADER, "feature CSV")
    ti = header.index("time")
    times = data[:, ti]
    _check_times(path, times)
    chans = [h for h in header if h != "time"]
    idx = [header.index(c) for c in chans]
    return FeatureTrack(tuple(chans), times.copy(), np.ascontiguousarray(data[:, idx]))


def marker_names(header: list[str]) -> tuple[str, ...]:
    """Marker names from `<m>_x,<m>_y` column pairs, in header order."""
    out = []
    for h in header:
        if h.endswith("_x") and f"{h[:-2]}_y" in header and h[:-2] not in out:
            out.append(h[:-2])
    return tuple(out)


def _status_number(text: str) -> float:
    return float(int(PointStatus.parse(text)))


def read_markers_table(path: str | Path) -> tuple[np.ndarray, MarkerTrack]:
    """A marker CSV → (frame numbers (N,), MarkerTrack of its N rows).

    Without status columns a point with x and y is AUTO (confidence 1); a `<m>_status` /
    `<m>_conf` cell overrides them. An empty x or y cell makes the point MISSING (NaN).
    """
    path = Path(path)
    header, data = _table(path, MARKER_HEADER, "marker CSV",
                          lambda col: _status_number if col.endswith("_status") else None)
    times = data[:, header.index("time")]
    _check_times(path, times)
    frames = data[:, header.index("frame")]
    bad = np.isnan(frames) | (frames != np.round(frames)) | (frames < 0) | (frames >= MAX_FRAMES)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise BadInput(f"frame number is not a whole number from 0 to {MAX_FRAMES - 1}",
                       file=path, where=f"row {k + 2}, column frame")
    if frames.size > 1 and (np.diff(frames) <= 0).any():
        k = int(np.flatnonzero(np.diff(frames) <= 0)[0])
        raise BadInput(f"frame numbers do not increase ({frames[k]:.0f} then {frames[k + 1]:.0f})",
                       file=path, where=f"row {k + 3}, column frame")
    names = marker_names(header)
    xy = np.stack([np.stack([data[:, header.index(f"{m}_x")], data[:, header.index(f"{m}_y")]], axis=1)
                   for m in names], axis=1)
    missing = np.isnan(xy).any(axis=2)
    xy[missing] = np.nan
    status = np.where(missing, PointStatus.MISSING, PointStatus.AUTO).astype(np.int8)
    conf = np.where(missing, 0.0, 1.0).astype(np.float32)
    for i, m in enumerate(names):
        for col, out in ((f"{m}_status", status), (f"{m}_conf", conf)):
            if col in header:
                cells = data[:, header.index(col)]
                given = ~np.isnan(cells)
                out[given, i] = cells[given]
    status[missing] = PointStatus.MISSING
    return frames.astype(np.int64), MarkerTrack(names, times.copy(), xy, status, conf)


def read_markers_csv(path: str | Path) -> MarkerTrack:
    """`<id>.markers.csv` (or a tracker's CSV) → MarkerTrack of its rows; see read_markers_table."""
    return read_markers_table(path)[1]


def frame_rate(times: np.ndarray, default: float = 25.0, file: str | Path | None = None) -> float:
    """Frame rate from sample times (median step), rounded to 1e-6 Hz; BadInput naming `file`
    when the times give no plausible rate (a step of 0, or of days)."""
    if len(times) < 2:
        return default
    step = float(np.median(np.diff(times)))
    rate = round(1.0 / step, 6) if step > 0 else float("inf")
    if (why := rate_problem(rate)) is not None:
        raise BadInput(why, file=file, where="column time",
                       hint="the time column must be in seconds, one row per sample")
    return rate
