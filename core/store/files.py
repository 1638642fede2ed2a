"""Project files on disk: check one read-only before use, create one, connect to one, upgrade one."""
from __future__ import annotations

import errno
import os
import re
import secrets
import sqlite3
from importlib import resources
from pathlib import Path

from ..errors import BadInput, ProjectError
from .codec import now
from .migrations import APPLICATION_ID, APPLICATION_NAME, SCHEMA_VERSION, migrate

SUFFIX = ".vlab"
SQLITE_MAGIC = b"SQLite format 3\x00"
BUSY_TIMEOUT = 10.0
"""Seconds SQLite waits for another program's write lock before giving up."""


def schema_sql() -> str:
    """The text of core/schema.sql (what a new project gets)."""
    return resources.files("core").joinpath("schema.sql").read_text(encoding="utf-8")


def schema_tables() -> frozenset[str]:
    """Names of the tables a current-schema project has."""
    return frozenset(re.findall(r"CREATE TABLE (\w+)", schema_sql()))


def sidecars(path: Path) -> tuple[Path, Path]:
    """SQLite's WAL and shared-memory files next to a project file."""
    return Path(f"{path}-wal"), Path(f"{path}-shm")


def _app_version() -> str:
    try:
        from importlib.metadata import version
        return f"visemelab {version('visemelab')}"
    except Exception:  # not installed (running from a source tree)
        return "visemelab (source tree)"


def corrupt(path: Path, reason: str) -> ProjectError:
    return ProjectError(f"{path}: the project file is corrupt: {reason}. "
                        "Restore it from a backup; VisemeLab did not change it.")


def not_project(path: Path, reason: str) -> ProjectError:
    return ProjectError(f"{path}: not a VisemeLab project ({reason})")


def newer(path: Path, version: int) -> ProjectError:
    return ProjectError(f"{path}: was made by a newer VisemeLab (schema {version}, this one reads "
                        f"up to {SCHEMA_VERSION}); update VisemeLab to open it")


