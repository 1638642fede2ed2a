"""The Project: one .vlab SQLite file, typed load/save per model type, a transaction per edit.

Threads: each thread gets its own connection (WAL lets a GUI thread read committed data while a
worker thread writes); writes are serialised by one lock per project, so a grouped transaction is
never interleaved with another thread's edits. Events are emitted after the outermost commit, in
the thread that committed, and never while the lock is held (a GUI must hop to its own thread,
e.g. through a queued Qt signal, before touching widgets).
"""
from __future__ import annotations

import contextlib
import json
import sqlite3
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from ..errors import BadInput, ProjectError
from ..model import Alignment, FeatureTrack, MarkerTrack, Recording, Utterance, VisemeDB
from . import files, markers as mk, records as rc, versions as vs
from .markers import Correction, FlagsArg
from .migrations import SCHEMA_VERSION
from .rows import CorruptRow
from .signals import ProjectEvents, StoreEvent, Topic, merge_events

LOCK_TIMEOUT = 120.0
"""Seconds an edit waits for another thread's transaction before failing with ProjectError."""


@dataclass
class _ThreadState:
    con: sqlite3.Connection
    depth: int = 0                       # nesting of transaction() in this thread
    reading: int = 0                     # nesting of read snapshots
    pending: list[StoreEvent] = field(default_factory=list)   # events of the open transaction


