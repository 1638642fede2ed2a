"""core.analysis: ensemble means and bands against hand computations, lag on a shifted copy,
closure on cases made to hit and to fail, per-phone errors, velocity, tidy CSV, bad input."""
from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from core.analysis import (MEASURED, closure_report, difference, difference_plot, ensemble,
                           ensemble_plot, lag_report, make_selection, mean_band,
                           phone_error_table, tidy_csv_text)
from core.errors import BadInput
from core.evaluation import GRID_STEP, grid_times
from core.model import Alignment, FeatureTrack, Interval, Recording, Utterance

RATE = 200.0


def _utt(uid, phones, fn, channels=("a",)):
    """An utterance whose channels are fn(t) (a (T, C) array) sampled at RATE Hz."""
    end = phones[-1][1]
    t = np.arange(0, end + 1e-9, 1 / RATE)
    vals = np.asarray(fn(t), dtype=np.float64).reshape(len(t), len(channels))
    ph = [Interval(s, e, lab) for s, e, lab in phones]
    return Utterance(Recording(uid), Alignment(ph, xmax=end), None, FeatureTrack(channels, t, vals))


class Const:
    """A predictor that predicts one value everywhere (the blend of constants is that value)."""

    def __init__(self, value, channels=("a",)):
        self.value, self.channels = value, tuple(channels)

    def predict(self, tps):
        return np.full((len(tps), len(self.channels), 10), float(self.value))


class Track:
    """A predictor whose synthesis is a given function of time (like the static viseme's path)."""

    def __init__(self, fn, channels=("a",)):
        self.fn, self.channels = fn, tuple(channels)

    def predict(self, tps):
        raise AssertionError("synthesise_track is used")

    def synthesise_track(self, phones, rate=25.0, beta=0.5, times=None):
        t = np.asarray(times, dtype=np.float64)
        return FeatureTrack(self.channels, t, np.asarray(self.fn(t)).reshape(len(t), -1))


LINEAR = [_utt("u1", [(0, 0.2, "sil"), (0.2, 0.4, "p"), (0.4, 0.6, "a"), (0.6, 0.8, "sil")],
               lambda t: 10 * t),
          _utt("u2", [(0, 0.5, "sil"), (0.5, 0.9, "p"), (0.9, 1.1, "i"), (1.1, 1.3, "sil")],
               lambda t: 10 * t),
          _utt("u3", [(0, 0.1, "sil"), (0.1, 0.2, "b"), (0.2, 0.6, "p"), (0.6, 0.8, "sil")],
               lambda t: 10 * t)]


