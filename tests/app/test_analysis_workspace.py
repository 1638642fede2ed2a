"""Analysis workspace: the worker's numbers equal core.analysis, a row of the error table opens
that phone's ensemble, bad input is said in the view, stale results show a banner."""
from __future__ import annotations

import time

import numpy as np
from PySide6.QtCore import Qt

from app.commands.alignment import AlignmentCommand
from core.alignment import edit as ae
from core.analysis import (closure_report, ensemble, make_selection, phone_error_table)
from core.analysis.models import model_from_json
from tests.app.test_models_workspace import (_finish, models_corpus, models_project,  # noqa: F401
                                             models_ws, trained)


def _analysis(w, qtbot):
    ws = w.set_workspace("analysis")
    qtbot.waitUntil(lambda: not ws._dirty)
    return ws


def test_analysis_shows_core_numbers_and_a_row_opens_its_phone(trained, qtbot):
    w, _models = trained
    ctx, project = w.ctx, w.ctx.project
    ws = _analysis(w, qtbot)
    assert ws.pickers.checked_models() == ["km test"]
    assert ws.pickers.channel.currentText() == "bottom_y"
    phones = [ws.pickers.phone.itemText(i) for i in range(ws.pickers.phone.count())]
    phone = "p" if "p" in phones else phones[1]
    ws.pickers.phone.setCurrentText(phone)
    _finish(qtbot, ctx, ws.pickers.run.click)
    utts = list(project.utterances())
    models = [("km test", model_from_json(project.load_model("km test")))]
    ens = ensemble(utts, "bottom_y", make_selection(phone=phone), models, context=0.25)
    shown = ws.ensemble_view.data
    means = [s for s in shown.series if s.legend]
    np.testing.assert_allclose(means[0].y, ens.bands()[0].mean)      # measured
    np.testing.assert_allclose(means[1].y, ens.bands()[1].mean)      # km test
    assert len(shown.bands) == 2 and ws.difference_view.data is not None
    rows = phone_error_table(utts, models, "bottom_y")
    assert ws.errors.phones == [r.phone for r in rows]
    assert ws.errors.item(0, 3).text() == f"{rows[0].rmse['km test']:.3f}"
    rep = closure_report(utts, models)
    assert f"{rep.rates[0].n_hits}/{rep.rates[0].n_measured_closed}" in ws.scores.closure.text()
    assert ws.scores.lag.rowCount() == len(models[0][1].channels)
    # Enter on the third row opens that phone's ensemble; the table stays as it was
    ws.errors.setCurrentCell(2, 0)
    with qtbot.waitSignal(ctx.runner.sigFinished, timeout=60000):
        qtbot.keyClick(ws.errors, Qt.Key.Key_Return)
    assert ws.pickers.phone.currentText() == rows[2].phone
    assert ws.ensemble_view.data.title.startswith(f"{rows[2].phone}: bottom_y")
    assert ws.errors.phones == [r.phone for r in rows]


def test_bad_input_is_said_in_the_view_and_stale_shows(trained, qtbot, prompts):
    w, _models = trained
    ctx, project = w.ctx, w.ctx.project
    ws = _analysis(w, qtbot)
    ws.pickers.phone.setCurrentText("qq")
    _finish(qtbot, ctx, ws.pickers.run.click, kind="failed")
    assert "unknown phone 'qq'" in ws.ensemble_view.message.text()
    assert ws.ensemble_view.data is None and prompts.errors == []     # no dialog for a typo
    ws.pickers.phone.setCurrentText(ws.pickers.phone.itemText(1))
    _finish(qtbot, ctx, ws.pickers.run.click)
    assert ws.ensemble_view.data is not None and not ws.stale_banner.isVisible()
    rec = project.recordings()[0].id
    al = project.load_alignment(rec)
    new = ae.copy_alignment(al)
    p0, p1 = new.phones[0], new.phones[1]
    mid = 0.5 * (p1.start + p1.end)
    new.phones[0] = type(p0)(p0.start, mid, p0.label)
    new.phones[1] = type(p1)(mid, p1.end, p1.label)
    ctx.undo_stack.push(AlignmentCommand(project, rec, al, new, "move boundary"))
    qtbot.waitUntil(ws.stale_banner.isVisible, timeout=3000)
    assert "km test" in ws.stale_banner.label.text()
    assert "the data changed" in ws.ensemble_view.title.text()   # the shown ensemble is older


def test_cancel_leaves_the_view_as_it_was(trained, qtbot, prompts, monkeypatch):
    import app.workspaces.analysis_jobs as aj
    w, _models = trained
    ws = _analysis(w, qtbot)
    real = aj.analysis_job
    seen = []

    def waits(project, req, job, utterances=None):
        for k in range(2000):                      # steps until cancelled (the check raises)
            job.step(k, 2000, "waiting")
            seen.append(k)
            time.sleep(0.005)
        return real(project, req, job, utterances)
    monkeypatch.setattr(aj, "analysis_job", waits)

    def start_then_cancel():
        ws.pickers.run.click()
        assert not ws.pickers.run.isEnabled()
        w.cancel_button.click()
    _finish(qtbot, w.ctx, start_then_cancel, kind="cancelled")
    assert ws.result is None and prompts.errors == [] and len(seen) < 2000
    assert ws.pickers.run.isEnabled()
