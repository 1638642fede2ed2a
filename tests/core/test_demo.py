"""The demo corpus generator: determinism, markers = video, lip closure, tiers, features, audio."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.demo import generate_corpus, render_video
from core.demo.coarticulation import articulate
from core.demo.face import FaceGeometry
from core.demo.speech import Lexicon, espeak_available, espeak_phonemes, match_events, speak
from core.errors import BadInput
from core.features import features_from_markers
from core.importers.csvio import read_features_csv, read_markers_csv
from core.model import MARKERS, Interval
from core.textgrid_io import read_alignment, validate_textgrid

THRESHOLD = 215  # markers are white (~250); teeth, eyes and skin stay well below


def _ids(folder: Path) -> list[str]:
    return [u["id"] for u in json.loads((folder / "corpus.json").read_text())["utterances"]]


def _event_frames(folder: Path, uid: str) -> set[int]:
    ev = json.loads((folder / f"{uid}.events.json").read_text())
    return {f for e in ev["occlusions"] + ev["flicker"] for f in e["frames"]}


def _blob_centres(gray: np.ndarray, expected: np.ndarray, radius: float) -> np.ndarray:
    """Intensity-weighted centre of the bright blob nearest each expected position (NaN if none)."""
    n, labels, _, _ = cv2.connectedComponentsWithStats((gray > THRESHOLD).astype(np.uint8), 8)
    w = np.clip(gray.astype(np.float64) - THRESHOLD, 0, None)
    out = np.full(expected.shape, np.nan)
    win = int(np.ceil(radius)) + 2
    for j, (x, y) in enumerate(expected):
        xi, yi = int(round(x)), int(round(y))
        patch = labels[yi - win:yi + win + 1, xi - win:xi + win + 1]
        ids = patch[patch > 0]
        if ids.size == 0:
            continue
        lab = np.bincount(ids).argmax()
        ys, xs = np.nonzero(labels == lab)
        ww = w[ys, xs]
        out[j] = [(ww * xs).sum() / ww.sum(), (ww * ys).sum() / ww.sum()]
    return out


def _video_errors(folder: Path, uid: str, ext: str, frames=None) -> tuple[np.ndarray, list[int]]:
    truth = read_markers_csv(folder / f"{uid}.markers.csv")
    skip = _event_frames(folder, uid)
    cap = cv2.VideoCapture(str(folder / f"{uid}{ext}"))
    errs, counts, k = [], [], 0
    geo = None
    while True:
        ok, img = cap.read()
        if not ok:
            break
        if geo is None:
            geo = FaceGeometry.for_size((img.shape[1], img.shape[0]))
        if k not in skip and (frames is None or k in frames):
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            c = _blob_centres(gray, truth.xy[k], geo.marker_radius)
            errs.append(np.hypot(*(c - truth.xy[k]).T))
            counts.append(cv2.connectedComponents((gray > THRESHOLD).astype(np.uint8))[0] - 1)
        k += 1
    cap.release()
    assert k == truth.n_frames, "video and markers.csv have different frame counts"
    return np.array(errs), counts


# ---------------------------------------------------------------------------------------------

def test_same_seed_same_files_other_seed_differs(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for d, seed in ((a, 5), (b, 5), (c, 6)):
        generate_corpus(d, n_utterances=2, seed=seed, size=(320, 240))
    for uid in _ids(a):
        for suffix in (".markers.csv", ".features.csv", ".TextGrid", ".events.json"):
            assert (a / f"{uid}{suffix}").read_bytes() == (b / f"{uid}{suffix}").read_bytes()
    assert (a / "demo_0000.markers.csv").read_bytes() != (c / "demo_0000.markers.csv").read_bytes()
    # utterance k depends only on (seed, k): a longer corpus starts with the same utterances
    d = tmp_path / "d"
    generate_corpus(d, n_utterances=1, seed=5, size=(320, 240))
    assert (d / "demo_0000.markers.csv").read_bytes() == (a / "demo_0000.markers.csv").read_bytes()


def test_markers_csv_is_where_the_video_draws_them(demo_corpus):
    ids = _ids(demo_corpus)
    for uid in ids[:3]:
        errs, counts = _video_errors(demo_corpus, uid, ".avi")
        assert errs.size and np.isfinite(errs).all(), "a marker was not found in the video"
        assert errs.max() < 0.5, f"{uid}: marker off by {errs.max():.2f} px"
        assert np.median(errs) < 0.2
        # exactly six bright blobs: teeth and eyes are not mistaken for markers
        assert set(counts) == {6}


def test_occlusion_hides_the_marker(tmp_path):
    out = tmp_path / "occ"
    generate_corpus(out, n_utterances=1, seed=0, size=(320, 240), with_audio=False)
    truth = read_markers_csv(out / "demo_0000.markers.csv")
    ev = {"occlusions": [{"marker": "chin", "frames": [3, 4], "angle": 0.0}], "flicker": []}
    info = render_video(truth.xy, (320, 240), 25, tmp_path / "v.avi", "MJPG", 0, ev)
    assert info["frames_written"] == truth.n_frames
    cap = cv2.VideoCapture(str(tmp_path / "v.avi"))
    frames = [cap.read()[1] for _ in range(5)]
    j = MARKERS.index("chin")
    for k, img in enumerate(frames):
        x, y = np.round(truth.xy[k, j]).astype(int)
        bright = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)[y, x] > THRESHOLD
        assert bright == (k not in (3, 4))


def test_bilabials_close_the_lips_and_open_vowels_open_them(demo_corpus):
    geo = FaceGeometry.for_size((640, 480))
    closed = geo.closed_gap * geo.px_per_mm
    bil, open_v = [], []
    for uid in _ids(demo_corpus):
        m = read_markers_csv(demo_corpus / f"{uid}.markers.csv")
        gap = m.xy[:, MARKERS.index("bottom"), 1] - m.xy[:, MARKERS.index("top"), 1]
        al = read_alignment(demo_corpus / f"{uid}.TextGrid")
        for p in al.phones:
            mid = (m.times >= p.start + 0.2 * p.duration) & (m.times <= p.end - 0.2 * p.duration)
            if p.label in ("p", "b", "m"):
                bil.extend(gap[mid])
            elif p.label in ("A:", "{", "aI", "aU"):
                open_v.extend(gap[mid])
    assert len(bil) >= 3 and len(open_v) >= 3
    assert max(bil) < closed + 1.0, "lips not closed during a bilabial"
    assert np.median(open_v) > closed + 6.0 and min(open_v) > closed + 3.0


def test_articulation_model_closes_for_b_and_rounds_for_u():
    phones = [Interval(0.0, 0.3, "sil"), Interval(0.3, 0.45, "A:"), Interval(0.45, 0.53, "b"),
              Interval(0.53, 0.68, "A:"), Interval(0.68, 0.78, "w"), Interval(0.78, 0.93, "u:"),
              Interval(0.93, 1.2, "sil")]
    t = np.array([0.375, 0.49, 0.605, 0.855])
    a = articulate(phones, t)
    jaw, ap, prot, spread = a.T
    assert ap[1] == pytest.approx(0.0, abs=1e-9)          # lips shut in the middle of /b/
    assert ap[0] > 8.0 and ap[2] > 8.0                     # wide open for /A:/
    assert prot[3] > 0.8 and prot[0] < 0.2                 # /u:/ rounded, /A:/ not
    assert jaw[0] > jaw[3]
    # coarticulation: /b/ between open vowels keeps the jaw lower than /b/ after silence
    b_after_sil = articulate([Interval(0, 0.3, "sil"), Interval(0.3, 0.38, "b"),
                              Interval(0.38, 0.6, "sil")], np.array([0.34]))
    assert jaw[1] > b_after_sil[0, 0] + 1.0


def test_textgrids_are_valid_contiguous_and_match_the_track(demo_corpus):
    from core.phonetics import Inventory
    inv = Inventory.default()
    meta = json.loads((demo_corpus / "corpus.json").read_text())
    for entry in meta["utterances"]:
        uid = entry["id"]
        tg = demo_corpus / f"{uid}.TextGrid"
        assert [p for p in validate_textgrid(tg) if p.severity == "error"] == []
        al = read_alignment(tg)
        ph = al.phones
        assert ph[0].start == 0.0 and ph[0].label == "sil" and ph[-1].label == "sil"
        assert ph[-1].end == pytest.approx(al.xmax)
        assert all(a.end == pytest.approx(b.start, abs=1e-9) for a, b in zip(ph, ph[1:]))
        assert all(p.duration > 0 for p in ph)
        assert all(inv.is_known(p.label) for p in ph)
        assert " ".join(al.labels()) == entry["phones"]
        bounds = {round(p.start, 6) for p in ph} | {round(ph[-1].end, 6)}
        assert al.words[0].start == 0.0 and al.words[-1].end == pytest.approx(al.xmax)
        for w in al.words:
            assert round(w.start, 6) in bounds and round(w.end, 6) in bounds
        words = [w.label for w in al.words if w.label != "sil"]
        assert " ".join(words) == entry["text"].lower().replace(",", "").rstrip(".")
        m = read_markers_csv(demo_corpus / f"{uid}.markers.csv")
        assert m.n_frames == entry["n_frames"]
        assert np.allclose(m.times, np.arange(m.n_frames) / 25.0)
        assert m.times[-1] <= al.xmax + 1e-9 and al.xmax - m.times[-1] < 1 / 25


def test_features_csv_is_core_features_of_markers_csv(demo_corpus):
    for uid in _ids(demo_corpus):
        m = read_markers_csv(demo_corpus / f"{uid}.markers.csv")
        f = read_features_csv(demo_corpus / f"{uid}.features.csv")
        ref = features_from_markers(m)
        assert f.channels == ref.channels
        assert np.allclose(f.times, ref.times)
        assert np.abs(f.values - ref.values).max() <= 6e-4


def test_header_and_formats_match_the_shared_corpus(demo_corpus, vtl_dir):
    for suffix in (".markers.csv", ".features.csv"):
        ours = (demo_corpus / f"demo_0000{suffix}").read_text().splitlines()[:2]
        theirs = (vtl_dir / f"A_s1_0000{suffix}").read_text().splitlines()[:2]
        assert ours[0] == theirs[0]
        assert [len(c.split(".")[-1]) for c in ours[1].split(",")] == \
               [len(c.split(".")[-1]) for c in theirs[1].split(",")]
    ours = json.loads((demo_corpus / "demo_0000.events.json").read_text())
    theirs = json.loads((vtl_dir / "A_s1_0000.events.json").read_text())
    assert set(ours) == set(theirs)


def test_the_importer_reads_the_demo_corpus(demo_corpus):
    from core.importers.corpus import read_corpus
    read = read_corpus(demo_corpus, strict=True)
    assert len(read.utterances) == 6
    for u in read.utterances:
        assert u.recording.video and u.recording.video.endswith(".avi")
        assert u.features is not None and u.markers is not None
        assert u.recording.frame_size == (640, 480)


def test_720p_mp4v(tmp_path):
    out = tmp_path / "hd"
    ids = generate_corpus(out, n_utterances=1, seed=2, size=(1280, 720), codec="mp4v",
                          with_audio=False)
    uid = ids[0]
    assert (out / f"{uid}.mp4").exists() and not (out / f"{uid}.avi").exists()
    assert not (out / f"{uid}.wav").exists()
    cap = cv2.VideoCapture(str(out / f"{uid}.mp4"))
    ok, img = cap.read()
    assert ok and img.shape == (720, 1280, 3)
    cap.release()
    errs, counts = _video_errors(out, uid, ".mp4", frames=set(range(0, 200, 7)))
    assert errs.max() < 0.5 and set(counts) == {6}
    meta = json.loads((out / "corpus.json").read_text())
    assert meta["frame_size"] == [1280, 720] and meta["marker_radius_px"] == pytest.approx(5.0)
    # the face scales with the image: the 720p mouth is 1.5x the 480p one
    m = read_markers_csv(out / f"{uid}.markers.csv")
    width = np.hypot(*(m.xy[:, MARKERS.index("right")] - m.xy[:, MARKERS.index("left")]).T)
    assert 95 < np.median(width) < 130


@pytest.mark.skipif(not espeak_available(), reason="espeak-ng is not installed")
def test_audio_agrees_with_the_textgrid(demo_corpus):
    import soundfile as sf
    meta = json.loads((demo_corpus / "corpus.json").read_text())
    assert meta["audio"].startswith("espeak-ng")
    for entry in meta["utterances"][:3]:
        uid = entry["id"]
        assert entry["timing"] == "espeak-ng" and entry["audio"] == f"{uid}.wav"
        wav, rate = sf.read(demo_corpus / f"{uid}.wav", dtype="int16")
        info = sf.info(demo_corpus / f"{uid}.wav")
        assert rate == 16000 and wav.ndim == 1 and info.subtype == "PCM_16"
        al = read_alignment(demo_corpus / f"{uid}.TextGrid")
        assert len(wav) == pytest.approx(al.xmax * rate, abs=2)
        x = wav.astype(np.float64)

        def rms(a: float, b: float) -> float:
            seg = x[int(a * rate):int(b * rate)]
            return float(np.sqrt(np.mean(seg ** 2))) if seg.size else 0.0

        lead, trail = al.phones[0], al.phones[-1]
        speech = rms(al.phones[1].start, al.phones[-2].end)
        assert rms(lead.start, lead.end) < 1e-3 * speech
        assert rms(trail.start + 0.01, trail.end) < 1e-3 * speech
        vowels = [p for p in al.phones if p.label in ("A:", "{", "i:", "u:", "eI", "aI", "oU", "O:")]
        if vowels:
            assert min(rms(v.start, v.end) for v in vowels) > 0.2 * speech


@pytest.mark.skipif(not espeak_available(), reason="espeak-ng is not installed")
def test_espeak_speaks_every_lexicon_entry_as_written():
    entries = [tuple(words) for e in Lexicon.default().classes.values() for words in e]
    _, spoken = speak([espeak_phonemes(words) for words in entries])
    for words, (_, events) in zip(entries, spoken):
        expected = [p for w in words for p in w.phones]
        marks = match_events(expected, events)
        assert marks is not None, f"espeak-ng does not say {[w.text for w in words]} as written"
        assert all(b > a for a, b in zip(marks, marks[1:]))


def test_without_audio_the_duration_model_times_the_phones(tmp_path):
    out = tmp_path / "quiet"
    generate_corpus(out, n_utterances=2, seed=1, size=(320, 240), with_audio=False)
    meta = json.loads((out / "corpus.json").read_text())
    assert not list(out.glob("*.wav"))
    assert {u["timing"] for u in meta["utterances"]} == {"duration-model"}
    al = read_alignment(out / "demo_0000.TextGrid")
    durs = [p.duration for p in al.phones if p.label != "sil"]
    assert min(durs) >= 0.03 and 0.04 < np.median(durs) < 0.15


def test_stale_files_of_a_previous_demo_run_are_removed(tmp_path):
    out = tmp_path / "c"
    generate_corpus(out, n_utterances=2, seed=0, size=(320, 240), with_audio=False)
    mine = out / "notes.txt"
    mine.write_text("mine")
    generate_corpus(out, n_utterances=1, seed=0, size=(320, 240), with_audio=False)
    assert not list(out.glob("demo_0001.*"))
    assert (out / "demo_0000.TextGrid").exists() and mine.read_text() == "mine"


def test_bad_arguments_raise_bad_input(tmp_path):
    with pytest.raises(BadInput, match="codec"):
        generate_corpus(tmp_path / "x", n_utterances=1, codec="H264")
    with pytest.raises(BadInput, match="size"):
        generate_corpus(tmp_path / "x", n_utterances=1, size=(100, 50))
    with pytest.raises(BadInput, match="utterances"):
        generate_corpus(tmp_path / "x", n_utterances=0)
    with pytest.raises(BadInput, match="shape"):
        render_video(np.zeros((3, 5, 2)), (320, 240), 25, tmp_path / "v.avi")
    assert not (tmp_path / "x").exists()
