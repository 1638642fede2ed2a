"""The Models workspace shows stale results: a track correction or an alignment edit (undoable
commands) bring up the banner; its one button rebuilds the database and retrains the model."""
from __future__ import annotations

import numpy as np

from app.commands.alignment import AlignmentCommand
from app.commands.tracking import MoveMarker
from core.alignment import edit as ae
from core.model import Interval
from core.staleness import MODEL_KEY, staleness
from tests.app.test_models_workspace import (models_corpus, models_project,  # noqa: F401
                                             models_ws, trained)


def test_track_correction_shows_stale_and_rebuild_retrains(trained, qtbot):
    w, ws = trained
    ctx, project = w.ctx, w.ctx.project
    banner = ws.stale_banner
    assert not banner.isVisible()
    meta = project.models()[0]["meta"]
    assert meta[MODEL_KEY] == project.versions()["database"]
    rec = project.recordings()[0].id
    track = project.load_markers(rec)
    x, y = track.xy[5, 2]
    ctx.undo_stack.push(MoveMarker(project, rec, track, 5, 2, (x + 2.0, y + 1.0)))
    qtbot.waitUntil(banner.isVisible, timeout=3000)
    assert f"markers of {rec}" in banner.label.text() and "km test" in banner.label.text()
    assert banner.button.text() == "Rebuild database and retrain"
    db_before = project.versions()["database"]
    old_json = project.load_model("km test")
    banner.button.click()
    qtbot.waitUntil(lambda: not ctx.runner.busy and not banner.isVisible(), timeout=60000)
    assert not staleness(project).any
    assert project.versions()["database"] == db_before + 1
    assert project.models()[0]["meta"][MODEL_KEY] == db_before + 1
    assert project.models()[0]["meta"]["algorithm"] == "km-cart"
    assert project.models()[0]["meta"]["params"]["min_occupancy"] == 3   # its own settings
    ctx.undo_stack.undo()                              # the retraining is one undo step
    assert project.load_model("km test") == old_json
    qtbot.waitUntil(banner.isVisible, timeout=3000)
    assert banner.button.text() == "Retrain stale models"


def test_alignment_edit_and_its_undo_keep_the_banner_true(trained, qtbot):
    w, ws = trained
    ctx, project = w.ctx, w.ctx.project
    banner = ws.stale_banner
    rec = project.recordings()[1].id
    al = project.load_alignment(rec)
    new = ae.copy_alignment(al)
    p1, p2 = new.phones[1], new.phones[2]
    mid = 0.5 * (p1.start + p1.end)
    new.phones[1] = Interval(p1.start, mid, p1.label)
    new.phones[2] = Interval(mid, p2.end, p2.label)
    ctx.undo_stack.push(AlignmentCommand(project, rec, al, new, "move boundary"))
    qtbot.waitUntil(banner.isVisible, timeout=3000)
    assert f"alignment of {rec}" in banner.label.text()
    # undoing the edit is an edit too: the database was still built from other data
    ctx.undo_stack.undo()
    qtbot.wait(300)
    assert banner.isVisible() and staleness(project).database is True
    np.testing.assert_allclose([p.end for p in project.load_alignment(rec).phones],
                               [p.end for p in al.phones])
