"""Text → timed X-SAMPA phones, words and audio with espeak-ng; bad text is a clear error."""
from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from core import tts
from core.errors import BadInput
from core.phonetics import Inventory

needs_espeak = pytest.mark.skipif(not tts.espeak_available(),
                                  reason="needs espeak-ng (Debian package espeak-ng)")


@needs_espeak
def test_phones_are_known_contiguous_and_cover_the_audio(tmp_path):
    s = tts.synthesise_text("Bob will place the blue pin, now.")
    inv = Inventory.default()
    assert all(inv.is_known(p.label) for p in s.phones)
    assert s.phones[0].label == "sil" and s.phones[0].end == pytest.approx(0.3, abs=1e-3)
    assert s.phones[-1].label == "sil" and s.phones[-1].end == pytest.approx(s.duration)
    for a, b in zip(s.phones, s.phones[1:]):
        assert a.end == pytest.approx(b.start) and b.end > b.start
    labels = [p.label for p in s.phones if p.label != "sil"]
    assert labels[:3] == ["b", "A:", "b"] and "eI" in labels
    assert [w.label for w in s.words if w.label != "sil"] == ["bob", "will", "place", "the",
                                                                "blue", "pin", "now"]
    assert any(p.label == "sil" and p.duration > 0.05 for p in s.phones[1:-1])   # the comma
    # the audio is speech where the phones are, silence in the lead
    lead = s.audio[: int(0.25 * s.rate)]
    assert np.abs(lead).max() == 0 and np.abs(s.audio).max() > 10000
    out = tts.write_wav(s, tmp_path / "s.wav")
    back, rate = sf.read(out, dtype="int16")
    assert rate == s.rate and np.array_equal(back, s.audio)


@needs_espeak
def test_stop_boundaries_sit_at_the_closure_and_release():
    s = tts.synthesise_text("a bob")
    b = next(p for p in s.phones if p.label == "b")
    t, db = tts._envelope(s.audio, s.rate)
    inside = db[(t > b.start + 0.01) & (t < b.end - 0.01)]
    after = db[(t > b.end + 0.005) & (t < b.end + 0.05)]
    assert inside.max() < after.min()            # quieter closure, then the release


@pytest.mark.parametrize("text, words", [("", "empty"), ("   \n", "empty"),
                                         ("... !?", "no words"), ("hello 你好", "你好"),
                                         ("snow ☃ man", "☃")])
def test_bad_text_is_bad_input_naming_the_word(text, words):
    with pytest.raises(BadInput, match=words):
        tts.synthesise_text(text)


def test_missing_espeak_says_how_to_install(monkeypatch):
    monkeypatch.setattr(tts, "_AVAILABLE", False)
    with pytest.raises(BadInput) as exc:
        tts.synthesise_text("hello")
    assert "espeak-ng" in str(exc.value) and "apt-get install espeak-ng" in (exc.value.hint or "")


def test_mbrola_only_when_binary_and_voice_exist(monkeypatch, tmp_path):
    monkeypatch.setattr(tts.shutil, "which", lambda name: None)
    assert tts.mbrola_voice("en-us") is None
    monkeypatch.setattr(tts.shutil, "which", lambda name: "/usr/bin/mbrola")
    monkeypatch.setattr(tts, "MBROLA_DIRS", (tmp_path,))
    assert tts.mbrola_voice("en-us") is None
    (tmp_path / "us2").mkdir()
    assert tts.mbrola_voice("en-us") == "mb-us2"


def test_unknown_espeak_phoneme_is_named():
    with pytest.raises(BadInput, match="'Q#'.*'word'"):
        tts.to_xsampa("Q#", "word")
    assert tts.to_xsampa("aI@") == ["aI", "@"] and tts.to_xsampa("r") == ["r\\"]