def test_ensemble_mean_and_band_match_a_hand_computation():
    ens = ensemble(LINEAR, "a", make_selection(phone="p"), [("c7", Const(7.0))], n_points=5)
    assert [t.key for t in ens.tokens] == ["u1:1", "u2:1", "u3:2"]
    tau = np.linspace(0, 1, 5)
    # value 10 t at t = start + τ (end − start): tokens (0.2, 0.4), (0.5, 0.9), (0.2, 0.6)
    hand = np.stack([10 * (0.2 + 0.2 * tau), 10 * (0.5 + 0.4 * tau), 10 * (0.2 + 0.4 * tau)])
    np.testing.assert_allclose(ens.curve(MEASURED).values, hand, atol=1e-9)
    m, s = ens.bands()
    np.testing.assert_allclose(m.mean, hand.mean(axis=0), atol=1e-9)
    sd = hand.std(axis=0, ddof=1)
    half = 4.302652729911275 * sd / math.sqrt(3)          # t(0.975, 2 dof)
    np.testing.assert_allclose(m.hi - m.mean, half, rtol=1e-9)
    np.testing.assert_allclose(m.mean - m.lo, half, rtol=1e-9)
    assert list(m.count) == [3] * 5
    np.testing.assert_allclose(s.mean, 7.0) and np.testing.assert_allclose(s.hi - s.lo, 0.0)
    d = difference(ens, "c7").band()
    np.testing.assert_allclose(d.mean, 7.0 - hand.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(d.hi - d.mean, half, rtol=1e-9)    # paired: same spread
    # the figure draws exactly these numbers: means as lines, bands between lo and hi
    plot = ensemble_plot(ens)
    lines = [x for x in plot.series if x.legend]
    np.testing.assert_allclose(lines[0].y, hand.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(plot.bands[0].hi - plot.bands[0].lo, 2 * half, rtol=1e-9)
    dplot = difference_plot(ens, [difference(ens, "c7")])
    np.testing.assert_allclose(dplot.series[0].y, 7.0 - hand.mean(axis=0), atol=1e-9)
    assert dplot.hlines == [0.0] and [v.x for v in dplot.vlines] == [0.0, 1.0]


def test_band_width_shrinks_with_tokens_as_t_over_root_n():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(10, 4))
    b = mean_band(v)
    np.testing.assert_allclose((b.hi - b.lo) / 2, 2.2621571627982 * v.std(axis=0, ddof=1)
                               / math.sqrt(10), rtol=1e-9)
    v[0, 1] = np.nan                                       # a missing sample: 9 tokens there
    b = mean_band(v)
    assert b.count[1] == 9
    np.testing.assert_allclose(b.mean[1], np.nanmean(v[:, 1]))
    one = mean_band(v[:1])
    assert np.isnan(one.lo).all() and np.isfinite(one.mean[[0, 2, 3]]).all()


def test_context_margin_class_selection_and_velocity():
    ens = ensemble(LINEAR, "a", make_selection(attribute="bilabial"), context=0.5, n_points=9,
                   quantity="velocity")
    assert [t.phone for t in ens.tokens] == ["p", "p", "b", "p"]
    assert ens.tau[0] == -0.5 and ens.tau[-1] == 1.5
    v = ens.curve(MEASURED).values
    np.testing.assert_allclose(v[np.isfinite(v)], 10.0, atol=1e-6)      # d(10 t)/dt
    wide = ensemble(LINEAR, "a", make_selection(phone="b"), context=1.5, n_points=7)
    assert np.isnan(wide.curve(MEASURED).values[0, 0])   # 0.1 − 1.5·0.1 s: before the track
    assert np.isfinite(wide.curve(MEASURED).values[0, 2:]).all()
    ctx = ensemble(LINEAR, "a", make_selection(context="*-p+a"))
    assert [t.key for t in ctx.tokens] == ["u1:1"]
    plot = ensemble_plot(ens)
    assert len(plot.bands) == 1 and plot.series[-1].name.startswith("measured")


def test_phone_error_table_rmse_by_hand_and_sorted_worst_first():
    rows = phone_error_table(LINEAR, [("c7", Const(7.0)), ("c2", Const(2.0))], "a")
    assert all(rows[k].rmse["c7"] >= rows[k + 1].rmse["c7"] for k in range(len(rows) - 1))
    sq, n = 0.0, 0
    for u in LINEAR:
        ph = u.alignment.phones
        g = grid_times(ph[0].start, ph[-1].end, GRID_STEP)
        which = np.clip(np.searchsorted([p.start for p in ph], g, side="right") - 1, 0, len(ph) - 1)
        for i, p in enumerate(ph):
            if p.label == "p":
                sel = g[which == i]
                sq += float(((7.0 - 10 * sel) ** 2).sum())
                n += len(sel)
    row = next(r for r in rows if r.phone == "p")
    assert row.n_tokens == 3 and row.n_samples == n
    assert row.rmse["c7"] == pytest.approx(math.sqrt(sq / n), rel=1e-6)
    assert "sil" not in {r.phone for r in rows}


def _lips(t, closures, open_=10.0):
    """top_y and bottom_y (nose-relative, y down) whose opening is 0 over the middle 60 % of each
    closure, with linear ramps either side."""
    top = np.full_like(t, 30.0)
    opening = np.full_like(t, open_)
    for s, e in closures:
        mid, half = (s + e) / 2, (e - s) / 2
        ramp = np.clip((np.abs(t - mid) - 0.6 * half) / (0.4 * half), 0, 1)
        opening = np.minimum(opening, open_ * ramp)
    return np.stack([top, top + opening], axis=1)


CLOS = [(0.3, 0.4), (0.7, 0.8)]
LIPS = [_utt(f"l{k}", [(0, 0.3, "sil"), (0.3, 0.4, "p"), (0.4, 0.7, "a"), (0.7, 0.8, "m"),
                        (0.8, 1.0, "a"), (1.0, 1.2, "sil")],
             lambda t: _lips(t, CLOS), channels=("top_y", "bottom_y")) for k in range(2)]


def test_closure_rate_hits_when_copied_and_fails_when_lips_stay_open():
    copy = Track(lambda t: _lips(t, CLOS), ("top_y", "bottom_y"))
    open_ = Track(lambda t: _lips(t, []), ("top_y", "bottom_y"))
    half = Track(lambda t: _lips(t, CLOS, 10.0) * [1, 1] + [0, 2.5], ("top_y", "bottom_y"))
    rep = closure_report(LIPS, [("copy", copy), ("open", open_), ("half", half)])
    rates = {r.model: r for r in rep.rates}
    assert rep.opening == ("bottom_y", "top_y")
    assert rates["copy"].n_tokens == 4 and rates["copy"].n_measured_closed == 4
    assert rates["copy"].hit_rate == 1.0 and rates["copy"].n_false == 0
    assert rates["open"].hit_rate == 0.0 and rates["open"].n_hits == 0
    # 2.5 px above closure: above lo + 0.2 (hi − lo) = 0 + 0.2 · 10 = 2, so no closure either
    tok = rep.tokens[0]
    assert tok.threshold == pytest.approx(2.0, abs=0.05)
    assert tok.synth_min["half"] == pytest.approx(2.5, abs=0.05)
    assert rates["half"].hit_rate == 0.0
    looser = closure_report(LIPS, [("half", half)], fraction=0.3)
    assert looser.rates[0].hit_rate == 1.0        # threshold 3 px: 2.5 px counts as closed
    with pytest.raises(BadInput, match="opening"):
        closure_report(LINEAR, [("c", Const(1.0))])


def _wiggle(t):
    return np.sin(2 * np.pi * 1.7 * t) + 0.5 * np.sin(2 * np.pi * 4.1 * t + 1.0)


def test_lag_found_on_a_shifted_copy():
    utts = [_utt(f"w{k}", [(0, 0.2, "sil"), (0.2, 1.6, "a"), (1.6, 2.0, "sil")],
                 lambda t, k=k: _wiggle(t + 0.1 * k)) for k in range(3)]
    late = Track(lambda t: _wiggle(t - 0.048))            # synthesised 48 ms late
    early = Track(lambda t: _wiggle(t + 0.024))           # 24 ms early
    same = Track(_wiggle)
    rows = {r.model: r for r in lag_report(utts[:1], [("late", late), ("early", early),
                                                       ("same", same)], max_lag=0.15)}
    assert rows["late"].lag_ms == pytest.approx(48.0, abs=GRID_STEP * 1000 / 2)
    assert rows["early"].lag_ms == pytest.approx(-24.0, abs=GRID_STEP * 1000 / 2)
    assert rows["same"].lag_ms == 0.0 and rows["same"].r_peak == pytest.approx(1.0)
    assert rows["late"].r_peak > 0.99 > rows["late"].r_zero


def test_tidy_csv_is_long_format_with_na_as_empty():
    ens = ensemble(LINEAR, "a", make_selection(phone="p"), [("c7", Const(7.0))], n_points=4,
                   context=0.6)
    rows = list(csv.DictReader(io.StringIO(tidy_csv_text(ens, [difference(ens, "c7")]))))
    assert len(rows) == 3 * 3 * 4                  # (measured, c7, c7 − measured) × tokens × τ
    r = rows[0]
    assert (r["utterance"], r["token"], r["phone"], r["context"], r["source"], r["channel"],
            r["quantity"]) == ("u1", "u1:1", "p", "sil-p+a", "measured", "a", "value")
    assert float(r["time_norm"]) == pytest.approx(-0.6)
    assert float(r["value"]) == pytest.approx(10 * (0.2 - 0.6 * 0.2))
    assert {x["source"] for x in rows} == {"measured", "c7", "c7 − measured"}
    u3_first = [x for x in rows if x["token"] == "u3:2" and x["source"] == "measured"][0]
    assert u3_first["value"] == "" or float(u3_first["time_s"]) >= 0


def test_bad_input_names_what_is_wrong():
    with pytest.raises(BadInput, match="unknown phone 'pp'.*did you mean 'p'"):
        make_selection(phone="pp")
    with pytest.raises(BadInput, match="attribute class 'labial'"):
        make_selection(attribute="labial")
    with pytest.raises(BadInput, match="L-P\\+R"):
        make_selection(context="a_p_a")
    with pytest.raises(BadInput, match="say which tokens"):
        make_selection()
    with pytest.raises(BadInput, match="no utterance has a channel 'zz'"):
        ensemble(LINEAR, "zz", make_selection(phone="p"))
    with pytest.raises(BadInput, match="no tokens of u"):
        ensemble(LINEAR, "a", make_selection(phone="u"))
    with pytest.raises(BadInput, match="has no channel 'a'"):
        ensemble(LINEAR, "a", make_selection(phone="p"), [("m", Const(1.0, ("b",)))])


def test_lag_curve_equals_pearson_at_every_lag_with_gaps():
    from core.analysis import lag_curve
    rng = np.random.default_rng(1)
    t = np.arange(700) * GRID_STEP
    meas = 50 + np.sin(2 * np.pi * 1.3 * t) + 0.3 * rng.normal(size=700)
    syn = np.interp(t - 0.03, t, meas) + 0.2 * rng.normal(size=700)
    syn[100:130] = np.nan
    meas[400:410] = np.nan
    lags, r, pairs = lag_curve(syn, meas, 80)
    for j, k in enumerate(lags):
        a, b = (syn[k:], meas[:700 - k]) if k >= 0 else (syn[:700 + k], meas[-k:])
        ok = np.isfinite(a) & np.isfinite(b)
        assert pairs[j] == ok.sum()
        assert r[j] == pytest.approx(np.corrcoef(a[ok], b[ok])[0, 1], abs=1e-9)


def test_a_shared_cache_synthesises_each_utterance_once_per_model():
    calls = []

    class Counting(Track):
        def synthesise_track(self, phones, rate=25.0, beta=0.5, times=None):
            calls.append(len(times))
            return super().synthesise_track(phones, rate, beta, times)
    m = [("c", Counting(lambda t: 10 * t + 1))]
    cache: dict = {}
    a = phone_error_table(LINEAR, m, "a", cache=cache)
    lag_report(LINEAR, m, cache=cache)
    assert len(calls) == len(LINEAR)
    assert a == phone_error_table(LINEAR, m, "a")            # same numbers without the cache
    assert a[0].rmse["c"] == pytest.approx(1.0)                # off by exactly 1 everywhere
