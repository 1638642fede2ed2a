"""The default shape-key map fitted to a model's training data: no key saturates on held-out
sentences; statistics from the model's record, its training utterances or its tree leaves."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.export import ShapeKeyMap
from core.export.autofit import (clipping, clipping_warnings, default_map_for, driver_range,
                                 fit_to_stats, stats_of, training_stats)
from core.model import CHANNELS, FeatureTrack


def track(n=400, seed=0, shift=0.0) -> FeatureTrack:
    rng = np.random.default_rng(seed)
    rest = np.array([29.0, 42.0, 82.0, -37.0, 36.0, 73.0, 40.0]) + shift
    v = rest + rng.normal(0, 3, (n, 7))
    return FeatureTrack(CHANNELS, np.arange(n) / 25, v)


def test_fit_maps_the_training_range_into_the_clamp_with_a_margin():
    tr = track()
    stats = stats_of(tr.values, CHANNELS)
    m = fit_to_stats(ShapeKeyMap.default(), stats, "test", margin=0.1)
    jaw = m.key("jaw")
    lo, hi, _ = driver_range(jaw, stats, 0.1)
    assert jaw.scale * lo + jaw.offset == pytest.approx(0.0)
    assert jaw.scale * hi + jaw.offset == pytest.approx(1.0)
    span = stats["chin_y"]["p99"] - stats["chin_y"]["p01"]
    assert hi - lo == pytest.approx(1.2 * span)
    shares = clipping(tr, m)
    assert max(shares.values()) <= 0.02 and clipping_warnings(tr, m) == []
    # a speaker far outside the training range is clipped, and the warning names the key
    far = track(shift=40.0)
    warned = clipping_warnings(far, m)
    assert any("'jaw'" in w for w in warned)


def test_overrides_survive_the_fit():
    stats = stats_of(track().values, CHANNELS)
    m = ShapeKeyMap.default().with_override("jaw", scale=0.5)
    fitted = fit_to_stats(m, stats)
    assert fitted.key("jaw").scale == 0.5 and "scale" in fitted.key("jaw").override
    lo, hi, _ = driver_range(fitted.key("jaw"), stats)
    assert 0.5 * (lo + hi) * 0.5 + fitted.key("jaw").offset == pytest.approx(0.5)


class _Leafy:
    """A model whose statistics come from a record, or from nothing at all."""

    def __init__(self, training):
        self.training, self.trees, self.algorithm = training, (), "x"


def test_statistics_prefer_the_models_record_then_utterances():
    from core.model import Recording, Utterance
    rec = {c: {"min": 0.0, "max": 10.0, "mean": 5.0, "std": 1.0, "p01": 1.0, "p99": 9.0}
           for c in CHANNELS}
    stats, source = training_stats(_Leafy({"channel_stats": rec}))
    assert source == "model record" and stats["chin_y"]["p99"] == 9.0
    utts = [Utterance(Recording(id="a"), features=track(seed=1)),
            Utterance(Recording(id="b"), features=track(seed=2, shift=100.0))]
    stats, source = training_stats(_Leafy({"utterances": ["a"]}), utts)
    assert source == "1 training utterances" and stats["chin_y"]["p99"] < 100
    with pytest.raises(BadInput, match="range of the model's training data"):
        training_stats(_Leafy({}))


def test_no_key_is_clipped_in_more_than_5_percent_of_held_out_frames(vtl_dir, tmp_path):
    """A model trained on 40 vtl-speaker-a utterances; the map fitted from its leaves alone;
    scored on the fixed held-out split."""
    from core.evaluation import synthesise_any
    from core.experiments.protocol import make_split
    from core.importers.corpus import read_corpus
    from core.trees import train
    from core.visemes import build_database
    ids = sorted(p.name[:-len(".TextGrid")] for p in vtl_dir.glob("*.TextGrid"))
    test = set(make_split(ids, seed=0).test)
    keep = [i for i in ids if i not in test][:40] + sorted(test)
    for i in keep:                                 # read only these (links, nothing copied)
        for ext in (".TextGrid", ".features.csv"):
            (tmp_path / f"{i}{ext}").symlink_to(vtl_dir / f"{i}{ext}")
    utts = read_corpus(tmp_path, strict=False).utterances
    tr = [u for u in utts if u.recording.id not in test]
    te = [u for u in utts if u.recording.id in test]
    model = train(build_database(tr)[0], "md-cart")
    old = ShapeKeyMap.default()
    fitted = default_map_for(model)
    meas = [u.features for u in te]
    synth = [synthesise_any(model, u.alignment.phones, rate=25.0) for u in te]
    pooled = lambda ts: FeatureTrack(CHANNELS, np.concatenate([t.times for t in ts]),  # noqa: E731
                                     np.concatenate([t.values for t in ts]))
    assert clipping(pooled(meas), old)["mouth_eversion"] > 0.9      # the shipped map saturates
    for tracks in (meas, synth):
        shares = clipping(pooled(tracks), fitted)
        assert max(shares.values()) <= 0.05, shares
