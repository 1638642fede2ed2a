"""Models workspace: build the database, train (undo/redo, cancel), evaluate, fit view, tree browser."""
from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt

from app.workspaces import models_jobs as mj
from core.evaluation import METRICS, evaluate
from core.plots import fit_plot_data
from core.trees import Model, TreeParams, train


@pytest.fixture(scope="session")
def models_corpus(tmp_path_factory):
    """Ten short 320×240 demo utterances (no audio): enough for a 10 % hold-out of one."""
    from core.demo import generate_corpus
    out = tmp_path_factory.mktemp("models-corpus")
    generate_corpus(out, n_utterances=10, seed=3, size=(320, 240), with_audio=False)
    return out


@pytest.fixture
def models_project(tmp_path, models_corpus):
    from core.project_ops import import_corpus
    from core.store import Project
    path = tmp_path / "proj" / "models.vlab"
    path.parent.mkdir(parents=True)
    with Project.create(path) as p:
        import_corpus(p, models_corpus)
    return path


def _finish(qtbot, ctx, trigger, kind="done"):
    """Run `trigger()`, wait for the worker job it starts, and check how it ended."""
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000) as blocker:
        trigger()
    outcome = blocker.args[0]
    assert outcome.kind == kind, outcome.trace or outcome.error
    return outcome


def test_cancelled_build_leaves_no_database(make_window, models_project, qtbot, monkeypatch):
    import core.project_ops as ops
    real = ops.build_database

    def waits_for_cancel(project, channels=None, job=None):
        assert job.cancel_event.wait(20), "the test never cancelled"
        return real(project, channels, job=job)
    monkeypatch.setattr(ops, "build_database", waits_for_cancel)
    w = make_window(models_project)
    ws = w.set_workspace("models")

    def start_then_cancel():
        ws.db_panel.build.click()
        assert not ws.db_panel.build.isEnabled()       # one job at a time
        w.cancel_button.click()                         # the status bar's Cancel
    _finish(qtbot, w.ctx, start_then_cancel, kind="cancelled")
    assert w.ctx.project.load_viseme_db() is None and ws.db_panel.build.isEnabled()
    assert "No database yet" in ws.db_panel.summary.text()


@pytest.fixture
def models_ws(make_window, models_project, qtbot):
    """(window, workspace) on a project whose database was built from the workspace."""
    w = make_window(models_project, size=(1500, 950))
    ws = w.set_workspace("models")
    qtbot.waitUntil(lambda: not ws._dirty)
    assert not ws.train_panel.train.isEnabled()          # nothing to train on yet
    _finish(qtbot, w.ctx, ws.db_panel.build.click)
    qtbot.waitUntil(lambda: bool(ws._utt_ids))
    return w, ws


@pytest.fixture
def trained(models_ws, qtbot):
    """A KM-CART model (occupancy 3) trained from the workspace with Ctrl+T."""
    w, ws = models_ws
    box = ws.train_panel.algorithm
    assert box.currentData() == "best"                   # the default is the suite's choice
    box.setCurrentIndex(box.findData("km-cart"))
    ws.train_panel.occupancy.setValue(3)
    ws.train_panel.name.setText("km test")
    ws.fit.setFocus()
    _finish(qtbot, w.ctx, lambda: qtbot.keyClick(ws.fit, Qt.Key.Key_T,
                                                 Qt.KeyboardModifier.ControlModifier))
    qtbot.waitUntil(lambda: ws.current_model == "km test")
    return w, ws


def _expected_split(project):
    db = project.load_viseme_db()
    from core.models.workflow import project_groups
    return db, *mj.split_ids(db.utterance_ids(), 0.1, 0, project_groups(project))


def test_build_database_shows_counts(models_ws):
    w, ws = models_ws
    db = w.ctx.project.load_viseme_db()
    assert len(db) > 100 and len(db.utterance_ids()) == 10
    text = ws.db_panel.summary.text()
    assert f"<td>{len(db)}" in text and "phones seen" in text and "unseen" in text
    assert ws.train_panel.train.isEnabled()


