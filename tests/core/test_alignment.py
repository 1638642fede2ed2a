"""The automatic aligner: accuracy on ground-truthed speech, and clear refusals of bad input."""
from __future__ import annotations

import json

import numpy as np
import pytest
import soundfile as sf

from core.alignment import (align_audio, align_samples, check_audio_covers_video, load_audio_16k,
                            missing_words, read_pronunciations, transcript_tokens)
from core.alignment.score import boundary_errors, pair_phones
from core.errors import BadInput
from core.model import Interval
from core.textgrid_io import read_alignment
from tests.conftest import shared_path


def test_vtl_boundaries_within_the_acceptance_bound():
    """Two utterances of the synthetic speaker: median ≤ 20 ms, 90 % ≤ 40 ms (whole corpus:
    benchmarks/eval_alignment.py)."""
    folder = shared_path("corpus", "vtl-speaker-a")
    utts = json.loads((folder / "corpus.json").read_text())["utterances"][:2]
    total = None
    for u in utts:
        ref = read_alignment(folder / f"{u['id']}.TextGrid")
        hyp, report = align_audio(folder / f"{u['id']}.wav", u["text"])
        assert hyp.phones[0].start == 0.0 and hyp.phones[-1].end == pytest.approx(hyp.xmax)
        assert all(a.end == b.start for a, b in zip(hyp.phones, hyp.phones[1:]))
        assert [w.label for w in hyp.words if w.label != "sil"] == transcript_tokens(u["text"])
        s = boundary_errors(ref.phones, hyp.phones, ref.xmin, ref.xmax)
        total = s if total is None else total + s
    summary = total.summary()
    assert summary["coverage"] > 0.9
    assert summary["median_ms"] <= 20.0 and summary["p90_ms"] <= 40.0, summary


def test_pairing_keeps_substituted_phones_and_never_pairs_a_pause():
    assert pair_phones(list("abcd"), list("axcd")) == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert pair_phones(["t", "V"], ["t", "sil", "V"]) == [(0, 0), (1, 2)]
    ref = [Interval(0, .1, "sil"), Interval(.1, .2, "a"), Interval(.2, .3, "b")]
    hyp = [Interval(0, .12, "sil"), Interval(.12, .19, "a"), Interval(.19, .3, "x")]
    s = boundary_errors(ref, hyp, 0.0, 0.3)
    np.testing.assert_allclose(s.errors, [0.02, -0.01], atol=1e-12)
    assert s.n_reference == 2


def _wav(path, x, sr=16000):
    sf.write(str(path), np.asarray(x, dtype=np.float32), sr, subtype="PCM_16")
    return path


def test_unreadable_empty_and_silent_audio_are_refused(tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"RIFF\x00\x00garbage" * 10)
    with pytest.raises(BadInput, match="cannot read audio") as e:
        load_audio_16k(bad)
    assert str(bad) in str(e.value)
    with pytest.raises(BadInput, match="empty"):
        load_audio_16k(_wav(tmp_path / "empty.wav", np.zeros(0)))
    with pytest.raises(BadInput, match="silent"):
        load_audio_16k(_wav(tmp_path / "silent.wav", np.zeros(8000)))
    with pytest.raises(BadInput, match="not found"):
        load_audio_16k(tmp_path / "nowhere.wav")


def test_resampling_and_mixdown(tmp_path):
    sr = 44100
    t = np.arange(int(sr * 0.5)) / sr
    stereo = np.stack([np.sin(2 * np.pi * 440 * t), np.sin(2 * np.pi * 440 * t)], 1) * 0.5
    sf.write(str(tmp_path / "s.wav"), stereo, sr)
    x = load_audio_16k(tmp_path / "s.wav")
    assert x.dtype == np.int16 and len(x) == pytest.approx(8000, abs=2)
    spec = np.abs(np.fft.rfft(x.astype(float)))
    assert np.argmax(spec) * 16000 / len(x) == pytest.approx(440, abs=3)


def test_out_of_dictionary_words_are_listed():
    noise = (np.random.default_rng(0).standard_normal(16000) * 3000).astype(np.int16)
    with pytest.raises(BadInput) as e:
        align_samples(noise, "the zorblaxian flibbertigibbetoid spoke", source="x.wav")
    msg = str(e.value)
    assert "zorblaxian" in msg and "flibbertigibbetoid" in msg and "spoke" not in msg
    assert "x.wav" in msg and "--dict" in msg
    with pytest.raises(BadInput, match="no words"):
        align_samples(noise, " ... ", source="x.wav")


def test_user_pronunciations(tmp_path):
    p = tmp_path / "extra.dict"
    p.write_text("# extra words\nzorblaxian Z AO1 R B L AE K S IY0 AH0 N\n")
    pron = read_pronunciations(p)
    assert pron == {"zorblaxian": "Z AO R B L AE K S IY AH N"}
    assert missing_words("the zorblaxian", pron) == []
    assert missing_words("the zorblaxian") == ["zorblaxian"]
    p.write_text("ok OW K EY\nbad B XX D\n")
    with pytest.raises(BadInput, match="XX") as e:
        read_pronunciations(p)
    assert e.value.where == "line 2"


def test_audio_much_shorter_than_video():
    check_audio_covers_video(2.0, 2.1, "a.wav")
    with pytest.raises(BadInput, match="0.50 s but the video is 2.00 s"):
        check_audio_covers_video(0.5, 2.0, "a.wav")


def test_align_project_skips_bad_recordings_and_keeps_the_project(tmp_path):
    from core.alignment.project import align_project, pending_recordings
    from core.model import Recording
    from core.store import Project
    _wav(tmp_path / "short.wav", np.random.default_rng(1).standard_normal(4000) * 0.1)
    with Project.create(tmp_path / "p.vlab") as p:
        p.add_recording(Recording("r1", audio="short.wav", fps=25, n_frames=100, duration=4.0,
                                  transcript="hello world"))
        p.add_recording(Recording("r2", audio="missing.wav", transcript="hello"))
        p.add_recording(Recording("r3", audio="short.wav", transcript="zorblaxian"))
        assert len(pending_recordings(p)) == 3
        out = align_project(p)
        assert out["aligned"] == []
        assert "video is 4.00 s" in out["failed"]["r1"]
        assert "missing" in out["failed"]["r2"] or "not found" in out["failed"]["r2"]
        assert "zorblaxian" in out["failed"]["r3"]
        assert all(p.load_alignment(r) is None for r in ("r1", "r2", "r3"))


def test_an_alignment_does_not_depend_on_what_was_aligned_before():
    """Pocketsphinx keeps its cepstral mean between utterances; the aligner resets it, so the
    same audio aligns the same whatever the decoder aligned before (batch order, GUI re-runs).
    Without the reset a muffled recording in between moved a boundary by 17 ms."""
    from scipy.signal import lfilter

    folder = shared_path("corpus", "vtl-speaker-a")
    utts = json.loads((folder / "corpus.json").read_text())["utterances"][1:4]
    previous, first, other = (load_audio_16k(folder / f"{u['id']}.wav") for u in utts)
    align_samples(previous, utts[0]["text"])
    before, _ = align_samples(first, utts[1]["text"])
    muffled = lfilter([0.2] * 5, [1.0], other.astype(float)).astype(np.int16)
    align_samples(muffled, utts[2]["text"])
    after, _ = align_samples(first, utts[1]["text"])
    assert [(p.start, p.label) for p in after.phones] == [(p.start, p.label) for p in before.phones]
