"""Rows ↔ dataclasses for recordings, alignments, features, the viseme DB, models and evaluations."""
from __future__ import annotations

import json
import os
import sqlite3
from pathlib import Path, PurePath

import numpy as np

from ..errors import BadInput, ProjectError
from ..model import Alignment, FeatureTrack, Interval, Recording, Tier, Triviseme, VisemeDB
from .codec import F8, dumps, from_blob, loads, now, to_blob

MEDIA_KINDS = ("video", "audio")

# ---------------------------------------------------------------- recordings and media paths


def relative_media(path: str | os.PathLike | None, root: Path) -> str | None:
    """A media path as stored: relative to the project folder, '/'-separated (absolute only if
    it is on another drive). A relative input is taken as relative to the folder already."""
    if path is None or str(path) == "":
        return None
    p = Path(path)
    if p.is_absolute():
        try:  # both resolved, so symlinked folders give the same relative path
            p = Path(os.path.relpath(p.resolve(), root.resolve()))
        except ValueError:  # another drive (Windows): no relative path exists
            return p.as_posix()
    return PurePath(p).as_posix()


def absolute_media(rel: str, root: Path) -> Path:
    """The absolute path of a stored media path."""
    p = Path(rel)
    return p if p.is_absolute() else Path(os.path.normpath(root / p))


def _recording_row(rec: Recording, root: Path) -> tuple:
    if not isinstance(rec.id, str) or not rec.id.strip():
        raise BadInput(f"a recording needs a non-empty text id, not {rec.id!r}")
    size = rec.frame_size
    w, h = (None, None) if size is None else (int(size[0]), int(size[1]))
    return (relative_media(rec.video, root), relative_media(rec.audio, root), float(rec.fps),
            int(rec.n_frames), float(rec.duration), str(rec.transcript or ""),
            str(rec.source or ""), w, h, rec.id)


_REC_COLUMNS = "video, audio, fps, n_frames, duration, transcript, source, frame_w, frame_h, id"


def _recording(row: tuple) -> Recording:
    video, audio, fps, n_frames, duration, transcript, source, w, h, rec_id = row
    return Recording(id=rec_id, video=video, audio=audio, fps=float(fps), n_frames=int(n_frames),
                     duration=float(duration), transcript=transcript, source=source,
                     frame_size=None if w is None or h is None else (int(w), int(h)))


def has_recording(con: sqlite3.Connection, rec_id: str) -> bool:
    """Whether the project has a recording rec_id."""
    return con.execute("SELECT 1 FROM recordings WHERE id = ?", (rec_id,)).fetchone() is not None


def require_recording(con: sqlite3.Connection, rec_id: str) -> None:
    """BadInput unless the project has a recording rec_id."""
    if not has_recording(con, rec_id):
        raise BadInput(f"the project has no recording {rec_id!r}")


def add_recording(con: sqlite3.Connection, rec: Recording, root: Path) -> None:
    """Insert a new recording (BadInput if the id is taken)."""
    row = _recording_row(rec, root)
    if has_recording(con, rec.id):
        raise BadInput(f"the project already has a recording {rec.id!r}",
                       hint="use update_recording() to change it")
    con.execute(f"INSERT INTO recordings ({_REC_COLUMNS}) VALUES ({', '.join('?' * 10)})", row)


def update_recording(con: sqlite3.Connection, rec: Recording, root: Path) -> None:
    """Overwrite the stored fields of an existing recording."""
    row = _recording_row(rec, root)
    require_recording(con, rec.id)
    sets = ", ".join(f"{c} = ?" for c in _REC_COLUMNS.split(", ")[:-1])
    con.execute(f"UPDATE recordings SET {sets} WHERE id = ?", row)


def recordings(con: sqlite3.Connection) -> list[Recording]:
    """All recordings in import order."""
    return [_recording(r) for r in con.execute(
        f"SELECT {_REC_COLUMNS} FROM recordings ORDER BY rowid")]


def recording(con: sqlite3.Connection, rec_id: str) -> Recording | None:
    """One recording, or None."""
    row = con.execute(f"SELECT {_REC_COLUMNS} FROM recordings WHERE id = ?", (rec_id,)).fetchone()
    return None if row is None else _recording(row)


def media_rel(con: sqlite3.Connection, rec_id: str, kind: str) -> str | None:
    """The stored (relative) path of a recording's video or audio."""
    if kind not in MEDIA_KINDS:
        raise BadInput(f"media kind must be one of {MEDIA_KINDS}, not {kind!r}")
    row = con.execute(f"SELECT {kind} FROM recordings WHERE id = ?", (rec_id,)).fetchone()
    if row is None:
        raise BadInput(f"the project has no recording {rec_id!r}")
    return row[0]


