"""Face rendering: MP4 streams and duration, frames that follow the trajectory, atomic output."""
from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from core.errors import BadInput
from core.model import CHANNELS, FeatureTrack
from core.render import (ChannelFace, RestGeometry, probe, read_frames, render_channels_video)
from render_helpers import make_track

def test_mp4_has_video_and_audio_of_the_right_duration(tmp_path):
    wav = tmp_path / "a.wav"
    sf.write(wav, np.zeros(int(16000 * 2.5), dtype=np.float32), 16000)
    out = render_channels_video(make_track(2.0), tmp_path / "o.mp4", fps=25, audio=wav, title="t")
    info = probe(out)
    assert info["streams"] == ["video", "audio"]
    assert info["video_codec"] == "h264" and info["audio_codec"] == "aac"
    assert (info["width"], info["height"]) == (640, 480)
    assert info["frames"] == 63                       # 0 .. 2.48 s at 25 fps covers the 2.5 s audio
    assert abs(info["audio_duration"] - 2.5) < 0.05
    assert not list(tmp_path.glob(".*part"))


def test_without_audio_the_video_covers_the_track(tmp_path):
    out = render_channels_video(make_track(1.0), tmp_path / "o.mp4", fps=20, size=(320, 240))
    info = probe(out)
    assert info["streams"] == ["video"] and info["frames"] == 21
    assert (info["width"], info["height"]) == (320, 240)


def test_mouth_pixels_change_only_where_the_channel_changes(tmp_path):
    out = render_channels_video(make_track(2.0), tmp_path / "o.mp4", fps=25)
    frames = read_frames(out).astype(np.float32)
    face = ChannelFace(make_track(2.0), (640, 480))
    x0, y0, x1, y1 = face.painter.roi
    mouth = frames[:, y0:y1, x0:x1].mean(axis=3)
    ref = mouth[5]
    diff = np.abs(mouth - ref).mean(axis=(1, 2))
    t = np.arange(len(frames)) / 25
    shut = (t < 0.7) | (t > 1.3)
    open_ = (t > 0.85) & (t < 1.15)
    assert diff[open_].min() > 5 * max(diff[shut].max(), 0.2)
    # and the region outside the mouth does not move at all (head still)
    top = frames[:, : y0 - 4].mean(axis=3)
    assert np.abs(top - top[5]).mean(axis=(1, 2)).max() < 1.0


def test_missing_channel_and_bad_size_are_bad_input(tmp_path):
    tr = make_track(1.0)
    with pytest.raises(BadInput, match="roll"):
        render_channels_video(FeatureTrack(CHANNELS[:6], tr.times, tr.values[:, :6]),
                              tmp_path / "o.mp4")
    with pytest.raises(BadInput, match="even"):
        render_channels_video(tr, tmp_path / "o.mp4", size=(641, 480))
    assert not (tmp_path / "o.mp4").exists()


def test_rest_geometry_from_channels_sets_the_scale():
    rest = RestGeometry.from_channels(make_track(1.0))
    assert rest.px_per_mm == pytest.approx(82.0 / 52.0)


def test_side_by_side_has_one_panel_per_source_and_each_face_follows_its_track(tmp_path):
    from core.model import Interval
    from core.render import Mp4Writer, render_side_by_side
    from core.render.sidebyside import STRIP_H, TITLE_H
    vid = tmp_path / "rec.mp4"
    w = Mp4Writer(vid, (64, 48), 25)
    for k in range(50):
        w.write(np.full((48, 64, 3), 5 * k, np.uint8))       # the recording brightens
    w.close()
    measured = make_track(2.0, open_at=(0.4, 0.8))
    model_a = make_track(2.0, open_at=(1.2, 1.6))
    phones = [Interval(0.0, 0.4, "sil"), Interval(0.4, 0.8, "A:"), Interval(0.8, 2.0, "sil")]
    out = render_side_by_side(tmp_path / "sbs.mp4", phones=phones, measured=measured,
                              synthesised=[("A", model_a), ("same", measured)], video=vid,
                              fps=25, panel_size=(160, 120))
    info = probe(out)
    assert (info["width"], info["height"]) == (4 * 160, TITLE_H + 120 + STRIP_H)
    f = read_frames(out).astype(np.float32)
    mid = slice(TITLE_H + 50, TITLE_H + 100)

    def motion(i):   # per frame, change of panel i's lower half against frame 0
        return np.abs(f[:, mid, i * 160:(i + 1) * 160] - f[0, mid, i * 160:(i + 1) * 160]).mean(axis=(1, 2, 3))
    rec, meas, a, same = (motion(i) for i in range(4))
    assert rec[45] > 100                                  # the recording's frames are shown
    assert meas[15] > 2 * max(meas[35], 0.3) and a[35] > 2 * max(a[15], 0.3)
    np.testing.assert_allclose(same, meas, atol=0.6)      # same track, same face
    strip = f[:, TITLE_H + 120:]
    assert np.abs(strip[15] - strip[35]).mean() > 1       # the phone strip scrolls


def test_any_channel_set_holding_the_seven_drives_the_face(tmp_path):
    tr = make_track(1.0, open_at=(0.4, 0.6))
    order = [6, 2, 0, 5, 1, 4, 3]
    extra = np.linspace(0, 1, len(tr.times))[:, None]
    shuffled = FeatureTrack(("UL_y",) + tuple(CHANNELS[i] for i in order), tr.times,
                            np.hstack([extra, tr.values[:, order]]))
    a = ChannelFace(tr, (320, 240)).frames(np.array([0.5]))
    b = ChannelFace(shuffled, (320, 240)).frames(np.array([0.5]))
    np.testing.assert_array_equal(next(a), next(b))


def test_marker_track_drives_the_same_face_as_its_channels(tmp_path):
    from core.features import features_from_markers
    from core.model import MARKERS, MarkerTrack, PointStatus
    from core.render import MarkerFace, render_markers_video
    t = np.arange(26) / 25
    rel = {"nose": (0, 0), "chin": (0, 82), "top": (0, 29), "bottom": (0, 42), "left": (-37, 35),
           "right": (36, 35)}
    xy = np.array([[(320 + rel[m][0], 200 + rel[m][1]) for m in MARKERS] for _ in t], float)
    xy[10:16, 3, 1] += 12                                        # the lower lip drops
    xy[10:16, 1, 1] += 8
    xy += np.array([3.0, -2.0]) * t[:, None, None]                # head motion drops out
    mt = MarkerTrack(MARKERS, t, xy, np.full((26, 6), PointStatus.AUTO, np.int8),
                     np.ones((26, 6), np.float32))
    out = render_markers_video(mt, tmp_path / "m.mp4", size=(320, 240), show_markers=False)
    frames = read_frames(out).astype(float)
    face = MarkerFace(mt, (320, 240), show_markers=False)
    x0, y0, x1, y1 = face.painter.roi
    d = np.abs(frames[:, y0:y1, x0:x1] - frames[0, y0:y1, x0:x1]).mean(axis=(1, 2, 3))
    assert d[12] > 5 * max(d[5], 0.2) and d[20] < 0.6 * d[12]
    via_channels = ChannelFace(features_from_markers(mt), (320, 240),
                               rest=RestGeometry.from_markers(mt))
    mk = next(face.frames(np.array([0.48]))).astype(float)
    ch = next(via_channels.frames(np.array([0.48]))).astype(float)
    assert np.abs(mk - ch).mean() < 0.5
