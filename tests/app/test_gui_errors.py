"""The workstation's error paths: bad input in a job or a file is shown to the user, never a crash,
and the open project stays open and unchanged."""
from __future__ import annotations

import hashlib
import shutil
import sqlite3

import pytest

from core.model import PointStatus
from core.store import Project


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _rows(path) -> list:
    """Every row of every table (the project's content, independent of page layout)."""
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        tables = [r[0] for r in con.execute(
            "SELECT name FROM sqlite_master WHERE type='table' ORDER BY name")]
        return [(t, sorted(map(repr, con.execute(f"SELECT * FROM '{t}'")))) for t in tables]
    finally:
        con.close()


def _bad_project(kind: str, tmp_path, project_path):
    p = tmp_path / "bad" / f"{kind}.vlab"
    p.parent.mkdir()
    if kind == "text":
        p.write_text("these are my notes, not a project\n")
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "truncated":
        p.write_bytes(project_path.read_bytes()[:3000])
    elif kind == "newer":
        shutil.copy(project_path, p)
        con = sqlite3.connect(p)
        con.execute("PRAGMA user_version = 999")
        con.commit()
        con.close()
    return p


@pytest.mark.parametrize("kind, message", [
    ("text", "not an SQLite database"), ("empty", "the file is empty"),
    ("truncated", "truncated"), ("newer", "newer VisemeLab (schema 999")])
def test_file_open_of_a_bad_project_shows_why_and_keeps_the_current_one(
        kind, message, make_window, project_path, prompts, tmp_path):
    w = make_window(project_path)
    current = w.ctx.project
    bad = _bad_project(kind, tmp_path, project_path)
    before = _digest(bad)
    prompts.open_path = bad
    w.open_project_dialog()                              # File ▸ Open…
    title, text = prompts.errors[-1]
    assert message in text and bad.name in text, text
    assert w.ctx.project is current and current.recordings()   # still open, still usable
    assert w.windowTitle() == f"VisemeLab — {project_path.name}"
    assert _digest(bad) == before                        # the bad file was not touched
    assert sorted(p.name for p in bad.parent.iterdir()) == [bad.name]   # no -wal / backup


def test_new_project_over_an_existing_file_is_refused(make_window, project_path, prompts,
                                                      tmp_path):
    w = make_window(project_path)
    mine = tmp_path / "mine.vlab"
    mine.write_text("my own file")
    prompts.new_path = mine
    w.new_project()
    text = prompts.errors[-1][1]
    assert "already exists" in text and "overwrite=True" not in text
    assert mine.read_text() == "my own file"
    assert w.ctx.project is not None and w.ctx.project.path == project_path.resolve()


def test_bad_input_in_a_job_is_shown_with_its_file(make_window, prompts, tmp_path, qtbot):
    empty = tmp_path / "empty.vlab"
    Project.create(empty).close()
    w = make_window(empty)
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=10000) as done:
        w.build_database()
    assert done.args[0].kind == "failed"
    title, text = prompts.errors[-1]
    assert title == "Building the viseme database"
    assert "the project has no utterances" in text and "empty.vlab" in text
    assert "Traceback" not in text
    assert w.statusBar().currentMessage().endswith("failed")
    assert w.ctx.project.load_viseme_db() is None


def test_a_bug_in_a_job_is_reported_as_a_bug(make_window, project_path, prompts, qtbot, capsys):
    w = make_window(project_path)
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=10000):
        w.ctx.run_replacing("Counting", lambda p, job: 1 / 0, on_failed=w._job_failed)
    text = prompts.errors[-1][1]
    assert "internal error (a bug" in text and "ZeroDivisionError" in text
    assert "ZeroDivisionError" in capsys.readouterr().err     # the trace, for a bug report
    assert w.ctx.project is not None


def _import(w, qtbot, folder, prompts):
    prompts.corpus = folder
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.import_corpus()                        # reads the preview in the worker
    if w.ctx.runner.busy:                        # confirmed: the import job runs
        with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
            pass


