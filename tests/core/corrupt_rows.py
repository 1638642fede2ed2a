"""Ways another program can damage a project's rows, one per column type, for the tests that
open such a project (tests/core/test_store_rows.py, tests/app/test_cli_hardening.py)."""
from __future__ import annotations

import sqlite3
from pathlib import Path

FIRST = {  # a WHERE clause picking one row of each table (some have no rowid)
    "recordings": "rowid = (SELECT min(rowid) FROM recordings)",
    "alignments": "recording = (SELECT min(recording) FROM alignments)",
    "alignment_intervals": "(recording, tier, idx) = (SELECT recording, tier, idx FROM "
                           "alignment_intervals ORDER BY recording, tier, idx LIMIT 1)",
    "features": "recording = (SELECT min(recording) FROM features)",
    "marker_tracks": "recording = (SELECT min(recording) FROM marker_tracks)",
    "marker_frames": "(recording, frame) = (SELECT recording, frame FROM marker_frames "
                     "ORDER BY recording, frame LIMIT 1)",
    "marker_names": "(recording, idx) = (SELECT recording, idx FROM marker_names "
                    "ORDER BY recording, idx LIMIT 1)",
    "corrections": "id = (SELECT min(id) FROM corrections)",
    "viseme_db": "id = 1",
    "trivisemes": "seq = (SELECT min(seq) FROM trivisemes)",
    "models": "name = (SELECT min(name) FROM models)",
    "evaluations": "name = (SELECT min(name) FROM evaluations)",
}

# (kind, table, column, SQL value); 1e999 is SQLite's literal for +Infinity
CORRUPTIONS: list[tuple[str, str, str, str]] = [
    ("text-in-real", "recordings", "fps", "'fast'"),
    ("zero-rate", "recordings", "fps", "0"),
    ("real-in-int", "recordings", "n_frames", "2.5"),
    ("inf-duration", "recordings", "duration", "1e999"),
    ("blob-in-text", "recordings", "transcript", "x'00ff'"),
    ("inf-xmax", "alignments", "xmax", "1e999"),
    ("bad-json-tiers", "alignments", "other_tiers", "'[{\"name\": '"),
    ("inf-tier-time", "alignments", "other_tiers",
     "'[{\"name\": \"x\", \"kind\": \"interval\", \"entries\": [[0, 1e999, \"a\"]]}]'"),
    ("inf-interval", "alignment_intervals", "t_end", "1e999"),
    ("absurd-interval", "alignment_intervals", "t_start", "1e300"),
    ("text-interval", "alignment_intervals", "t_start", "'soon'"),
    ("blob-label", "alignment_intervals", "label", "x'6100'"),
    ("short-times-blob", "features", "times", "x'0000'"),
    ("text-data", "features", "data", "'data'"),
    ("bad-json-channels", "features", "channels", "'[\"a\",'"),
    ("huge-n-times", "features", "n_times", "9223372036854775807"),
    ("short-xy-blob", "marker_frames", "xy", "x'00'"),
    ("bad-status-blob", "marker_frames", "status", "x'636363636363'"),
    ("text-frame-time", "marker_frames", "time", "'noon'"),
    ("blob-marker-name", "marker_names", "name", "x'ff'"),
    ("huge-n-markers", "marker_tracks", "n_markers", "100000"),
    ("text-correction", "corrections", "old_x", "'left'"),
    ("bad-json-report", "viseme_db", "report", "'{'"),
    ("short-traj", "trivisemes", "traj", "x'0102'"),
    ("text-t0", "trivisemes", "t0", "'early'"),
    ("bad-json-model", "models", "json", "'{\"trees\": '"),
    ("list-meta", "models", "meta", "'[]'"),
    ("bad-json-result", "evaluations", "result", "'{{'"),
]

TRIGGER = ("CREATE TRIGGER boom BEFORE INSERT ON recordings "
           "BEGIN SELECT RAISE(ABORT, 'no more recordings'); END")


def corrupt(path: Path, table: str, column: str, value: str) -> None:
    """Set one row's column of the project at `path` to an SQL value (checkpointed, WAL kept)."""
    con = sqlite3.connect(path, isolation_level=None)
    try:
        con.execute("PRAGMA foreign_keys = OFF")
        cur = con.execute(f"UPDATE {table} SET {column} = {value} WHERE {FIRST[table]}")
        assert cur.rowcount == 1, (table, column)
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        con.close()


def execute(path: Path, sql: str) -> None:
    """Run one statement on the project at `path` (as another program would)."""
    con = sqlite3.connect(path, isolation_level=None)
    try:
        con.execute(sql)
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        con.close()


def full_project(path: Path, corpus: Path) -> Path:
    """A project with a row in every table: recordings, tracks, alignments, features, a
    correction, the viseme database, a model and an evaluation."""
    from core.project_ops import build_database, import_corpus
    from core.store import Project
    from core.trees import train
    with Project.create(path) as p:
        import_corpus(p, corpus)
        rec = p.recordings()[0].id
        p.log_correction(rec, 0, 0, (1.0, 2.0), (1.5, 2.5), "moved")
        build_database(p)
        model = train(p.load_viseme_db(), "md-cart")
        p.save_model("md", model.to_json(), {"algorithm": "md-cart"})
        p.save_evaluation("md-test", {"rmse": 0.1})
    return path
