"""`visemelab import / build-db / info / validate`: exit codes, messages, and untouched projects."""
from __future__ import annotations

import importlib.util
import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import run

_spec = importlib.util.spec_from_file_location(
    "synth_corpus", Path(__file__).resolve().parents[1] / "core" / "synth_corpus.py")
synth = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synth)

REPO = Path(__file__).resolve().parents[2]


def _ids(folder):
    return sorted(p.name[:-len(".TextGrid")] for p in folder.glob("*.TextGrid"))


@pytest.fixture
def project(tmp_path):
    """A project holding one good utterance and its database; returns (path, rows hash)."""
    good = synth.make_corpus(tmp_path / "good", 1)
    path = tmp_path / "p.vlab"
    assert run(["import", str(good), "--project", str(path), "--quiet"]) == 0
    assert run(["build-db", "--project", str(path), "--quiet"]) == 0
    return path


def _bad_corpus(tmp_path):
    """Two utterances (the first is the project's one); the caller breaks the second."""
    folder = synth.make_corpus(tmp_path / "bad", 2)
    return folder, _ids(folder)[1]


def _import_fails(path, folder, capsys, *expected):
    before = synth.rows_hash(path)
    capsys.readouterr()
    code = run(["import", str(folder), "--project", str(path), "--replace", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("error: ")
    for text in expected:
        assert text in err, err
    assert synth.rows_hash(path) == before
    return err


def test_import_build_info_json(tmp_path, capsys):
    folder = synth.make_corpus(tmp_path / "c", 3)
    path = tmp_path / "new.vlab"
    assert run(["import", str(folder), "--project", str(path)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("imported 3 utterances (") and f"into {path}" in out
    assert "100.0% 3/3" in err                            # progress on stderr
    assert run(["build-db", "--project", str(path), "--channels", "top_y,width", "--quiet"]) == 0
    out = capsys.readouterr().out
    n = int(out.split()[1])
    assert out.startswith(f"built {n} trivisemes from 3 utterances ({n} phones)")
    assert run(["info", "--project", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["utterances"], info["phones"], info["trivisemes"]) == (3, n, n)
    assert info["channels"] == ["top_y", "width"] and info["n_channels"] == 2
    assert sum(info["coverage"]["phone_counts"].values()) == n
    assert run(["info", "--project", str(path)]) == 0
    text = capsys.readouterr().out
    assert f"trivisemes   {n}" in text and "channels     2: top_y, width" in text
    assert "coverage" in text


def test_import_failure_into_a_new_project_leaves_no_file(tmp_path, capsys):
    folder, bad = _bad_corpus(tmp_path)
    (folder / f"{bad}.TextGrid").write_bytes(b"")
    path = tmp_path / "fresh.vlab"
    assert run(["import", str(folder), "--project", str(path), "--quiet"]) == 2
    assert "the file is empty, not a TextGrid" in capsys.readouterr().err
    assert not path.exists() and not Path(f"{path}-wal").exists()


@pytest.mark.parametrize("kind", ["empty", "binary", "truncated"])
def test_unreadable_textgrids(tmp_path, capsys, project, kind):
    folder, bad = _bad_corpus(tmp_path)
    tg = folder / f"{bad}.TextGrid"
    if kind == "empty":
        tg.write_bytes(b"")
        expected = "the file is empty, not a TextGrid"
    elif kind == "binary":
        tg.write_bytes(bytes(range(256)) * 8)
        expected = "this is a binary file, not a TextGrid"
    else:
        text = tg.read_text()
        tg.write_text(text[:len(text) // 2])
        expected = "truncated"
    _import_fails(project, folder, capsys, f"{tg}:", expected)


def test_overlapping_intervals(tmp_path, capsys, project):
    folder, bad = _bad_corpus(tmp_path)
    tg = folder / f"{bad}.TextGrid"
    lines = tg.read_text().splitlines()
    # the 3rd interval's xmin moves 10 ms before the 2nd interval's xmax
    idx = [i for i, ln in enumerate(lines) if ln.strip().startswith("intervals [3]")][0] + 1
    old = float(lines[idx].split("=")[1])
    lines[idx] = f"            xmin = {old - 0.01:.3f}"
    tg.write_text("\n".join(lines) + "\n")
    _import_fails(project, folder, capsys, f"{tg}:", f"starts at {old - 0.01:.3f} s, before",
                  f"ends at {old:.3f} s")


def test_unknown_label(tmp_path, capsys, project):
    folder, bad = _bad_corpus(tmp_path)
    tg = folder / f"{bad}.TextGrid"
    text = tg.read_text()
    k = text.index('text = "', text.index("intervals [2]"))
    end = text.index('"', k + 8)
    tg.write_text(text[:k] + 'text = "Zq' + text[end:])
    _import_fails(project, folder, capsys, f"{tg}:", "unknown X-SAMPA phone label 'Zq' at ",
                  "nearest known label")


def test_csv_missing_columns(tmp_path, capsys, project):
    folder, bad = _bad_corpus(tmp_path)
    csv = folder / f"{bad}.features.csv"
    rows = [",".join(ln.split(",")[:-1]) for ln in csv.read_text().splitlines()]
    csv.write_text("\n".join(rows) + "\n")
    _import_fails(project, folder, capsys, f"{csv}: header (row 1): missing column(s) roll")


def test_csv_non_numeric_cell(tmp_path, capsys, project):
    folder, bad = _bad_corpus(tmp_path)
    csv = folder / f"{bad}.markers.csv"
    rows = csv.read_text().splitlines()
    cells = rows[3].split(",")
    cells[6] = "12..5"
    rows[3] = ",".join(cells)
    csv.write_text("\n".join(rows) + "\n")
    _import_fails(project, folder, capsys, f"{csv}: row 4, column top_x: non-numeric cell '12..5'")


def test_track_shorter_than_textgrid(tmp_path, capsys, project):
    folder, bad = _bad_corpus(tmp_path)
    csv = folder / f"{bad}.features.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:21]) + "\n")
    (folder / f"{bad}.markers.csv").unlink()
    _import_fails(project, folder, capsys, f"{csv}: vs {bad}.TextGrid: the feature track ends at "
                  "0.760 s but the TextGrid has speech up to ")


def test_newer_schema_project(tmp_path, capsys, project):
    con = sqlite3.connect(project)
    con.execute("PRAGMA user_version = 999")
    con.commit()
    con.close()
    before = synth.file_hash(project)
    folder = synth.make_corpus(tmp_path / "c", 1)
    for argv in (["import", str(folder), "--project", str(project), "--quiet"],
                 ["build-db", "--project", str(project), "--quiet"],
                 ["info", "--project", str(project)]):
        assert run(argv) == 2
        err = capsys.readouterr().err
        assert f"error: {project.resolve()}: was made by a newer VisemeLab (schema 999" in err
    assert synth.file_hash(project) == before


def test_not_a_project_and_missing_things(tmp_path, capsys):
    junk = tmp_path / "junk.vlab"
    junk.write_text("hello")
    assert run(["info", "--project", str(junk)]) == 2
    assert f"error: {junk}: " in (err := capsys.readouterr().err) and "not an SQLite database" in err
    assert junk.read_text() == "hello"
    assert run(["info", "--project", str(tmp_path / "none.vlab")]) == 2
    assert "project file not found" in capsys.readouterr().err
    assert run(["import", str(tmp_path / "nodir"), "--project", str(tmp_path / "x.vlab")]) == 2
    assert "corpus folder not found" in capsys.readouterr().err
    assert not (tmp_path / "x.vlab").exists()


def test_build_db_unknown_channel(tmp_path, capsys, project):
    before = synth.rows_hash(project)
    assert run(["build-db", "--project", str(project), "--channels", "top_y,nope", "--quiet"]) == 2
    assert "lacks channel(s) ['nope']" in capsys.readouterr().err
    assert synth.rows_hash(project) == before


def test_bug_gives_exit_1(tmp_path, capsys, project, monkeypatch):
    import core.project_ops
    monkeypatch.setattr(core.project_ops, "project_info", lambda p: 1 / 0)
    assert run(["info", "--project", str(project)]) == 1
    assert "ZeroDivisionError" in capsys.readouterr().err


def test_validate(tmp_path, capsys):
    folder = synth.make_corpus(tmp_path / "c", 2)
    good, bad = (folder / f"{i}.TextGrid" for i in _ids(folder))
    assert run(["validate", str(good)]) == 0
    assert capsys.readouterr().out.strip() == f"ok: {good}"
    text = bad.read_text()
    k = text.index('text = "', text.index("intervals [2]"))
    end = text.index('"', k + 8)
    bad.write_text(text[:k] + 'text = "Zq' + text[end:])
    empty = tmp_path / "empty.TextGrid"
    empty.write_bytes(b"")
    assert run(["validate", str(good), str(bad), str(empty)]) == 2
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert lines[0] == f"ok: {good}"
    assert lines[1].startswith(f"error: {bad}: tier phones: ") and "unknown X-SAMPA phone label 'Zq'" \
        in lines[1]
    assert lines[2] == f"error: {empty}: the file is empty, not a TextGrid"
    assert "3 file(s): 2 error(s)" in err


def test_validate_real_textgrids(capsys, realdata):
    mary = realdata / "praatio_examples/examples_files/mary.TextGrid"
    assert run(["validate", str(mary), "--tier", "phone", "--alphabet", "ipa"]) == 0
    assert capsys.readouterr().out.strip() == f"ok: {mary}"
    emu = realdata / "emuR_ae_demo/msajc003.TextGrid"
    assert run(["validate", str(emu), "--tier", "Phonetic", "--alphabet", "sampa"]) == 0
    capsys.readouterr()
    assert run(["validate", str(emu), "--tier", "Phonetic"]) == 2
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (f"error: {emu}: tier Phonetic: 0.597 s: unknown X-SAMPA phone label 'H' at "
                      "0.597-0.674 s (nearest known label: 'h')")
    assert len(out) == 5
    same = realdata / "praatio_examples/tests_files/all_tiers_have_the_same_name.TextGrid"
    assert run(["validate", str(same), "--tier", "Mary"]) == 2
    assert "3 tiers are named 'Mary', so the phone tier is ambiguous" in capsys.readouterr().out


def test_entry_point_subprocess(tmp_path):
    empty = tmp_path / "x.TextGrid"
    empty.write_bytes(b"")
    proc = subprocess.run([sys.executable, "-m", "app", "validate", str(empty)], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout.strip() == f"error: {empty}: the file is empty, not a TextGrid"
