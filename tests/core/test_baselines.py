"""Baselines (METHOD §6): the flat static viseme and the DecisionTreeRegressor on one-hot context."""
from __future__ import annotations

import numpy as np
import pytest

from core.baselines import RegressionTreeBaseline, StaticViseme
from core.evaluation import evaluate, synthesise_any
from core.model import (Alignment, FeatureTrack, Interval, Recording, Triviseme, Utterance,
                        VisemeDB)
from core.evaluation import GRID_STEP


def _utt(uid="u1"):
    t = np.arange(0, 1.0 + 1e-9, 0.04)                 # frames at 0, 0.04, ..., 1.0
    a = np.where(t < 0.4, 10.0, np.where(t < 0.43, 99.0, 20.0))
    b = t.copy()
    feat = FeatureTrack(("a", "b"), t, np.stack([a, b], 1))
    # "p" (0.41-0.43) holds no frame: it takes the value at its midpoint 0.42
    phones = [Interval(0.0, 0.41, "sil"), Interval(0.41, 0.43, "p"), Interval(0.43, 1.0, "a")]
    return Utterance(Recording(uid, fps=25.0), Alignment(phones, xmax=1.0), None, feat)


def test_static_viseme_means_per_phone_and_midpoint_rule():
    sv = StaticViseme.fit([_utt()])
    # sil holds frames 0..0.40: a = 10 (0..0.36) and 99 (0.40)
    t = np.arange(0, 1.0 + 1e-9, 0.04)
    sil = t[t < 0.41]
    assert sv.value("sil")[0] == pytest.approx((10.0 * 10 + 99.0) / 11)
    assert sv.value("sil")[1] == pytest.approx(sil.mean())
    # p: interpolated between frame 0.40 (99) and 0.44 (20) at 0.42 → 59.5; b = 0.42
    assert sv.value("p")[0] == pytest.approx(59.5)
    assert sv.value("p")[1] == pytest.approx(0.42)
    assert sv.counts["p"] == 1
    # unseen phone: the overall mean
    assert sv.value("zz").shape == (2,)


def test_static_viseme_is_flat_over_each_phone():
    sv = StaticViseme.fit([_utt()])
    phones = _utt().alignment.phones
    g = np.arange(0.0, 1.0, GRID_STEP)
    tr = synthesise_any(sv, phones, times=g)
    for p in phones:
        inside = (g >= p.start) & (g < p.end)
        vals = tr.values[inside]
        assert np.ptp(vals, axis=0).max() == 0.0        # flat, no blending with neighbours
        np.testing.assert_allclose(vals[0], sv.value(p.label))
    pred = sv.predict([("sil", "p", "a")])
    assert pred.shape == (1, 2, 10) and np.ptp(pred[0], axis=1).max() == 0.0
    res = evaluate(sv, [_utt()])
    assert res.mean("rmse") > 0 and res.utterances == ["u1"]


def _db(n_rep=6):
    """Trajectories that depend on the centre phone only: vowels high, consonants low."""
    items = []
    phones = ["a", "i", "p", "t", "m", "s"]
    k = 0
    for r in range(n_rep):
        for j, c in enumerate(phones):
            l, rr = phones[(j + r) % 6], phones[(j + 2 * r + 1) % 6]
            base = 5.0 if c in ("a", "i") else -5.0
            traj = np.stack([np.full(10, base), np.linspace(0, 1, 10) + (c == "p")])
            items.append(Triviseme(f"u{r}", j, l, c, rr, (0.0, 0.1, 0.2, 0.3), traj))
            k += 1
    return VisemeDB(("a", "b"), items)


def test_regression_tree_separates_vowels_and_respects_leaf_size():
    pytest.importorskip("core.phonetics")
    db = _db()
    m = RegressionTreeBaseline.fit(db, min_samples_leaf=3, random_state=0)
    pred = m.predict([("p", "a", "t"), ("a", "p", "a"), ("s", "t", "m")])
    assert pred.shape == (3, 2, 10)
    assert pred[0, 0].mean() == pytest.approx(5.0)
    assert pred[2, 0].mean() == pytest.approx(-5.0)
    np.testing.assert_allclose(pred[1, 1], np.linspace(0, 1, 10) + 1.0)
    for tree in m.trees:
        t = tree.tree_
        leaves = t.children_left == -1
        assert (t.n_node_samples[leaves] >= 3).all()
    # an unseen phone still gets a prediction
    assert np.isfinite(m.predict([("sil", "O:", "sil")])).all()
    again = RegressionTreeBaseline.fit(db, min_samples_leaf=3, random_state=0)
    np.testing.assert_array_equal(again.predict(db.triphones()), m.predict(db.triphones()))


def test_regression_tree_rejects_empty_training_set():
    from core.errors import BadInput
    with pytest.raises(BadInput):
        RegressionTreeBaseline.fit(VisemeDB(("a",), []))