def test_train_stores_model_and_undo_redo(trained):
    w, ws = trained
    ctx, project = w.ctx, w.ctx.project
    stored = {m["name"]: m for m in project.models()}
    assert list(stored) == ["km test"]
    meta = stored["km test"]["meta"]
    assert meta["algorithm"] == "km-cart" and meta["params"]["min_occupancy"] == 3
    db, train_ids, test_ids = _expected_split(project)
    assert meta["split"]["train"] == train_ids and meta["split"]["test"] == test_ids
    assert len(test_ids) == 1 and set(train_ids).isdisjoint(test_ids)
    # the stored model is exactly what core trains on the training list with those settings
    from core.models import train_model
    expect = train_model("km-cart", [project.utterance(i) for i in train_ids],
                         TreeParams(min_occupancy=3), db=db.subset(train_ids),
                         database_version=project.load_viseme_db_versioned()[1])
    text = project.load_model("km test")
    assert text == expect.to_json()
    assert expect.training["channel_stats"]["top_y"]["p99"] >= \
        expect.training["channel_stats"]["top_y"]["p01"]
    assert ws.models_table.names == ["km test"]
    assert ctx.undo_stack.count() == 1
    ctx.undo_stack.undo()
    assert project.models() == [] and ws.models_table.names == [] and ws.model is None
    ctx.undo_stack.redo()
    assert project.load_model("km test") == text
    assert ws.models_table.names == ["km test"] and ws.current_model == "km test"


def test_metrics_table_equals_core_evaluate(trained, qtbot):
    w, ws = trained
    project = w.ctx.project
    db, _train_ids, test_ids = _expected_split(project)
    model = Model.from_json(project.load_model("km test"))
    res = evaluate(model, [project.utterance(i) for i in test_ids])
    table = ws.metrics
    assert table.row_names[:len(model.channels)] == list(model.channels)

    def check():
        for c, ch in enumerate(model.channels):
            for m in METRICS:
                assert table.value(ch, m) == pytest.approx(res.channel_mean(m)[c], rel=1e-12)
        for m in METRICS:
            assert table.value("mean", m) == pytest.approx(res.mean(m), rel=1e-12)
    check()                                            # the test scores stored at training
    ws.metrics.set_result(None)
    ws.eval_panel.subset.setCurrentIndex(0)            # held-out list
    _finish(qtbot, w.ctx, ws.eval_panel.evaluate.click)
    check()                                            # recomputed in the worker, same numbers
    assert "static viseme baseline" in ws.eval_panel.note.text()
    # the training list too
    ws.eval_panel.subset.setCurrentIndex(1)
    assert "not evaluated" in ws.eval_panel.note.text()
    _finish(qtbot, w.ctx, lambda: qtbot.keyClick(ws.fit, Qt.Key.Key_E,
                                                 Qt.KeyboardModifier.ControlModifier))
    train_res = evaluate(model, [project.utterance(i) for i in _train_ids])
    assert ws.metrics.value("mean", "rmse") == pytest.approx(train_res.mean("rmse"), rel=1e-12)


def _assert_plot_matches(ws, model, utt, channel):
    data = fit_plot_data(model, utt, channel, model_label=ws.current_model)
    x, y = ws.fit.measured_curve.getOriginalDataset()
    np.testing.assert_array_equal(x, data.measured_times)
    np.testing.assert_array_equal(y, data.measured)
    x, y = ws.fit.synth_curve.getOriginalDataset()
    np.testing.assert_array_equal(x, data.synth_times)
    np.testing.assert_array_equal(y, data.synth)
    assert len(ws.fit.piece_curves) == len(data.pieces)
    for curve, piece in zip(ws.fit.piece_curves, data.pieces):
        px, py = curve.getOriginalDataset()
        np.testing.assert_array_equal(px, piece.times)
        np.testing.assert_array_equal(py, piece.values)
    assert [t.toPlainText() for t in ws.fit.phone_labels] == [p.label for p in data.phones]
    bounds = {round(p.start, 6) for p in data.phones} | {round(p.end, 6) for p in data.phones}
    assert sorted(line.value() for line in ws.fit.boundary_lines) == sorted(bounds)


