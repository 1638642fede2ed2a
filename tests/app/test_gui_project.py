"""Project handling in the shell: crash safety, moved media, import preview, settings, jobs."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt

from core.model import PointStatus
from core.store import Project

REPO = Path(__file__).resolve().parents[2]


def test_edit_survives_sigkill(project_path, tmp_path):
    """An edit made in the GUI is in SQLite at once: kill -9 after it, reopen, find it."""
    script = tmp_path / "edit.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(REPO)!r})
        from PySide6.QtCore import QPoint, QSettings, Qt
        from PySide6.QtTest import QTest
        from app.context import AppContext
        from app.main_window import MainWindow, create_app
        app = create_app()
        ctx = AppContext(settings=QSettings({str(tmp_path / 's.ini')!r}, QSettings.Format.IniFormat))
        w = MainWindow(ctx); w.resize(1200, 800); w.show()
        w.open_project({str(project_path)!r})
        ws = w.set_workspace("tracking"); w.open_recording("demo_0000"); ctx.session.set_frame(8)
        app.processEvents()
        vp = ws.view.viewport(); start = ws.view.marker_view_pos(1)
        QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, start)
        QTest.mouseMove(vp, start + QPoint(30, 20))
        QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                           start + QPoint(30, 20))
        x, y = (float(v) for v in ctx.session.track.xy[8, 1])
        print(f"EDITED {{x!r}} {{y!r}}", flush=True)
        app.exec()   # keeps running until killed
    """))
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        timer = threading.Timer(60, proc.kill)
        timer.start()
        line = proc.stdout.readline()
        timer.cancel()
        assert line.startswith("EDITED"), proc.stderr.read() if proc.poll() is not None else line
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    x, y = (float(v) for v in line.split()[1:3])
    with Project.open(project_path) as p:
        t = p.load_markers("demo_0000")
        np.testing.assert_allclose(t.xy[8, 1], [x, y])
        assert t.status[8, 1] == PointStatus.CORRECTED
        assert p.corrections("demo_0000")[-1].frame == 8


def _move_media(project_path, corpus, dest):
    """Copy the corpus's videos to `dest` and repoint the project at a folder that is gone."""
    dest.mkdir()
    with Project.open(project_path) as p:
        for rec in p.recordings():
            src = p.media_path(rec.id, "video")
            shutil.copy(src, dest / src.name)
        # simulate a move: the project's own copy of the media vanishes
        gone = project_path.parent / "gone"
        gone.mkdir()
        for rec in p.recordings():
            tmp = gone / Path(rec.video).name
            shutil.copy(p.media_path(rec.id, "video"), tmp)
            p.relink_media(rec.id, "video", tmp)
        shutil.rmtree(gone)
        return {r.id: p.load_markers(r.id) for r in p.recordings()}, \
            {r.id: p.corrections(r.id) for r in p.recordings()}


def _corrected(project_path):
    with Project.open(project_path) as p:
        t = p.load_markers("demo_0000")
        p.update_points("demo_0000", np.array([3]), np.array([0]), t.xy[[3], 0] + 2.0,
                        np.array([PointStatus.CORRECTED], np.int8), np.ones(1, np.float32))
        p.log_correction("demo_0000", 3, 0, tuple(t.xy[3, 0]), tuple(t.xy[3, 0] + 2.0))


def test_moved_media_is_asked_for_and_relinked(make_window, project_path, gui_corpus, prompts,
                                              tmp_path):
    _corrected(project_path)
    tracks, logs = _move_media(project_path, gui_corpus, tmp_path / "moved")
    prompts.relink_answer = tmp_path / "moved" / "demo_0000.avi"
    w = make_window(project_path)
    # asked once: the second file was found in the same new folder
    assert [a[:3] for a in prompts.asked] == [("relink", "demo_0000", "video")]
    p = w.ctx.project
    assert p.missing_media() == []
    for rec_id, t in tracks.items():
        assert p.media_path(rec_id, "video") == (tmp_path / "moved" / f"{rec_id}.avi").resolve()
        new = p.load_markers(rec_id)
        np.testing.assert_array_equal(new.xy, t.xy)
        np.testing.assert_array_equal(new.status, t.status)
        assert new.flags == t.flags
        assert p.corrections(rec_id) == logs[rec_id]
    w.open_recording("demo_0000")
    assert w.ctx.session.frames is not None and w.ctx.session.media_error == ""
    assert not any(r.startswith("⚠") for r in
                   (w.recordings.topLevelItem(i).text(0) for i in range(2)))


def test_moved_media_skipped_keeps_tracks(make_window, project_path, gui_corpus, prompts,
                                         tmp_path, qtbot):
    _corrected(project_path)
    tracks, logs = _move_media(project_path, gui_corpus, tmp_path / "moved")
    prompts.relink_answer = None          # the user cancels
    w = make_window(project_path)
    assert len(prompts.asked) == 1        # one "skip" is not asked again for each file
    p = w.ctx.project
    assert len(p.missing_media()) == 2
    for rec_id, t in tracks.items():
        np.testing.assert_array_equal(p.load_markers(rec_id).xy, t.xy)
        assert p.corrections(rec_id) == logs[rec_id]
    qtbot.waitUntil(lambda: w.recordings.topLevelItem(0).text(0).startswith("⚠"))
    assert "media missing" in w.recordings.topLevelItem(0).toolTip(0).lower()
    w.open_recording("demo_0000")
    s = w.ctx.session
    assert s.track is not None and s.frames is None
    assert s.media_error.startswith("media missing")
    ws = w.workspaces["tracking"]
    assert ws.view._placeholder.startswith("media missing")
    assert len(ws.view._markers) == 6     # the track is still shown over an empty canvas


