"""Project operations: all-or-nothing import, database build and info, on small and full corpora."""
from __future__ import annotations

import re

import numpy as np
import pytest
from synth_corpus import first_id, make_corpus, rows_hash, write_media

from core.errors import BadInput
from core.model import CHANNELS, N_POINTS
from core.project_ops import build_database, import_corpus, project_info
from core.sources import load_utterances
from core.store import Project


def _silence_merged_count(tg_path) -> int:
    """Phones of a TextGrid's phones tier after merging adjacent silences, counted independently."""
    labels = re.findall(r'text = "([^"]*)"', tg_path.read_text().split('name = "words"')[0])
    n, prev_sil = 0, False
    for lab in labels:
        sil = lab.strip() in ("", "sil", "sp", "pau", "_", "#", "<p:>", "SIL")
        if not (sil and prev_sil):
            n += 1
        prev_sil = sil
    return n


def test_import_build_and_info_small(tmp_path):
    folder = make_corpus(tmp_path / "c", 3)
    with Project.create(tmp_path / "p.vlab") as proj:
        rep = import_corpus(proj, folder)
        assert rep.n_utterances == 3 and rep.n_with_features == 3 and rep.n_with_markers == 3
        assert rep.problems == []
        uid = first_id(folder)
        u = proj.utterance(uid)
        ref = load_utterances(folder)[0]
        np.testing.assert_array_equal(u.features.values, ref.features.values)
        assert u.alignment.labels() == ref.alignment.labels()
        assert u.recording.fps == 25.0 and u.recording.n_frames == ref.recording.n_frames
        b = build_database(proj)
        assert b.n_trivisemes == b.n_phones == rep.n_phones
        info = project_info(proj)
        assert info["utterances"] == 3 and info["phones"] == rep.n_phones
        assert info["trivisemes"] == rep.n_phones and info["channels"] == list(CHANNELS)
        assert sum(info["coverage"]["phone_counts"].values()) == rep.n_phones
        sub = build_database(proj, channels=["width", "top_y"])
        assert proj.load_viseme_db().channels == ("width", "top_y")
        assert sub.n_trivisemes == b.n_trivisemes
    # load_utterances on the project gives what was imported
    utts = load_utterances(tmp_path / "p.vlab")
    assert sorted(x.recording.id for x in utts) == sorted(x.recording.id for x in load_utterances(folder))


def test_media_paths_are_relative_to_the_project(tmp_path):
    folder = make_corpus(tmp_path / "corpus", 1)
    uid = first_id(folder)
    write_media(folder, uid, ".mp4")             # import probes the media: they must be real
    (tmp_path / "proj").mkdir()
    with Project.create(tmp_path / "proj" / "p.vlab") as proj:
        import_corpus(proj, folder)
        rec = proj.recording(uid)
        assert rec.video == f"../corpus/{uid}.mp4" and rec.audio == f"../corpus/{uid}.wav"
        assert proj.media_path(uid, "video") == (folder / f"{uid}.mp4").resolve()
        assert proj.missing_media() == []


def test_bad_input_leaves_the_project_unchanged(tmp_path):
    good = make_corpus(tmp_path / "good", 2)
    bad = make_corpus(tmp_path / "bad", 3)
    ids = sorted(p.name[:-9] for p in bad.glob("*.TextGrid"))
    csv = bad / f"{ids[2]}.features.csv"
    lines = csv.read_text().splitlines()
    lines[5] = lines[5].replace(",", ",x", 1)
    csv.write_text("\n".join(lines) + "\n")
    path = tmp_path / "p.vlab"
    with Project.create(path) as proj:
        import_corpus(proj, good)
        build_database(proj)
    before = rows_hash(path)
    with Project.open(path) as proj:
        with pytest.raises(BadInput, match=rf"{ids[2]}.features.csv: row 6, column top_y: non-numeric cell .x"):
            import_corpus(proj, bad, replace_existing=True)
        # a clash with existing recordings is refused unless replacing
        with pytest.raises(BadInput, match="already in the project"):
            import_corpus(proj, good)
    assert rows_hash(path) == before
    with Project.open(path) as proj:
        rep = import_corpus(proj, good, replace_existing=True)
        assert len(rep.replaced) == 2 and len(proj.recordings()) == 2


def test_build_database_on_empty_project(tmp_path):
    with Project.create(tmp_path / "p.vlab") as proj:
        with pytest.raises(BadInput, match="the project has no utterances"):
            build_database(proj)
        with pytest.raises(BadInput, match=r"lacks channel\(s\) \['nope'\]"):
            import_corpus(proj, make_corpus(tmp_path / "c", 1))
            build_database(proj, channels=["nope"])


def test_vtl_full_corpus_acceptance(tmp_path, vtl_dir):
    """All 120 utterances; trivisemes == phones after silence merging; 7 × 10 each (speed: benchmarks/bench_import.py)."""
    with Project.create(tmp_path / "vtl.vlab") as proj:
        rep = import_corpus(proj, vtl_dir)
        b = build_database(proj)
        db = proj.load_viseme_db()
        info = project_info(proj)
    assert rep.n_utterances == 120 and rep.n_with_video == 120 and rep.n_with_audio == 120
    expected = sum(_silence_merged_count(p) for p in sorted(vtl_dir.glob("*.TextGrid")))
    assert rep.n_phones == b.n_phones == expected
    assert len(db) == b.n_trivisemes == expected
    assert b.skipped_missing_data == 0 and b.skipped_past_end == 0
    assert db.channels == CHANNELS
    assert all(t.traj.shape == (7, N_POINTS) and np.isfinite(t.traj).all() for t in db.items)
    assert info["utterances"] == 120 and info["trivisemes"] == expected


def test_grid_subset_with_nan(tmp_path, grid_dir):
    """GRID: empty cells (no face) are NaN; their segments are left out and counted."""
    import shutil
    folder = tmp_path / "grid"
    folder.mkdir()
    for uid in ("bbizzn", "bbaf2n", "prii9a"):
        for suf in (".TextGrid", ".features.csv", ".markers.csv"):
            shutil.copyfile(grid_dir / f"{uid}{suf}", folder / f"{uid}{suf}")
    with Project.create(tmp_path / "g.vlab") as proj:
        rep = import_corpus(proj, folder)
        b = build_database(proj)
        u = proj.utterance("bbizzn")
    assert np.isnan(u.features.values[:12]).all()
    assert b.skipped_missing_data > 0
    assert b.n_trivisemes + b.skipped_missing_data + b.skipped_past_end == rep.n_phones


def test_a_failure_while_writing_rolls_the_whole_import_back(tmp_path, monkeypatch):
    folder = make_corpus(tmp_path / "c", 3)
    path = tmp_path / "p.vlab"
    Project.create(path).close()
    before = rows_hash(path)
    with Project.open(path) as proj:
        calls = []
        real = proj.save_features

        def flaky(rec_id, features):
            calls.append(rec_id)
            if len(calls) == 3:
                raise BadInput("disk trouble (simulated)", file=rec_id)
            real(rec_id, features)
        monkeypatch.setattr(proj, "save_features", flaky)
        with pytest.raises(BadInput, match="simulated"):
            import_corpus(proj, folder)
        assert proj.recordings() == []
    assert len(calls) == 3 and rows_hash(path) == before


def test_load_utterances_bad_path(tmp_path):
    with pytest.raises(BadInput, match="no such project file or corpus folder"):
        load_utterances(tmp_path / "missing")
