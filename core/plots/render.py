"""The headless renderer: PlotData → matplotlib (Agg canvas, never Qt) → PNG, PDF or SVG.

Figures are drawn on a `matplotlib.figure.Figure` with its own Agg canvas, without pyplot, so
no global backend or state is touched and worker threads can render side by side.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence, Union

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

from ..errors import BadInput
from ..fileio import atomic_path
from .data import Color, FitPlotData, PlotData

FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
"""Figure formats by file suffix."""
DPI = 100
DASHES = {"solid": "-", "dashed": "--", "dotted": ":"}
Plotlike = Union[PlotData, FitPlotData]


def _rgb(c: Color) -> tuple[float, float, float]:
    return (c[0] / 255.0, c[1] / 255.0, c[2] / 255.0)


def _as_plot(p: Plotlike) -> PlotData:
    return p.to_plot() if isinstance(p, FitPlotData) else p


def draw(ax, plot: PlotData) -> None:
    """Draw one PlotData on a matplotlib Axes."""
    for b in plot.bands:
        ax.fill_between(np.asarray(b.x, float), np.asarray(b.lo, float), np.asarray(b.hi, float),
                        color=_rgb(b.color), alpha=b.alpha, linewidth=0,
                        label=b.name if b.legend and b.name else None)
    for y in plot.hlines:
        ax.axhline(y, color="0.55", linewidth=0.8, zorder=1)
    for v in plot.vlines:
        ax.axvline(v.x, color=_rgb(v.color), linestyle=DASHES[v.style], linewidth=v.width * 0.8,
                   zorder=1)
    for s in plot.series:
        x, y = np.asarray(s.x, float), np.asarray(s.y, float)
        kw = dict(color=_rgb(s.color), linestyle=DASHES[s.style], linewidth=s.width * 0.75,
                  alpha=s.alpha, label=s.name if s.legend and s.name else None, zorder=3)
        if s.markers:
            kw.update(marker="o", markersize=s.width + 2.5)
        if s.yerr is not None:
            ax.errorbar(x, y, yerr=np.asarray(s.yerr, float), capsize=3, elinewidth=0.8, **kw)
        else:
            ax.plot(x, y, **kw)
    if plot.xlog:
        ax.set_xscale("log")
    if plot.xticks is not None:
        ax.set_xticks(plot.xticks)
        ax.set_xticklabels([f"{t:g}" for t in plot.xticks])
    if plot.xlim is not None:
        ax.set_xlim(*plot.xlim)
    if plot.ylim is not None:
        ax.set_ylim(*plot.ylim)
    ax.set_xlabel(plot.xlabel)
    ax.set_ylabel(plot.ylabel)
    ax.grid(True, color="0.9", linewidth=0.8)
    ax.set_axisbelow(True)
    if plot.top_labels:
        tr = blended_transform_factory(ax.transData, ax.transAxes)
        lo, hi = ax.get_xlim()
        for m in plot.top_labels:
            if min(lo, hi) <= m.x <= max(lo, hi):
                ax.text(m.x, 1.015 + 0.05 * (1 - m.row), m.text, transform=tr, ha="center",
                        va="bottom", color=(0.08, 0.43, 0.08), fontsize=9, clip_on=False)
    if plot.title:
        ax.set_title(plot.title, pad=34 if plot.top_labels else 8, fontweight="bold")
    if any(s.legend and s.name for s in plot.series) or any(b.legend for b in plot.bands):
        ax.legend(loc="best", fontsize=9, framealpha=0.85)


def figure(plots: Plotlike | Sequence[Plotlike], size: tuple[int, int] = (1400, 620)) -> Figure:
    """A matplotlib Figure with one panel per plot, stacked; size is pixels per panel."""
    items = [plots] if isinstance(plots, (PlotData, FitPlotData)) else list(plots)
    if not items:
        raise BadInput("nothing to draw: no plots")
    w, h = size
    fig = Figure(figsize=(w / DPI, h * len(items) / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(items), 1, squeeze=False)[:, 0]
    for ax, p in zip(axes, items):
        draw(ax, _as_plot(p))
    fig.tight_layout()
    return fig


def figure_format(path: str | os.PathLike) -> str:
    """The format named by the file's suffix (png, pdf, svg); BadInput for any other."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise BadInput(f"cannot tell the figure format from {Path(path).name!r}",
                       file=str(path), hint="end the file name in .png, .pdf or .svg")
    return FORMATS[suffix]


def render_figure(plots: Plotlike | Sequence[Plotlike], path: str | os.PathLike,
                  size: tuple[int, int] = (1400, 620)) -> Path:
    """Write the plot(s) to `path` in the format its suffix names, atomically."""
    fmt = figure_format(path)
    path = Path(path)
    fig = figure(plots, size)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=DPI,
                        metadata={"Software": "VisemeLab"} if fmt == "png" else None)
    return path


def render_png(plot: Plotlike, path: str | os.PathLike, size: tuple[int, int] = (1400, 620)
               ) -> Path:
    """Render a plot (or a fit plot) headless to a file; PNG unless the suffix says PDF or SVG."""
    return render_figure(plot, path, size)


def render_image(plot: Plotlike, size: tuple[int, int] = (1400, 620)) -> np.ndarray:
    """Draw the plot into a (H, W, 3) BGR uint8 image."""
    fig = figure(plot, size)
    canvas = fig.canvas
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[:, :, 2::-1])


def stack_images(images: Sequence[np.ndarray]) -> np.ndarray:
    """Panels one above the other (e.g. MD, KM and SS fits as in Fig. 7.6)."""
    w = max(i.shape[1] for i in images)
    padded = [np.pad(i, ((0, 0), (0, w - i.shape[1]), (0, 0)), constant_values=255) for i in images]
    return np.concatenate(padded, axis=0)


def write_png(image: np.ndarray, path: str | os.PathLike) -> Path:
    """Write a (H, W, 3) BGR image as a PNG atomically."""
    import cv2
    path = Path(path)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise BadInput("could not encode the PNG", file=str(path))
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())
    return path
