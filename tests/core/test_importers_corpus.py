"""read_corpus on small corpus folders: values read, and every kind of bad input rejected clearly."""
from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from synth_corpus import FEATURE_HEADER, first_id, make_corpus, write_media

from core.errors import BadInput
from core.importers import read_corpus
from core.model import CHANNELS, SILENCE
from core.visemes import build_database


def _features_for(folder, uid, end, fps=25.0):
    """A synthetic features.csv for `uid` covering [0, end]."""
    n = int(np.ceil(end * fps)) + 1
    t = np.arange(n) / fps
    rows = [FEATURE_HEADER] + [",".join([f"{x:.4f}"] + [f"{np.sin(x * (k + 1)):.4f}" for k in range(7)])
                               for x in t]
    (folder / f"{uid}.features.csv").write_text("\n".join(rows) + "\n")


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, count))


def test_small_corpus_values(tmp_path):
    folder = make_corpus(tmp_path / "c", 3)
    read = read_corpus(folder)
    assert len(read.utterances) == 3 and read.problems == [] and read.folder == folder
    for u in read.utterances:
        r = u.recording
        assert r.fps == 25.0 and r.source == "corpus"
        assert r.n_frames == len(u.features.times) == len(u.markers.times)
        assert r.duration == pytest.approx(r.n_frames / 25.0)
        assert u.features.channels == CHANNELS
        assert u.alignment.phones[0].label == SILENCE
        assert r.video is None and r.audio is None
        # phones tile the TextGrid, and no two silences are adjacent after merging
        ph = u.alignment.phones
        assert all(a.end == pytest.approx(b.start) for a, b in zip(ph, ph[1:]))
        assert not any(a.label == b.label == SILENCE for a, b in zip(ph, ph[1:]))


def test_vtl_utterance_exact_values(tmp_path, vtl_dir):
    folder = make_corpus(tmp_path / "c", 1)
    shutil.copyfile(vtl_dir / "corpus.json", folder / "corpus.json")
    shutil.copyfile(vtl_dir / "A_s1_0000.mp4", folder / "A_s1_0000.mp4")   # media are probed
    shutil.copyfile(vtl_dir / "A_s1_0000.wav", folder / "A_s1_0000.wav")   # (header, 1st frame)
    u = read_corpus(folder).utterances[0]
    r = u.recording
    assert (r.id, r.video, r.audio, r.n_frames, r.fps) == ("A_s1_0000", "A_s1_0000.mp4",
                                                           "A_s1_0000.wav", 49, 25.0)
    assert r.duration == pytest.approx(1.96)
    assert r.transcript == "The blue whale is the biggest animal on earth."
    assert r.frame_size == (640, 480)
    ph = u.alignment.phones
    assert [(p.label, p.start, p.end) for p in ph[:3]] == [("sil", 0.0, 0.385), ("D", 0.385, 0.442),
                                                           ("@", 0.442, 0.463)]
    assert " ".join(u.alignment.labels()) == ("sil D @ b l u: w eI l I z D @ b I g I s t { n I m l "
                                              "O: n 3` T sil")
    assert u.features.values[0, 0] == 30.411


def test_features_are_computed_from_markers_when_absent(tmp_path):
    folder = make_corpus(tmp_path / "c", 1)
    uid = first_id(folder)
    with_csv = read_corpus(folder).utterances[0].features
    (folder / f"{uid}.features.csv").unlink()
    computed = read_corpus(folder).utterances[0].features
    assert computed.channels == CHANNELS
    np.testing.assert_allclose(computed.values, with_csv.values, atol=2e-3)


def test_textgrid_without_data_and_files_without_textgrid(tmp_path):
    folder = make_corpus(tmp_path / "c", 2)
    uid = first_id(folder)
    (folder / f"{uid}.features.csv").unlink()
    (folder / f"{uid}.markers.csv").unlink()
    with pytest.raises(BadInput, match=rf"{uid}.TextGrid: utterance '{uid}' has a TextGrid but no"):
        read_corpus(folder)
    (folder / f"{uid}.TextGrid").unlink()
    (folder / "orphan.features.csv").write_text(FEATURE_HEADER + "\n0,1,2,3,4,5,6,7\n")
    read = read_corpus(folder)
    assert len(read.utterances) == 1
    assert read.problems == ["orphan: no orphan.TextGrid; its files were skipped"]


