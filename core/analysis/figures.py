"""Analysis results as plot data (`core.plots.PlotData`): the matplotlib figure and the GUI draw these."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..plots import PALETTE, Band as PlotBand, Color, PlotData, Series, VLine
from .ensembles import MEASURED, Curves, Ensemble, mean_band

MEASURED_COLOR: Color = (0, 0, 0)
MAX_TOKEN_TRACES = 60
"""At most this many single-token traces are drawn faintly behind the measured mean."""


def source_color(source: str, sources: Sequence[str]) -> Color:
    """Black for measured, then the palette in model order (so every view colours alike)."""
    if source == MEASURED:
        return MEASURED_COLOR
    models = [s for s in sources if s != MEASURED]
    return PALETTE[models.index(source) % len(PALETTE)] if source in models else PALETTE[-1]


def _ylabel(ens: Ensemble) -> str:
    unit = ens.units or "units"
    return f"{ens.channel} velocity ({unit}/s)" if ens.quantity == "velocity" \
        else f"{ens.channel} ({unit})"


def _bounds(ens: Ensemble) -> list[VLine]:
    return [VLine(0.0, (60, 170, 60)), VLine(1.0, (60, 170, 60))]


def ensemble_plot(ens: Ensemble, level: float = 0.95, tokens: bool = True) -> PlotData:
    """Mean per source with its confidence band; faint single measured tokens behind them."""
    plot = PlotData(title=f"{ens.selection.label}: {ens.channel}, {len(ens.tokens)} tokens",
                    xlabel="normalised time (0 = phone start, 1 = phone end)",
                    ylabel=_ylabel(ens), vlines=_bounds(ens),
                    xlim=(float(ens.tau[0]), float(ens.tau[-1])))
    if tokens:
        meas = ens.curve(MEASURED).values
        step = max(1, len(meas) // MAX_TOKEN_TRACES)
        for k, row in enumerate(meas[::step]):
            plot.series.append(Series("tokens", ens.tau, row, (150, 150, 150), "solid", 1,
                                      legend=False, alpha=0.35))
    for cur in ens.curves:
        b = cur.band(level)
        col = source_color(cur.source, ens.sources)
        plot.bands.append(PlotBand(f"{cur.source} {level:.0%} CI", ens.tau, b.lo, b.hi, col, 0.2))
        plot.series.append(Series(f"{cur.source} (mean ± {level:.0%} CI)", ens.tau, b.mean, col,
                                  "solid" if cur.source == MEASURED else "dashed", 3))
    return plot


def difference_plot(ens: Ensemble, diffs: Sequence[Curves], level: float = 0.95) -> PlotData:
    """Mean of each paired difference curve with its band, around a zero line."""
    plot = PlotData(title=f"{ens.selection.label}: {ens.channel} differences, "
                          f"{len(ens.tokens)} tokens",
                    xlabel="normalised time (0 = phone start, 1 = phone end)",
                    ylabel=f"difference ({ens.units or 'units'}"
                           f"{'/s' if ens.quantity == 'velocity' else ''})",
                    vlines=_bounds(ens), hlines=[0.0],
                    xlim=(float(ens.tau[0]), float(ens.tau[-1])))
    for k, d in enumerate(diffs):
        b = mean_band(d.values, d.source, level)
        col = PALETTE[(k + 2) % len(PALETTE)]
        plot.bands.append(PlotBand(f"{d.source} {level:.0%} CI", ens.tau, b.lo, b.hi, col, 0.2))
        plot.series.append(Series(f"{d.source} (mean ± {level:.0%} CI)", ens.tau, b.mean, col,
                                  "solid", 3))
    return plot


def lag_curve_plot(lags_ms: np.ndarray, r: np.ndarray, label: str) -> PlotData:
    """r against lag (ms) of one model and channel."""
    return PlotData(title=f"cross-correlation: {label}", xlabel="lag (ms; > 0: synthesised late)",
                    ylabel="Pearson r", series=[Series(label, lags_ms, r, PALETTE[0])],
                    vlines=[VLine(0.0, (120, 120, 120), "dotted")])