def test_fit_plot_curves_equal_fit_plot_data(trained, qtbot):
    w, ws = trained
    project = w.ctx.project
    model = ws.model
    _db, _tr, test_ids = _expected_split(project)
    order = [ws.fit_panel.utterances.itemData(i) for i in range(ws.fit_panel.utterances.count())]
    assert order[0] == test_ids[0] and len(order) == 10      # the held-out utterance first
    assert "held-out" in ws.fit_panel.utterances.itemText(0)
    assert ws.channel == model.channels[0]
    _assert_plot_matches(ws, model, project.utterance(ws.utterance), ws.channel)
    ws.set_recording(order[0])
    assert ws.utterance == order[0]
    _assert_plot_matches(ws, model, project.utterance(order[0]), ws.channel)
    ws.fit.setFocus()
    qtbot.keyClick(ws.fit, Qt.Key.Key_Down)            # next utterance
    assert ws.utterance == order[1]
    qtbot.keyClick(ws.fit, Qt.Key.Key_Right)           # next channel
    assert ws.channel == model.channels[1]
    _assert_plot_matches(ws, model, project.utterance(order[1]), model.channels[1])
    qtbot.keyClick(ws.fit, Qt.Key.Key_Up)
    qtbot.keyClick(ws.fit, Qt.Key.Key_Left)
    assert (ws.utterance, ws.channel) == (order[0], model.channels[0])
    # the recordings list drives the fit view too
    w.open_recording(order[3])
    assert ws.utterance == order[3]