class Project:
    """An open VisemeLab project file; use Project.create / Project.open, then close()."""

    def __init__(self, path: Path, readonly: bool = False) -> None:
        """Private: use Project.open or Project.create."""
        self.path = path
        self.root = path.parent
        self.readonly = readonly
        self.events = ProjectEvents()
        self._local = threading.local()
        self._write_lock = threading.Lock()
        self._conns: list[tuple[threading.Thread, sqlite3.Connection]] = []
        self._conns_lock = threading.Lock()
        self._closed = False
        self._active = 0                     # operations under way in any thread
        self._idle = threading.Condition()

    # ------------------------------------------------------------ opening and closing

    @classmethod
    def create(cls, path: str | Path, overwrite: bool = False) -> "Project":
        """Make a new empty project file (suffix .vlab) and open it; refuses to replace a file
        unless overwrite=True."""
        path = Path(path).expanduser().resolve()
        files.create_file(path, overwrite=overwrite)
        return cls.open(path)

    @classmethod
    @contextmanager
    def creating(cls, path: str | Path) -> Iterator["Project"]:
        """A new project, filled inside the block and put at `path` only when the block ends
        well; ProjectExists (the block's work undone) if another program made `path` meanwhile.

        Nothing is at `path` while the block runs, so an interrupted first import leaves no
        empty project, and two first imports never replace each other's file.
        """
        path = Path(path).expanduser().resolve()
        tmp = files.new_file(path)
        try:
            project = cls.open(tmp)
            project.root = path.parent
            try:
                yield project
            finally:
                project.close()
        except BaseException:
            files.discard(tmp)
            raise
        files.publish(tmp, path)

    @classmethod
    def open(cls, path: str | Path, readonly: bool = False, quick_check: bool = True) -> "Project":
        """Open an existing project, upgrading an older schema (after a backup next to it).

        ProjectError when the file is missing, corrupt, not a project or of a newer schema; the
        file is then left byte-for-byte unchanged. quick_check runs SQLite's page check first.
        """
        path = Path(path).expanduser().resolve()
        version = files.probe(path, quick_check=quick_check)
        if version < SCHEMA_VERSION:
            if readonly:
                raise ProjectError(f"{path}: is of the older schema {version}; open it once "
                                   "for writing to upgrade it")
            files.upgrade(path, version)
        project = cls(path, readonly)
        try:
            with project._read() as con:
                files.check_contents(con, path)
        except BaseException:
            project.close()
            raise
        return project

    def close(self) -> None:
        """Close every thread's connection, after waiting for operations under way to end.

        Operations started later raise ProjectError; closing twice is harmless.
        """
        st = getattr(self._local, "state", None)
        if st is not None and (st.depth or st.reading):
            raise ProjectError(f"{self.path}: cannot close the project inside its own transaction")
        with self._idle:
            self._closed = True
            if not self._idle.wait_for(lambda: self._active == 0, timeout=LOCK_TIMEOUT):
                raise ProjectError(f"{self.path}: a job is still using the project; not closed")
        with self._conns_lock:
            conns, self._conns = self._conns, []
        for _, con in conns:
            try:
                con.close()
            except sqlite3.Error:
                pass

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "Project":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Project({str(self.path)!r}{', closed' if self._closed else ''})"

    # ------------------------------------------------------------ connections and transactions

    @contextmanager
    def _operation(self) -> Iterator[None]:
        """Count an outermost read or transaction, so close() can wait for it to end."""
        with self._idle:
            if self._closed:
                raise ProjectError(f"{self.path}: the project is closed")
            self._active += 1
        try:
            yield
        finally:
            with self._idle:
                self._active -= 1
                self._idle.notify_all()

    def _state(self) -> _ThreadState:
        if self._closed:
            raise ProjectError(f"{self.path}: the project is closed")
        st = getattr(self._local, "state", None)
        if st is None or st.con is None:
            con = files.connect(self.path, readonly=self.readonly)
            with self._conns_lock:
                if self._closed:
                    con.close()
                    raise ProjectError(f"{self.path}: the project is closed")
                alive = []
                for thread, c in self._conns:  # connections of finished threads are not needed
                    if thread.is_alive():
                        alive.append((thread, c))
                    else:
                        c.close()
                alive.append((threading.current_thread(), con))
                self._conns = alive
            st = self._local.state = _ThreadState(con)
        return st

    @contextmanager
    def _errors(self) -> Iterator[None]:
        """Turn SQLite's errors about the file into ProjectError (a corrupt row names the file)."""
        try:
            yield
        except CorruptRow as exc:
            if exc.path is not None:
                raise
            raise exc.with_path(self.path) from None
        except sqlite3.OperationalError as exc:
            text = str(exc)
            if "locked" in text or "busy" in text:
                raise ProjectError(f"{self.path}: the project is busy: another program or "
                                   f"import is writing to it ({text}); try again when it is "
                                   "done") from exc
            if "readonly" in text or "read-only" in text:
                raise ProjectError(f"{self.path}: cannot be written ({text})") from exc
            if "disk" in text or "I/O" in text or "full" in text:
                raise ProjectError(f"{self.path}: could not be written ({text})") from exc
            raise
        except sqlite3.DatabaseError as exc:
            if type(exc) is sqlite3.DatabaseError:  # SQLITE_CORRUPT / NOTADB
                raise files.corrupt(self.path, str(exc)) from exc
            raise

    @contextmanager
    def transaction(self) -> Iterator["Project"]:
        """Group edits into one transaction: all are committed at the end, or none on exception.

        Nested use joins the outer transaction (an inner failure rolls back the inner part and
        propagates). Events are emitted once the outermost transaction has committed.
        """
        if self.readonly:
            raise ProjectError(f"{self.path}: the project was opened read-only")
        st = self._state()
        if st.depth == 0:
            with self._operation():
                events = yield from self._transaction(st)
            for event in events:  # after the commit, outside every lock
                self.events.emit(event)
        else:
            yield from self._transaction(st)

    def _transaction(self, st: _ThreadState):
        """The body of transaction(): yields once; returns the events to emit after a commit."""
        outer = st.depth == 0
        if outer:
            if not self._write_lock.acquire(timeout=LOCK_TIMEOUT):
                raise ProjectError(f"{self.path}: another job has been writing to the project "
                                   f"for over {LOCK_TIMEOUT:.0f} s; try again when it is done")
            try:
                with self._errors():
                    st.con.execute("BEGIN IMMEDIATE")
            except BaseException:
                self._write_lock.release()
                raise
        else:
            savepoint = f"sp{st.depth}"
            st.con.execute(f"SAVEPOINT {savepoint}")
            n_pending = len(st.pending)
        st.depth += 1
        events: list[tuple[str, tuple]] = []
        try:
            try:
                with self._errors():
                    yield self
            except BaseException:
                st.depth -= 1
                if outer:
                    st.pending.clear()
                else:
                    del st.pending[n_pending:]
                # SQLite may have rolled back already (disk full, I/O error): never mask the cause
                if st.con.in_transaction:
                    with contextlib.suppress(sqlite3.Error):
                        if outer:
                            st.con.execute("ROLLBACK")
                        else:
                            st.con.execute(f"ROLLBACK TO {savepoint}")
                            st.con.execute(f"RELEASE {savepoint}")
                raise
            st.depth -= 1
            if outer:
                try:
                    with self._errors():
                        st.con.execute("COMMIT")
                except BaseException:
                    st.pending.clear()
                    if not st.con.in_transaction:
                        raise
                    st.con.execute("ROLLBACK")
                    raise
                events, st.pending = merge_events(st.pending), []
            else:
                st.con.execute(f"RELEASE {savepoint}")
        finally:
            if outer:
                self._write_lock.release()
        return events

    @contextmanager
    def _write(self, event: StoreEvent | None = None) -> Iterator[sqlite3.Connection]:
        """One edit: its own transaction, or part of the thread's open one; queues its event."""
        with self.transaction():
            st = self._state()
            yield st.con
            if event is not None:
                st.pending.append(event)

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """A consistent snapshot for a read (inside a transaction: that transaction's view)."""
        st = self._state()
        if st.depth or st.reading:
            with self._errors():
                yield st.con
            return
        with self._operation():
            with self._errors():
                st.con.execute("BEGIN")
            st.reading += 1
            try:
                with self._errors():
                    yield st.con
            finally:
                st.reading -= 1
                if st.con.in_transaction:
                    try:
                        st.con.execute("COMMIT")  # ends the read snapshot; nothing was written
                    except sqlite3.Error:
                        pass

    def check(self) -> list[str]:
        """SQLite's full integrity check of the file; an empty list means no damage found."""
        with self._read() as con:
            rows = [str(r[0]) for r in con.execute("PRAGMA integrity_check(20)")]
        return [] if rows == ["ok"] else rows

    def verify(self) -> None:
        """Decode every row once; CorruptRow names table, row and column of the first bad value.

        For a workstation about to show the project: a damaged row is refused at open, with a
        message, rather than when a view meets it.
        """
        with self._read() as con:
            for rec in rc.recordings(con):
                mk.load_markers(con, rec.id)
                mk.corrections(con, rec.id)
                rc.load_alignment(con, rec.id)
                rc.load_features(con, rec.id)
                for kind in rc.MEDIA_KINDS:
                    rel = rc.media_rel(con, rec.id, kind)
                    if rel is not None:
                        try:
                            rc.resolve_media(con, rec.id, kind, rel, self.root)
                        except BadInput:
                            pass             # said by missing_media(), relinked when asked
            rc.load_viseme_db(con)
            rc.viseme_db_report(con)
            rc.evaluations(con)
            for m in rc.models(con):
                rc.load_model(con, m["name"])

    def meta(self) -> dict[str, str]:
        """The meta table (application, schema_version, created, created_with, ...)."""
        with self._read() as con:
            return dict(con.execute("SELECT key, value FROM meta"))

    # ------------------------------------------------------------ recordings and media

    def add_recording(self, rec: Recording) -> None:
        """Add a recording; absolute media paths are stored relative to the project folder."""
        with self._write(StoreEvent(Topic.RECORDINGS)) as con:
            rc.add_recording(con, rec, self.root)
            vs.data_edited(con, f"recording {rec.id} added")

    def update_recording(self, rec: Recording) -> None:
        """Replace the stored fields of the recording with id rec.id."""
        with self._write(StoreEvent(Topic.RECORDINGS)) as con:
            rc.update_recording(con, rec, self.root)

    def recordings(self) -> list[Recording]:
        """All recordings in import order (media paths relative to the project folder)."""
        with self._read() as con:
            return rc.recordings(con)

    def recording(self, rec_id: str) -> Recording:
        """One recording; BadInput when there is none with that id."""
        with self._read() as con:
            rec = rc.recording(con, rec_id)
        if rec is None:
            raise BadInput(f"the project has no recording {rec_id!r}")
        return rec

    def remove_recording(self, rec_id: str) -> None:
        """Remove a recording with its markers, corrections, alignment and features (not media)."""
        with self._write(StoreEvent(Topic.RECORDINGS)) as con:
            rc.require_recording(con, rec_id)
            con.execute("DELETE FROM recordings WHERE id = ?", (rec_id,))
            vs.data_edited(con, f"recording {rec_id} removed")
            con.execute("DELETE FROM meta WHERE key = ?", (f"tracking_method/{rec_id}",))

    def tracking_method(self, rec_id: str) -> str | None:
        """The tracking method chosen for a recording ("markers" | "markerless"), None if unset."""
        with self._read() as con:
            row = con.execute("SELECT value FROM meta WHERE key = ?",
                              (f"tracking_method/{rec_id}",)).fetchone()
        return None if row is None else str(row[0])

    def set_tracking_method(self, rec_id: str, method: str | None) -> None:
        """Store (or with None clear) a recording's tracking method."""
        if method not in (None, "markers", "markerless"):
            raise BadInput(f"tracking method must be markers or markerless, not {method!r}")
        with self._write(StoreEvent(Topic.RECORDINGS)) as con:
            rc.require_recording(con, rec_id)
            con.execute("DELETE FROM meta WHERE key = ?", (f"tracking_method/{rec_id}",))
            if method is not None:
                con.execute("INSERT INTO meta (key, value) VALUES (?, ?)",
                            (f"tracking_method/{rec_id}", method))

    def media_path(self, rec_id: str, kind: str) -> Path | None:
        """The absolute path of a recording's "video" or "audio" (None if it has none).

        The one resolver of stored media paths: BadInput (naming the project) for a path that
        is absolute or leads out of the project folder and the folders media came from.
        """
        with self._read() as con:
            rel = rc.media_rel(con, rec_id, kind)
            if rel is None:
                return None
            try:
                return rc.resolve_media(con, rec_id, kind, rel, self.root)
            except BadInput as exc:
                raise BadInput(exc.message, file=str(self.path), where=exc.where,
                               hint=exc.hint) from None

    def relink_media(self, rec_id: str, kind: str, new_abs_path: str | Path | None) -> None:
        """Point a recording's media at another file (stored relative); tracks are kept."""
        rel = None
        if new_abs_path is not None:
            p = Path(new_abs_path).expanduser().resolve()
            if not p.is_file():
                raise BadInput("there is no such media file", file=str(p))
            rel = rc.relative_media(p, self.root)
        with self._write(StoreEvent(Topic.RECORDINGS)) as con:
            rc.set_media(con, rec_id, kind, rel, self.root)

    def missing_media(self) -> list[tuple[str, str, str]]:
        """(rec_id, kind, stored relative path) of every media file that is not there."""
        with self._read() as con:
            return rc.missing_media(con, self.root)

    # ------------------------------------------------------------ markers

    def save_markers(self, rec_id: str, track: MarkerTrack | None) -> None:
        """Replace the whole marker track of a recording (None removes it)."""
        with self._write(StoreEvent(Topic.MARKERS, rec_id)) as con:
            rc.require_recording(con, rec_id)
            mk.save_markers(con, rec_id, track)
            vs.data_edited(con, f"markers of {rec_id}")

    def load_markers(self, rec_id: str) -> MarkerTrack | None:
        """The marker track of a recording, or None when it has none."""
        with self._read() as con:
            return mk.load_markers(con, rec_id)

    def update_points(self, rec_id: str, frames, marker_idx, xy, status, conf,
                      flags: FlagsArg = None) -> None:
        """Overwrite only the given points (arrays of one length N, xy (N, 2)), in one transaction.

        flags: None leaves flags alone; a list of N reason lists (None entries = leave) or a dict
        {(frame, marker): reasons} replaces the reasons of those points ([] clears them).
        """
        with self.transaction():
            st = self._state()
            rc.require_recording(st.con, rec_id)
            frames_touched = mk.update_points(st.con, rec_id, frames, marker_idx, xy, status, conf,
                                              flags)
            vs.data_edited(st.con, f"markers of {rec_id}")
            st.pending.append(StoreEvent(Topic.MARKERS, rec_id, tuple(frames_touched)))

    def log_correction(self, rec_id: str, frame: int, marker: int | str, old_xy, new_xy,
                       note: str = "") -> Correction:
        """Append a manual correction of one point to the recording's correction log."""
        with self._write(StoreEvent(Topic.CORRECTIONS, rec_id)) as con:
            rc.require_recording(con, rec_id)
            return mk.log_correction(con, rec_id, frame, marker, old_xy, new_xy, note)

    def corrections(self, rec_id: str) -> list[Correction]:
        """The correction log of a recording, oldest first."""
        with self._read() as con:
            return mk.corrections(con, rec_id)

    # ------------------------------------------------------------ alignments and features

    def save_alignment(self, rec_id: str, alignment: Alignment | None) -> None:
        """Replace the alignment of a recording (None removes it)."""
        with self._write(StoreEvent(Topic.ALIGNMENT, rec_id)) as con:
            rc.require_recording(con, rec_id)
            rc.save_alignment(con, rec_id, alignment)
            vs.data_edited(con, f"alignment of {rec_id}")

    def load_alignment(self, rec_id: str) -> Alignment | None:
        with self._read() as con:
            return rc.load_alignment(con, rec_id)

    def alignment_calibration(self) -> dict | None:
        """The project's alignment calibration (core.alignment.calibrate JSON), None if unset."""
        with self._read() as con:
            row = con.execute("SELECT value FROM meta WHERE key = 'alignment_calibration'"
                              ).fetchone()
        if row is None:
            return None
        try:
            return json.loads(row[0])
        except ValueError:
            return None

    def set_alignment_calibration(self, calibration: dict | None) -> None:
        """Store (or with None clear) the project's alignment calibration, in the meta table."""
        with self._write() as con:
            con.execute("DELETE FROM meta WHERE key = 'alignment_calibration'")
            if calibration is not None:
                con.execute("INSERT INTO meta (key, value) VALUES ('alignment_calibration', ?)",
                            (json.dumps(calibration, ensure_ascii=False),))

    def save_features(self, rec_id: str, features: FeatureTrack | None) -> None:
        """Replace the feature track of a recording (None removes it)."""
        with self._write(StoreEvent(Topic.FEATURES, rec_id)) as con:
            rc.require_recording(con, rec_id)
            rc.save_features(con, rec_id, features)
            vs.data_edited(con, f"features of {rec_id}")

    def load_features(self, rec_id: str) -> FeatureTrack | None:
        with self._read() as con:
            return rc.load_features(con, rec_id)

    # ------------------------------------------------------------ viseme database, models

    def save_viseme_db(self, db: VisemeDB, report: dict, data_version: int | None = None) -> None:
        """Replace the project's viseme database and its build report; record the data version
        it was built from (read it with versions() before reading the utterances; None: now)."""
        with self._write(StoreEvent(Topic.DATABASE)) as con:
            rc.save_viseme_db(con, db, report)
            vs.database_built(con, data_version)

    def load_viseme_db(self) -> VisemeDB | None:
        with self._read() as con:
            return rc.load_viseme_db(con)

    def versions(self) -> dict:
        """{"data", "database", "database_data", "data_changed"}: see core.store.versions."""
        with self._read() as con:
            return vs.versions(con)

    def load_viseme_db_versioned(self) -> tuple[VisemeDB | None, int | None]:
        """The viseme database and its database version, read in one snapshot."""
        with self._read() as con:
            return rc.load_viseme_db(con), vs.get_int(con, vs.DATABASE)

    def viseme_db_report(self) -> dict | None:
        """The build report saved with the viseme database, or None when there is no database."""
        with self._read() as con:
            return rc.viseme_db_report(con)

    def save_model(self, name: str, model_json: str, meta: dict) -> None:
        """Store (or replace) a model's JSON text under a name, with metadata."""
        with self._write(StoreEvent(Topic.MODELS)) as con:
            rc.save_model(con, name, model_json, meta)

    def load_model(self, name: str) -> str:
        """A stored model's JSON text; BadInput naming the stored models if there is none."""
        with self._read() as con:
            return rc.load_model(con, name)

    def remove_model(self, name: str) -> None:
        with self._write(StoreEvent(Topic.MODELS)) as con:
            rc.remove_model(con, name)

    def models(self) -> list[dict]:
        """[{"name", "meta", "created"}] of the stored models, oldest first."""
        with self._read() as con:
            return rc.models(con)

    def save_evaluation(self, name: str, result: dict) -> None:
        """Store (or replace) an evaluation result (JSON-able dict) under a name."""
        with self._write(StoreEvent(Topic.EVALUATIONS)) as con:
            rc.save_evaluation(con, name, result)

    def evaluations(self) -> list[dict]:
        """[{"name", "result", "created"}] of the stored evaluations, oldest first."""
        with self._read() as con:
            return rc.evaluations(con)

    # ------------------------------------------------------------ everything per recording

    def utterance(self, rec_id: str) -> Utterance:
        """One recording joined with its alignment, markers and features (one snapshot)."""
        with self._read() as con:
            rec = rc.recording(con, rec_id)
            if rec is None:
                raise BadInput(f"the project has no recording {rec_id!r}")
            return Utterance(rec, rc.load_alignment(con, rec_id), mk.load_markers(con, rec_id),
                             rc.load_features(con, rec_id))

    def utterances(self) -> Iterator[Utterance]:
        """Every recording (import order) joined with its alignment, markers and features."""
        for rec in self.recordings():
            try:
                yield self.utterance(rec.id)
            except BadInput:  # removed by another thread meanwhile
                continue
