"""Data and database versions in the meta table: what tells a built database or model it is stale.

`data_version` is bumped in the same transaction as every edit of tracks, alignments, features
or recordings (an import, a correction, a boundary drag). Building the viseme database records
the data version it was built from and bumps `database_version`; a model trained from the
project records the database version it was trained on (`core.staleness.stamp_model_meta`).
"""
from __future__ import annotations

import sqlite3

from .codec import now

DATA = "data_version"
DATA_CHANGED = "data_changed"            # what the last data edit was and when (for messages)
DATABASE = "database_version"
DATABASE_DATA = "database_data_version"  # the data version the current database was built from


def get_int(con: sqlite3.Connection, key: str) -> int | None:
    """An integer meta value, or None when it is not there (or not a number)."""
    row = con.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
    try:
        return None if row is None else int(row[0])
    except (TypeError, ValueError):
        return None


def set_value(con: sqlite3.Connection, key: str, value) -> None:
    con.execute("INSERT INTO meta (key, value) VALUES (?, ?) "
                "ON CONFLICT (key) DO UPDATE SET value = excluded.value", (key, str(value)))


def bump(con: sqlite3.Connection, key: str) -> int:
    """Add one to an integer meta value (0 when absent) and return the new value."""
    v = (get_int(con, key) or 0) + 1
    set_value(con, key, v)
    return v


def data_edited(con: sqlite3.Connection, what: str) -> int:
    """Record an edit of the data the database is built from; returns the new data version."""
    set_value(con, DATA_CHANGED, f"{now()} {what}")
    return bump(con, DATA)


def database_built(con: sqlite3.Connection, data_version: int | None) -> int:
    """Record a database build from `data_version` (None: the current one); returns its version."""
    built_from = (get_int(con, DATA) or 0) if data_version is None else int(data_version)
    set_value(con, DATABASE_DATA, built_from)
    return bump(con, DATABASE)


def versions(con: sqlite3.Connection) -> dict:
    """{"data", "database", "database_data", "data_changed"} (None where not recorded)."""
    row = con.execute("SELECT value FROM meta WHERE key = ?", (DATA_CHANGED,)).fetchone()
    return {"data": get_int(con, DATA) or 0, "database": get_int(con, DATABASE),
            "database_data": get_int(con, DATABASE_DATA),
            "data_changed": None if row is None else row[0]}
