"""Project files: create/open refusals, damaged and foreign files left unchanged, upgrades, crashes."""
from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.errors import BadInput, ProjectError
from core.model import MarkerTrack, Recording
from core.store import APPLICATION_ID, SCHEMA_VERSION, Project

REPO = Path(__file__).resolve().parents[2]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def small_project(path: Path, n: int = 12) -> Path:
    with Project.create(path) as p:
        for i in range(n):
            p.add_recording(Recording(f"u{i}", n_frames=70))
            track = MarkerTrack.empty(70, 25.0)
            track.xy[:] = i
            p.save_markers(f"u{i}", track)
    return path


def raw_sql(path: Path, *statements: str) -> None:
    con = sqlite3.connect(path, isolation_level=None)
    for s in statements:
        con.execute(s)
    con.close()


def make_newer(tmp: Path) -> Path:
    p = small_project(tmp / "newer.vlab", 2)
    raw_sql(p, "PRAGMA user_version = 99")
    return p


def make_truncated_pages(tmp: Path) -> Path:
    p = small_project(tmp / "cut.vlab")
    data = p.read_bytes()
    p.write_bytes(data[:(len(data) // 2) // 4096 * 4096])   # whole pages, but fewer than announced
    return p


def make_truncated_odd(tmp: Path) -> Path:
    p = small_project(tmp / "odd.vlab", 2)
    p.write_bytes(p.read_bytes()[:5000])
    return p


def make_short(tmp: Path) -> Path:
    p = small_project(tmp / "short.vlab", 1)
    p.write_bytes(p.read_bytes()[:60])
    return p


def make_random(tmp: Path) -> Path:
    p = tmp / "random.vlab"
    p.write_bytes(np.random.default_rng(0).bytes(20000))
    return p


def make_damaged_page(tmp: Path) -> Path:
    p = small_project(tmp / "damaged.vlab")
    data = bytearray(p.read_bytes())
    data[5 * 4096:6 * 4096] = np.random.default_rng(1).bytes(4096)
    p.write_bytes(bytes(data))
    return p


def make_empty(tmp: Path) -> Path:
    p = tmp / "empty.vlab"
    p.write_bytes(b"")
    return p


def make_other_sqlite(tmp: Path, suffix: str) -> Path:
    p = tmp / f"other{suffix}"
    raw_sql(p, "CREATE TABLE songs (title TEXT)", "INSERT INTO songs VALUES ('x')")
    return p


def make_text(tmp: Path) -> Path:
    p = tmp / "notes.txt"
    p.write_text("not a project at all\n" * 20)
    return p


BAD_FILES = [
    (make_newer, f"was made by a newer VisemeLab \\(schema 99, this one reads up to {SCHEMA_VERSION}\\)"),
    (make_truncated_pages, "corrupt: truncated"),
    (make_truncated_odd, "corrupt: truncated"),
    (make_short, "corrupt: truncated to 60 bytes"),
    (make_random, "corrupt: it is not an SQLite database"),
    (make_damaged_page, "corrupt: SQLite finds damage"),
    (make_empty, "corrupt: the file is empty"),
    (lambda t: make_other_sqlite(t, ".vlab"), "not a VisemeLab project \\(an SQLite database of another"),
    (lambda t: make_other_sqlite(t, ".sqlite"), "not a VisemeLab project"),
    (make_text, "not a VisemeLab project \\(it is not an SQLite database\\)"),
]


@pytest.mark.parametrize("make, message", BAD_FILES)
def test_unusable_files_give_project_error_and_stay_unchanged(tmp_path, make, message):
    path = make(tmp_path)
    before, listing = digest(path), sorted(os.listdir(tmp_path))
    with pytest.raises(ProjectError, match=message):
        Project.open(path)
    assert digest(path) == before
    assert sorted(os.listdir(tmp_path)) == listing      # no -wal / -shm left next to it


def test_open_and_create_refusals(tmp_path):
    with pytest.raises(ProjectError, match="no such project file"):
        Project.open(tmp_path / "missing.vlab")
    with pytest.raises(ProjectError, match="not a file"):
        Project.open(tmp_path)
    path = small_project(tmp_path / "p.vlab", 2)
    before = digest(path)
    with pytest.raises(ProjectError, match="already exists"):
        Project.create(path)
    assert digest(path) == before
    with Project.create(path, overwrite=True) as p:
        assert p.recordings() == []
        assert p.meta()["schema_version"] == str(SCHEMA_VERSION)
    with pytest.raises(BadInput, match="must end in .vlab"):
        Project.create(tmp_path / "p.db")
    Project.create(tmp_path / "new" / "folder" / "p.vlab").close()   # makes the folder
    assert (tmp_path / "new" / "folder" / "p.vlab").is_file()
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()
    assert sorted(os.listdir(tmp_path)) == ["new", "p.vlab"]   # closed cleanly: no sidecar files


def test_readonly_open_reads_but_refuses_edits(tmp_path):
    path = small_project(tmp_path / "p.vlab", 3)
    before = digest(path)
    with Project.open(path, readonly=True) as p:
        assert [r.id for r in p.recordings()] == ["u0", "u1", "u2"]
        assert p.load_markers("u2").xy[0, 0, 0] == 2.0
        with pytest.raises(ProjectError, match="read-only"):
            p.add_recording(Recording("x"))
    assert digest(path) == before


V1_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID;
CREATE TABLE recordings (id TEXT PRIMARY KEY, video TEXT, audio TEXT, fps REAL NOT NULL,
    n_frames INTEGER NOT NULL, duration REAL NOT NULL, transcript TEXT NOT NULL DEFAULT '',
    source TEXT NOT NULL DEFAULT '', frame_size TEXT);
CREATE TABLE marker_tracks (recording TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    n_frames INTEGER NOT NULL, n_markers INTEGER NOT NULL);
CREATE TABLE marker_names (recording TEXT NOT NULL REFERENCES marker_tracks(recording)
    ON DELETE CASCADE, idx INTEGER NOT NULL, name TEXT NOT NULL, PRIMARY KEY (recording, idx))
    WITHOUT ROWID;
CREATE TABLE marker_frames (recording TEXT NOT NULL REFERENCES marker_tracks(recording)
    ON DELETE CASCADE, frame INTEGER NOT NULL, time REAL, xy BLOB NOT NULL, status BLOB NOT NULL,
    conf BLOB NOT NULL, PRIMARY KEY (recording, frame)) WITHOUT ROWID;
CREATE TABLE marker_flags (recording TEXT NOT NULL REFERENCES marker_tracks(recording)
    ON DELETE CASCADE, frame INTEGER NOT NULL, marker INTEGER NOT NULL, seq INTEGER NOT NULL,
    reason TEXT NOT NULL, PRIMARY KEY (recording, frame, marker, seq)) WITHOUT ROWID;
CREATE TABLE corrections (id INTEGER PRIMARY KEY, recording TEXT NOT NULL REFERENCES
    recordings(id) ON DELETE CASCADE, frame INTEGER NOT NULL, marker INTEGER NOT NULL, old_x REAL,
    old_y REAL, new_x REAL, new_y REAL, time TEXT NOT NULL, note TEXT NOT NULL DEFAULT '');
CREATE INDEX corrections_by_recording ON corrections (recording, id);
CREATE TABLE alignments (recording TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    xmin REAL NOT NULL, xmax REAL NOT NULL, phone_tier TEXT NOT NULL, word_tier TEXT NOT NULL,
    other_tiers TEXT NOT NULL DEFAULT '[]');
CREATE TABLE alignment_intervals (recording TEXT NOT NULL REFERENCES alignments(recording)
    ON DELETE CASCADE, tier TEXT NOT NULL CHECK (tier IN ('phones', 'words')),
    idx INTEGER NOT NULL, t_start REAL NOT NULL, t_end REAL NOT NULL, label TEXT NOT NULL,
    PRIMARY KEY (recording, tier, idx)) WITHOUT ROWID;
CREATE TABLE features (recording TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    channels TEXT NOT NULL, n_times INTEGER NOT NULL, n_channels INTEGER NOT NULL,
    times BLOB NOT NULL, data BLOB NOT NULL);
CREATE TABLE viseme_db (id INTEGER PRIMARY KEY CHECK (id = 1), channels TEXT NOT NULL,
    report TEXT NOT NULL DEFAULT '{}', created TEXT NOT NULL);
CREATE TABLE trivisemes (seq INTEGER PRIMARY KEY, utterance TEXT NOT NULL, idx INTEGER NOT NULL,
    l_phone TEXT NOT NULL, c_phone TEXT NOT NULL, r_phone TEXT NOT NULL, t0 REAL NOT NULL,
    t1 REAL NOT NULL, t2 REAL NOT NULL, t3 REAL NOT NULL, n_points INTEGER NOT NULL,
    traj BLOB NOT NULL);
CREATE TABLE models (name TEXT PRIMARY KEY, json TEXT NOT NULL, created TEXT NOT NULL);
"""
"""Schema 1 as a pre-release VisemeLab wrote it: frame size as text, models without meta,
no evaluations table. Frozen here on purpose (it must not follow core/schema.sql)."""


def make_v1(path: Path, break_it: bool = False) -> Path:
    """A hand-made file of schema 1 with a little data in it."""
    con = sqlite3.connect(path, isolation_level=None)
    con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    con.execute("PRAGMA journal_mode = WAL")
    con.executescript(V1_SCHEMA)
    if break_it:  # a column the upgrade wants to add is already there: the upgrade must fail
        con.execute("ALTER TABLE recordings ADD COLUMN frame_w INTEGER")
    con.executemany("INSERT INTO meta VALUES (?, ?)", [("application", "VisemeLab"),
                                                        ("schema_version", "1")])
    con.execute("INSERT INTO recordings VALUES ('a', 'media/a.avi', NULL, 25, 3, 0.12, 'hi', "
                "'corpus', '640x480'%s)" % (", NULL" if break_it else ""))
    con.execute("INSERT INTO recordings VALUES ('b', NULL, NULL, 25, 0, 0, '', '', NULL%s)"
                % (", NULL" if break_it else ""))
    con.execute("INSERT INTO marker_tracks VALUES ('a', 1, 1)")
    con.execute("INSERT INTO marker_names VALUES ('a', 0, 'nose')")
    con.execute("INSERT INTO marker_frames VALUES ('a', 0, 0.0, ?, ?, ?)",
                (np.array([1.5, 2.5], "<f8").tobytes(), np.array([2], "i1").tobytes(),
                 np.array([0.75], "<f4").tobytes()))
    con.execute("INSERT INTO models VALUES ('m', '{\"kind\": \"md-cart\"}', '2016-01-01')")
    con.execute("PRAGMA user_version = 1")
    con.close()
    return path


def columns(path: Path) -> dict[str, set[str]]:
    con = sqlite3.connect(path.as_uri() + "?mode=ro", uri=True)
    names = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
    out = {n: {r[1] for r in con.execute(f"PRAGMA table_info({n})")} for n in names}
    con.close()
    return out


def test_upgrade_from_schema_1(tmp_path):
    old = make_v1(tmp_path / "old.vlab")
    with Project.open(old) as p:
        assert p.meta()["schema_version"] == str(SCHEMA_VERSION)
        assert p.meta()["migrated_from"] == "1"
        a = p.recording("a")
        assert (a.frame_size, a.video, a.transcript) == ((640, 480), "media/a.avi", "hi")
        assert p.recording("b").frame_size is None
        t = p.load_markers("a")
        assert t.markers == ("nose",) and t.xy.tolist() == [[[1.5, 2.5]]]
        assert t.status.tolist() == [[2]] and t.conf.tolist() == [[0.75]]
        assert p.load_model("m") == '{"kind": "md-cart"}' and p.models()[0]["meta"] == {}
        p.save_evaluation("e", {"rmse": 1.0})
        assert p.evaluations()[0]["result"] == {"rmse": 1.0}
    con = sqlite3.connect(old)
    assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    con.close()
    assert columns(old) == columns(small_project(tmp_path / "fresh.vlab", 0))
    backup = tmp_path / "old.schema1-backup.vlab"
    con = sqlite3.connect(backup)
    assert con.execute("PRAGMA user_version").fetchone()[0] == 1
    assert con.execute("SELECT frame_size FROM recordings WHERE id = 'a'").fetchone()[0] == "640x480"
    con.close()


def test_failed_upgrade_leaves_the_file_unchanged(tmp_path):
    old = make_v1(tmp_path / "old.vlab", break_it=True)
    before = digest(old)
    with pytest.raises(ProjectError, match="could not upgrade it from schema 1"):
        Project.open(old)
    assert digest(old) == before


CHILD = """
import os, signal, sys
from core.model import Recording
from core.store import Project
p = Project.open(sys.argv[1])
p.update_points("u3", [5], [2], [[123.5, 456.25]], [2], [0.5])
p.log_correction("u3", 5, 2, (3.0, 3.0), (123.5, 456.25), note="by hand")
with p.transaction():              # a group that never commits must vanish
    p.add_recording(Recording("half"))
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_edit_survives_sigkill(tmp_path):
    path = small_project(tmp_path / "p.vlab", 5)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    with Project.open(path) as p:
        t = p.load_markers("u3")
        assert t.xy[5, 2].tolist() == [123.5, 456.25] and t.status[5, 2] == 2
        assert t.conf[5, 2] == np.float32(0.5) and t.xy[5, 1].tolist() == [3.0, 3.0]
        assert [c.note for c in p.corrections("u3")] == ["by hand"]
        assert [r.id for r in p.recordings()] == ["u0", "u1", "u2", "u3", "u4"]
    assert sorted(os.listdir(tmp_path)) == ["p.vlab"]
