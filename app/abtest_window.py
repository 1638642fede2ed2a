"""The rater window of the A/B test: watch two faces, say which articulates better.

Per trial (METHOD §8) the left face speaks, then the right, then both together; the rater can
replay any of them, then chooses left, right or no preference. Each answer is written to
responses.csv at once (core.abtest.RaterSession), so closing the window loses nothing and the
next `abtest run` resumes at the first unanswered trial. No condition name, file name or trial
id is ever shown. Answers are appended, never deleted: Back lets the rater judge the previous
trial again, and the new answer supersedes the old one.
"""
from __future__ import annotations

import sys

from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import (QHBoxLayout, QLabel, QMainWindow, QProgressBar, QPushButton,
                               QStackedWidget, QVBoxLayout, QWidget)

from app.abtest_player import StimulusPane
from core.abtest import AbTest, RaterSession
from core.errors import BadInput

KEYS = [("1", "play the left face"), ("2", "play the right face"), ("3 / B", "both together"),
        ("Space", "play the sequence again"), ("← / L", "the left face is better"),
        ("→ / R", "the right face is better"), ("↓ / N", "no preference"),
        ("Backspace", "back to the previous trial")]
SEQUENCE = ("left", "right", "both")


class RaterWindow(QMainWindow):
    """One rater's way through a test; owns no data beyond the session it is given."""

    sigAnswered = Signal(str, str)      # trial id, choice — saved to responses.csv already
    sigFinished = Signal()              # every trial has an answer

    def __init__(self, test: AbTest, session: RaterSession, autoplay: bool = True):
        super().__init__()
        self.test, self.session, self.autoplay = test, session, autoplay
        self.setWindowTitle(f"VisemeLab A/B test — rater {session.rater}")
        self.resize(1280, 720)
        self.index: int | None = None
        self._queue: list[str] = []
        self._waiting: set[str] = set()
        self._build()
        self._shortcuts()
        first = session.next_index()
        if first is None:
            self._show_finished()
        else:
            self.show_trial(first)

    # ---- layout -----------------------------------------------------------------------------

    def _button(self, text: str, tip: str, slot) -> QPushButton:
        b = QPushButton(text)
        b.setToolTip(tip)
        b.setFocusPolicy(Qt.FocusPolicy.NoFocus)      # Space and arrows belong to the window
        b.clicked.connect(slot)
        return b

    def _build(self) -> None:
        self.pages = QStackedWidget()
        self.setCentralWidget(self.pages)
        trial = QWidget()
        v = QVBoxLayout(trial)
        top = QHBoxLayout()
        self.progress_label = QLabel()
        self.progress = QProgressBar()
        self.progress.setRange(0, self.session.total)
        self.progress.setTextVisible(False)
        self.progress.setMaximumHeight(10)
        top.addWidget(self.progress_label)
        top.addWidget(self.progress, 1)
        v.addLayout(top)
        self.question = QLabel("Which face articulates the sentence better? Watch both, "
                               "then choose.")
        self.question.setAlignment(Qt.AlignmentFlag.AlignCenter)
        qf = self.question.font()
        qf.setPointSizeF(qf.pointSizeF() * 1.3)
        self.question.setFont(qf)
        v.addWidget(self.question)
        panes = QHBoxLayout()
        self.left = StimulusPane("Left")
        self.right = StimulusPane("Right")
        for side, pane in (("left", self.left), ("right", self.right)):
            pane.sigFinished.connect(lambda s=side: self._pane_finished(s))
            pane.sigMessage.connect(self._message)
            panes.addWidget(pane, 1)
        v.addLayout(panes, 1)
        plays = QHBoxLayout()
        self.play_left_btn = self._button("▶ Play left  [1]", "Play the left face from the start",
                                          lambda: self.play("left"))
        self.play_both_btn = self._button("▶▶ Both together  [3]",
                                          "Play both faces at once (sound from one)",
                                          lambda: self.play("both"))
        self.replay_btn = self._button("⟲ Replay all  [Space]",
                                       "Left, then right, then both together",
                                       self.play_sequence)
        self.play_right_btn = self._button("Play right ▶  [2]",
                                           "Play the right face from the start",
                                           lambda: self.play("right"))
        for b in (self.play_left_btn, self.play_both_btn, self.replay_btn, self.play_right_btn):
            plays.addWidget(b)
        v.addLayout(plays)
        choose = QHBoxLayout()
        self.choose_left_btn = self._button("◀ Left is better  [←]", "The left face articulates "
                                            "better", lambda: self.choose("left"))
        self.choose_none_btn = self._button("No preference  [↓]", "Cannot tell them apart, or "
                                            "equally good", lambda: self.choose("none"))
        self.choose_right_btn = self._button("Right is better ▶  [→]", "The right face "
                                             "articulates better", lambda: self.choose("right"))
        for b in (self.choose_left_btn, self.choose_none_btn, self.choose_right_btn):
            b.setMinimumHeight(44)
            choose.addWidget(b)
        v.addLayout(choose)
        bottom = QHBoxLayout()
        self.back_btn = self._button("Back  [Backspace]", "Judge the previous trial again",
                                     self.back)
        self.keys_label = QLabel("  ·  ".join(f"{k} {what}" for k, what in KEYS))
        self.keys_label.setWordWrap(True)
        self.keys_label.setStyleSheet("color: #9aa0a6;")
        bottom.addWidget(self.back_btn)
        bottom.addWidget(self.keys_label, 1)
        v.addLayout(bottom)
        self.pages.addWidget(trial)
        done = QWidget()
        dv = QVBoxLayout(done)
        self.finished_label = QLabel()
        self.finished_label.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.finished_label.setWordWrap(True)
        ff = self.finished_label.font()
        ff.setPointSizeF(ff.pointSizeF() * 1.5)
        self.finished_label.setFont(ff)
        self.close_btn = QPushButton("Close")
        self.close_btn.clicked.connect(self.close)
        dv.addStretch(1)
        dv.addWidget(self.finished_label)
        dv.addWidget(self.close_btn, 0, Qt.AlignmentFlag.AlignCenter)
        dv.addStretch(1)
        self.pages.addWidget(done)
        self.statusBar().showMessage("Answers are saved as you give them; you can stop and "
                                     "come back at any time.")

    def _shortcuts(self) -> None:
        table = [(("1",), lambda: self.play("left")), (("2",), lambda: self.play("right")),
                 (("3", "B"), lambda: self.play("both")), (("Space",), self.play_sequence),
                 (("Left", "L"), lambda: self.choose("left")),
                 (("Right", "R"), lambda: self.choose("right")),
                 (("Down", "N"), lambda: self.choose("none")), (("Backspace",), self.back)]
        self._actions = []
        for keys, slot in table:
            act = QAction(self)
            act.setShortcuts([QKeySequence(k) for k in keys])
            act.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
            act.triggered.connect(slot)
            self.addAction(act)
            self._actions.append(act)

    # ---- trials ----------------------------------------------------------------------------

    @property
    def trial(self):
        return None if self.index is None else self.session.order[self.index]

    @property
    def finished(self) -> bool:
        return self.pages.currentIndex() == 1

    def show_trial(self, index: int) -> None:
        """Show trial `index` of the rater's order and start its sequence (with autoplay)."""
        self._stop()
        self.index = index
        t = self.trial
        self.left.set_source(self.test.stimulus(t.left, t.sentence))
        self.right.set_source(self.test.stimulus(t.right, t.sentence))
        done = self.session.done
        self.progress_label.setText(f"Trial {index + 1} of {self.session.total}  ·  "
                                    f"{done} answered")
        self.progress.setValue(done)
        self.back_btn.setEnabled(index > 0)
        self._update_choice()
        self.pages.setCurrentIndex(0)
        if self.autoplay:
            QTimer.singleShot(300, self._autostart)

    def _autostart(self) -> None:
        if (self.isVisible() and not self.finished and self.left.plays == 0
                and self.right.plays == 0):          # not after the window was closed
            self.play_sequence()

    def _update_choice(self) -> None:
        seen = self.left.plays > 0 and self.right.plays > 0
        for b in (self.choose_left_btn, self.choose_none_btn, self.choose_right_btn):
            b.setEnabled(seen)
        prev = self.session.answers.get(self.trial.id) if self.trial else None
        self.question.setText("Which face articulates the sentence better? "
                              + ("Choose left, right or no preference." if seen else
                                 "Watch both, then choose.")
                              + (f"  (You answered: {_SAID[prev]})" if prev else ""))

    def play(self, which: str) -> None:
        """Play the left or right face, or both together, from the start."""
        self._queue = []
        self._start(which)

    def play_sequence(self) -> None:
        """Left, then right, then both together (METHOD §8)."""
        if self.finished:
            return
        self._queue = list(SEQUENCE[1:])
        self._start(SEQUENCE[0])

    def _start(self, which: str) -> None:
        if self.finished:
            return
        self.left.stop()
        self.right.stop()
        if which == "both":
            self._waiting = {"left", "right"}
            self.left.play(sound=True)
            self.right.play(sound=False)          # one soundtrack: no echo
        else:
            self._waiting = {which}
            (self.left if which == "left" else self.right).play(sound=True)
        self._update_choice()

    def _pane_finished(self, side: str) -> None:
        self._waiting.discard(side)
        if not self._waiting and self._queue:
            self._start(self._queue.pop(0))

    def _stop(self) -> None:
        self._queue, self._waiting = [], set()
        self.left.stop()
        self.right.stop()

    def choose(self, choice: str) -> None:
        """Save the answer for the current trial at once, then go to the next unanswered one."""
        if self.finished or self.trial is None:
            return
        if not (self.left.plays and self.right.plays):
            self._message("Please watch both faces before choosing")
            return
        trial = self.trial
        try:
            self.session.answer(trial.id, choice)
        except BadInput as exc:
            self._message(f"The answer could not be saved: {exc}")
            return
        self.sigAnswered.emit(trial.id, choice)
        self.statusBar().showMessage(f"Saved ({_SAID[choice]}).", 4000)
        nxt = self.session.next_index()
        if nxt is None:
            self._show_finished()
        else:
            self.show_trial(nxt)

    def back(self) -> None:
        """Show the previous trial of the order again."""
        if self.finished or not self.index:
            return
        self.show_trial(self.index - 1)

    def _show_finished(self) -> None:
        self._stop()
        self.index = None
        self.finished_label.setText(f"Thank you, {self.session.rater}!\n\nAll "
                                    f"{self.session.total} trials are answered: the test is "
                                    f"finished for you. You can close this window.")
        self.pages.setCurrentIndex(1)
        self.sigFinished.emit()

    def _message(self, text: str) -> None:
        self.statusBar().showMessage(text, 8000)

    def closeEvent(self, event) -> None:    # noqa: N802 (Qt)
        self._stop()
        self.left.release()
        self.right.release()
        super().closeEvent(event)