def test_import_of_a_broken_corpus_shows_the_file_and_changes_nothing(
        make_window, project_path, gui_corpus, prompts, tmp_path, qtbot):
    folder = tmp_path / "more"
    folder.mkdir()
    for f in gui_corpus.glob("demo_0001.*"):
        shutil.copy(f, folder / f.name.replace("demo_0001", "extra_01"))
    shutil.copy(gui_corpus / "demo_0000.TextGrid", folder / "extra_02.TextGrid")
    (folder / "extra_02.features.csv").write_text("time,top_y\n0.0,abc\n")
    w = make_window(project_path)
    before = _rows(project_path)
    _import(w, qtbot, folder, prompts)
    text = prompts.errors[-1][1]
    assert "extra_02.features.csv" in text and "missing column(s) bottom_y" in text, text
    assert w.ctx.runner.last_outcome.kind == "failed"
    assert _rows(project_path) == before


@pytest.mark.parametrize("answer", [False, True])
def test_import_of_recordings_already_there_asks_first(
        answer, make_window, project_path, gui_corpus, prompts, qtbot, monkeypatch):
    asked = []
    monkeypatch.setattr(prompts, "confirm",
                        lambda parent, title, text: asked.append((title, text)) or answer)
    w = make_window(project_path)
    before = _rows(project_path)
    _import(w, qtbot, gui_corpus, prompts)
    assert asked and "demo_0000" in asked[0][1] and "already in the project" in asked[0][1]
    assert not prompts.errors, prompts.errors
    p = w.ctx.project
    status = p.load_markers("demo_0000").status[[4, 11, 17], 2]   # the fixture flagged these
    if answer:
        assert w.ctx.runner.last_outcome.kind == "done"
        assert sorted(r.id for r in p.recordings()) == ["demo_0000", "demo_0001"]
        assert (status == PointStatus.AUTO).all()                 # replaced by the folder's
    else:
        assert w.ctx.runner.last_outcome.label.startswith("Reading")   # no import job ran
        qtbot.waitUntil(lambda: "unchanged" in w.statusBar().currentMessage(), timeout=2000)
        assert (status == PointStatus.FLAGGED).all()
        assert _rows(project_path) == before


def _private_project(gui_corpus, tmp_path):
    """A project of a private copy of the corpus (a test may damage its media)."""
    from core.project_ops import import_corpus
    folder = tmp_path / "own-corpus"
    shutil.copytree(gui_corpus, folder)
    path = tmp_path / "own.vlab"
    with Project.create(path) as p:
        import_corpus(p, folder)
    return path, folder


def test_a_corrupt_video_is_reported_on_the_recording_not_a_crash(
        make_window, gui_corpus, tmp_path, qtbot):
    path, folder = _private_project(gui_corpus, tmp_path)
    (folder / "demo_0000.avi").write_bytes(b"\x00garbage" * 500)   # went bad after import
    w = make_window(path)
    w.set_workspace("tracking")
    w.open_recording("demo_0000")
    qtbot.waitUntil(lambda: bool(w.ctx.session.media_error), timeout=5000)
    assert "cannot" in w.ctx.session.media_error and "demo_0000" in w.ctx.session.media_error
    assert w.ctx.session.track is not None                  # the track is still there to edit
    assert "cannot" in w.rec_info.text()


def test_tracking_a_video_that_went_bad_shows_the_file(make_window, gui_corpus, prompts, tmp_path,
                                                       qtbot):
    from core.project_ops import import_corpus
    folder = tmp_path / "videos"
    folder.mkdir()
    for suffix in (".TextGrid", ".avi"):                      # video only: untracked
        shutil.copy(gui_corpus / f"demo_0001{suffix}", folder / f"demo_0001{suffix}")
    path = tmp_path / "v.vlab"
    with Project.create(path) as p:
        import_corpus(p, folder)
    (folder / "demo_0001.avi").write_bytes(b"")               # then the file was emptied
    w = make_window(path)
    ws = w.set_workspace("tracking")
    before = _rows(path)
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000) as done:
        ws.track_untracked()
    assert done.args[0].kind == "failed"
    title, text = prompts.errors[-1]
    assert title.startswith("Track 1 recording") and "demo_0001.avi" in text and "empty" in text
    assert _rows(path) == before