def _check_header(path: Path, head: bytes, size: int) -> tuple[int, int]:
    """Check the 100-byte SQLite header; return (application_id, user_version) from it."""
    if not head or not head.startswith(SQLITE_MAGIC[:len(head)]):
        reason = "the file is empty" if not head else "it is not an SQLite database"
        if path.suffix.lower() == SUFFIX:  # a .vlab that is not SQLite was damaged or overwritten
            raise corrupt(path, reason)
        raise not_project(path, reason)
    if len(head) < 100:
        raise corrupt(path, f"truncated to {size} bytes")
    page_size = int.from_bytes(head[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise corrupt(path, "its SQLite header is damaged")
    if size % page_size:
        raise corrupt(path, f"truncated ({size} bytes is not a whole number of {page_size}-byte pages)")
    n_pages = int.from_bytes(head[28:32], "big")
    announced = n_pages * page_size
    if n_pages and head[24:28] == head[92:96] and size < announced and not sidecars(path)[0].exists():
        raise corrupt(path, f"truncated ({size} of the {announced} bytes its header announces)")
    return (int.from_bytes(head[68:72], "big", signed=True),
            int.from_bytes(head[60:64], "big", signed=True))


def check_contents(con: sqlite3.Connection, path: Path, quick_check: bool = False) -> int:
    """Check tables and meta of an open project (raises ProjectError); return its schema version."""
    version = con.execute("PRAGMA user_version").fetchone()[0]
    if con.execute("PRAGMA application_id").fetchone()[0] != APPLICATION_ID:
        raise not_project(path, "an SQLite database of another program")
    if version > SCHEMA_VERSION:
        raise newer(path, version)
    if version < 1:
        raise corrupt(path, "it has no schema version")
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if "meta" not in tables:
        raise corrupt(path, "its meta table is missing")
    app = con.execute("SELECT value FROM meta WHERE key = 'application'").fetchone()
    if app is None or app[0] != APPLICATION_NAME:
        raise corrupt(path, "its meta table does not name VisemeLab")
    if version == SCHEMA_VERSION and (missing := sorted(schema_tables() - tables)):
        raise corrupt(path, f"table(s) {', '.join(missing)} are missing")
    extra = con.execute("SELECT type, name FROM sqlite_master WHERE type IN ('trigger', 'view') "
                        "ORDER BY name").fetchall()
    if extra:      # VisemeLab makes none; one added by another program could fail or fake edits
        raise corrupt(path, f"it holds a {extra[0][0]} {extra[0][1]!r} that VisemeLab never makes")
    if quick_check:
        rows = con.execute("PRAGMA quick_check(5)").fetchall()
        if rows != [("ok",)]:
            raise corrupt(path, "SQLite finds damage: " + "; ".join(str(r[0]) for r in rows))
    return version


def probe(path: Path, quick_check: bool = True) -> int:
    """Check, writing nothing, that `path` is a project this version can open; return its schema.

    Reads the header by hand, then the tables through an immutable read-only connection, so a
    file that fails is left byte-for-byte unchanged and no -wal/-shm files appear next to it.
    """
    if not path.exists():
        raise ProjectError(f"{path}: no such project file")
    if not path.is_file():
        raise ProjectError(f"{path}: is not a file (a project is one .vlab file)")
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(100)
    except OSError as exc:
        raise ProjectError(f"{path}: cannot be read ({exc.strerror})") from exc
    app_id, version = _check_header(path, head, size)
    if app_id != APPLICATION_ID:
        raise not_project(path, "an SQLite database of another program")
    if version > SCHEMA_VERSION:
        raise newer(path, version)
    wal = sidecars(path)[0].exists()  # left by a crash or by another program using the project
    uri = path.as_uri() + ("?mode=ro" if wal else "?mode=ro&immutable=1")
    con = None
    try:
        con = sqlite3.connect(uri, uri=True, isolation_level=None)
        return check_contents(con, path, quick_check)
    except sqlite3.OperationalError as exc:
        if wal:  # the WAL needs recovery, which needs write access: the caller checks after connecting
            return version
        raise corrupt(path, str(exc)) from exc
    except sqlite3.DatabaseError as exc:
        raise corrupt(path, str(exc)) from exc
    finally:
        if con is not None:
            con.close()


def connect(path: Path, readonly: bool = False) -> sqlite3.Connection:
    """A connection to an existing project: WAL, synchronous=FULL, foreign keys on, any thread."""
    if readonly:
        writable_dir = os.access(path.parent, os.W_OK)
        uri = path.as_uri() + ("?mode=ro" if writable_dir else "?mode=ro&immutable=1")
    else:
        uri = path.as_uri() + "?mode=rw"
    try:
        con = sqlite3.connect(uri, uri=True, isolation_level=None, check_same_thread=False,
                              timeout=BUSY_TIMEOUT)
        con.execute("PRAGMA foreign_keys = ON")
        if not readonly:
            con.execute("PRAGMA journal_mode = WAL")
            # FULL: each commit fsyncs the WAL, so an edit survives power loss, not only a crash.
            con.execute("PRAGMA synchronous = FULL")
    except sqlite3.OperationalError as exc:
        raise ProjectError(f"{path}: cannot be opened {'for reading' if readonly else 'for writing'} "
                           f"({exc})") from exc
    return con


class ProjectExists(ProjectError):
    """Another program made the project file while this one was being made."""


def check_new_path(path: Path) -> None:
    """BadInput unless `path` can be a new project: a .vlab name whose folder exists or can be
    made (it is made)."""
    if path.suffix.lower() != SUFFIX:
        raise BadInput(f"a project file name must end in {SUFFIX}", file=str(path),
                       hint=f"use {path.with_suffix(SUFFIX).name}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot make the folder for the new project ({exc.strerror or exc})",
                       file=str(path)) from None


def _unwritable(path: Path, exc: BaseException) -> ProjectError:
    reason = getattr(exc, "strerror", None) or str(exc)
    return ProjectError(f"{path}: cannot create the project here ({reason}); is the folder "
                        "writable and the disk not full?")


def _clean_stale(path: Path) -> None:
    """Remove temporary files of project creations whose process has died (killed mid-import)."""
    prefix = f".{path.name}.new-"
    for tmp in path.parent.glob(prefix + "*"):
        pid = tmp.name[len(prefix):].split(".")[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


def new_file(path: Path) -> Path:
    """Write a new empty project beside `path` under a temporary name; return that name.

    Nothing appears at `path` itself: publish() puts it there, so there is never half a project
    and an interrupted creation leaves no empty one.
    """
    check_new_path(path)
    _clean_stale(path)
    tmp = path.with_name(f".{path.name}.new-{os.getpid()}.{secrets.token_hex(4)}")
    for p in (tmp, *sidecars(tmp)):
        p.unlink(missing_ok=True)
    try:
        con = sqlite3.connect(tmp, isolation_level=None)
        try:
            con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            con.execute("PRAGMA journal_mode = WAL")
            con.executescript(schema_sql())
            con.execute("BEGIN")
            con.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", [
                ("application", APPLICATION_NAME), ("schema_version", str(SCHEMA_VERSION)),
                ("created", now()), ("created_with", _app_version())])
            con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            con.execute("COMMIT")
        finally:
            con.close()
    except (OSError, sqlite3.Error) as exc:
        discard(tmp)
        raise _unwritable(path, exc) from None
    return tmp


def discard(tmp: Path) -> None:
    """Remove a temporary project file and its sidecars."""
    for p in (tmp, *sidecars(tmp)):
        p.unlink(missing_ok=True)


def publish(tmp: Path, path: Path, overwrite: bool = False) -> None:
    """Move a finished temporary project to `path`; ProjectExists if one appeared there meanwhile
    (without overwrite a hard link makes the move fail rather than replace it)."""
    try:
        if overwrite:
            for p in sidecars(path):  # a stale WAL of the replaced file must never meet the new one
                p.unlink(missing_ok=True)
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise ProjectExists(f"{path}: another program made this project meanwhile") from None
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EXDEV, errno.EMLINK):
                    raise
                if path.exists():     # no hard links here (some network drives): check, then move
                    raise ProjectExists(f"{path}: another program made this project meanwhile")
                os.replace(tmp, path)
    except ProjectError:
        raise
    except OSError as exc:
        raise _unwritable(path, exc) from None
    finally:
        discard(tmp)


