"""Plot data: what a figure shows, as numbers and labels only (fit plot of Fig. 7.6, curves, bands).

A Qt view (pyqtgraph) and the headless matplotlib renderer (`core.plots.render`) draw the same
`PlotData`, so the GUI and the written figure agree.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import BadInput
from ..model import Interval, Utterance
from ..evaluation import GRID_STEP
from ..synthesis import DEFAULT_BETA

Color = tuple[int, int, int]                 # RGB, 0..255
LineStyle = Literal["solid", "dashed", "dotted"]

PALETTE: tuple[Color, ...] = ((31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189),
                              (255, 127, 14), (140, 86, 75), (227, 119, 194), (127, 127, 127))
"""Default series colours (RGB)."""


@dataclass
class Series:
    """One line of a plot: points, style and legend name (legend=False hides it there)."""

    name: str
    x: np.ndarray
    y: np.ndarray
    color: Color = (0, 0, 0)
    style: LineStyle = "solid"
    width: int = 2
    markers: bool = False
    yerr: np.ndarray | None = None
    legend: bool = True
    alpha: float = 1.0


@dataclass
class Band:
    """A shaded region between lo and hi along x (e.g. a 95 % confidence band)."""

    name: str
    x: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    color: Color = (0, 0, 0)
    alpha: float = 0.2
    legend: bool = False


@dataclass
class VLine:
    """A vertical line across the plot (e.g. a phone boundary)."""

    x: float
    color: Color = (60, 170, 60)
    style: LineStyle = "solid"
    width: int = 1


@dataclass
class TextMark:
    """A label placed at data x, in the band above the plot (row 0 or 1, to stagger)."""

    x: float
    text: str
    row: int = 0


@dataclass
class PlotData:
    """Everything a renderer needs for one x/y plot."""

    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    series: list[Series] = field(default_factory=list)
    bands: list[Band] = field(default_factory=list)
    hlines: list[float] = field(default_factory=list)   # thin grey lines across (e.g. y = 0)
    vlines: list[VLine] = field(default_factory=list)
    top_labels: list[TextMark] = field(default_factory=list)
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    xlog: bool = False
    xticks: list[float] | None = None        # fixed tick positions (e.g. training sizes)


# ---------------------------------------------------------------------------------------------
# fit plot (Fig. 7.6)

@dataclass
class VisemePiece:
    """One triviseme's leaf mean stretched over its segment."""

    index: int
    triphone: tuple[str, str, str]
    times: np.ndarray                        # (10,)
    values: np.ndarray                       # (10,)


@dataclass
class FitPlotData:
    """Measured vs synthesised track of one channel of one utterance, with visemes and phones."""

    utterance: str
    channel: str
    model_label: str
    measured_times: np.ndarray
    measured: np.ndarray
    synth_times: np.ndarray
    synth: np.ndarray
    pieces: list[VisemePiece]
    phones: list[Interval]
    units: str = "px"

    def to_plot(self) -> PlotData:
        """The generic plot: measured solid black, synthesised dashed blue, visemes red,
        phone boundaries green."""
        series = [
            Series("measured", self.measured_times, self.measured, (0, 0, 0), "solid", 2),
            Series("synthesised", self.synth_times, self.synth, (30, 80, 220), "dashed", 2),
        ]
        for k, p in enumerate(self.pieces):
            series.append(Series("dynamic visemes", p.times, p.values, (215, 40, 40), "solid", 1,
                                 legend=(k == 0)))
        bounds = sorted({round(p.start, 6) for p in self.phones} |
                        {round(p.end, 6) for p in self.phones})
        vlines = [VLine(b) for b in bounds]
        labels = [TextMark(0.5 * (p.start + p.end), p.label, row=k % 2)
                  for k, p in enumerate(self.phones)]
        xs = [p.start for p in self.phones[:1]] + [p.end for p in self.phones[-1:]]
        xlim = (min(xs), max(xs)) if xs else None
        title = f"{self.utterance}  {self.channel}  ({self.model_label})" if self.model_label \
            else f"{self.utterance}  {self.channel}"
        return PlotData(title=title, xlabel="time (s)", ylabel=f"{self.channel} ({self.units})",
                        series=series, vlines=vlines, top_labels=labels, xlim=xlim)


def fit_plot_data(predictor, utterance: Utterance, channel: str, beta: float = DEFAULT_BETA,
                  step: float = GRID_STEP, model_label: str = "") -> FitPlotData:
    """Synthesise one utterance and collect what Fig. 7.6 shows for one channel."""
    from ..evaluation import grid_times, synthesise_any
    from ..visemes import triphones
    uid = utterance.recording.id
    if utterance.alignment is None or not utterance.alignment.phones:
        raise BadInput("utterance has no phone alignment", file=uid)
    if channel not in predictor.channels:
        raise BadInput(f"the model has no channel {channel!r}", file=uid,
                       hint=f"channels: {', '.join(predictor.channels)}")
    feat = utterance.features
    if feat is None or channel not in feat.channels:
        raise BadInput(f"utterance has no measured {channel!r} track", file=uid)
    phones = utterance.alignment.phones
    c = list(predictor.channels).index(channel)
    g = grid_times(phones[0].start, phones[-1].end, step)
    synth = synthesise_any(predictor, phones, beta=beta, times=g)
    tps = triphones(phones)
    seq = getattr(predictor, "predict_sequence", None)     # visemes from a wider context
    if callable(seq):
        pred = np.asarray(seq(phones))
    elif callable(getattr(predictor, "predict", None)):
        pred = np.asarray(predictor.predict([tp.labels for tp in tps]))
    else:                                                  # a frame model has no visemes
        pred = np.zeros((0, len(predictor.channels), 2))
    pieces = []
    for tp, traj in zip(tps, pred):
        t0, _, _, t3 = tp.times
        pieces.append(VisemePiece(tp.index, tp.labels, np.linspace(t0, t3, traj.shape[-1]),
                                  np.asarray(traj[c], dtype=np.float64)))
    return FitPlotData(uid, channel, model_label, np.asarray(feat.times, dtype=np.float64),
                       np.asarray(feat.channel(channel), dtype=np.float64), synth.times,
                       synth.values[:, c], pieces, list(phones))
