"""MOCHA-TIMIT EMA: `.ema` (EST track, binary or ASCII, or MOCHAtools' headerless ASCII) + `.lab`."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..checks import strict_float
from ..errors import BadInput
from .channelmap import ChannelMap, load_channel_map
from .csvio import read_bytes
from .ema import EmaRead, ema_utterance, nan_count
from .labels import make_alignment, past_end_problems, read_lab

HEADER_END = b"EST_Header_End"


def _parse_header(raw: bytes, path: Path) -> tuple[dict[str, str], dict[int, str], bytes]:
    end = raw.find(HEADER_END)
    if end < 0:
        raise BadInput("EST header has no EST_Header_End line (truncated file?)", file=path)
    nl = raw.find(b"\n", end)
    body = raw[nl + 1:] if nl >= 0 else b""
    try:
        text = raw[:end].decode("ascii")
    except UnicodeDecodeError:
        raise BadInput("EST header is not ASCII text", file=path) from None
    keys: dict[str, str] = {}
    names: dict[int, str] = {}
    for line in text.splitlines():
        parts = line.split(None, 1)
        if len(parts) != 2:
            continue
        k, v = parts[0], parts[1].strip()
        if k.startswith("Channel_") and k[8:].isdigit():
            names[int(k[8:])] = v
        else:
            keys[k] = v
    return keys, names, body


def _ascii_matrix(text: str, path: Path, first_line: int = 1) -> np.ndarray:
    rows = []
    width = None
    for k, line in enumerate(text.splitlines(), start=first_line):
        parts = line.split()
        if not parts:
            continue
        if width is None:
            width = len(parts)
        if len(parts) != width:
            raise BadInput(f"{len(parts)} columns where earlier lines have {width}", file=path,
                           where=f"line {k}", hint="truncated or malformed line")
        try:
            rows.append([strict_float(p) for p in parts])
        except ValueError:
            bad = next(p for p in parts if not _isfloat(p))
            raise BadInput(f"non-numeric value {bad[:30]!r}", file=path, where=f"line {k}") from None
    if not rows:
        raise BadInput("EMA file has no data rows", file=path)
    return np.asarray(rows, dtype=np.float64)


def _isfloat(s: str) -> bool:
    try:
        strict_float(s)
        return True
    except ValueError:
        return False


def read_ema(path: str | Path, cmap: ChannelMap) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(times, values (T, C) raw units, channel names) of a MOCHA `.ema`; breaks become NaN."""
    path = Path(path)
    raw = read_bytes(path, "EMA file")
    if raw.startswith(b"EST_File"):
        keys, names, body = _parse_header(raw, path)
        try:
            nch = int(keys.get("NumChannels", len(names) or len(cmap.columns)))
            nfr = int(keys["NumFrames"]) if "NumFrames" in keys else None
        except ValueError:
            raise BadInput("EST header has a non-numeric NumChannels/NumFrames", file=path) from None
        breaks = keys.get("BreaksPresent", "true").lower() in ("true", "1", "yes")
        chan_names = [names.get(i, cmap.columns[i] if i < len(cmap.columns) else f"ch{i}")
                      for i in range(nch)]
        if keys.get("DataType", "ascii").lower().startswith("bin"):
            bo = keys.get("ByteOrder", "10").upper()
            dtype = ">f4" if bo in ("01", "BIGENDIAN", "MSB", "BIG") else "<f4"
            width = nch + 1 + int(breaks)
            if len(body) % 4:
                raise BadInput(f"binary EMA body of {len(body)} bytes is not whole float32 values "
                               "(truncated file?)", file=path)
            data = np.frombuffer(body, dtype=dtype).astype(np.float64)
            if data.size % width or (nfr is not None and data.size != nfr * width):
                raise BadInput(f"binary EMA body holds {data.size} values; expected "
                               f"{nfr if nfr is not None else 'N'} frames x {width}", file=path,
                               hint="truncated file, or a header that does not match its data")
            mat = data.reshape(-1, width)
        else:
            hdr_lines = raw[:raw.find(HEADER_END)].count(b"\n") + 2
            mat = _ascii_matrix(body.decode("ascii", errors="replace"), path, hdr_lines)
            if mat.shape[1] != nch + 1 + int(breaks):
                raise BadInput(f"ASCII EST track has {mat.shape[1]} columns, header says "
                               f"{nch} channels + time{' + break' if breaks else ''}", file=path)
        times = mat[:, 0]
        vals = mat[:, 1 + int(breaks):]
        present = mat[:, 1] if breaks else np.ones(len(mat))
    else:
        if b"\x00" in raw[:4096]:
            raise BadInput("EMA file is binary but has no EST header", file=path,
                           hint="expected an EST track ('EST_File Track' header) or ASCII columns")
        mat = _ascii_matrix(raw.decode("ascii", errors="replace"), path)
        n = len(cmap.columns)
        chan_names = list(cmap.columns)
        if mat.shape[1] == n + 2:
            times, present, vals = mat[:, 0], mat[:, 1], mat[:, 2:]
        elif mat.shape[1] == n + 1:
            times, present, vals = mat[:, 0], np.ones(len(mat)), mat[:, 1:]
        else:
            raise BadInput(f"headerless MOCHA EMA has {mat.shape[1]} columns; expected {n + 2} "
                           f"(time, present flag, {n} channels)", file=path)
    vals = np.array(vals, dtype=np.float64)
    vals[present == 0] = np.nan
    if len(times) > 1 and (np.diff(times) <= 0).any():
        k = int(np.flatnonzero(np.diff(times) <= 0)[0])
        raise BadInput(f"EMA times do not increase ({times[k]:g} then {times[k + 1]:g})", file=path,
                       where=f"frame {k + 2}")
    return np.asarray(times, dtype=np.float64), vals, chan_names


def read_mocha(ema_path: str | Path, lab_path: str | Path | None = None, channel_map=None
               ) -> EmaRead:
    """One MOCHA-TIMIT utterance: named channels (mm) and X-SAMPA phones; labels that run past
    the end of the EMA are reported in `problems` (the database build leaves those segments out)."""
    ema_path = Path(ema_path)
    lab_path = Path(lab_path) if lab_path is not None else ema_path.with_suffix(".lab")
    cmap = load_channel_map(channel_map, "mocha")
    times, vals, names = read_ema(ema_path, cmap)
    raw = {n: vals[:, i] for i, n in enumerate(names)}
    track = cmap.apply(raw, times, file=str(ema_path))
    rows = read_lab(lab_path)
    alphabet = str(cmap.raw.get("label_alphabet", "mocha"))
    alignment = make_alignment(rows, cmap, alphabet, str(lab_path))
    problems = past_end_problems(rows, track, lab_path.name, f"EMA in {ema_path.name}")
    if nan_count(track):
        problems.append(f"{ema_path.name}: {nan_count(track)} missing samples (break frames) are NaN;"
                        " segments touching them are left out of the database")
    utt = ema_utterance(ema_path.stem, track, alignment, "mocha", ema_path)
    return EmaRead(utt, problems)
