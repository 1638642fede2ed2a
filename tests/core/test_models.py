"""core.models: every family trains, saves, loads (checked, never pickle) and predicts the same."""
from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from core.errors import BadInput, ModelError
from core.evaluation import evaluate
from core.models import (ALGORITHMS, BEST, NAMES, load_model, load_model_text, make_params,
                         model_metadata, model_text, resolve, save_model, train_model)
from tests.core.synth_corpus import write_synthetic_utterance

FAST = {"n_estimators": 4, "train_rate": 0.0}


@pytest.fixture(scope="module")
def utts(tmp_path_factory):
    from core.sources import load_utterances
    d = tmp_path_factory.mktemp("models-corpus")
    for k in range(6):
        write_synthetic_utterance(d, f"S_{k:04d}", seed=k)
    return load_utterances(d)


@pytest.fixture(scope="module")
def trained(utts):
    return {alg: train_model(alg, utts[:5], make_params(alg, **FAST)) for alg in ALGORITHMS}


def test_registry_names_and_best():
    assert NAMES[0] == "best" and resolve("best") == BEST and BEST in ALGORITHMS
    assert {"md-cart", "km-cart", "ss-cart", "window", "trivi-forest", "dtr", "static"} <= \
        set(ALGORITHMS)
    with pytest.raises(BadInput) as e:
        resolve("random-forest")
    assert all(n in str(e.value) for n in NAMES)


@pytest.mark.parametrize("bad", [{"min_occupancy": 0}, {"n_estimators": 0},
                                 {"max_features": 1.5}, {"normalise": "zscore"},
                                 {"articulation": "loud"}, {"train_rate": -1}])
def test_out_of_range_settings_are_one_bad_input(bad):
    with pytest.raises(BadInput) as e:
        make_params("window", **bad)
    assert str(e.value).count("must be") == 1


@pytest.mark.parametrize("alg", ALGORITHMS)
def test_save_load_round_trip_predicts_the_same(alg, trained, utts, tmp_path):
    m = trained[alg]
    path = tmp_path / ("m.json" if alg in ("md-cart", "km-cart", "ss-cart") else "m.npz")
    save_model(m, path)
    again = load_model(path)
    assert again.algorithm == alg and tuple(again.channels) == tuple(m.channels)
    a, b = evaluate(m, utts[5:]), evaluate(again, utts[5:])
    np.testing.assert_array_equal(a.scores["rmse"], b.scores["rmse"])
    assert load_model_text(model_text(m)).algorithm == alg      # as a project stores it
    md = model_metadata(again)
    assert md["training_ids"] == sorted(u.recording.id for u in utts[:5])
    st = md["channel_stats"]["bottom_y"]
    assert st["min"] <= st["p01"] <= st["mean"] <= st["p99"] <= st["max"] and st["std"] > 0
    assert md["params"] == m.params.as_dict() and md["channels"] == list(m.channels)
    path2 = tmp_path / "again" / path.name
    save_model(again, path2)
    assert path2.read_bytes() == path.read_bytes()             # deterministic files


def _npz(header: dict, arrays: dict) -> bytes:
    """An npz with exactly this header (schema and version as given, not filled in)."""
    raw = io.BytesIO()
    items = {"header": np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays}
    with zipfile.ZipFile(raw, "w") as zf:
        for k, v in items.items():
            buf = io.BytesIO()
            np.save(buf, v, allow_pickle=False)
            zf.writestr(k + ".npy", buf.getvalue())
    return raw.getvalue()


def _edit(path, tmp_path, change) -> "Path":
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(arrays.pop("header").tobytes())
    change(header, arrays)
    out = tmp_path / "edited.npz"
    out.write_bytes(_npz(header, arrays))
    return out


