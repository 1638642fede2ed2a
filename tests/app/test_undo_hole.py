"""The context's one write path: a replacing import or database build clears the undo stack."""
from __future__ import annotations

import shutil

import numpy as np

from app.commands.tracking import MoveMarker
from core.model import PointStatus


def _move(w, rec_id="demo_0000", frame=4, marker=2, xy=(10.0, 20.0)):
    p = w.ctx.project
    w.ctx.undo_stack.push(MoveMarker(p, rec_id, p.load_markers(rec_id), frame, marker, xy))


def _import(w, qtbot, folder, prompts, monkeypatch, answer=True):
    monkeypatch.setattr(prompts, "confirm", lambda parent, title, text: answer)
    prompts.corpus = folder
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.import_corpus()                        # the preview, read in the worker
    if w.ctx.runner.busy:
        with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
            pass


def test_undo_after_a_replacing_import_does_not_touch_the_new_data(
        make_window, project_path, gui_corpus, prompts, qtbot, monkeypatch):
    w = make_window(project_path)
    _move(w)
    assert w.ctx.undo_stack.count() == 1 and w.ctx.undo_stack.canUndo()
    _import(w, qtbot, gui_corpus, prompts, monkeypatch)
    assert w.ctx.runner.last_outcome.kind == "done"
    p = w.ctx.project
    imported = p.load_markers("demo_0000")
    assert imported.status[4, 2] == PointStatus.AUTO           # the folder's track replaced ours
    assert w.ctx.undo_stack.count() == 0 and not w.ctx.undo_stack.canUndo()
    qtbot.waitUntil(lambda: "undo history was cleared" in w.statusBar().currentMessage(),
                    timeout=2000)
    w.act_undo.trigger()                                         # nothing to undo: harmless
    after = p.load_markers("demo_0000")
    assert np.array_equal(after.xy, imported.xy, equal_nan=True)
    assert np.array_equal(after.status, imported.status)


def test_an_import_of_new_recordings_only_keeps_the_undo_history(
        make_window, project_path, gui_corpus, prompts, qtbot, monkeypatch, tmp_path):
    folder = tmp_path / "more"
    folder.mkdir()
    for f in gui_corpus.glob("demo_0001.*"):
        shutil.copy(f, folder / f.name.replace("demo_0001", "extra_01"))
    w = make_window(project_path)
    _move(w)
    _import(w, qtbot, folder, prompts, monkeypatch)
    assert "extra_01" in {r.id for r in w.ctx.project.recordings()}
    assert w.ctx.undo_stack.count() == 1                         # its edits are still valid
    w.ctx.undo_stack.undo()
    assert w.ctx.project.load_markers("demo_0000").status[4, 2] == PointStatus.FLAGGED


def test_building_the_database_clears_the_history_and_a_failed_build_keeps_it(
        make_window, project_path, qtbot, tmp_path):
    w = make_window(project_path)
    _move(w)
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.build_database()
    assert w.ctx.runner.last_outcome.kind == "done"
    assert w.ctx.project.load_viseme_db() is not None
    assert w.ctx.undo_stack.count() == 0
    _move(w)
    with qtbot.waitSignal(w.ctx.runner.sigFinished, timeout=20000):
        w.ctx.run_replacing("Failing", lambda p, job: 1 / 0, on_failed=lambda o: None)
    assert w.ctx.runner.last_outcome.kind == "failed"
    assert w.ctx.undo_stack.count() == 1                         # nothing changed: kept