def set_media(con: sqlite3.Connection, rec_id: str, kind: str, rel: str | None) -> None:
    """Store a new relative path for a recording's video or audio."""
    media_rel(con, rec_id, kind)  # checks kind and recording
    con.execute(f"UPDATE recordings SET {kind} = ? WHERE id = ?", (rel, rec_id))


def missing_media(con: sqlite3.Connection, root: Path) -> list[tuple[str, str, str]]:
    """(rec_id, kind, rel) of every stored media path whose file is not there."""
    out = []
    for rec_id, video, audio in con.execute("SELECT id, video, audio FROM recordings ORDER BY rowid"):
        for kind, rel in (("video", video), ("audio", audio)):
            if rel and not absolute_media(rel, root).is_file():
                out.append((rec_id, kind, rel))
    return out

# ---------------------------------------------------------------- alignments


def save_alignment(con: sqlite3.Connection, rec_id: str, al: Alignment | None) -> None:
    """Replace the alignment of rec_id (None removes it)."""
    con.execute("DELETE FROM alignments WHERE recording = ?", (rec_id,))
    if al is None:
        return
    tiers = [{"name": t.name, "kind": t.kind, "entries": [list(e) for e in t.entries]}
             for t in al.other_tiers]
    con.execute("INSERT INTO alignments (recording, xmin, xmax, phone_tier, word_tier, other_tiers) "
                "VALUES (?, ?, ?, ?, ?, ?)", (rec_id, float(al.xmin), float(al.xmax),
                                              al.phone_tier, al.word_tier, dumps(tiers)))
    rows = [(rec_id, tier, i, float(iv.start), float(iv.end), str(iv.label))
            for tier, ivs in (("phones", al.phones), ("words", al.words))
            for i, iv in enumerate(ivs)]
    con.executemany("INSERT INTO alignment_intervals (recording, tier, idx, t_start, t_end, label) "
                    "VALUES (?, ?, ?, ?, ?, ?)", rows)


def load_alignment(con: sqlite3.Connection, rec_id: str) -> Alignment | None:
    """The alignment of rec_id, or None."""
    row = con.execute("SELECT xmin, xmax, phone_tier, word_tier, other_tiers FROM alignments "
                      "WHERE recording = ?", (rec_id,)).fetchone()
    if row is None:
        return None
    xmin, xmax, phone_tier, word_tier, other = row
    tiers: dict[str, list[Interval]] = {"phones": [], "words": []}
    for tier, start, end, label in con.execute(
            "SELECT tier, t_start, t_end, label FROM alignment_intervals WHERE recording = ? "
            "ORDER BY tier, idx", (rec_id,)):
        tiers[tier].append(Interval(float(start), float(end), label))
    others = [Tier(t["name"], t["kind"], [tuple(e) for e in t["entries"]])
              for t in loads(other, [])]
    return Alignment(phones=tiers["phones"], words=tiers["words"], xmin=float(xmin),
                     xmax=float(xmax), phone_tier=phone_tier, word_tier=word_tier,
                     other_tiers=others)

# ---------------------------------------------------------------- feature tracks


def save_features(con: sqlite3.Connection, rec_id: str, ft: FeatureTrack | None) -> None:
    """Replace the feature track of rec_id (None removes it)."""
    con.execute("DELETE FROM features WHERE recording = ?", (rec_id,))
    if ft is None:
        return
    t, c = len(ft.times), len(ft.channels)
    if np.shape(ft.times) != (t,) or np.shape(ft.values) != (t, c):
        raise BadInput(f"feature values have shape {np.shape(ft.values)}, expected ({t}, {c}) for "
                       f"{t} times and {c} channels", where=f"features of {rec_id!r}")
    con.execute("INSERT INTO features (recording, channels, n_times, n_channels, times, data) "
                "VALUES (?, ?, ?, ?, ?, ?)", (rec_id, dumps(list(ft.channels)), t, c,
                                              to_blob(ft.times, F8), to_blob(ft.values, F8)))


def load_features(con: sqlite3.Connection, rec_id: str) -> FeatureTrack | None:
    """The feature track of rec_id, or None."""
    row = con.execute("SELECT channels, n_times, n_channels, times, data FROM features "
                      "WHERE recording = ?", (rec_id,)).fetchone()
    if row is None:
        return None
    channels, t, c, times, data = row
    try:
        return FeatureTrack(tuple(loads(channels)), from_blob(times, F8, (t,), np.float64),
                            from_blob(data, F8, (t, c), np.float64))
    except ValueError as exc:
        raise ProjectError(f"the feature track of {rec_id!r} is damaged ({exc})") from exc

# ---------------------------------------------------------------- the viseme database


