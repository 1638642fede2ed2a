"""The blend family (window + triviseme forest, weights measured on held-out training halves)
and the utterance-residual normalisation: real behaviour on small synthetic data."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import BadInput, ModelError
from core.models import load_model, make_params, save_model, train_model
from core.models.blend import _half_model, weights
from core.models.gain import held_out_parts, residual_offsets
from tests.core.synth_corpus import write_synthetic_utterance
from tests.core.test_models import _edit


@pytest.fixture(scope="module")
def utts(tmp_path_factory):
    from core.sources import load_utterances
    d = tmp_path_factory.mktemp("blend-corpus")
    for k in range(7):
        write_synthetic_utterance(d, f"S_{k:04d}", seed=k)
    return load_utterances(d)


@pytest.fixture(scope="module")
def blend(utts):
    return train_model("blend", utts[:6], make_params("blend", n_estimators=4))


def test_weights_are_the_least_squares_mix_clipped_to_unit_interval():
    rng = np.random.default_rng(0)
    a = [rng.normal(size=(50, 3)) for _ in range(4)]
    b = [rng.normal(size=(50, 3)) for _ in range(4)]
    y = [0.3 * x + 0.7 * z for x, z in zip(a, b)]
    assert np.allclose(weights(a, b, y), 0.3)
    assert np.allclose(weights(a, b, a), 1.0) and np.allclose(weights(a, b, b), 0.0)
    far = [3.0 * x - 2.0 * z for x, z in zip(a, b)]          # w = 3 is out of range
    assert np.allclose(weights(a, b, far), 1.0)
    y[0][5, 1] = np.nan                                       # NaN rows are left out
    assert np.allclose(weights(a, b, y), 0.3)


def test_residual_offsets_find_each_utterances_unexplained_offset():
    rng = np.random.default_rng(1)
    X = [rng.normal(size=(80, 2)) for _ in range(6)]
    shift = [np.array([k - 2.5, 2.0 * k]) for k in range(6)]
    ys = [np.stack([x[:, 0], x[:, 1]], axis=1) + s for x, s in zip(X, shift)]

    class Linear:                                 # a stand-in learner: y = X (no offsets)
        def fit(self, a, b):
            return self

        def predict(self, a):
            return a

    parts = held_out_parts(lambda a, b: Linear().fit(a, b), X, ys)
    offs = residual_offsets(parts, ys, 2)
    for o, s in zip(offs, shift):
        assert np.allclose(o, s)


def test_residual_normalisation_trains_and_stores_its_offset(utts, tmp_path):
    p = make_params("window", n_estimators=4, train_rate=0.0, normalise="utterance-residual")
    m = train_model("window", utts[:6], p)
    assert m.params.normalise == "utterance-residual" and np.isfinite(m.offset).all()
    path = tmp_path / "w.npz"
    save_model(m, path)
    assert load_model(path).params.normalise == "utterance-residual"
    with pytest.raises(BadInput, match="normalise"):
        make_params("window", normalise="z-score")


def test_blend_is_the_weighted_mean_of_its_components_with_its_gain(blend, utts):
    w = blend.weight
    assert w.shape == (7,) and ((w >= 0) & (w <= 1)).all()
    assert "held-out halves of 6 training utterances" == blend.training["weights_from"]
    assert blend.training["utterances"] == sorted(u.recording.id for u in utts[:6])
    ph = utts[6].alignment.phones
    t = np.linspace(ph[0].start, ph[-1].end, 50)
    mix = blend.synthesise_track(ph, times=t).values
    a = blend.window.synthesise_track(ph, times=t).values
    b = blend.trivi.synthesise_track(ph, times=t).values
    c, g = blend.centre, blend.gain
    assert g.shape == (7,) and (g >= 0).all() and np.isfinite(c).all()
    np.testing.assert_allclose(mix, c + g * (w * a + (1 - w) * b - c))
    g = dict(blend.importance_groups())
    assert any(k.startswith("window ") for k in g) and any(k.startswith("trivi ") for k in g)
    assert abs(sum(g.values()) - 1) < 1e-9


def test_blend_weights_come_from_half_forests_that_never_saw_the_utterance(utts):
    from core.models.window import train_window
    keep: dict = {}
    m = train_window(utts[:6], make_params("window", n_estimators=3, train_rate=0.0),
                     keep=keep)
    assert keep["ids"] == [u.recording.id for u in utts[:6]]
    predicted = sorted(i for idx, _f in keep["halves"] for i in idx)
    assert predicted == list(range(6))          # each utterance predicted by exactly one half
    for k, uid in enumerate(keep["ids"]):
        half = _half_model(m, keep, uid)
        owner = next(f for idx, f in keep["halves"] if k in idx)
        assert half.forest is owner and half.forest is not m.forest
    assert _half_model(m, keep, "not-trained-on") is None


def test_blend_file_round_trip_and_edited_files(blend, utts, tmp_path):
    path = tmp_path / "b.npz"
    save_model(blend, path)
    again = load_model(path)
    ph = utts[6].alignment.phones
    np.testing.assert_array_equal(again.synthesise_track(ph).values,
                                  blend.synthesise_track(ph).values)
    bad = [
        lambda h, a: a.__setitem__("weight", a["weight"] + 2.0),        # weight outside [0, 1]
        lambda h, a: a.__setitem__("gain", -a["gain"] - 1.0),             # a negative gain
        lambda h, a: a.pop("centre"),
        lambda h, a: a.pop("trivi-forest.gain"),                         # a component damaged
        lambda h, a: h["parts"].pop("window"),
        lambda h, a: h["parts"]["window"].__setitem__("channels", ["x"] * 7),
        lambda h, a: a.__setitem__("extra", np.zeros(3)),
    ]
    for k, change in enumerate(bad):
        with pytest.raises(ModelError):
            load_model(_edit(path, tmp_path, change))
            pytest.fail(f"edit {k} was accepted")
    with pytest.raises(BadInput, match="n_estimators"):
        make_params("blend", n_estimators=-1)
    assert json.loads(json.dumps(blend.params.as_dict())) == blend.params.as_dict()


def test_blend_gain_is_measured_only_when_asked(blend, utts):
    assert blend.params.articulation == "none" and (blend.gain == 1).all()
    m = train_model("blend", utts[:6], make_params("blend", n_estimators=4,
                                                   articulation="calibrated"))
    assert m.params.articulation == "calibrated" and not np.allclose(m.gain, 1.0)
    ph = utts[6].alignment.phones
    w, c, g = m.weight, m.centre, m.gain
    mix = w * m.window.synthesise_track(ph).values + (1 - w) * m.trivi.synthesise_track(ph).values
    np.testing.assert_allclose(m.synthesise_track(ph).values, c + g * (mix - c))
    with pytest.raises(BadInput, match="articulation"):
        make_params("blend", articulation="loud")
