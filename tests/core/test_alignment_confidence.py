"""Per-phone confidence, the refinement pass, and the warnings for a transcript that does not fit."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.alignment import align_audio, align_samples, load_audio_16k
from core.alignment.confidence import (DERIVED, DOUBTFUL, MODEL_PATH, PHONE_CLASSES,
                                       RAW_FEATURES, TIER_NAME, ConfidenceModel,
                                       boundary_features, confidences_of, doubtful_order,
                                       is_automatic, load_model, phone_confidences)
from core.alignment.edit import move_boundary
from core.alignment.refine import WIN_S, RefineOptions, move_edges, refine_phones
from core.alignment.score import auc, boundary_errors, pair_phones
from core.model import Interval
from core.textgrid_io import read_alignment
from tests.conftest import shared_path


def _vtl(uid: str):
    folder = shared_path("corpus", "vtl-speaker-a")
    text = next(u["text"] for u in json.loads((folder / "corpus.json").read_text())["utterances"]
                if u["id"] == uid)
    return folder / f"{uid}.wav", text, folder / f"{uid}.TextGrid"


def test_the_confidence_tier_has_the_phone_intervals_and_numbers():
    wav, text, _ = _vtl("A_s1_0000")
    al, report = align_audio(wav, text)
    tier = next(t for t in al.other_tiers if t.name == TIER_NAME)
    assert [(s, e) for s, e, _ in tier.entries] == [(p.start, p.end) for p in al.phones]
    assert [float(c) for _, _, c in tier.entries] == report.confidence
    assert all(0.0 <= c <= 1.0 for c in report.confidence)
    assert confidences_of(al) == report.confidence and is_automatic(al)
    assert not report.warnings
    edited = al.phones
    edited, _ = move_boundary(edited, edited[3].start, edited[3].start + 0.004, al.xmin, al.xmax)
    al.phones = edited      # a hand edit: the tier no longer matches, the alignment is a person's
    assert confidences_of(al) is None and not is_automatic(al)


def test_boundaries_far_off_have_lower_confidence():
    """Over ten utterances, boundaries more than 20 ms off score clearly lower."""
    folder = shared_path("corpus", "vtl-speaker-a")
    utts = json.loads((folder / "corpus.json").read_text())["utterances"][:10]
    bad, good = [], []
    for u in utts:
        ref = read_alignment(folder / f"{u['id']}.TextGrid")
        hyp, report = align_audio(folder / f"{u['id']}.wav", u["text"])
        s = boundary_errors(ref.phones, hyp.phones, ref.xmin, ref.xmax)
        pairs = [(i, j) for i, j in pair_phones(ref.labels(), hyp.labels())
                 if ref.xmin + 1e-6 < ref.phones[i].start < ref.xmax - 1e-6]
        for (i, j), e in zip(pairs, s.abs_ms):
            (bad if e > 20 else good).append(report.confidence[j])
    assert len(bad) >= 10
    conf = np.r_[bad, good]
    is_bad = np.r_[np.ones(len(bad), bool), np.zeros(len(good), bool)]
    assert auc(1.0 - conf, is_bad) >= 0.65
    assert np.mean(np.asarray(bad) < DOUBTFUL) > 2 * np.mean(np.asarray(good) < DOUBTFUL)


def test_a_wrong_transcript_gets_low_confidence_everywhere_and_a_warning():
    wav, right, _ = _vtl("A_s1_0001")
    _, report = align_audio(wav, right)
    assert not report.warnings and np.mean(report.confidence) > 0.5
    al, report = align_audio(wav, "Could you move your bike away from the door?")
    assert any("does not seem to match the audio" in w for w in report.warnings)
    assert max(report.confidence) <= 0.1
    assert max(confidences_of(al)) <= 0.1


def test_the_model_alone_doubts_a_wrong_transcript():
    """Before the mismatch cap, the learned confidence is already lower for every kind of phone
    when the transcript is another sentence (poor acoustic fit, scattered landmarks)."""
    wav, right, _ = _vtl("A_s1_0001")
    _, good = align_audio(wav, right)
    _, bad = align_audio(wav, "Could you move your bike away from the door?")
    c_good = np.asarray(phone_confidences(good.features))
    c_bad = np.asarray(phone_confidences(bad.features))
    assert np.mean(c_bad) < np.mean(c_good) - 0.1
    assert np.mean(c_bad < DOUBTFUL) > 2 * np.mean(c_good < DOUBTFUL)


def test_audio_far_longer_than_the_transcript_is_reported():
    wav, text, _ = _vtl("A_s1_0000")
    x = load_audio_16k(wav)
    tail = (np.random.default_rng(0).standard_normal(16000 * 8) * 20).astype(np.int16)
    _, report = align_samples(np.r_[x, tail], text, source="long.wav")
    assert any("far longer than the transcript" in w and "long.wav" in w
               for w in report.warnings), report.warnings


def _step_signal():
    """A low hum, then loud broadband noise from 0.503 s."""
    rng = np.random.default_rng(1)
    t = np.arange(16000) / 16000
    x = 2000 * np.sin(2 * np.pi * 150 * t)
    x[8048:] = rng.standard_normal(16000 - 8048) * 6000
    return x.astype(np.int16)


def test_refinement_snaps_to_the_spectral_change_and_moves_word_edges():
    x = _step_signal()
    phones = [Interval(0.0, 0.2, "sil"), Interval(0.2, 0.51, "a:"), Interval(0.51, 1.0, "s")]
    out, ev, moved = refine_phones(phones, x)
    assert out[2].start == pytest.approx(0.503, abs=0.01)   # was 0.51; 25 ms window
    assert all(a.end == b.start for a, b in zip(out, out[1:]))
    assert ev[2].peak > ev[1].peak and ev[2].moved >= 0.004
    words = move_edges([Interval(0.2, 0.51, "ah"), Interval(0.51, 1.0, "s")], moved)
    assert words[0].end == out[2].start == words[1].start
    same, _, none = refine_phones(phones, x, options=RefineOptions(enabled=False))
    assert [p.start for p in same] == [p.start for p in phones] and not none
    after_stop = [Interval(0.0, 0.2, "sil"), Interval(0.2, 0.51, "t"), Interval(0.51, 1.0, "s")]
    assert refine_phones(after_stop, x)[0][2].start == 0.51     # a stop's release keeps its time


def test_doubtful_phones_worst_first():
    conf = [0.9, 0.2, 0.45, 0.05, 0.3, 0.2, 0.95]
    labels = ["sil", "a", "b", "sil", "c", "d", "e"]
    assert doubtful_order(conf, labels) == [1, 5, 4, 2]


def _fricative_signal():
    """A voiced hum (150 + 450 Hz) until 0.5 s, then high-band noise (a fricative onset)."""
    from scipy.signal import butter, lfilter
    rng = np.random.default_rng(1)
    t = np.arange(16000) / 16000
    hum = 2000 * np.sin(2 * np.pi * 150 * t) + 300 * np.sin(2 * np.pi * 450 * t)
    b, a = butter(4, 3500 / 8000, "high")
    x = hum.copy()
    x[8000:] = lfilter(b, a, rng.standard_normal(16000))[8000:] * 8000 + 0.2 * hum[8000:]
    return x.astype(np.int16)


@pytest.mark.parametrize("start", [0.480, 0.512])
def test_refinement_moves_a_boundary_toward_a_fricative_onset_from_either_side(start):
    """The onset is at 0.5 s. The log spectrum sees the noise as soon as the leading edge of the
    25 ms window reaches it, so the change point lands up to half a window early, never late."""
    x = _fricative_signal()
    phones = [Interval(0.0, 0.2, "sil"), Interval(0.2, start, "a:"), Interval(start, 1.0, "s")]
    out, ev, _ = refine_phones(phones, x)
    assert abs(out[2].start - 0.5) < abs(start - 0.5)          # closer to the change than before
    assert 0.5 - WIN_S / 2 <= out[2].start <= 0.5
    assert ev[2].off_high <= 6.0 and ev[2].spread <= 15.0       # the detectors agree there


def test_a_boundary_on_a_clear_change_is_more_confident_than_one_in_a_steady_sound():
    """Landmark agreement and spectral change: a boundary in the middle of a steady hum (nothing
    marks it) gets a lower confidence than the one on the fricative onset."""
    x = _fricative_signal()
    phones = [Interval(0.0, 0.1, "sil"), Interval(0.1, 0.3, "a:"), Interval(0.3, 0.5, "a:"),
              Interval(0.5, 1.0, "s")]
    out, ev, _ = refine_phones(phones, x)
    assert ev[2].spread > ev[3].spread and ev[2].peak < ev[3].peak
    conf = phone_confidences(boundary_features(out, ev, [-10.0] * len(out)))
    assert conf[2] < conf[3]


def test_the_shipped_confidence_model_is_json_and_names_its_held_out_auc(tmp_path):
    model = load_model()
    assert MODEL_PATH.suffix == ".json" and model.features
    assert set(model.features) <= set(RAW_FEATURES) | set(DERIVED)
    aucs = model.meta["auc_of_error_probability_for_errors_over_20ms"]
    assert any("held out" in k for k in aucs) and any("cross-validated" in k for k in aucs)
    rows = np.random.default_rng(0).normal(size=(20, len(RAW_FEATURES)))
    rows[:, RAW_FEATURES.index("class_left")] = 1
    rows[:, RAW_FEATURES.index("class_right")] = 3
    p = model.error_probability(rows)
    assert p.shape == (20,) and np.all((p > 0) & (p < 1))
    path = tmp_path / "m.json"
    path.write_text(json.dumps(model.to_json()))
    again = ConfidenceModel.from_json(json.loads(path.read_text()))
    assert np.allclose(again.error_probability(rows), p, atol=1e-5)
    bad = model.to_json()
    bad["coef"] = bad["coef"][:-1]
    with pytest.raises(ValueError):
        ConfidenceModel.from_json(bad)


def test_fitting_the_model_learns_which_boundaries_are_off():
    """The learner ranks held-out rows by the feature that marks the errors."""
    rng = np.random.default_rng(2)
    n = 600
    rows = rng.normal(size=(n, len(RAW_FEATURES)))
    rows[:, RAW_FEATURES.index("class_left")] = rng.integers(0, 6, n)
    rows[:, RAW_FEATURES.index("class_right")] = rng.integers(0, 6, n)
    spread = RAW_FEATURES.index("spread")
    is_error = rows[:, spread] + 0.5 * rng.normal(size=n) > 1.0
    m = ConfidenceModel.fit(rows[:400], is_error[:400], ["spread", "local", "z_min"])
    assert auc(m.error_probability(rows[400:]), is_error[400:]) > 0.9
    assert m.coef[0] > 0 and set(m.duration_priors) == set(PHONE_CLASSES)
