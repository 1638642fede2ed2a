"""The spectrogram image on the shared time axis (computed by core.spectrogram, off the GUI thread)."""
from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF

from core.spectrogram import Spectrogram
from widgets.time_axis import TimePlot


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

    def set_spectrogram(self, spec: Spectrogram | None) -> None:
        """Show a spectrogram (None clears it)."""
        self.spec = spec
        if spec is None or not spec.db.size:
            self.image.clear()
            return
        db = spec.db
        top = float(np.percentile(db, 99.8))
        self.image.setImage(db.T, levels=(top - self.dynamic_range, top), autoLevels=False)
        t, f = spec.times, spec.freqs
        dt = (t[1] - t[0]) if len(t) > 1 else spec.duration
        fmax = float(f[-1]) if len(f) else 8000.0
        self.image.setRect(QRectF(float(t[0] - dt / 2), 0.0, float(dt * len(t)), fmax))
        self.getPlotItem().setYRange(0, fmax, padding=0)
