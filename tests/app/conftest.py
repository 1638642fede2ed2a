"""GUI test fixtures: settings in a temp file, a small demo project, a main window on it."""
from __future__ import annotations

import numpy as np
import pytest

FLAGGED = {"demo_0000": [4, 11, 17]}
"""Frames (of recording demo_0000) the fixture flags, marker 2 ("top"), with a reason."""


@pytest.fixture(autouse=True)
def _temp_settings(tmp_path, monkeypatch):
    """Every GUI test gets its own QSettings file, never the user's."""
    monkeypatch.setenv("VISEMELAB_SETTINGS", str(tmp_path / "settings.ini"))


@pytest.fixture(scope="session")
def gui_corpus(tmp_path_factory):
    """Two short 320×240 MJPG demo utterances (no audio), made once."""
    from core.demo import generate_corpus
    out = tmp_path_factory.mktemp("gui-corpus")
    generate_corpus(out, n_utterances=2, seed=3, size=(320, 240), with_audio=False)
    return out


def make_project(path, corpus, flagged=FLAGGED):
    """Import `corpus` into a new project at `path` and flag some points; returns the path."""
    from core.model import PointStatus
    from core.project_ops import import_corpus
    from core.store import Project
    path.parent.mkdir(parents=True, exist_ok=True)
    with Project.create(path) as p:
        import_corpus(p, corpus)
        for rec_id, frames in flagged.items():
            n = len(frames)
            t = p.load_markers(rec_id)
            p.update_points(rec_id, np.array(frames), np.full(n, 2), t.xy[frames, 2],
                            np.full(n, PointStatus.FLAGGED, dtype=np.int8),
                            np.full(n, 0.2, dtype=np.float32),
                            flags=[[f"low confidence at {f}"] for f in frames])
    return path


@pytest.fixture
def project_path(tmp_path, gui_corpus):
    return make_project(tmp_path / "proj" / "test.vlab", gui_corpus)


class FakePrompts:
    """Answers the questions the app asks, and remembers them."""

    def __init__(self):
        self.asked: list[tuple] = []
        self.relink_answer = None
        self.corpus = None
        self.new_path = None
        self.open_path = None
        self.import_ok = True
        self.previews = []
        self.errors: list[tuple[str, str]] = []
        self.confirm_answer = True
        self.confirms: list[tuple[str, str]] = []
        self.abtest_answer = None

    def relink(self, parent, rec_id, kind, rel, root):
        self.asked.append(("relink", rec_id, kind, rel))
        return self.relink_answer

    def corpus_folder(self, parent):
        return self.corpus

    def new_project_path(self, parent):
        return self.new_path

    def open_project_path(self, parent):
        return self.open_path

    def confirm_import(self, parent, folder, preview):
        self.previews.append(preview)
        return self.import_ok

    def abtest_rater(self, parent):
        return self.abtest_answer

    def error(self, parent, title, text):
        self.errors.append((title, text))

    def confirm(self, parent, title, text):
        self.confirms.append((title, text))
        return self.confirm_answer


@pytest.fixture
def prompts():
    return FakePrompts()


@pytest.fixture
def make_window(qtbot, prompts, tmp_path):
    """make_window(project_path=None) → a shown MainWindow with a temp-settings context."""
    from PySide6.QtCore import QSettings

    from app.context import AppContext
    from app.main_window import MainWindow, create_app
    create_app()
    made = []

    def make(path=None, settings_file=None, size=(1280, 800)):
        settings = QSettings(str(settings_file or tmp_path / "settings.ini"),
                             QSettings.Format.IniFormat)
        ctx = AppContext(settings=settings, prompts=prompts)
        w = MainWindow(ctx)
        qtbot.addWidget(w)
        if size is not None:
            w.resize(*size)
        w.show()
        qtbot.waitExposed(w)
        if path is not None:
            w.open_project(path)
        made.append(w)
        return w
    yield make
    for w in made:
        w.close()


@pytest.fixture
def tracking(make_window, project_path, qtbot):
    """(window, workspace) with the project open on demo_0000, focus in the video."""
    w = make_window(project_path)
    ws = w.set_workspace("tracking")
    w.open_recording("demo_0000")
    ws.view.setFocus()
    qtbot.waitUntil(lambda: w.ctx.session.track is not None)
    return w, ws
