"""Schema versions of a project file and the steps that upgrade an older file to the current one.

The version lives in `PRAGMA user_version` (and, for people reading the file, in `meta`).
`MIGRATIONS[n]` upgrades a file of schema n to n + 1; `migrate` runs them all inside the caller's
transaction, so a failed upgrade leaves the file as it was. A new schema version means: change
`core/schema.sql` (what new files get), bump SCHEMA_VERSION and add the step here, plus a test.
"""
from __future__ import annotations

import sqlite3
from typing import Callable

from ..errors import ProjectError

SCHEMA_VERSION = 2
"""The schema this VisemeLab writes; it reads (by upgrading) every version from 1 up to this."""

APPLICATION_ID = 0x564C6162  # "VLab": PRAGMA application_id of every VisemeLab project file
APPLICATION_NAME = "VisemeLab"

Migration = Callable[[sqlite3.Connection], None]


def _v1_to_v2(con: sqlite3.Connection) -> None:
    """Schema 1 (pre-release) → 2: frame size as two integers, model metadata, evaluations."""
    con.execute("ALTER TABLE recordings ADD COLUMN frame_w INTEGER")
    con.execute("ALTER TABLE recordings ADD COLUMN frame_h INTEGER")
    rows = con.execute("SELECT id, frame_size FROM recordings WHERE frame_size IS NOT NULL").fetchall()
    for rec_id, text in rows:
        try:
            w, h = (int(v) for v in str(text).lower().split("x"))
        except ValueError:
            w = h = None  # unreadable size: forget it, the video reader measures it again
        con.execute("UPDATE recordings SET frame_w = ?, frame_h = ? WHERE id = ?", (w, h, rec_id))
    con.execute("ALTER TABLE recordings DROP COLUMN frame_size")
    con.execute("ALTER TABLE models ADD COLUMN meta TEXT NOT NULL DEFAULT '{}'")
    con.execute("CREATE TABLE evaluations (name TEXT PRIMARY KEY, result TEXT NOT NULL, "
                "created TEXT NOT NULL)")


MIGRATIONS: dict[int, Migration] = {1: _v1_to_v2}
assert sorted(MIGRATIONS) == list(range(1, SCHEMA_VERSION)), "one migration step per version"


def migrate(con: sqlite3.Connection, from_version: int) -> None:
    """Upgrade the open file from `from_version` to SCHEMA_VERSION (caller holds a transaction)."""
    if not 1 <= from_version <= SCHEMA_VERSION:
        raise ProjectError(f"cannot upgrade a project of schema {from_version}")
    for version in range(from_version, SCHEMA_VERSION):
        MIGRATIONS[version](con)
        con.execute(f"PRAGMA user_version = {version + 1}")
    con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('schema_version', ?)",
                (str(SCHEMA_VERSION),))
    con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('migrated_from', ?)",
                (str(from_version),))
