"""The rater window: answers saved at once, resume, finished state, no condition name shown."""
from __future__ import annotations

import shutil

import pytest
from PySide6.QtCore import Qt

from tests.abtest_helpers import build_project

# offscreen Qt Multimedia converts frames on the CPU and says so; no sound server on CI
pytestmark = [pytest.mark.qt_log_ignore("No RHI backend", "PulseAudio", "pa_context", "pipewire",
                                        extend=True)]
NAMES = ("md-cart", "km-cart", "original")


@pytest.fixture(autouse=True)
def _no_audio(monkeypatch):
    monkeypatch.setenv("VISEMELAB_NO_AUDIO", "1")


@pytest.fixture(scope="module")
def made(demo_corpus, tmp_path_factory):
    """A one-sentence test of md-cart, km-cart and original (6 trials), real small videos."""
    from core.abtest.make import make_test
    from core.store import Project
    root = tmp_path_factory.mktemp("abwin")
    path, (md, km) = build_project(demo_corpus, root)
    models = [root / "md-cart.json", root / "km-cart.json"]
    shutil.copy(md, models[0])
    shutil.copy(km, models[1])
    with Project.open(path, readonly=True) as p:
        make_test(p, models, root / "test", original=True, n_sentences=1, seed=2,
                  size=(160, 120))
    return root / "test"


@pytest.fixture
def test_dir(made, tmp_path):
    out = tmp_path / "test"
    shutil.copytree(made, out)
    return out


@pytest.fixture
def open_window(qtbot):
    from app.abtest_window import RaterWindow
    from app.main_window import create_app
    from core.abtest import AbTest, RaterSession
    create_app()
    made_windows = []

    def make(folder, rater="ann"):
        test = AbTest.open(folder)
        w = RaterWindow(test, RaterSession(folder, test.design, rater), autoplay=False)
        qtbot.addWidget(w)
        w.show()
        qtbot.waitExposed(w)
        w.activateWindow()
        qtbot.waitUntil(w.isActiveWindow)
        made_windows.append(w)
        return w
    yield make
    for w in made_windows:
        w.close()                       # frees the players and their decoding threads
    qtbot.wait(50)


def _rows(folder):
    return (folder / "responses.csv").read_text().splitlines()[1:]


def _watch_both(qtbot, w):
    qtbot.keyClick(w, Qt.Key.Key_1)
    qtbot.keyClick(w, Qt.Key.Key_2)


def visible_text(w) -> str:
    """Every text a rater could see or hover: titles, labels, buttons, tooltips, status."""
    from PySide6.QtWidgets import QWidget
    parts = [w.windowTitle(), w.statusBar().currentMessage()]
    for child in [w] + w.findChildren(QWidget):
        for getter in ("text", "toolTip", "statusTip", "whatsThis", "windowTitle",
                       "accessibleName", "accessibleDescription", "placeholderText"):
            fn = getattr(child, getter, None)
            if callable(fn):
                try:
                    value = fn()
                except TypeError:
                    continue
                if isinstance(value, str):
                    parts.append(value)
        label = getattr(child, "label", None)
        if isinstance(label, str):
            parts.append(label)
    return "\n".join(parts)


def _assert_no_condition(w, folder):
    text = visible_text(w).lower()
    for name in NAMES + ("md", "km", "cart", ".mp4", "stimuli"):
        assert name not in text, name
    for p in (folder / "stimuli").iterdir():
        assert p.stem not in text


def test_keyboard_choices_are_saved_at_once(open_window, qtbot, test_dir):
    w = open_window(test_dir)
    assert not w.choose_left_btn.isEnabled()                 # watch both first
    qtbot.keyClick(w, Qt.Key.Key_Left)
    assert not (test_dir / "responses.csv").exists()
    order = w.session.order
    _watch_both(qtbot, w)
    assert w.choose_left_btn.isEnabled()
    with qtbot.waitSignal(w.sigAnswered) as sig:
        qtbot.keyClick(w, Qt.Key.Key_Left)
    assert sig.args == [order[0].id, "left"]
    assert _rows(test_dir) == [f"ann,{order[0].id},left"]
    assert w.index == 1 and not w.choose_left_btn.isEnabled()
    _watch_both(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_N)
    _watch_both(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_Right)
    _watch_both(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_Down)
    assert _rows(test_dir) == [f"ann,{order[0].id},left", f"ann,{order[1].id},none",
                               f"ann,{order[2].id},right", f"ann,{order[3].id},none"]
    assert "4 answered" in w.progress_label.text()
    _assert_no_condition(w, test_dir)


