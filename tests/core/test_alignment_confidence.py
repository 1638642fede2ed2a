"""Per-phone confidence, the refinement pass, and the warnings for a transcript that does not fit."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.alignment import align_audio, align_samples, load_audio_16k
from core.alignment.confidence import (DOUBTFUL, TIER_NAME, confidences_of, doubtful_order,
                                       is_automatic)
from core.alignment.edit import move_boundary
from core.alignment.refine import RefineOptions, move_edges, refine_phones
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