_SAID = {"left": "left is better", "right": "right is better", "none": "no preference"}


_NOISE = ("propagateSizeHints", "No RHI backend", "No HW decoder", "Using Qt multimedia with FFmpeg",
          "pipewire")


def _quiet_multimedia_noise() -> None:
    """Drop Qt Multimedia's harmless notes (FFmpeg version, CPU conversion); print the rest."""
    from PySide6.QtCore import qInstallMessageHandler

    def handler(mode, context, message: str) -> None:
        if not any(n in message for n in _NOISE):
            print(message, file=sys.stderr)
    qInstallMessageHandler(handler)


def run_rater_window(test: AbTest, session: RaterSession) -> int:
    """Open the rater window and run the Qt event loop until it is closed."""
    from app.main_window import create_app
    _quiet_multimedia_noise()
    app = create_app(sys.argv[:1])
    w = RaterWindow(test, session)
    w.show()
    app.exec()
    return 0


def screenshot(test: AbTest, session: RaterSession, out, size: tuple[int, int]) -> None:
    """Write a PNG of the window at the rater's next trial, both faces seen (nothing saved)."""
    from app.main_window import create_app
    from core.fileio import atomic_path
    _quiet_multimedia_noise()
    app = create_app(sys.argv[:1])
    w = RaterWindow(test, session, autoplay=False)
    w.resize(*size)
    w.show()
    if not w.finished:
        w.left.plays = w.right.plays = 1          # as after watching both: choices enabled
        w._update_choice()
    for _ in range(5):
        app.processEvents()
    with atomic_path(out) as tmp:
        if not w.grab().save(str(tmp), "PNG"):
            raise BadInput("cannot write the screenshot", file=str(out))
    w.close()
