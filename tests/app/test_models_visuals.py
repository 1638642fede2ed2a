"""Models workspace: --recording highlights the same recording in the list, a new model opens
on a held-out utterance, the cursor has its own colour, leaves are counts, `gui --model`."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.app.test_models_workspace import (_finish, models_corpus, models_project,  # noqa: F401
                                             models_ws, trained)
from widgets.fit_plot import CURSOR, MEASURED, SYNTH

REPO = Path(__file__).resolve().parents[2]


def test_a_new_model_opens_on_a_held_out_utterance(models_ws, qtbot):
    from PySide6.QtCore import Qt
    w, ws = models_ws
    train_ids = [u for u in ws._utt_ids]
    ws.set_recording(train_ids[-1])                       # looking at some utterance first
    ws.train_panel.occupancy.setValue(3)
    ws.train_panel.name.setText("held")
    ws.fit.setFocus()
    _finish(qtbot, w.ctx, lambda: qtbot.keyClick(ws.fit, Qt.Key.Key_T,
                                                 Qt.KeyboardModifier.ControlModifier))
    qtbot.waitUntil(lambda: ws.current_model == "held" and ws.model is not None)
    held = ws.meta["split"]["test"]
    assert held and ws.utterance in held
    assert "held-out" in ws.fit_panel.title.text()


def test_list_highlight_cursor_colour_leaves_and_gui_model_file(trained, qtbot, tmp_path):
    """One trained model, four checks (training takes seconds)."""
    w, ws = trained
    other = next(u for u in ws._utt_ids if u != w.ctx.session.rec_id)
    ws.set_recording(other)
    assert ws.utterance == other and w.ctx.session.rec_id == other
    from PySide6.QtCore import Qt

    def highlighted():
        it = w.recordings.currentItem()
        return it is not None and it.data(0, Qt.ItemDataRole.UserRole) == other
    qtbot.waitUntil(highlighted, timeout=2000)
    colour = ws.fit.cursor.pen.color().name()
    assert colour == CURSOR.lower() and colour not in (MEASURED.lower(), SYNTH.lower())
    row = ws.models_table.names.index("km test")
    text = ws.models_table.item(row, 2).text()
    assert text.isdigit(), text
    from core.trees import Model
    model_file = tmp_path / "km.json"
    Model.from_json(w.ctx.project.load_model("km test")).save(model_file)
    project = w.ctx.project.path
    out = tmp_path / "shot.png"
    env = dict(os.environ, PYTHONPATH=str(REPO), QT_QPA_PLATFORM="offscreen",
               VISEMELAB_SETTINGS=str(tmp_path / "s.ini"))
    code = ("import sys; from app.cli import gui, build_parser; "
            "a = build_parser().parse_args(sys.argv[1:]); "
            "from app.main_window import MainWindow; import app.cli.gui as g; "
            "orig = g._screenshot\n"
            "def shot(app, window, out):\n"
            "    ws = window.workspaces['models']\n"
            "    print('MODEL', ws.current_model, ws.model is not None, ws.utterance in "
            "ws.meta['split']['test'])\n"
            "    return orig(app, window, out)\n"
            "g._screenshot = shot; sys.exit(a.func(a))")
    res = subprocess.run([sys.executable, "-c", code, "gui", str(project), "--model",
                          str(model_file), "--screenshot", str(out), "--size", "1200x800"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "MODEL km.json True True" in res.stdout and out.stat().st_size > 10000
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    res = subprocess.run([sys.executable, "-m", "app", "gui", str(project), "--model", str(bad),
                          "--screenshot", str(out)], env=env, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and "bad.json" in res.stderr
