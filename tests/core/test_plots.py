"""Headless figures: the fit plot's content, matplotlib drawing it, formats by suffix."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from core.baselines import StaticViseme
from core.errors import BadInput
from core.model import Alignment, FeatureTrack, Interval, Recording, Utterance
from core.plots import (Band, FitPlotData, PlotData, Series, figure_format, fit_plot_data,
                        render_figure, render_image, render_png)
from core.evaluation import GRID_STEP


def _utt():
    t = np.arange(0, 1.0 + 1e-9, 0.04)
    feat = FeatureTrack(("a",), t, np.sin(6 * t)[:, None])
    ph = [Interval(0, 0.3, "sil"), Interval(0.3, 0.5, "p"), Interval(0.5, 0.8, "a"),
          Interval(0.8, 1.0, "sil")]
    return Utterance(Recording("u"), Alignment(ph, xmax=1.0), None, feat)


def test_fit_plot_data_collects_what_fig_7_6_shows(tmp_path):
    u = _utt()
    d = fit_plot_data(StaticViseme.fit([u]), u, "a", model_label="static")
    assert isinstance(d, FitPlotData)
    assert len(d.pieces) == 4 and d.pieces[1].triphone == ("sil", "p", "a")
    assert d.pieces[1].times[0] == 0.0 and d.pieces[1].times[-1] == pytest.approx(0.8)
    assert len(d.measured) == 26 and d.synth_times[1] - d.synth_times[0] == pytest.approx(GRID_STEP)
    plot = d.to_plot()
    assert [s.style for s in plot.series[:2]] == ["solid", "dashed"]
    assert sorted(v.x for v in plot.vlines) == [0.0, 0.3, 0.5, 0.8, 1.0]
    assert [m.text for m in plot.top_labels] == ["sil", "p", "a", "sil"]
    path = render_png(d, tmp_path / "fit.png", (900, 400))
    img = cv2.imread(str(path))
    assert img.shape == (400, 900, 3)
    b, g, r = (img[:, :, k].astype(int) for k in range(3))
    blue = (b > 180) & (r < 90) & (g < 130)        # the dashed synthesised line (30, 80, 220)
    red = (r > 180) & (b < 90) & (g < 90)          # the visemes (215, 40, 40)
    assert blue.sum() > 200 and red.sum() > 200


def test_formats_by_suffix_have_their_magic_bytes(tmp_path):
    plot = PlotData("t", "x", "y", [Series("s", np.arange(5.0), np.arange(5.0) ** 2)],
                    bands=[Band("b", np.arange(5.0), np.arange(5.0), np.arange(5.0) + 2)])
    png = render_figure(plot, tmp_path / "f.png", (400, 300)).read_bytes()
    pdf = render_figure(plot, tmp_path / "f.PDF", (400, 300)).read_bytes()
    svg = render_figure([plot, plot], tmp_path / "f.svg", (400, 300)).read_text()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert pdf[:5] == b"%PDF-"
    assert "<svg" in svg[:2000] and svg.count("<g id=\"axes_") == 2    # two stacked panels
    assert figure_format("x.svg") == "svg"
    with pytest.raises(BadInput, match="png, .pdf or .svg"):
        render_figure(plot, tmp_path / "f.jpg")
    assert not (tmp_path / "f.jpg").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.PDF", "f.png", "f.svg"]  # no temp left


def test_band_is_shaded_between_its_bounds():
    x = np.linspace(0, 1, 50)
    plot = PlotData(bands=[Band("ci", x, np.full(50, 1.0), np.full(50, 3.0), (214, 39, 40), 0.5)],
                    series=[Series("m", x, np.full(50, 2.0), (0, 0, 0))], ylim=(0.0, 4.0))
    img = render_image(plot, (400, 400))
    col = img[:, 200].astype(int)                   # a column through the middle
    pink = (col[:, 2] > 200) & (col[:, 1] < 190) & (col[:, 1] > 100)
    rows = np.flatnonzero(pink)
    # the shaded rows span about half of the axes height (1..3 of 0..4)
    assert 100 < rows.max() - rows.min() < 200


def test_render_curve_with_nan_gap_and_log_axis():
    x = np.array([1, 2, 5, 10, 20.0])
    y = np.array([1.0, np.nan, 0.8, 0.7, 0.75])
    img = render_image(PlotData("t", "x", "y", [Series("s", x, y, (255, 0, 0), markers=True,
                                                       yerr=np.full(5, 0.02))], xlog=True),
                       (600, 400))
    assert img.shape == (400, 600, 3) and (img < 250).any()
