"""Every column type a project holds, damaged one at a time: reading it raises one ProjectError
naming project, table, row and column; the file is left byte-identical; media paths that leave
the project are never followed."""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from core.errors import BadInput, ProjectError
from core.store import Project
from corrupt_rows import CORRUPTIONS, TRIGGER, corrupt, execute, full_project


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    from core.demo import generate_corpus
    root = tmp_path_factory.mktemp("rows")
    generate_corpus(root / "corpus", n_utterances=2, seed=2, size=(160, 120), with_audio=False)
    return full_project(root / "good.vlab", root / "corpus")


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_the_fixture_project_reads_cleanly(good):
    with Project.open(good) as p:
        p.verify()


@pytest.mark.parametrize("kind, table, column, value", CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS])
def test_a_corrupt_row_is_refused_naming_table_row_and_column(kind, table, column, value, good,
                                                              tmp_path):
    path = tmp_path / "p.vlab"
    shutil.copy(good, path)
    corrupt(path, table, column, value)
    before = _digest(path)
    with Project.open(path) as p:
        with pytest.raises(ProjectError) as err:
            p.verify()
    text = str(err.value)
    assert text.startswith(f"corrupt project {path}: table {table}, row "), text
    assert f", column {column}: " in text, text
    assert _digest(path) == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["p.vlab"]


def test_a_trigger_is_refused_at_open(good, tmp_path):
    path = tmp_path / "p.vlab"
    shutil.copy(good, path)
    execute(path, TRIGGER)
    before = _digest(path)
    with pytest.raises(ProjectError, match="holds a trigger 'boom' that VisemeLab never makes"):
        Project.open(path)
    assert _digest(path) == before


@pytest.mark.parametrize("stored", ["/etc/passwd", "../../../../../../etc/passwd",
                                    "../outside.wav", "sub/../../outside.wav"])
def test_media_paths_that_leave_the_project_are_never_followed(stored, good, tmp_path):
    path = tmp_path / "proj" / "p.vlab"
    path.parent.mkdir()
    shutil.copy(good, path)
    (tmp_path / "outside.wav").write_bytes(b"RIFF")
    execute(path, f"UPDATE recordings SET audio = '{stored}' "
                  "WHERE rowid = (SELECT min(rowid) FROM recordings)")
    with Project.open(path) as p:
        rec = p.recordings()[0].id
        with pytest.raises(BadInput, match="not follow it") as err:
            p.media_path(rec, "audio")
        assert str(path) in str(err.value)
        assert (rec, "audio", stored) in p.missing_media()     # so the workstation asks
        p.verify()                                            # not a corrupt project


def test_media_imported_from_elsewhere_is_followed_and_relinking_is_remembered(tmp_path):
    from core.model import Recording
    media = tmp_path / "media"
    media.mkdir()
    (media / "a.wav").write_bytes(b"RIFF")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "b.wav").write_bytes(b"RIFF")
    with Project.create(tmp_path / "proj" / "p.vlab") as p:
        p.add_recording(Recording(id="r", audio=str(media / "a.wav"), fps=25.0, n_frames=1,
                                  duration=0.04))
        assert p.media_path("r", "audio") == media / "a.wav"
        p.relink_media("r", "audio", tmp_path / "other" / "b.wav")
        assert p.media_path("r", "audio") == tmp_path / "other" / "b.wav"
        assert p.recording("r").audio == "../other/b.wav"


