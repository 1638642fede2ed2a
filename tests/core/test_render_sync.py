"""Audio–video sync of the rendered MP4, read back as a player would (stream timestamps):
the lips' opening against the acoustic release, within one frame."""
from __future__ import annotations

import numpy as np
import pytest

from core.model import CHANNELS, SILENCE
from core.render import ChannelFace, RestGeometry, render_channels_video

from render_helpers import REST, make_track

FPS = 25.0


def lip_gap(img: np.ndarray, roi, cx: int) -> float:
    """Pixels between the upper and lower lip in the face's centre column (0 = lips shut)."""
    x0, y0, x1, y1 = roi
    col = img[y0:y1, cx - 2:cx + 2].astype(int).mean(axis=1)
    lip = (col[:, 2] - col[:, 1] > 60) & (col[:, 1] < 130)
    rows = np.nonzero(lip)[0]
    return float((~lip[rows.min():rows.max() + 1]).sum()) if len(rows) else 0.0


def decoded(path):
    """(video frame times, frames) and (audio sample times, mono samples), by stream timestamps."""
    import av
    with av.open(str(path)) as c:
        vt, frames = [], []
        for f in c.decode(video=0):
            vt.append(float(f.time))
            frames.append(f.to_ndarray(format="bgr24"))
    with av.open(str(path)) as c:
        at, samples = [], []
        for f in c.decode(audio=0):
            x = f.to_ndarray()[0]
            at.append(float(f.time) + np.arange(len(x)) / f.sample_rate)
            samples.append(x)
    return np.array(vt), frames, np.concatenate(at), np.concatenate(samples)


def opening_time(vt, frames, face: ChannelFace, after: float, before: float) -> float:
    """When the lip gap first crosses half-way from its minimum to its maximum in (after, before)."""
    roi, cx = face.painter.roi, int(round(face.painter.nose[0]))
    gaps = np.array([lip_gap(f, roi, cx) for f in frames])
    m = (vt > after) & (vt < before)
    t, g = vt[m], gaps[m]
    lo_i = int(np.argmin(g))
    hi = g[lo_i:].max()
    half = 0.5 * (g[lo_i] + hi)
    k = lo_i + int(np.nonzero(g[lo_i:] >= half)[0][0])
    return float(t[k - 1] + (half - g[k - 1]) / (g[k] - g[k - 1]) * (t[k] - t[k - 1]))


def test_lips_open_with_the_audio_onset_in_the_muxed_file(tmp_path):
    t_r = 1.013                                   # between frames on purpose
    tr = make_track(2.0, rate=400.0, open_at=(t_r, 9.0), amount=12.0)
    ramp = np.clip((tr.times - (t_r - 0.04)) / 0.08, 0.0, 1.0)  # a 80 ms opening centred on t_r
    for c, k in (("bottom_y", 12.0), ("chin_y", 8.4)):
        tr.values[:, CHANNELS.index(c)] = REST[c] + k * ramp
    sr = 16000
    t = np.arange(int(2.0 * sr)) / sr
    audio = np.where(t >= t_r, 0.5 * np.sin(2 * np.pi * 700 * t), 0.0).astype(np.float32)
    out = render_channels_video(tr, tmp_path / "sync.mp4", fps=FPS, audio=(audio, sr))
    vt, frames, at, x = decoded(out)
    onset = float(at[np.nonzero(np.abs(x) > 0.1)[0][0]])
    opened = opening_time(vt, frames, ChannelFace(tr, (640, 480)), 0.5, 1.6)
    assert abs(onset - t_r) < 0.005                # the audio is not shifted (AAC priming handled)
    assert abs(opened - onset) < 1.0 / FPS         # within one frame...
    assert abs(opened - onset) < 0.012             # ...in fact to about a quarter of a frame


class LipsPredictor:
    """A stand-in model: lips shut on bilabials, open on vowels, at rest elsewhere."""

    channels = CHANNELS

    def predict(self, triphones):
        from core.phonetics import Inventory
        inv = Inventory.default()
        out = np.tile(np.array([REST[c] for c in CHANNELS])[None, :, None], (len(triphones), 1, 10))
        for i, (_, c, _) in enumerate(triphones):
            if c == SILENCE:
                continue
            att = inv.attributes(c)
            d = -3.0 if att.get("bilabial") else 12.0 if att.get("vowel") else 0.0
            out[i, CHANNELS.index("bottom_y")] += d
            out[i, CHANNELS.index("chin_y")] += 0.7 * d
        return out


def release_time(at, x, start: float, end: float) -> float:
    """The acoustic release: the steepest rise of the smoothed energy (dB) in [start, end]."""
    sr = 1.0 / np.median(np.diff(at))
    w = int(0.010 * sr)
    c = np.concatenate([[0.0], np.cumsum(x.astype(np.float64) ** 2)])
    idx = np.arange(0, len(x) - w, max(1, w // 8))
    db = 10 * np.log10((c[idx + w] - c[idx]) / w + 1e-12)
    tt = at[idx] + 0.5 * w / sr
    rise = np.gradient(np.convolve(db, np.ones(5) / 5, mode="same"), tt)
    m = (tt >= start) & (tt <= end)
    return float(tt[m][np.argmax(rise[m])])


def test_spoken_bilabials_open_at_their_acoustic_release(tmp_path):
    """espeak-ng text → phones (stop closures and releases refined) → blend → MP4 with audio.

    Rendered at 100 frames/s so that the opening is measured to 10 ms; the bound is one frame
    at the usual 25 frames/s. Without refine_stops espeak's `b` ends ~45 ms after its release.
    """
    from core import tts
    from core.phonetics import Inventory
    from core.render.say import speak_text, synthesise_track
    if not tts.espeak_available():
        pytest.skip("needs espeak-ng (Debian package espeak-ng)")
    inv = Inventory.default()
    spoken = speak_text("the baby bought a puppy")
    ph = spoken.phones
    pairs = [(ph[i], ph[i + 1]) for i in range(len(ph) - 1)
             if ph[i].label in ("b", "p") and inv.is_vowel(ph[i + 1].label)]
    assert len(pairs) >= 4
    track = synthesise_track(LipsPredictor(), spoken, fps=200.0)
    out = render_channels_video(track, tmp_path / "bab.mp4", fps=100.0,
                                audio=(spoken.audio, spoken.rate))
    vt, frames, at, x = decoded(out)
    face = ChannelFace(track, (640, 480))
    for stop, vowel in pairs:
        release = release_time(at, x, stop.start + 0.02, vowel.start + 0.06)
        opened = opening_time(vt, frames, face, stop.start - 0.02, vowel.end)
        assert abs(opened - release) < 1.0 / FPS, (stop, vowel, opened, release)
        assert abs(vowel.start - release) < 0.02, (stop, vowel, release)