def test_cancelled_job_leaves_project_unchanged(make_window, project_path, qtbot):
    w = make_window(project_path)
    ctx = w.ctx
    before = ctx.project.load_markers("demo_0000")
    started = threading.Event()

    def slow_edit(job):
        # a long job that writes in a transaction and is cancelled half-way
        with ctx.project.transaction():
            for k in range(1000):
                ctx.project.update_points("demo_0000", np.array([k % 20]), np.array([0]),
                                          np.array([[1.0, 1.0]]),
                                          np.array([0], np.int8), np.ones(1, np.float32))
                started.set()
                job.step(k, 1000, "editing")
                job.cancel_event.wait(0.01)
    with qtbot.waitSignal(ctx.runner.sigStarted, timeout=2000):
        ctx.runner.run("slow edit", slow_edit)
    assert w.cancel_button.isVisible() and w.progress.isVisible()
    qtbot.waitUntil(started.is_set, timeout=5000)
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=10000) as blocker:
        qtbot.mouseClick(w.cancel_button, Qt.MouseButton.LeftButton)
    assert blocker.args[0].kind == "cancelled"
    assert not w.cancel_button.isVisible()
    after = ctx.project.load_markers("demo_0000")
    np.testing.assert_array_equal(after.xy, before.xy)
    assert ctx.undo_stack.count() == 0
    assert ctx.project.check() == []


def test_import_preview_then_import(make_window, gui_corpus, prompts, tmp_path, qtbot):
    bad = tmp_path / "corpus"
    shutil.copytree(gui_corpus, bad)
    (bad / "demo_0001.TextGrid").write_text("this is not a TextGrid")
    prompts.new_path = tmp_path / "new.vlab"
    prompts.corpus = bad
    prompts.import_ok = False
    w = make_window()
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.import_corpus()
    preview = prompts.previews[-1]
    assert [u.recording.id for u in preview.utterances] == ["demo_0000"]
    assert any("demo_0001" in str(p) for p in preview.problems)
    from app.dialogs.import_preview import ImportPreviewDialog
    dlg = ImportPreviewDialog(bad, preview, w)
    qtbot.addWidget(dlg)
    assert dlg.table.topLevelItemCount() == 1 and dlg.table.topLevelItem(0).text(0) == "demo_0000"
    assert dlg.problems.count() == len(preview.problems) >= 1
    assert not dlg.import_button.isEnabled()   # all or nothing: errors must be fixed first
    assert w.ctx.project is not None and w.ctx.project.recordings() == []  # cancelled: unchanged
    # the good folder imports, in the worker, and the list shows it
    prompts.corpus, prompts.import_ok = gui_corpus, True
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.import_corpus()
    qtbot.waitUntil(lambda: w.ctx.runner.last_outcome.label.startswith("Importing"),
                    timeout=20000)
    qtbot.waitUntil(lambda: w.recordings.ids == ["demo_0000", "demo_0001"], timeout=5000)
    assert w.recordings.row_text("demo_0000")[2] == "✓"
    assert w.recordings.row_text("demo_0000")[5] == "✓"      # aligned
    # building the database is a job too; the list then shows the recordings in the DB
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=30000) as b:
        w.act_build.trigger()
    assert b.args[0].kind == "done", b.args[0].trace
    qtbot.waitUntil(lambda: w.recordings.row_text("demo_0001")[6] == "✓", timeout=5000)


def test_settings_recent_and_layout_persist(make_window, project_path, tmp_path, prompts):
    ini = tmp_path / "layout.ini"
    w = make_window(project_path, settings_file=ini)
    from app.workspaces import WORKSPACES
    assert list(w.workspaces) == [name for name, _ in WORKSPACES]   # one tab each, no placeholders
    assert w.tabs.count() == len(WORKSPACES)
    w.resize(711, 533)   # within the offscreen screen (800×600), which restore clamps to
    size = (w.width(), w.height())   # what the window allows (its minimum may be wider)
    assert size[1] == 533
    w.close()
    w2 = make_window(settings_file=ini, size=None)
    assert w2.ctx.recent_projects()[0] == str(project_path.resolve())
    assert w2.recent_menu.actions()[0].text() == str(project_path.resolve())
    assert (w2.width(), w2.height()) == size
    # Edit menu: undo/redo with the standard shortcuts; the help overlay lists every key
    keys = [s.toString() for s in w2.act_undo.shortcuts()] + \
        [s.toString() for s in w2.act_redo.shortcuts()]
    assert "Ctrl+Z" in keys and "Ctrl+Shift+Z" in keys
    helped = " ".join(k for k, _ in w2.help.rows)
    for key in ("Space", "Shift+←", "N / P", "1 – 6", "Alt+arrows", "R", "I", "A", "Ctrl+Z"):
        assert key in helped
    w2.toggle_help()
    assert w2.help.isVisible()
    w2.toggle_help()
    # File ▸ New makes an empty project and opens it
    prompts.new_path = tmp_path / "fresh.vlab"
    w2.new_project()
    assert w2.ctx.project.path == prompts.new_path and w2.recordings.ids == []
    assert w2.windowTitle().endswith("fresh.vlab")


def test_screenshot_cli(project_path, tmp_path):
    out = tmp_path / "shot.png"
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("QT_QPA_PLATFORM", None)
    r = subprocess.run([sys.executable, "-m", "app", "gui", str(project_path), "--workspace",
                        "tracking", "--recording", "demo_0000", "--frame", "11",
                        "--screenshot", str(out), "--size", "1280x800"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from PySide6.QtGui import QImage
    img = QImage(str(out))
    assert (img.width(), img.height()) == (1280, 800)
    r = subprocess.run([sys.executable, "-m", "app", "gui", str(project_path), "--recording",
                        "nope", "--screenshot", str(out)], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nope" in r.stderr