def test_video_only_utterance_is_recorded_with_the_container_frame_count(tmp_path):
    folder = make_corpus(tmp_path / "c", 1)
    uid = first_id(folder)
    for suf in (".features.csv", ".markers.csv"):
        (folder / f"{uid}{suf}").unlink()
    write_media(folder, uid, ".avi", seconds=1.2, audio=False)   # only the first frame is decoded
    u = read_corpus(folder).utterances[0]
    assert u.recording.video == f"{uid}.avi" and u.features is None and u.markers is None
    assert (u.recording.n_frames, u.recording.fps, u.recording.frame_size) == (30, 25.0, (64, 48))
    (folder / f"{uid}.avi").write_bytes(b"\x00" * 64)           # not a video: said at import
    with pytest.raises(BadInput, match=f"{uid}.avi: cannot open as a video"):
        read_corpus(folder)


def test_track_shorter_than_textgrid_names_both_end_times(tmp_path):
    folder = make_corpus(tmp_path / "c", 2)
    uid = first_id(folder)
    csv = folder / f"{uid}.features.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(lines[:21]) + "\n")          # 20 frames: ends at 0.760 s
    (folder / f"{uid}.markers.csv").unlink()
    with pytest.raises(BadInput) as e:
        read_corpus(folder)
    msg = str(e.value)
    assert msg.startswith(f"{csv}: vs {uid}.TextGrid: the feature track ends at 0.760 s but the "
                          "TextGrid has speech up to ")
    speech_end = float(re.search(r"speech up to ([0-9.]+) s", msg).group(1))
    assert speech_end > 0.76 + 1.5 / 25
    # with strict=False the bad utterance is skipped, the others are read
    read = read_corpus(folder, strict=False)
    assert len(read.utterances) == 1 and read.problems[0].startswith("error: ")


def test_track_within_one_and_a_half_frames_is_fine(tmp_path):
    folder = make_corpus(tmp_path / "c", 1)
    uid = first_id(folder)
    u = read_corpus(folder).utterances[0]
    speech_end = max(p.end for p in u.alignment.phones if p.label != SILENCE)
    keep = int(np.floor(speech_end * 25 - 1.4)) + 1        # last frame 1.4 frames before speech end
    csv = folder / f"{uid}.features.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:keep + 1]) + "\n")
    (folder / f"{uid}.markers.csv").unlink()
    read = read_corpus(folder)
    assert read.utterances[0].recording.n_frames == keep


def test_unknown_label_named_with_time_and_suggestion(tmp_path):
    folder = make_corpus(tmp_path / "c", 2)
    uid = first_id(folder)
    tg = folder / f"{uid}.TextGrid"
    u = read_corpus(folder).utterances[0]
    target = u.alignment.phones[1]
    _edit(tg, f'text = "{target.label}"', 'text = "Qx"')
    with pytest.raises(BadInput) as e:
        read_corpus(folder)
    msg = str(e.value)
    assert msg.startswith(f"{tg}: tier phones at {target.start:.3f} s: unknown X-SAMPA phone label 'Qx' at "
                          f"{target.start:.3f}-{target.end:.3f} s (nearest known label: ")


def test_overlapping_intervals_rejected(tmp_path):
    folder = make_corpus(tmp_path / "c", 1)
    uid = first_id(folder)
    tg = folder / f"{uid}.TextGrid"
    u = read_corpus(folder).utterances[0]
    p1, p2 = u.alignment.phones[1], u.alignment.phones[2]
    # the second phone now starts 20 ms before the first ends
    text = tg.read_text()
    k = text.index(f"xmin = {p2.start:g}", text.index(f'text = "{p1.label}"'))
    tg.write_text(text[:k] + f"xmin = {p2.start - 0.02:.3f}" + text[k + len(f'xmin = {p2.start:g}'):])
    with pytest.raises(BadInput) as e:
        read_corpus(folder)
    assert f"{p2.label!r} starts at {p2.start - 0.02:.3f} s, before {p1.label!r} ends at " \
           f"{p1.end:.3f} s" in str(e.value)
    assert str(tg) in str(e.value)


@pytest.mark.parametrize("content, message", [
    (b"", "the file is empty, not a TextGrid"),
    (bytes(range(256)) * 4, "this is a binary file, not a TextGrid"),
])
def test_empty_and_binary_textgrids(tmp_path, content, message):
    folder = make_corpus(tmp_path / "c", 2)
    tg = folder / f"{first_id(folder)}.TextGrid"
    tg.write_bytes(content)
    with pytest.raises(BadInput) as e:
        read_corpus(folder)
    assert str(e.value).startswith(f"{tg}: {message}")
    assert "1 of 2" not in str(e.value)