def test_tree_browser_leaves_and_members(trained, qtbot):
    w, ws = trained
    model, ch = ws.model, ws.channel
    c = list(model.channels).index(ch)
    tb = ws.tree_browser
    assert tb.n_leaves() == len(model.tree(ch).leaves) == model.n_leaves[c]
    assert sorted(tb.leaf_nodes()) == sorted(model.tree(ch).leaves)
    # clicking a viseme of the fit view selects the leaf it came from, with its members
    k = len(ws.fit_data.pieces) // 2
    tri = ws.fit_data.pieces[k].triphone
    ws.fit._piece_clicked(k)
    leaf = model.leaves_for([tri])[0][c]
    assert tb.current_node() == leaf.node
    assert tb.member_ids() == list(leaf.members) and len(leaf.members) == leaf.count
    # the cursor walks phone by phone (Shift+→) and the tree follows it
    ws.fit.setFocus()
    qtbot.keyClick(ws.fit, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    qtbot.keyClick(ws.fit, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    k2 = ws.fit.phone_at(ws.fit.time)
    assert k2 >= 1 and ws.channel == ch                # the channel did not change
    leaf_k2 = model.leaves_for([ws.fit_data.pieces[k2].triphone])[0][c]
    assert tb.current_node() == leaf_k2.node
    # other channel: other tree
    ws.set_channel(model.channels[2])
    c2 = 2
    assert tb.n_leaves() == model.n_leaves[c2]
    ws.find_leaf(f"{tri[0]}-{tri[1]}+{tri[2]}")
    leaf2 = model.leaves_for([tri])[0][c2]
    assert tb.member_ids() == list(leaf2.members)
    # a member opens its recording at its phone in the tracking workspace
    utt, idx = tb.member_ids()[0]
    tb._member_activated(0)
    assert w.ctx.session.rec_id == utt
    assert w.tabs.currentWidget() is w.workspaces["tracking"]
    start = next(t for t in ws._db.items if (t.utterance, t.index) == (utt, idx)).times[1]
    assert w.ctx.session.frame == min(int(round(start * w.ctx.session.fps)),
                                      w.ctx.session.n_frames - 1)


def test_cancel_training_stores_nothing(models_ws, qtbot, monkeypatch):
    w, ws = models_ws
    ctx = w.ctx
    import core.models.workflow as wf
    real = wf.train_model

    def waits_for_cancel(algorithm, utts, params, db, job, database_version=None):
        assert job.cancel_event.wait(20), "the test never cancelled"
        return real(algorithm, utts, params, db=db, job=job)   # its first step raises Cancelled
    monkeypatch.setattr(wf, "train_model", waits_for_cancel)

    def start_then_cancel():
        ws.train_panel.train.click()
        assert ws.train_panel.train.text() == "Cancel training"
        ws.train_panel.train.click()                   # the same button cancels
    _finish(qtbot, ctx, start_then_cancel, kind="cancelled")
    assert ctx.project.models() == [] and ctx.undo_stack.count() == 0
    assert ws.models_table.names == [] and ws.train_panel.train.text() == "Train"
    # cancelled while scoring the held-out list (after the trees were trained): nothing either
    monkeypatch.setattr(wf, "train_model", real)
    real_eval = wf.evaluate

    def cancelled_while_testing(model, utts, beta, label, job):
        job.cancel()
        return real_eval(model, utts, beta=beta, label=label, job=job)
    monkeypatch.setattr(wf, "evaluate", cancelled_while_testing)
    _finish(qtbot, ctx, ws.train, kind="cancelled")
    assert ctx.project.models() == [] and ctx.undo_stack.count() == 0


def test_rename_and_delete_are_undoable(trained, qtbot, prompts):
    w, ws = trained
    ctx, project = w.ctx, w.ctx.project
    text = project.load_model("km test")
    table = ws.models_table
    table.item(0, 0).setText("renamed")                # what editing the cell in place does
    assert [m["name"] for m in project.models()] == ["renamed"]
    assert ws.current_model == "renamed" and project.load_model("renamed") == text
    table.item(0, 0).setText("")                       # an empty name is refused, nothing changes
    assert [m["name"] for m in project.models()] == ["renamed"]
    table.setFocus()
    qtbot.keyClick(table, Qt.Key.Key_Delete)
    assert project.models() == [] and ws.current_model == ""
    ctx.undo_stack.undo()                              # delete undone
    assert [m["name"] for m in project.models()] == ["renamed"] and ws.current_model == "renamed"
    ctx.undo_stack.undo()                              # rename undone
    assert [m["name"] for m in project.models()] == ["km test"]
    assert ws.current_model == "km test" and project.load_model("km test") == text
    assert ctx.undo_stack.count() == 3                 # train, rename, delete
    # a model not parsed yet loads in the background; the views follow when it is there
    ws._model_cache.clear()
    ws.select_model("km test")
    assert ws.model is None and "Loading" in ws.fit.message.text()
    qtbot.waitUntil(lambda: ws.model is not None)
    assert ws.model.to_json() == text and ws.fit_data is not None
    assert ws.tree_browser.n_leaves() == ws.model.n_leaves[0]


def test_training_while_another_tab_is_shown(models_ws, qtbot):
    w, ws = models_ws
    w.set_workspace("tracking")
    _finish(qtbot, w.ctx, ws.train)                    # e.g. from the Models menu
    from core.models import BEST
    assert ws.models_table.names == [f"{BEST} 1"] and ws._stale   # drawn when shown (best)
    w.set_workspace("models")
    assert not ws._stale and ws.fit_data is not None
    if hasattr(ws.model, "trees"):
        assert ws.tree_browser.n_leaves() == ws.model.n_leaves[0]
    else:                                # a forest: which offsets and attributes matter
        assert ws.importance.isVisible() and not ws.tree_browser.isVisible()
        groups = dict(ws.importance.groups)
        # (the blend prefixes each component's groups: "window +0 ms", "trivi durations")
        assert any(g.endswith("+0 ms") for g in groups) and any(g.endswith("timing")
                                                               for g in groups)
        assert abs(sum(groups.values()) - 1.0) < 1e-6 and ws.importance.features
        assert ws.tree_box.title() == "What the model uses"
        assert "where in the context" in ws.importance.label.text()
