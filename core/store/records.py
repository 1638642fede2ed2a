"""Rows ↔ dataclasses for recordings, alignments, features, the viseme DB, models and evaluations."""
from __future__ import annotations

import json
import os
import sqlite3
from pathlib import Path, PurePath

import numpy as np

from ..checks import MAX_FRAMES, time_problem
from ..errors import BadInput
from ..model import Alignment, FeatureTrack, Interval, Recording, Tier, Triviseme, VisemeDB
from .codec import F8, dumps, from_blob, now, to_blob
from .rows import Row, finite_times, one, rows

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
    """The absolute path of a stored media path (unchecked: readers use resolve_media)."""
    p = Path(rel)
    return p if p.is_absolute() else Path(os.path.normpath(root / p))


MEDIA_SUFFIXES = frozenset({".avi", ".mp4", ".mpg", ".mpeg", ".mov", ".mkv", ".webm", ".m4v",
                            ".wmv", ".wav", ".flac", ".ogg", ".mp3", ".aif", ".aiff", ".m4a",
                            ".opus", ".au", ".snd"})
"""What a media file outside the project folder may be (so no path leads to a system file)."""


def _inside(p: Path, folder: Path) -> bool:
    return p == folder or folder in p.parents


def media_folders(con: sqlite3.Connection) -> list[str]:
    """Folders outside the project folder that media were imported or relinked from (relative)."""
    row = one(con, "meta", "SELECT key, value FROM meta WHERE key = 'media_folders'", key=("key",))
    if row is None:
        return []
    folders = row.json("value", list)
    if not all(isinstance(f, str) for f in folders):
        raise row.fail("value", "media_folders is not a list of folder names")
    return folders


def _remember_folder(con: sqlite3.Connection, rel: str | None, root: Path) -> None:
    """Remember the folder of a media path given through the API when it leaves the project."""
    if rel is None or _inside(absolute_media(rel, root), Path(os.path.normpath(root))):
        return
    folder = PurePath(rel).parent.as_posix()
    folders = media_folders(con)
    if folder not in folders:
        con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('media_folders', ?)",
                    (dumps(folders + [folder]),))


def resolve_media(con: sqlite3.Connection, rec_id: str, kind: str, rel: str, root: Path) -> Path:
    """The absolute path of a stored media path, refused (BadInput) unless it lies inside the
    project folder, or is a media file inside a folder media were imported or relinked from.

    The path in the file is never followed out of those folders: a project edited to point at
    /etc/passwd or ../../secret is refused, not read.
    """
    home = Path(os.path.normpath(root))
    p = absolute_media(rel, root)
    if PurePath(rel).is_absolute() or Path(rel).drive:
        why = "is an absolute path"
    elif _inside(p, home):
        return p
    elif p.suffix.lower() in MEDIA_SUFFIXES and any(
            _inside(p, absolute_media(f, root)) for f in media_folders(con)):
        return p
    else:
        why = "leads out of the project folder"
    raise BadInput(f"the {kind} path {rel!r} of recording {rec_id!r} {why}; VisemeLab does "
                   "not follow it", where=f"recording {rec_id!r}",
                   hint="relink the media (the workstation asks for it), or re-import")


def _recording_row(rec: Recording, root: Path) -> tuple:
    if not isinstance(rec.id, str) or not rec.id.strip():
        raise BadInput(f"a recording needs a non-empty text id, not {rec.id!r}")
    size = rec.frame_size
    w, h = (None, None) if size is None else (int(size[0]), int(size[1]))
    return (relative_media(rec.video, root), relative_media(rec.audio, root), float(rec.fps),
            int(rec.n_frames), float(rec.duration), str(rec.transcript or ""),
            str(rec.source or ""), w, h, rec.id)


_REC_COLUMNS = "video, audio, fps, n_frames, duration, transcript, source, frame_w, frame_h, id"
_MAX_SIDE = 100_000


def _recording(r: Row) -> Recording:
    w, h = r.int("frame_w", 1, _MAX_SIDE, nullable=True), r.int("frame_h", 1, _MAX_SIDE, nullable=True)
    return Recording(id=r.text("id"), video=r.text("video", True), audio=r.text("audio", True),
                     fps=r.rate("fps"), n_frames=r.int("n_frames"), duration=r.time("duration"),
                     transcript=r.text("transcript"), source=r.text("source"),
                     frame_size=None if w is None or h is None else (w, h))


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
    for rel in row[:2]:
        _remember_folder(con, rel, root)


