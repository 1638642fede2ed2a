"""Wisconsin X-ray Microbeam: `.txy` pellet tracks (1000000 = missing → NaN, never filled) + `.lab`."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadInput
from .channelmap import load_channel_map
from .csvio import read_bytes
from .ema import EmaRead, ema_utterance
from .labels import make_alignment, past_end_problems, read_lab
from .mocha import _ascii_matrix


def read_txy(path: str | Path, columns: tuple[str, ...], missing_value: float = 1000000.0,
             time_scale: float = 1e-6) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """(times s, raw columns with missing → NaN, number of missing cells) of a `.txy` file."""
    path = Path(path)
    raw = read_bytes(path, ".txy file")
    if b"\x00" in raw[:4096]:
        raise BadInput(".txy file is binary; expected ASCII columns", file=path)
    mat = _ascii_matrix(raw.decode("ascii", errors="replace"), path)
    if mat.shape[1] != len(columns) + 1:
        raise BadInput(f".txy has {mat.shape[1]} columns; expected {len(columns) + 1} "
                       f"(time + {', '.join(columns)})", file=path)
    times = mat[:, 0] * time_scale
    vals = mat[:, 1:].copy()
    missing = vals == missing_value
    vals[missing] = np.nan
    if len(times) > 1 and (np.diff(times) <= 0).any():
        k = int(np.flatnonzero(np.diff(times) <= 0)[0])
        raise BadInput("times do not increase", file=path, where=f"line {k + 2}")
    return times, {c: vals[:, i] for i, c in enumerate(columns)}, int(missing.sum())


def read_xrmb(txy_path: str | Path, lab_path: str | Path | None = None, channel_map=None) -> EmaRead:
    """One XRMB utterance: pellets → named channels (mm); missing samples stay NaN and are
    reported; the database build leaves segments touching them out and counts them."""
    txy_path = Path(txy_path)
    lab_path = Path(lab_path) if lab_path is not None else txy_path.with_suffix(".lab")
    cmap = load_channel_map(channel_map, "xrmb")
    times, raw, n_missing = read_txy(txy_path, cmap.columns,
                                     float(cmap.raw.get("missing_value", 1000000)),
                                     float(cmap.raw.get("time_scale", 1e-6)))
    track = cmap.apply(raw, times, file=str(txy_path))
    rows = read_lab(lab_path)
    alignment = make_alignment(rows, cmap, "arpabet", str(lab_path))
    problems = past_end_problems(rows, track, lab_path.name, f"data in {txy_path.name}")
    if n_missing:
        bad_frames = int(np.isnan(track.values).any(axis=1).sum())
        problems.append(f"{txy_path.name}: {n_missing} missing samples (value "
                        f"{int(cmap.raw.get('missing_value', 1000000))}) in {bad_frames} frames are "
                        "NaN; segments touching them are left out of the database")
    utt = ema_utterance(txy_path.stem, track, alignment, "xrmb", txy_path)
    return EmaRead(utt, problems)