def test_several_bad_utterances_are_all_counted(tmp_path):
    folder = make_corpus(tmp_path / "c", 3)
    tgs = sorted(folder.glob("*.TextGrid"))
    for tg in tgs[:2]:
        tg.write_bytes(b"")
    with pytest.raises(BadInput, match=r"\[2 of 3 utterances have errors; also: .*empty"):
        read_corpus(folder)


def test_not_a_folder(tmp_path):
    with pytest.raises(BadInput, match="corpus folder not found"):
        read_corpus(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BadInput, match="no utterances found"):
        read_corpus(tmp_path / "empty")


# --------------------------------------------------------- real third-party TextGrids via read_corpus

def _one_utterance_corpus(tmp_path, src, uid="utt"):
    from core.textgrid_io import read_textgrid
    folder = tmp_path / "real"
    folder.mkdir()
    shutil.copyfile(src, folder / f"{uid}.TextGrid")
    _features_for(folder, uid, read_textgrid(src).xmax)
    return folder


def test_praatio_ipa_short_format_imports(tmp_path, realdata):
    folder = _one_utterance_corpus(tmp_path, realdata / "praatio_examples/examples_files/mary.TextGrid")
    u = read_corpus(folder, phone_tier="phone", alphabet="ipa").utterances[0]
    labs = [(p.label, round(p.start, 3), round(p.end, 3)) for p in u.alignment.phones]
    assert labs[:5] == [("sil", 0.0, 0.315), ("m", 0.315, 0.385), ("@", 0.385, 0.491),
                        ("r\\", 0.491, 0.569), ("i", 0.569, 0.676)]
    assert len(labs) == 16
    db, rep = build_database([u])
    assert len(db) == 16 and rep.skipped_past_end == 0


def test_praatio_negative_zero_times_import(tmp_path, realdata):
    src = realdata / "praatio_examples/tests_files/mary_longfile_with_negative_zero.TextGrid"
    raw = src.read_bytes()
    assert raw.startswith(b"\xfe\xff") and "= -0" in raw.decode("utf-16")   # UTF-16 BE, BOM, "-0"
    folder = _one_utterance_corpus(tmp_path, src)
    u = read_corpus(folder, phone_tier="phone", alphabet="ipa").utterances[0]
    assert u.alignment.phones[0].start == 0.0 and u.alignment.xmin == 0.0
    assert len(u.alignment.phones) == 16


def test_praatio_duplicate_tier_names_fail_exactly(tmp_path, realdata):
    src = realdata / "praatio_examples/tests_files/all_tiers_have_the_same_name.TextGrid"
    folder = _one_utterance_corpus(tmp_path, src)
    with pytest.raises(BadInput) as e:
        read_corpus(folder, phone_tier="Mary")
    assert str(e.value) == (f"{folder / 'utt.TextGrid'}: tier Mary: 3 tiers are named 'Mary', so "
                            "the phone tier is ambiguous (hint: rename the tiers in Praat so that "
                            "each name is unique)")


def test_emur_phonetic_tier(tmp_path, realdata):
    folder = _one_utterance_corpus(tmp_path, realdata / "emuR_ae_demo/msajc003.TextGrid")
    u = read_corpus(folder, phone_tier="Phonetic", alphabet="sampa").utterances[0]
    labs = [(p.label, round(p.start, 3)) for p in u.alignment.phones]
    assert labs[:8] == [("sil", 0.0), ("V", 0.187), ("m", 0.257), ("V", 0.34), ("N", 0.427),
                        ("s", 0.483), ("t", 0.567), ("3:", 0.674)]
    # the aspiration 'H' (0.597-0.674) was merged into the preceding t
    assert u.alignment.phones[6].end == pytest.approx(0.674, abs=1e-3)
    # read as X-SAMPA, the SAMPA-style labels are errors naming the first label and its time
    with pytest.raises(BadInput) as e:
        read_corpus(folder, phone_tier="Phonetic")
    assert str(e.value).startswith(
        f"{folder / 'utt.TextGrid'}: tier Phonetic at 0.597 s: unknown X-SAMPA phone label 'H' at "
        "0.597-0.674 s (nearest known label: 'h') (and 4 more: ")