def update_recording(con: sqlite3.Connection, rec: Recording, root: Path) -> None:
    """Overwrite the stored fields of an existing recording."""
    row = _recording_row(rec, root)
    require_recording(con, rec.id)
    sets = ", ".join(f"{c} = ?" for c in _REC_COLUMNS.split(", ")[:-1])
    con.execute(f"UPDATE recordings SET {sets} WHERE id = ?", row)
    for rel in row[:2]:
        _remember_folder(con, rel, root)


def recordings(con: sqlite3.Connection) -> list[Recording]:
    """All recordings in import order."""
    return [_recording(r) for r in rows(
        con, "recordings", f"SELECT {_REC_COLUMNS} FROM recordings ORDER BY rowid", key=("id",))]


def recording(con: sqlite3.Connection, rec_id: str) -> Recording | None:
    """One recording, or None."""
    row = one(con, "recordings", f"SELECT {_REC_COLUMNS} FROM recordings WHERE id = ?", (rec_id,),
              key=("id",))
    return None if row is None else _recording(row)


def media_rel(con: sqlite3.Connection, rec_id: str, kind: str) -> str | None:
    """The stored (relative) path of a recording's video or audio."""
    if kind not in MEDIA_KINDS:
        raise BadInput(f"media kind must be one of {MEDIA_KINDS}, not {kind!r}")
    row = one(con, "recordings", f"SELECT id, {kind} FROM recordings WHERE id = ?", (rec_id,),
              key=("id",))
    if row is None:
        raise BadInput(f"the project has no recording {rec_id!r}")
    return row.text(kind, nullable=True)


def set_media(con: sqlite3.Connection, rec_id: str, kind: str, rel: str | None, root: Path
              ) -> None:
    """Store a new relative path for a recording's video or audio."""
    media_rel(con, rec_id, kind)  # checks kind and recording
    con.execute(f"UPDATE recordings SET {kind} = ? WHERE id = ?", (rel, rec_id))
    _remember_folder(con, rel, root)


def missing_media(con: sqlite3.Connection, root: Path) -> list[tuple[str, str, str]]:
    """(rec_id, kind, rel) of every stored media path whose file is not there, or that may not
    be followed (see resolve_media; such a path is never looked at)."""
    out = []
    for r in rows(con, "recordings", "SELECT id, video, audio FROM recordings ORDER BY rowid",
                  key=("id",)):
        rec_id = r.text("id")
        for kind, rel in (("video", r.text("video", True)), ("audio", r.text("audio", True))):
            if not rel:
                continue
            try:
                there = resolve_media(con, rec_id, kind, rel, root).is_file()
            except BadInput:
                there = False
            if not there:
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


def _other_tiers(r: Row) -> list[Tier]:
    """The other_tiers JSON of an alignments row, every entry checked."""
    out = []
    for n, t in enumerate(r.json("other_tiers", list)):
        if not (isinstance(t, dict) and isinstance(t.get("name"), str)
                and t.get("kind") in ("interval", "point") and isinstance(t.get("entries"), list)):
            raise r.fail("other_tiers", f"tier {n} is not a {{name, kind, entries}} object")
        width = 3 if t["kind"] == "interval" else 2
        entries = []
        for e in t["entries"]:
            if not (isinstance(e, list) and len(e) == width and isinstance(e[-1], str)
                    and all(time_problem(x) is None for x in e[:-1])):
                raise r.fail("other_tiers", f"tier {t['name']!r} has an entry {str(e)[:60]} that "
                                            "is not finite times and a label")
            entries.append(tuple(float(x) for x in e[:-1]) + (e[-1],))
        out.append(Tier(t["name"], t["kind"], entries))
    return out


