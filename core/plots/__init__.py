"""Figures: plot data (`data`) drawn headless by matplotlib (`render`) or in the GUI by pyqtgraph.

The renderer is imported on first use, so views that only need the plot data (the GUI) never
load matplotlib.
"""
from .data import (PALETTE, Band, Color, FitPlotData, LineStyle, PlotData, Series, TextMark,
                   VisemePiece, VLine, fit_plot_data)

_RENDER = ("FORMATS", "figure", "figure_format", "render_figure", "render_image", "render_png",
           "stack_images", "write_png")

__all__ = ["PALETTE", "Band", "Color", "FitPlotData", "LineStyle", "PlotData", "Series",
           "TextMark", "VisemePiece", "VLine", "fit_plot_data", *_RENDER]


def __getattr__(name: str):
    """The renderer's names (render_png, render_figure, ...), importing matplotlib then."""
    if name in _RENDER:
        from . import render
        return getattr(render, name)
    raise AttributeError(f"module 'core.plots' has no attribute {name!r}")
