"""Haskins MVIEW `.mat` EMA (HPRC): sensor entries + an AUDIO entry with ARPAbet phones and words."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadInput
from .channelmap import load_channel_map
from .ema import EmaRead, ema_utterance, nan_count
from .labels import make_alignment, past_end_problems

AXES = ("X", "Y", "Z")


def _load(path: Path):
    import scipy.io
    try:
        with open(path, "rb") as fh:
            head = fh.read(128)
    except OSError as exc:
        raise BadInput(f"cannot read .mat file: {exc.strerror or exc}", file=path) from None
    if not head:
        raise BadInput(".mat file is empty", file=path)
    try:
        m = scipy.io.loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except Exception as exc:  # scipy raises many kinds for a damaged file
        raise BadInput(f"not a readable MATLAB .mat file ({type(exc).__name__}: {exc})", file=path,
                       hint="expected a Haskins MVIEW struct array saved by MATLAB") from None
    entries = [v for k, v in m.items() if not k.startswith("__")]
    if len(entries) != 1:
        raise BadInput(f".mat file holds {len(entries)} variables; expected one MVIEW struct array",
                       file=path)
    arr = np.atleast_1d(entries[0])
    if arr.dtype != object or not all(hasattr(e, "NAME") and hasattr(e, "SIGNAL") for e in arr):
        raise BadInput("the variable is not an MVIEW struct array (entries with NAME, SIGNAL)",
                       file=path)
    return arr


def _labels(struct_list, file: Path, what: str) -> list[tuple[float, float, str]]:
    out = []
    for k, s in enumerate(np.atleast_1d(struct_list)):
        try:
            lab = str(s.LABEL)
            a, b = np.asarray(s.OFFS, dtype=np.float64).ravel()[:2]
        except (AttributeError, ValueError, TypeError):
            raise BadInput(f"{what} entry {k + 1} lacks LABEL/OFFS [start end]", file=file,
                           where=f"AUDIO.{what}") from None
        out.append((float(a), float(b), lab))
    return out


def read_haskins(mat_path: str | Path, channel_map=None) -> EmaRead:
    """One Haskins utterance: sensors → named channels (mm), ARPAbet phones → X-SAMPA."""
    path = Path(mat_path)
    cmap = load_channel_map(channel_map, "haskins")
    arr = _load(path)
    audio = next((e for e in arr if str(e.NAME).upper() == "AUDIO"), None)
    if audio is None or not hasattr(audio, "PHONES"):
        raise BadInput("no AUDIO entry with PHONES (the phone labels live there)", file=path)
    sensors = [e for e in arr if e is not audio]
    rates = {float(e.SRATE) for e in sensors}
    if len(rates) != 1:
        raise BadInput(f"sensors have different sample rates {sorted(rates)}", file=path)
    rate = rates.pop()
    raw: dict[str, np.ndarray] = {}
    n = None
    for e in sensors:
        sig = np.asarray(e.SIGNAL, dtype=np.float64)
        if sig.ndim != 2 or sig.shape[1] < 3:
            raise BadInput(f"sensor {e.NAME} SIGNAL has shape {sig.shape}; expected N x 6", file=path)
        if n is None:
            n = sig.shape[0]
        elif sig.shape[0] != n:
            raise BadInput(f"sensor {e.NAME} has {sig.shape[0]} samples, others {n}", file=path)
        for i, ax in enumerate(AXES):
            raw[f"{e.NAME}.{ax}"] = sig[:, i]
    times = np.arange(n or 0, dtype=np.float64) / rate
    track = cmap.apply(raw, times, file=str(path))
    phones = _labels(audio.PHONES, path, "PHONES")
    words = _labels(audio.WORDS, path, "WORDS") if hasattr(audio, "WORDS") else []
    words = [(s, e, w) for s, e, w in words if w.strip().lower() not in ("sp", "sil", "")]
    alphabet = str(cmap.raw.get("label_alphabet", "arpabet"))
    alignment = make_alignment(phones, None, alphabet, str(path), words=words)
    problems = past_end_problems(phones, track, path.name, "EMA")
    if nan_count(track):
        problems.append(f"{path.name}: {nan_count(track)} missing samples are NaN; segments touching"
                        " them are left out of the database")
    sentence = str(getattr(audio, "SENTENCE", "") or "")
    utt = ema_utterance(path.stem, track, alignment, "haskins", path, transcript=sentence, fps=rate)
    return EmaRead(utt, problems)
