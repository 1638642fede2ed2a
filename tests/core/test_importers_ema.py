"""EMA importers on the real samples in ../shared/realdata: values, labels, and what is reported."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import BadInput
from core.importers import load_channel_map, read_corpus, read_haskins, read_mocha, read_xrmb
from core.importers.channelmap import MAP_DIR
from core.visemes import build_database, triphones

MOCHA = "mocha_timit_fsew0_001"
MOCHA_LABELS = "sil D I s w @ z i: z i f @ r\\ V s sil"
MOCHA_CHANNELS = ("UL_x", "UL_y", "LL_x", "LL_y", "JAW_x", "JAW_y", "TT_x", "TT_y", "TB_x", "TB_y",
                  "TD_x", "TD_y", "V_x", "V_y", "UI_x", "UI_y", "BN_x", "BN_y", "LA")


def test_channel_maps_are_documented_json():
    for name in ("mocha", "haskins", "xrmb"):
        data = json.loads((MAP_DIR / f"{name}.json").read_text())
        assert data["units"] == "mm" and data["axes"] and data["raw_units"]
        cmap = load_channel_map(None, name)
        assert {"UL_y", "LL_y", "JAW_y", "UL_x", "LA"} <= set(cmap.names)
        assert cmap.channels["LA"] == {"minus": ["UL_y", "LL_y"],
                                       "what": "lip aperture UL_y - LL_y (mm)"}


# ------------------------------------------------------------------------------------- MOCHA

def test_mocha_values_labels_and_past_end_report(realdata):
    d = realdata / MOCHA
    utt, problems = read_mocha(d / "fsew0_001.ema", d / "fsew0_001.lab")
    rec, track = utt.recording, utt.features
    assert (rec.id, rec.fps, rec.n_frames, rec.source, rec.audio) == ("fsew0_001", 500.0, 966,
                                                                      "mocha", "fsew0_001.wav")
    assert track.channels == MOCHA_CHANNELS
    assert track.end == pytest.approx(1.93)
    # first frame: ul_y = 494.564819, ll_y = -1845.789062 (1e-5 m) → mm; x is negated (anterior +)
    assert track.channel("UL_y")[0] == pytest.approx(4.94564819)
    assert track.channel("LL_y")[0] == pytest.approx(-18.45789062)
    assert track.channel("UL_x")[0] == pytest.approx(8.14498352)
    assert track.channel("LA")[0] == pytest.approx(23.40353881)
    assert track.channel("JAW_y")[0] == pytest.approx(-20.00491699)
    la = track.channel("LA")
    assert 15.0 < la.min() < 17.0 and 28.0 < la.max() < 29.5      # lips never closer than 15 mm
    # labels → X-SAMPA; "sil breath sil" merged into one silence
    assert " ".join(utt.alignment.labels()) == MOCHA_LABELS
    assert (utt.alignment.phones[0].start, utt.alignment.phones[0].end) == (0.0, 0.35)
    # the labels run 0.27 s past the end of the EMA: reported with file, label and times
    assert problems == ["fsew0_001.lab: label 'sil' at 1.670-2.200 s runs past the end of the EMA "
                        "in fsew0_001.ema (1.930 s) by 0.270 s; segments past the end are left out "
                        "of the database"]
    db, rep = build_database([utt])
    assert rep.skipped_past_end == 2 and rep.skipped_missing_data == 0
    assert len(db) == 14 and [t.centre for t in db.items][-1] == "V"
    assert all(t.times[3] <= 1.93 + 1.5 / 500 for t in db.items)
    assert db.items[0].traj.shape == (19, 10)


def _est_header(n_frames, names, dtype="binary", byte_order="10"):
    lines = ["EST_File Track", f"DataType {dtype}", f"NumFrames {n_frames}",
             f"ByteOrder {byte_order}", f"NumChannels {len(names)}", "NumAuxChannels 0",
             "EqualSpace 1", "BreaksPresent true", "CommentChar ;", ""]
    lines += [f"Channel_{i} {n}" for i, n in enumerate(names)]
    return ("\n".join(lines) + "\nEST_Header_End\n").encode("ascii")


@pytest.mark.parametrize("byte_order, dtype", [("10", "<f4"), ("01", ">f4")])
def test_mocha_est_binary_matches_ascii(tmp_path, realdata, byte_order, dtype):
    d = realdata / MOCHA
    raw = np.loadtxt(d / "fsew0_001.ema")
    names = list(load_channel_map(None, "mocha").columns)
    # shuffle the channel order: the EST header's names decide, not the position
    order = list(range(20))[::-1]
    mat = np.column_stack([raw[:, 0], raw[:, 1], raw[:, 2:][:, order]])
    mat[100, 1] = 0                                        # a break frame → NaN
    ema = tmp_path / "fsew0_001.ema"
    ema.write_bytes(_est_header(len(mat), [names[i] for i in order], byte_order=byte_order)
                    + mat.astype(dtype).tobytes())
    utt, problems = read_mocha(ema, d / "fsew0_001.lab")
    ref, _ = read_mocha(d / "fsew0_001.ema", d / "fsew0_001.lab")
    ok = np.ones(len(mat), bool)
    ok[100] = False
    np.testing.assert_allclose(utt.features.values[ok], ref.features.values[ok], rtol=1e-6, atol=1e-4)
    assert np.isnan(utt.features.values[100]).all()
    assert "fsew0_001.ema: 19 missing samples (break frames) are NaN" in problems[1]
    # EST ascii with the same header works too
    ema.write_bytes(_est_header(len(raw), names, dtype="ascii")
                    + "\n".join(" ".join(f"{v:.6f}" for v in row) for row in raw).encode())
    utt2, _ = read_mocha(ema, d / "fsew0_001.lab")
    np.testing.assert_allclose(utt2.features.values, ref.features.values, atol=1e-6)


def test_mocha_bad_files(tmp_path, realdata):
    d = realdata / MOCHA
    names = list(load_channel_map(None, "mocha").columns)
    ema = tmp_path / "x.ema"
    ema.write_bytes(_est_header(10, names) + np.zeros(10 * 22 - 3, "<f4").tobytes())
    with pytest.raises(BadInput, match=r"binary EMA body holds 217 values; expected 10 frames x 22"):
        read_mocha(ema, d / "fsew0_001.lab")
    ema.write_text("0.0 1 2 3\n0.002 1 2 3\n")
    with pytest.raises(BadInput, match=r"headerless MOCHA EMA has 4 columns; expected 22"):
        read_mocha(ema, d / "fsew0_001.lab")
    ema.write_bytes(b"")
    with pytest.raises(BadInput, match="EMA file is empty"):
        read_mocha(ema, d / "fsew0_001.lab")
    lab = tmp_path / "x.lab"
    lab.write_text("0 0.5 sil\n0.5 0.7 qq\n")
    with pytest.raises(BadInput) as e:
        read_mocha(d / "fsew0_001.ema", lab)
    assert str(e.value).startswith(f"{lab}: labels: unknown MOCHA phone label 'qq' at 0.500-0.700 s")


def test_mocha_folder_imports_through_read_corpus(realdata):
    read = read_corpus(realdata / MOCHA)
    assert [u.recording.id for u in read.utterances] == ["fsew0_001"]
    assert any("label 'sil' at 1.670-2.200 s runs past the end" in p for p in read.problems)


# ----------------------------------------------------------------------------------- Haskins

def test_haskins_arpabet_phones_and_channels(realdata):
    utt, problems = read_haskins(realdata / "haskins_ieee_examples/F01_B01_S01_R01_N.mat")
    rec, track, al = utt.recording, utt.features, utt.alignment
    assert (rec.id, rec.fps, rec.n_frames, rec.source) == ("F01_B01_S01_R01_N", 100.0, 262, "haskins")
    assert rec.transcript == "The birch canoe slid on the smooth planks."
    assert problems == []
    # ARPAbet with stress → X-SAMPA: sp DH AH0 B ER1 CH K AH0 N UW1 ...
    assert " ".join(al.labels()) == ("sil D @ b 3` tS k @ n u: s l I d A: n D @ s m u: D p l { N k "
                                     "s sil")
    d = al.phones[1]
    assert d.label == "D" and d.start == pytest.approx(0.2) and d.end == pytest.approx(0.2399093)
    er = al.phones[4]
    assert er.label == "3`" and er.start == pytest.approx(0.36961451) and er.end == pytest.approx(0.4893424)
    assert [w.label for w in al.words] == ["THE", "BIRCH", "CANOE", "SLID", "ON", "THE", "SMOOTH",
                                           "PLANKS"]
    # channels in mm: UL vertical = MVIEW posZ; the lips are 17.5-35.7 mm apart
    assert track.channel("UL_y")[0] == pytest.approx(5.8436694)
    assert track.channel("UL_x")[0] == pytest.approx(10.166459)
    la = track.channel("LA")
    assert la.min() == pytest.approx(17.5178, abs=1e-3) and la.max() == pytest.approx(35.7009, abs=1e-3)
    assert track.channel("LL_y").min() == pytest.approx(-31.825237, abs=1e-5)
    db, rep = build_database([utt], channels=("UL_y", "LL_y", "JAW_y", "LA"))
    assert len(db) == len(al.phones) == 29 and rep.skipped_past_end == 0
    b = next(t for t in db.items if t.centre == "b")
    # at /b/ the lips close: LA at the centre of the segment is well below its mean
    assert b.traj[3].min() < la.mean() - 3


def test_haskins_interior_pause_becomes_sil(realdata):
    utt, _ = read_haskins(realdata / "haskins_ieee_examples/M01_B01_S01_R01_N.mat")
    labels = utt.alignment.labels()
    assert labels.count("sil") == 3 and labels[22] == "sil"
    assert utt.alignment.phones[22].start == pytest.approx(1.826, abs=1e-3)


def test_haskins_not_a_mat_file(tmp_path):
    p = tmp_path / "x.mat"
    p.write_bytes(b"MATLAB 5.0 garbage" * 4)
    with pytest.raises(BadInput, match="not a readable MATLAB .mat file"):
        read_haskins(p)


# -------------------------------------------------------------------------------------- XRMB

def test_xrmb_missing_samples_are_nan_and_left_out(realdata):
    d = realdata / "xrmb_jw11_tp005"
    text = (d / "jw11_tp005.txy").read_text()
    n_marked = sum(tok == "1000000" for tok in text.split())
    assert n_marked == 96
    utt, problems = read_xrmb(d / "jw11_tp005.txy", d / "jw11_tp005.lab")
    track = utt.features
    assert utt.recording.fps == pytest.approx(145.645, abs=1e-3) and utt.recording.n_frames == 730
    raw_nan = np.isnan(track.values[:, :16]).sum()      # the 16 pellet channels, not LA
    assert raw_nan == n_marked
    bad_frames = np.flatnonzero(np.isnan(track.values).any(axis=1))
    assert bad_frames.tolist() == [0, 1, 2, 3, 4, 5]
    assert np.isfinite(track.values[6:]).all()           # nothing else was touched or filled
    assert track.channel("UL_y")[6] == pytest.approx(float(text.splitlines()[6].split()[2]) / 1000)
    assert any("96 missing samples (value 1000000) in 6 frames are NaN" in p for p in problems)
    assert " ".join(utt.alignment.labels()) == "sil " + " ".join(["s A:"] * 9)
    db, rep = build_database([utt])
    assert rep.skipped_missing_data == 2                 # the two segments over the first 6 frames
    assert len(db) + rep.skipped_missing_data + rep.skipped_past_end == len(utt.alignment.phones)
    t_bad = track.times[bad_frames]
    kept = {t.index for t in db.items}
    for tp in triphones(utt.alignment.phones):
        if tp.times[0] <= t_bad.max():
            assert tp.index not in kept
    for t in db.items:
        assert np.isfinite(t.traj).all()


def test_xrmb_label_past_end_reported(realdata):
    d = realdata / "xrmb_jw11_tp005"
    _, problems = read_xrmb(d / "jw11_tp005.txy")
    assert ("jw11_tp005.lab: label 'a' at 4.722-5.019 s runs past the end of the data in "
            "jw11_tp005.txy (5.005 s) by 0.014 s") in problems[0]
