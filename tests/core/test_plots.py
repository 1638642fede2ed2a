"""Headless plot rendering: tick choice and labels, the fit plot's content, PNG output."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from core.baselines import StaticViseme
from core.model import Alignment, FeatureTrack, Interval, Recording, Utterance
from core.plots import (FitPlotData, PlotData, Series, _fmt, fit_plot_data, nice_ticks,
                        render_image, render_png)


def test_nice_ticks_and_labels():
    t = nice_ticks(0.0, 2.36, 5)
    assert t == [0.0, 0.5, 1.0, 1.5, 2.0]
    q = nice_ticks(0.0, 1.0, 4)
    assert q == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert [_fmt(v, q) for v in q] == ["0.00", "0.25", "0.50", "0.75", "1.00"]
    assert [_fmt(v, [40, 45]) for v in (40, 45)] == ["40", "45"]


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
    assert len(d.measured) == 26 and d.synth_times[1] - d.synth_times[0] == pytest.approx(0.0024)
    plot = d.to_plot()
    assert [s.style for s in plot.series[:2]] == ["solid", "dashed"]
    assert sorted(v.x for v in plot.vlines) == [0.0, 0.3, 0.5, 0.8, 1.0]
    assert [m.text for m in plot.top_labels] == ["sil", "p", "a", "sil"]
    path = render_png(d, tmp_path / "fit.png", (900, 400))
    img = cv2.imread(str(path))
    assert img.shape == (400, 900, 3)
    blue = (img[:, :, 0] > 180) & (img[:, :, 2] < 80)      # the dashed synthesised line
    red = (img[:, :, 2] > 180) & (img[:, :, 0] < 80)       # the visemes
    assert blue.sum() > 200 and red.sum() > 200


def test_render_curve_with_nan_gap_and_log_axis():
    x = np.array([1, 2, 5, 10, 20.0])
    y = np.array([1.0, np.nan, 0.8, 0.7, 0.75])
    img = render_image(PlotData("t", "x", "y", [Series("s", x, y, (255, 0, 0), markers=True,
                                                       yerr=np.full(5, 0.02))], xlog=True),
                       (600, 400))
    assert img.shape == (400, 600, 3) and (img < 250).any()
