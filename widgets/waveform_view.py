"""The waveform of a recording on the shared time axis (peak-downsampled, so long audio stays fast)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg

from widgets.time_axis import TimePlot

WAVE_PEN = pg.mkPen("#7fb3ff", width=1)


class WaveformView(TimePlot):
    """Shows samples in [-1, 1] against time; `set_audio(None)` shows a message instead."""

    def __init__(self, parent=None):
        super().__init__(parent)
        pi = self.getPlotItem()
        pi.setYRange(-1.05, 1.05, padding=0)
        pi.getAxis("left").setTicks([[(-1, "-1"), (0, "0"), (1, "1")]])
        pi.getAxis("left").setLabel("wave", color="#9aa0a6")
        self.curve = pg.PlotDataItem(pen=WAVE_PEN)
        self.curve.setDownsampling(auto=True, method="peak")
        self.curve.setClipToView(True)
        self.addItem(self.curve)
        self.zero = pg.InfiniteLine(pos=0, angle=0, movable=False, pen=pg.mkPen("#2c313a"))
        self.addItem(self.zero, ignoreBounds=True)
        self.message = pg.TextItem("", color="#9aa0a6", anchor=(0.5, 0.5))
        self.addItem(self.message, ignoreBounds=True)
        self.samples: np.ndarray | None = None
        self.sr = 0

    def set_audio(self, samples: np.ndarray | None, sr: int = 16000, message: str = "") -> None:
        """Mono samples (any scale; shown normalised to the peak), or None with a message."""
        if samples is None or not len(samples):
            self.samples, self.sr = None, 0
            self.curve.setData([], [])
            self.message.setText(message or "no audio")
            self.message.setPos(max(self.duration, 1.0) / 2, 0)
            self.message.show()
            return
        x = np.asarray(samples, dtype=np.float32)
        peak = float(np.max(np.abs(x))) or 1.0
        self.samples, self.sr = x, int(sr)
        t = np.arange(len(x), dtype=np.float64) / sr
        self.curve.setData(t, x / peak)
        self.message.hide()
        self.getPlotItem().setYRange(-1.05, 1.05, padding=0)