def load_alignment(con: sqlite3.Connection, rec_id: str) -> Alignment | None:
    """The alignment of rec_id, or None."""
    row = one(con, "alignments", "SELECT recording, xmin, xmax, phone_tier, word_tier, other_tiers "
              "FROM alignments WHERE recording = ?", (rec_id,), key=("recording",))
    if row is None:
        return None
    tiers: dict[str, list[Interval]] = {"phones": [], "words": []}
    for r in rows(con, "alignment_intervals", "SELECT recording, tier, idx, t_start, t_end, label "
                  "FROM alignment_intervals WHERE recording = ? ORDER BY tier, idx", (rec_id,),
                  key=("recording", "tier", "idx")):
        tier = r.text("tier")
        if tier not in tiers:
            raise r.fail("tier", f"{tier!r} is neither 'phones' nor 'words'")
        tiers[tier].append(Interval(r.time("t_start"), r.time("t_end"), r.text("label")))
    return Alignment(phones=tiers["phones"], words=tiers["words"], xmin=row.time("xmin"),
                     xmax=row.time("xmax"), phone_tier=row.text("phone_tier"),
                     word_tier=row.text("word_tier"), other_tiers=_other_tiers(row))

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
    r = one(con, "features", "SELECT recording, channels, n_times, n_channels, times, data "
            "FROM features WHERE recording = ?", (rec_id,), key=("recording",))
    if r is None:
        return None
    channels = r.names("channels")
    t, c = r.int("n_times", 0, 100 * MAX_FRAMES), r.int("n_channels", 0, 10_000)
    if c != len(channels):
        raise r.fail("n_channels", f"says {c} channels where channels names {len(channels)}")
    times = finite_times(r, "times", from_blob(r.blob("times", 8 * t), F8, (t,), np.float64))
    data = from_blob(r.blob("data", 8 * t * c), F8, (t, c), np.float64)
    if np.isinf(data).any():
        raise r.fail("data", "holds an infinite value")
    return FeatureTrack(channels, times, data)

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
    row = one(con, "viseme_db", "SELECT id, channels FROM viseme_db WHERE id = 1", key=("id",))
    if row is None:
        return None
    channels = row.names("channels")
    c = len(channels)
    items = []
    for r in rows(con, "trivisemes", "SELECT seq, utterance, idx, l_phone, c_phone, r_phone, t0, "
                  "t1, t2, t3, n_points, traj FROM trivisemes ORDER BY seq", key=("seq",)):
        npts = r.int("n_points", 1, 100_000)
        traj = from_blob(r.blob("traj", 8 * c * npts), F8, (c, npts), np.float64)
        items.append(Triviseme(r.text("utterance"), r.int("idx", 0, 100 * MAX_FRAMES),
                               r.text("l_phone"), r.text("c_phone"), r.text("r_phone"),
                               tuple(r.time(k) for k in ("t0", "t1", "t2", "t3")), traj))
    return VisemeDB(channels, items)


def viseme_db_report(con: sqlite3.Connection) -> dict | None:
    """The build report stored with the viseme database."""
    row = one(con, "viseme_db", "SELECT id, report FROM viseme_db WHERE id = 1", key=("id",))
    return None if row is None else row.json("report", dict)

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
    row = one(con, "models", "SELECT name, json FROM models WHERE name = ?", (name,), key=("name",))
    if row is None:
        known = [str(r[0]) for r in con.execute("SELECT name FROM models ORDER BY name")]
        raise BadInput(f"the project has no model {name!r}",
                       hint=f"models: {', '.join(known)}" if known else "train one first")
    row.json("json", dict)
    return row.text("json")


def remove_model(con: sqlite3.Connection, name: str) -> None:
    """Delete a stored model (BadInput if absent)."""
    load_model(con, name)
    con.execute("DELETE FROM models WHERE name = ?", (name,))


def models(con: sqlite3.Connection) -> list[dict]:
    """Name, meta and creation time of every model."""
    return [{"name": r.text("name"), "meta": r.json("meta", dict), "created": r.text("created")}
            for r in rows(con, "models", "SELECT name, meta, created FROM models "
                          "ORDER BY created, name", key=("name",))]


def save_evaluation(con: sqlite3.Connection, name: str, result: dict) -> None:
    """Insert or replace an evaluation result."""
    _name(name, "evaluation")
    con.execute("INSERT INTO evaluations (name, result, created) VALUES (?, ?, ?) "
                "ON CONFLICT (name) DO UPDATE SET result = excluded.result, "
                "created = excluded.created", (name, dumps(result), now()))


def evaluations(con: sqlite3.Connection) -> list[dict]:
    """Name, result and creation time of every evaluation."""
    return [{"name": r.text("name"), "result": r.json("result", dict), "created": r.text("created")}
            for r in rows(con, "evaluations", "SELECT name, result, created FROM evaluations "
                          "ORDER BY created, name", key=("name",))]