def test_hostile_and_edited_files_are_model_errors(trained, tmp_path):
    path = tmp_path / "w.npz"
    save_model(trained["window"], path)
    bad = [
        lambda h, a: a.__setitem__("forest.left", a["forest.left"] + 10 ** 6),   # child out
        lambda h, a: a.__setitem__("forest.feature", np.where(a["forest.feature"] >= 0, 10 ** 6,
                                                              a["forest.feature"])),
        lambda h, a: a.__setitem__("forest.value", a["forest.value"] * np.nan),
        lambda h, a: h.__setitem__("params", {**h["params"], "n_estimators": -3}),
        lambda h, a: h.__setitem__("algorithm", "deep-net"),
        lambda h, a: h.__setitem__("version", 99),
        lambda h, a: a.pop("gain"),
        lambda h, a: h.__setitem__("channels", ["a", "a"]),
    ]
    assert load_model(_edit(path, tmp_path, lambda h, a: None)).algorithm == "window"
    for k, change in enumerate(bad):
        with pytest.raises(ModelError):
            load_model(_edit(path, tmp_path, change))
            pytest.fail(f"edit {k} was accepted")
    # a pickled object array inside the archive: refused, never unpickled
    buf = io.BytesIO()
    np.save(buf, np.array([object()], dtype=object), allow_pickle=True)
    raw = io.BytesIO()
    with zipfile.ZipFile(raw, "w") as zf:
        zf.writestr("header.npy", buf.getvalue())
    evil = tmp_path / "evil.npz"
    evil.write_bytes(raw.getvalue())
    with pytest.raises(ModelError, match="objects|header"):
        load_model(evil)
    other = tmp_path / "other.npz"
    other.write_bytes(_npz({"schema": "visemelab.other", "version": 1}, {}))
    with pytest.raises(ModelError, match="schema"):
        load_model(other)


def test_window_model_names_unseen_phones_and_uses_their_attributes(trained):
    from core.model import Interval
    m = trained["window"]
    phones = [Interval(0.0, 0.2, "sil"), Interval(0.2, 0.35, "p"), Interval(0.35, 0.6, "u:"),
              Interval(0.6, 0.8, "sil")]
    assert m.unseen(phones) == ["p", "u:"]
    track = m.synthesise_track(phones, rate=100.0)
    assert track.values.shape == (len(track.times), 7) and np.isfinite(track.values).all()
    g = dict(m.importance_groups())
    assert "+0 ms" in g and "timing" in g and abs(sum(g.values()) - 1) < 1e-9


def test_window_predicts_any_rate_consistently(trained, utts):
    m = trained["window"]
    ph = utts[5].alignment.phones
    fine = m.synthesise_track(ph, rate=1000.0)
    coarse = m.synthesise_track(ph, rate=25.0)
    at = np.interp(coarse.times, fine.times, fine.values[:, 0])
    assert np.abs(at - coarse.values[:, 0]).max() < 0.2 * np.ptp(coarse.values[:, 0]) + 1e-9


def test_articulation_gain_measured_on_held_out_halves():
    from core.models.gain import gains
    rng = np.random.default_rng(0)
    y = rng.normal(size=(400, 2))
    pred = 0.5 * y + 0.01 * rng.normal(size=y.shape)      # a shrunk prediction
    _c, g = gains(pred, y, 2, "calibrated")
    assert np.allclose(g, 2.0, atol=0.05)
    _c, g = gains(pred, y, 2, "matched")                  # capped at slope + headroom
    assert np.all(g <= 2.0 + 0.1 + 1e-9) and np.all(g >= 1.9)
    assert np.all(gains(pred, y, 2, "none")[1] == 1.0)


def test_repeat_safe_split_keeps_sentences_together():
    from core.experiments.protocol import make_split
    ids = [f"u{i:03d}" for i in range(60)]
    groups = {i: f"text:{int(i[1:]) % 40}" for i in ids}          # 20 sentences read twice
    sp = make_split(ids, 0.1, 6, 0, groups=groups)
    test_keys = {groups[i] for i in sp.test}
    assert len(sp.test) == 6 and not test_keys & {groups[i] for i in sp.train}
    for k, sub in enumerate(sp.subsets):
        others = {groups[i] for j, s in enumerate(sp.subsets) if j != k for i in s}
        assert not {groups[i] for i in sub} & others