def save_viseme_db(con: sqlite3.Connection, db: VisemeDB, report: dict) -> None:
    """Replace the project's viseme database and its build report."""
    c = len(db.channels)
    rows = []
    for seq, t in enumerate(db.items):
        traj = np.asarray(t.traj, dtype=np.float64)
        if traj.ndim != 2 or traj.shape[0] != c:
            raise BadInput(f"trajectory has shape {traj.shape}, expected ({c}, points)",
                           where=f"triviseme {seq} ({t.utterance} #{t.index})")
        if len(t.times) != 4:
            raise BadInput("a triviseme needs 4 times", where=f"triviseme {seq}")
        rows.append((seq, t.utterance, int(t.index), t.left, t.centre, t.right,
                     *(float(x) for x in t.times), traj.shape[1], to_blob(traj, F8)))
    con.execute("DELETE FROM trivisemes")
    con.execute("DELETE FROM viseme_db")
    con.execute("INSERT INTO viseme_db (id, channels, report, created) VALUES (1, ?, ?, ?)",
                (dumps(list(db.channels)), dumps(report or {}), now()))
    con.executemany("INSERT INTO trivisemes (seq, utterance, idx, l_phone, c_phone, r_phone, "
                    "t0, t1, t2, t3, n_points, traj) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    rows)


def load_viseme_db(con: sqlite3.Connection) -> VisemeDB | None:
    """The viseme database in database order, or None when none was built."""
    row = con.execute("SELECT channels FROM viseme_db WHERE id = 1").fetchone()
    if row is None:
        return None
    channels = tuple(loads(row[0]))
    c = len(channels)
    items = [Triviseme(utt, int(idx), l, cc, r, (t0, t1, t2, t3),
                       from_blob(traj, F8, (c, int(npts)), np.float64))
             for utt, idx, l, cc, r, t0, t1, t2, t3, npts, traj in con.execute(
                 "SELECT utterance, idx, l_phone, c_phone, r_phone, t0, t1, t2, t3, n_points, traj "
                 "FROM trivisemes ORDER BY seq")]
    return VisemeDB(channels, items)


def viseme_db_report(con: sqlite3.Connection) -> dict | None:
    """The build report stored with the viseme database."""
    row = con.execute("SELECT report FROM viseme_db WHERE id = 1").fetchone()
    return None if row is None else loads(row[0], {})

# ---------------------------------------------------------------- models and evaluations


def _name(name: str, what: str) -> str:
    if not isinstance(name, str) or not name.strip():
        raise BadInput(f"a {what} needs a non-empty name, not {name!r}")
    return name


def save_model(con: sqlite3.Connection, name: str, model_json: str, meta: dict) -> None:
    """Insert or replace a model (its JSON text is checked to be JSON)."""
    _name(name, "model")
    if not isinstance(model_json, str):
        raise BadInput(f"model {name!r}: expected the model's JSON text, got {type(model_json).__name__}")
    try:
        json.loads(model_json)
    except ValueError as exc:
        raise BadInput(f"model {name!r}: the model text is not JSON ({exc})") from exc
    con.execute("INSERT INTO models (name, json, meta, created) VALUES (?, ?, ?, ?) "
                "ON CONFLICT (name) DO UPDATE SET json = excluded.json, meta = excluded.meta, "
                "created = excluded.created", (name, model_json, dumps(meta or {}), now()))


def load_model(con: sqlite3.Connection, name: str) -> str:
    """A model's JSON text; BadInput naming the stored models if absent."""
    row = con.execute("SELECT json FROM models WHERE name = ?", (name,)).fetchone()
    if row is None:
        known = [r[0] for r in con.execute("SELECT name FROM models ORDER BY name")]
        raise BadInput(f"the project has no model {name!r}",
                       hint=f"models: {', '.join(known)}" if known else "train one first")
    return row[0]


def remove_model(con: sqlite3.Connection, name: str) -> None:
    """Delete a stored model (BadInput if absent)."""
    load_model(con, name)
    con.execute("DELETE FROM models WHERE name = ?", (name,))


def models(con: sqlite3.Connection) -> list[dict]:
    """Name, meta and creation time of every model."""
    return [{"name": n, "meta": loads(m, {}), "created": c} for n, m, c in con.execute(
        "SELECT name, meta, created FROM models ORDER BY created, name")]


def save_evaluation(con: sqlite3.Connection, name: str, result: dict) -> None:
    """Insert or replace an evaluation result."""
    _name(name, "evaluation")
    con.execute("INSERT INTO evaluations (name, result, created) VALUES (?, ?, ?) "
                "ON CONFLICT (name) DO UPDATE SET result = excluded.result, "
                "created = excluded.created", (name, dumps(result), now()))


def evaluations(con: sqlite3.Connection) -> list[dict]:
    """Name, result and creation time of every evaluation."""
    return [{"name": n, "result": loads(r, {}), "created": c} for n, r, c in con.execute(
        "SELECT name, result, created FROM evaluations ORDER BY created, name")]