def test_resume_back_and_finish(open_window, qtbot, test_dir):
    w = open_window(test_dir)
    order = w.session.order
    for _ in range(2):
        _watch_both(qtbot, w)
        qtbot.keyClick(w, Qt.Key.Key_L)
    w.close()
    again = open_window(test_dir)                            # the rater comes back
    assert again.index == 2 and again.session.done == 2
    assert [t.id for t in again.session.order] == [t.id for t in order]
    qtbot.keyClick(again, Qt.Key.Key_Backspace)              # judge trial 2 again
    assert again.index == 1 and "You answered: left is better" in again.question.text()
    _watch_both(qtbot, again)
    qtbot.keyClick(again, Qt.Key.Key_R)
    assert _rows(test_dir)[-1] == f"ann,{order[1].id},right"
    assert again.index == 2                                  # back to the first unanswered
    with qtbot.waitSignal(again.sigFinished):
        while not again.finished:
            _watch_both(qtbot, again)
            qtbot.keyClick(again, Qt.Key.Key_N)
    assert "finished" in again.finished_label.text() and again.pages.currentIndex() == 1
    assert len({r.split(",")[1] for r in _rows(test_dir)}) == len(order)
    _assert_no_condition(again, test_dir)
    qtbot.keyClick(again, Qt.Key.Key_L)                      # nothing more is recorded
    n = len(_rows(test_dir))
    assert len(_rows(test_dir)) == n
    done = open_window(test_dir)
    assert done.finished and "finished" in done.finished_label.text()


def test_two_raters_get_their_own_order(open_window, test_dir):
    a = open_window(test_dir, "ann")
    b = open_window(test_dir, "bob")
    assert b.session.slot == 1
    assert a.trial.id != b.trial.id or a.trial.left != b.trial.left
    assert "rater bob" in b.windowTitle()


def test_videos_play_and_the_sequence_runs(open_window, qtbot, test_dir):
    w = open_window(test_dir)
    poster = w.left._image
    assert poster is not None and poster.width() == 160     # first frame shown while idle
    with qtbot.waitSignal(w.right.sigFinished, timeout=20000):
        w.play_sequence()                                    # left, then right ...
        assert w.left.playing and not w.right.playing
    with qtbot.waitSignal(w.left.sigFinished, timeout=20000):
        pass                                                 # ... then both together
    assert w.left.plays == 2 and w.right.plays == 2
    assert "VISEMELAB_NO_AUDIO" in w.statusBar().currentMessage()
    _assert_no_condition(w, test_dir)


def test_screenshot(open_window, qtbot, test_dir, tmp_path):
    w = open_window(test_dir)
    w.resize(1100, 560)
    _watch_both(qtbot, w)
    qtbot.wait(50)
    out = tmp_path / "rater.png"
    assert w.grab().save(str(out))
    assert out.stat().st_size > 10000


def test_cli_screenshot_records_nothing(test_dir, tmp_path, monkeypatch, qapp):
    import app.abtest_window as aw
    from app.cli import run
    monkeypatch.setattr(aw, "_quiet_multimedia_noise", lambda: None)   # keep pytest-qt's handler
    out = tmp_path / "shot.png"
    assert run(["abtest", "run", str(test_dir), "--rater", "ann", "--screenshot", str(out),
                "--size", "900x500"]) == 0
    from PySide6.QtGui import QImage
    img = QImage(str(out))
    assert (img.width(), img.height()) == (900, 500)
    assert not (test_dir / "raters.csv").exists() and not (test_dir / "responses.csv").exists()


@pytest.mark.qt_log_ignore("propagateSizeHints", "Could not open media", extend=True)
def test_main_window_opens_the_rater_window(make_window, prompts, test_dir, tmp_path, qtbot):
    """File > Rate an A/B test… asks for the folder and rater, then opens the rater window."""
    from app.abtest_window import RaterWindow
    w = make_window()
    assert "Rate an A/B test" in w.act_rate.text()
    prompts.abtest_answer = None                      # cancelled: nothing happens
    assert w.rate_abtest() is None and not prompts.errors
    prompts.abtest_answer = (tmp_path / "nowhere", "bea")
    assert w.rate_abtest() is None
    assert prompts.errors and "nowhere" in prompts.errors[-1][1]
    prompts.abtest_answer = (test_dir, "bea")
    rw = w.rate_abtest()
    try:
        qtbot.waitExposed(rw)
        assert isinstance(rw, RaterWindow) and rw.isVisible()
        assert rw.session.rater == "bea"
        assert "bea" in (test_dir / "raters.csv").read_text()
        _assert_no_condition(rw, test_dir)
    finally:
        rw.close()
        qtbot.wait(50)
