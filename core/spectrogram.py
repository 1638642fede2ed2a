"""A wide-band spectrogram (STFT through scipy.signal): computed in the worker, drawn by the GUI."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_COLUMNS = 20000
"""At most this many analysis frames, so hours of audio still fit in memory."""


@dataclass
class Spectrogram:
    """Power in dB (T, F) at `times` (frame centres, s) and `freqs` (Hz)."""

    db: np.ndarray
    times: np.ndarray
    freqs: np.ndarray
    duration: float = 0.0    # of the audio, s


def compute_spectrogram(samples: np.ndarray, sr: int, window_s: float = 0.005,
                        hop_s: float = 0.002, fmax: float = 8000.0,
                        preemphasis: float = 0.97) -> Spectrogram:
    """Wide-band spectrogram like Praat's default view: ~5 ms Hann window, pre-emphasised."""
    from scipy.signal import spectrogram

    x = np.asarray(samples, dtype=np.float64)
    if preemphasis:
        x = np.append(x[:1], x[1:] - preemphasis * x[:-1])
    duration = len(x) / sr
    hop_s = max(hop_s, duration / MAX_COLUMNS)
    nper = max(int(round(window_s * sr)), 16)
    hop = max(int(round(hop_s * sr)), 1)
    nfft = max(256, 1 << int(np.ceil(np.log2(nper * 2))))
    if len(x) < nper:
        x = np.pad(x, (0, nper - len(x)))
    f, t, s = spectrogram(x, fs=sr, window="hann", nperseg=nper, noverlap=max(nper - hop, 0),
                          nfft=nfft, detrend=False, scaling="spectrum", mode="psd")
    keep = f <= min(fmax, sr / 2)
    db = 10.0 * np.log10(np.maximum(s[keep].T, 1e-20))
    return Spectrogram(db=db.astype(np.float32), times=t, freqs=f[keep], duration=duration)
