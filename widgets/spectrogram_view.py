"""A wide-band spectrogram (STFT through scipy.signal) on the shared time axis."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF

from widgets.time_axis import TimePlot

MAX_COLUMNS = 20000
"""At most this many analysis frames, so hours of audio still fit in memory."""


@dataclass
class Spectrogram:
    """Power in dB (T, F) at `times` (frame centres, s) and `freqs` (Hz)."""

    db: np.ndarray
    times: np.ndarray
    freqs: np.ndarray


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
    return Spectrogram(db=db.astype(np.float32), times=t, freqs=f[keep])


class SpectrogramView(TimePlot):
    """The spectrogram image (dark = quiet) with a frequency axis in kHz."""

    def __init__(self, parent=None, dynamic_range: float = 50.0):
        super().__init__(parent)
        self.dynamic_range = dynamic_range
        pi = self.getPlotItem()
        ax = pi.getAxis("left")
        ax.setLabel("kHz", color="#9aa0a6")
        ax.setTicks([[(k * 1000.0, str(k)) for k in range(0, 9, 2)]])
        self.image = pg.ImageItem(axisOrder="row-major")
        self.image.setColorMap(pg.colormap.get("inferno"))
        self.addItem(self.image)
        pi.setYRange(0, 8000, padding=0)
        self.spec: Spectrogram | None = None

    def set_audio(self, samples: np.ndarray | None, sr: int = 16000) -> None:
        """Compute and show the spectrogram of mono samples (None clears it)."""
        if samples is None or not len(samples):
            self.spec = None
            self.image.clear()
            return
        self.spec = compute_spectrogram(samples, sr)
        db = self.spec.db
        top = float(np.percentile(db, 99.8)) if db.size else 0.0
        self.image.setImage(db.T, levels=(top - self.dynamic_range, top), autoLevels=False)
        t, f = self.spec.times, self.spec.freqs
        dt = (t[1] - t[0]) if len(t) > 1 else len(samples) / sr
        fmax = float(f[-1]) if len(f) else sr / 2
        self.image.setRect(QRectF(float(t[0] - dt / 2), 0.0, float(dt * len(t)), fmax))
        self.getPlotItem().setYRange(0, fmax, padding=0)
