"""Evaluation metrics on the 2.4 ms grid (METHOD §6): known values, NaN handling, aggregation."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.evaluation import (GRID_STEP, channel_scores, evaluate, grid_times,
                             interp_no_fill, normalise_utterances, score_tracks)
from core.model import Alignment, FeatureTrack, Interval, Recording, Utterance


def _track(t, *cols, names=None):
    vals = np.stack(cols, axis=1).astype(float)
    names = names or tuple(f"c{i}" for i in range(vals.shape[1]))
    return FeatureTrack(tuple(names), np.asarray(t, float), vals)


def test_grid_is_2p4_ms_and_inclusive():
    g = grid_times(0.0, 0.024)
    assert len(g) == 11 and g[1] == pytest.approx(GRID_STEP) and g[-1] == pytest.approx(0.024)


def test_channel_scores_known_values():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    s = y + 1.0                                   # a constant offset of 1
    sc = channel_scores(s, y)
    assert sc["rmse"] == pytest.approx(1.0)
    assert sc["rmse_offset"] == pytest.approx(0.0, abs=1e-12)
    assert sc["r"] == pytest.approx(1.0)
    assert sc["uai"] == pytest.approx(1.0)
    assert sc["r2"] == pytest.approx(1 - 4.0 / 5.0)   # SSres 4, SStot 5
    half = channel_scores(0.5 * y, y)                 # under-articulated by half
    assert half["uai"] == pytest.approx(0.5)
    assert half["r"] == pytest.approx(1.0)
    assert half["rmse"] == pytest.approx(np.sqrt(np.mean((0.5 * y) ** 2)))


def test_channel_scores_skip_nan_and_flat():
    y = np.array([0.0, np.nan, 2.0, 4.0])
    s = np.array([1.0, 100.0, 3.0, 5.0])
    sc = channel_scores(s, y)
    assert sc["n"] == 3 and sc["rmse"] == pytest.approx(1.0)
    flat = channel_scores(np.ones(5), np.ones(5))
    assert flat["rmse"] == 0.0 and np.isnan(flat["r"]) and np.isnan(flat["uai"])


def test_interp_never_fills_gaps_and_stops_at_track_end():
    tr = _track([0.0, 0.04, 0.08, 0.12], [0.0, 4.0, np.nan, 12.0])
    g = np.array([0.0, 0.02, 0.04, 0.06, 0.10, 0.12, 0.14])
    v = interp_no_fill(tr, g)[:, 0]
    assert v[0] == 0.0 and v[1] == pytest.approx(2.0) and v[2] == 4.0
    assert np.isnan(v[3]) and np.isnan(v[4])          # next to the NaN frame: left out
    assert v[5] == 12.0 and np.isnan(v[6])            # past the last frame: left out


def test_score_tracks_only_where_both_exist():
    meas = _track(np.arange(0, 1.0001, 0.04), np.arange(26) * 0.04)      # y = t up to 1 s
    g = grid_times(0.0, 1.2)                                           # TextGrid runs past
    synth = FeatureTrack(("c0",), g, (g + 0.5)[:, None])
    sc = score_tracks(synth, meas)
    assert sc["rmse"][0] == pytest.approx(0.5)
    assert sc["n"][0] == len(grid_times(0.0, 1.0))


class _Const:
    """A fake predictor: synthesises a constant through its own path."""

    channels = ("a", "b")

    def __init__(self, value):
        self.value = np.asarray(value, float)

    def predict(self, tri):
        return np.broadcast_to(self.value[None, :, None], (len(tri), 2, 10)).copy()

    def synthesise_track(self, phones, rate=25.0, beta=0.5, times=None):
        return FeatureTrack(self.channels, times, np.tile(self.value, (len(times), 1)))


def _utt(uid, a, b, t_end=1.0):
    t = np.arange(0, t_end + 1e-9, 0.04)
    feat = FeatureTrack(("a", "b"), t, np.stack([a(t), b(t)], 1))
    al = Alignment([Interval(0.0, 0.3, "sil"), Interval(0.3, 0.7, "a"), Interval(0.7, t_end, "sil")],
                   xmax=t_end)
    return Utterance(Recording(uid, fps=25.0), al, None, feat)


def test_evaluate_aggregates_over_channels_and_utterances():
    u1 = _utt("u1", lambda t: np.full_like(t, 1.0), lambda t: np.full_like(t, 3.0))
    u2 = _utt("u2", lambda t: np.full_like(t, 2.0), lambda t: np.full_like(t, 5.0))
    res = evaluate(_Const([1.0, 3.0]), [u1, u2, Utterance(Recording("empty"))])
    assert res.utterances == ["u1", "u2"] and res.skipped == ["empty"]
    np.testing.assert_allclose(res.scores["rmse"], [[0.0, 0.0], [1.0, 2.0]], atol=1e-12)
    assert res.mean("rmse") == pytest.approx(0.75)
    assert res.std("rmse") == pytest.approx(np.std([0.0, 1.5]))
    np.testing.assert_allclose(res.channel_mean("rmse"), [0.5, 1.0])
    np.testing.assert_allclose(res.scores["rmse_offset"], 0.0, atol=1e-12)
    d = json.loads(json.dumps(res.as_dict()))              # JSON-able, NaN → null
    assert d["summary"]["rmse"] == pytest.approx(0.75)
    assert d["per_utterance"][1]["channels"]["b"]["rmse"] == pytest.approx(2.0)
    assert d["summary"]["r"] is None                       # constant tracks: r undefined


def test_normalisation_subtracts_rest_and_scales_face():
    big = _utt("big", lambda t: 200.0 + 10 * (t > 0.3), lambda t: np.full_like(t, 7.0))
    small = _utt("small", lambda t: 100.0 + 5 * (t > 0.3), lambda t: np.full_like(t, 3.0))
    out, info = normalise_utterances([big, small], face_channel="a")
    assert info.reference_size == pytest.approx(150.0)
    a_big = out[0].features.channel("a")
    a_small = out[1].features.channel("a")
    assert a_big[0] == pytest.approx(0.0) and a_small[0] == pytest.approx(0.0)
    # after scaling both faces to 150 px the opening gesture has the same size
    assert a_big[-1] == pytest.approx(7.5) and a_small[-1] == pytest.approx(7.5)
    np.testing.assert_allclose(out[0].features.channel("b"), 0.0)
    assert big.features.channel("a")[0] == 200.0          # inputs untouched