def create_file(path: Path, overwrite: bool = False) -> None:
    """Write a new empty project at `path` (via a temporary file, so there is never half a project)."""
    check_new_path(path)
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise ProjectError(f"{path}: already exists; VisemeLab does not replace a project "
                               f"file (choose another name, or open this one)")
        if not path.is_file():
            raise ProjectError(f"{path}: exists and is not a file; not replacing it")
    publish(new_file(path), path, overwrite)


def upgrade(path: Path, version: int) -> Path:
    """Back the file up next to itself, then migrate it to SCHEMA_VERSION in one transaction."""
    backup = path.with_name(f"{path.stem}.schema{version}-backup{SUFFIX}")
    n = 1
    while backup.exists():
        n += 1
        backup = path.with_name(f"{path.stem}.schema{version}-backup{n}{SUFFIX}")
    con = connect(path)
    try:
        dst = sqlite3.connect(backup)
        try:
            con.backup(dst)
        finally:
            dst.close()
        con.execute("BEGIN IMMEDIATE")
        try:
            migrate(con, version)
            con.execute("COMMIT")
        except Exception as exc:
            con.execute("ROLLBACK")
            raise ProjectError(f"{path}: could not upgrade it from schema {version} to "
                               f"{SCHEMA_VERSION} ({exc}); the file is unchanged") from exc
    except sqlite3.Error as exc:
        raise ProjectError(f"{path}: could not upgrade it ({exc})") from exc
    finally:
        con.close()
    return backup
