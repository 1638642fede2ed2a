"""Stale results: is the viseme database older than the data, and which models are older than it.

The database is stale when the data (tracks, alignments, features, recordings) was edited after
it was built; a model stored in the project is stale when it was trained on another database
version than the current one, or on the current one while that is stale. The versions live in
the project's meta table (`core.store.versions`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

MODEL_KEY = "database_version"
"""The key in a stored model's metadata naming the database version it was trained on."""


@dataclass
class Staleness:
    """What is out of date in a project, and why."""

    database: bool | None            # None: no database, or built before versions were recorded
    models: list[str] = field(default_factory=list)           # stale stored models
    untracked_models: list[str] = field(default_factory=list)  # no recorded database version
    reason: str = ""

    @property
    def any(self) -> bool:
        return bool(self.database) or bool(self.models)

    def as_dict(self) -> dict:
        return {"database": self.database, "models": list(self.models),
                "untracked_models": list(self.untracked_models), "reason": self.reason}

    def message(self) -> str:
        """One line for a banner or the CLI ('' when nothing is stale)."""
        if not self.any:
            return ""
        parts = []
        if self.database:
            parts.append("the viseme database")
        if self.models:
            n = len(self.models)
            parts.append(f"{n} model{'s' if n != 1 else ''} ({', '.join(self.models[:4])}"
                         f"{', …' if n > 4 else ''})")
        return f"Stale: {' and '.join(parts)}" + (f" — {self.reason}" if self.reason else "")


def stamp_model_meta(meta: dict, database_version: int | None) -> dict:
    """`meta` with the database version a model was trained on (call it where models are made)."""
    out = dict(meta)
    if database_version is not None:
        out[MODEL_KEY] = int(database_version)
    return out


def staleness(project) -> Staleness:
    """The project's stale database and models (reads only the meta table and model metadata)."""
    v = project.versions()
    has_db = project.viseme_db_report() is not None
    db_stale: bool | None = None
    reason = ""
    if has_db and v["database_data"] is not None:
        db_stale = v["database_data"] != v["data"]
        if db_stale:
            last = (v.get("data_changed") or "").split(" ", 1)
            what = last[1] if len(last) == 2 else "the data"
            reason = f"{what} changed after the database was built"
    stale, untracked = [], []
    for m in project.models():
        trained_on = (m.get("meta") or {}).get(MODEL_KEY)
        if not isinstance(trained_on, int):
            untracked.append(m["name"])
        elif not has_db or trained_on != v["database"] or db_stale:
            stale.append(m["name"])
    if stale and not db_stale and not reason:
        reason = "the database was rebuilt after they were trained"
    return Staleness(db_stale, stale, untracked, reason)
