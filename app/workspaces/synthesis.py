"""Synthesis workspace: say a typed sentence, or replay an utterance of the project, with one or
two models; watch the faces (and the recording) with the audio, scrub and step; compare one
channel's trajectories; export mp4, csv or a Blender script. Long work runs in the worker.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtCore import QElapsedTimer, Qt, QTimer
from PySide6.QtWidgets import (QButtonGroup, QComboBox, QFormLayout, QGroupBox, QHBoxLayout,
                               QLabel, QLineEdit, QPushButton, QRadioButton, QSizePolicy, QSlider, QSplitter,
                               QVBoxLayout, QWidget)

from app.audio_player import AudioPlayer
from app.dialogs import error_text
from app.workspaces import synthesis_jobs as sj
from app.workspaces.models_panels import STYLE
from app.workspaces.synthesis_view import COLOURS, MUTED, ChannelPlot, ImagePanel, colour_key
from core.model import CHANNELS
from widgets.actions import make_action

NONE = "(none)"
SHORTCUTS = [("Space", "play / pause (with the audio)"), ("← / →", "previous / next frame"),
             ("Home / End", "first / last frame"), ("Ctrl+Enter", "synthesise"),
             ("↑ / ↓", "previous / next channel in the plot")]


class SynthesisWorkspace(QWidget):
    """Text or an utterance → faces driven by the measured channels and by one or two models."""

    title = "Synthesis"

    def __init__(self, ctx, parent: QWidget | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.shown: sj.Shown | None = None
        self.frame = 0
        self.n_frames = 0
        self._geometry: list[tuple[np.ndarray, np.ndarray]] = []   # per face: (rel mm, eversion)
        self._painters: dict[int, object] = {}
        self._video = None
        self.player = AudioPlayer(self)
        self.player.sigMessage.connect(lambda text: self.ctx.status(text, 6000))
        self._clock = QElapsedTimer()
        self._clock_t0 = 0.0
        self._timer = QTimer(self)
        self._timer.setInterval(15)
        self._timer.timeout.connect(self._tick)
        self._build()
        self._build_actions()
        ctx.sigProjectChanged.connect(self._refresh_lists)
        ctx.sigModelsChanged.connect(self._refresh_lists)
        ctx.sigRecordingsChanged.connect(self._refresh_lists)
        ctx.runner.sigBusyChanged.connect(self._update_enabled)
        ctx.session.sigRecordingChanged.connect(self.set_recording)
        self._refresh_lists()

    # ---- layout -------------------------------------------------------------------------------
    def _build(self) -> None:
        self.setStyleSheet(STYLE)
        src = QGroupBox("Say")
        self.use_text = QRadioButton("a sentence")
        self.use_utt = QRadioButton("an utterance of the project")
        self.use_text.setChecked(True)
        grp = QButtonGroup(self)
        grp.addButton(self.use_text)
        grp.addButton(self.use_utt)
        self.text = QLineEdit("Bob will place the blue pin at F two now")
        self.text.setPlaceholderText("type a sentence (English)")
        self.utterance = QComboBox()
        fl = QVBoxLayout(src)
        fl.addWidget(self.use_text)
        fl.addWidget(self.text)
        fl.addWidget(self.use_utt)
        fl.addWidget(self.utterance)
        mdl = QGroupBox("Models")
        self.model_a, self.model_b = QComboBox(), QComboBox()
        ml = QFormLayout(mdl)
        ml.addRow("first", self.model_a)
        ml.addRow("second", self.model_b)
        self.go = QPushButton("Synthesise")
        self.go.setObjectName("primary")
        exp = QGroupBox("Export")
        el = QVBoxLayout(exp)
        self.export_mp4 = QPushButton("Video (.mp4)…")
        self.export_csv = QPushButton("Trajectories (.csv)…")
        self.export_py = QPushButton("Blender script (.py)…")
        for b in (self.export_mp4, self.export_csv, self.export_py):
            el.addWidget(b)
        self.info = QLabel("")
        self.info.setWordWrap(True)
        self.info.setStyleSheet(f"color:{MUTED}")
        side = QWidget()
        sl = QVBoxLayout(side)
        sl.setContentsMargins(0, 0, 4, 0)
        for w in (src, mdl, self.go, exp, self.info):
            sl.addWidget(w)
        sl.addStretch(1)
        side.setMinimumWidth(170)
        side.setMaximumWidth(340)

        self.panels_box = QWidget()
        self.panels_lay = QHBoxLayout(self.panels_box)
        self.panels_lay.setContentsMargins(0, 0, 0, 0)
        self.panels: list[ImagePanel] = []
        self.play_button = QPushButton("▶ Play")
        self.back_button, self.fwd_button = QPushButton("◀"), QPushButton("▶|")
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.time_label = QLabel("–")
        self.time_label.setMinimumWidth(90)
        self.slider.setMinimumWidth(60)
        self.channel = QComboBox()
        self.channel.addItems(CHANNELS)
        self.channel.setCurrentText("bottom_y")
        tl = QHBoxLayout()
        for w in (self.play_button, self.back_button, self.fwd_button):
            tl.addWidget(w)
        tl.addWidget(self.slider, 1)
        tl.addWidget(self.time_label)
        self.key = QLabel("")
        self.key.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        cl = QHBoxLayout()
        cl.addWidget(QLabel("channel"))
        cl.addWidget(self.channel)
        cl.addWidget(self.key, 1)
        top = QWidget()
        tv = QVBoxLayout(top)
        tv.setContentsMargins(0, 0, 0, 0)
        tv.addWidget(self.panels_box, 1)
        tv.addLayout(tl)
        self.plot = ChannelPlot()
        bottom = QWidget()
        bl = QVBoxLayout(bottom)
        bl.setContentsMargins(0, 0, 0, 0)
        bl.addLayout(cl)
        bl.addWidget(self.plot, 1)
        right = QSplitter(Qt.Orientation.Vertical)
        right.addWidget(top)
        right.addWidget(bottom)
        right.setStretchFactor(0, 3)
        right.setStretchFactor(1, 2)
        self.splitter = right
        main = QSplitter(Qt.Orientation.Horizontal)
        main.addWidget(side)
        main.addWidget(right)
        main.setStretchFactor(1, 1)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 4)
        lay.addWidget(main)
        self._set_panels(["first model"])

        self.go.clicked.connect(self.synthesise)
        self.export_mp4.clicked.connect(lambda: self.export("mp4"))
        self.export_csv.clicked.connect(lambda: self.export("csv"))
        self.export_py.clicked.connect(lambda: self.export("py"))
        self.play_button.clicked.connect(self.toggle_play)
        self.back_button.clicked.connect(lambda: self.step(-1))
        self.fwd_button.clicked.connect(lambda: self.step(1))
        self.slider.valueChanged.connect(self.set_frame)
        self.channel.currentTextChanged.connect(lambda _t: self._plot())
        self.plot.sigSeek.connect(lambda t: self.set_frame(int(round(t * self._fps))))
        self.utterance.activated.connect(lambda _i: self.use_utt.setChecked(True))
        self.text.textEdited.connect(lambda _t: self.use_text.setChecked(True))
        self.text.returnPressed.connect(self.synthesise)
        self._update_enabled()

    def _build_actions(self) -> None:
        make_action(self, "Play / pause", self.toggle_play, ["Space"])
        make_action(self, "Previous frame", lambda: self.step(-1), ["Left"])
        make_action(self, "Next frame", lambda: self.step(1), ["Right"])
        make_action(self, "First frame", lambda: self.set_frame(0), ["Home"])
        make_action(self, "Last frame", lambda: self.set_frame(self.n_frames - 1), ["End"])
        make_action(self, "Synthesise", self.synthesise, ["Ctrl+Return"])
        make_action(self, "Previous channel", lambda: self._step_channel(-1), ["Up"])
        make_action(self, "Next channel", lambda: self._step_channel(1), ["Down"])

    def shortcut_help(self) -> list[tuple[str, str]]:
        return SHORTCUTS

    @property
    def _fps(self) -> float:
        return self.shown.fps if self.shown is not None else sj.FPS

    def _set_panels(self, titles: list[str]) -> None:
        for p in self.panels:
            self.panels_lay.removeWidget(p)
            p.deleteLater()
        self.panels = [ImagePanel(t) for t in titles]
        for p in self.panels:
            self.panels_lay.addWidget(p, 1)
        self._painters = {}

    # ---- the project's lists --------------------------------------------------------------------
    def _refresh_lists(self, *_a) -> None:
        p = self.ctx.project
        ids = [r.id for r in p.recordings()] if p is not None else []
        names = [m["name"] for m in p.models()] if p is not None else []
        keep_u, keep_a, keep_b = (self.utterance.currentText(), self.model_a.currentText(),
                                  self.model_b.currentText())
        for combo, items, keep in ((self.utterance, ids, keep_u), (self.model_a, names, keep_a),
                                   (self.model_b, [NONE] + names, keep_b)):
            combo.blockSignals(True)
            combo.clear()
            combo.addItems(items)
            if keep in items:
                combo.setCurrentText(keep)
            elif combo is self.model_a and "best" in items:
                combo.setCurrentText("best")
            elif combo is self.model_a and items:
                combo.setCurrentIndex(len(items) - 1)
            combo.blockSignals(False)
        self._update_enabled()

    def _update_enabled(self, *_a) -> None:
        busy = self.ctx.runner.busy
        has_project = self.ctx.project is not None
        self.go.setEnabled(has_project and not busy and self.model_a.count() > 0)
        for b in (self.export_mp4, self.export_csv, self.export_py):
            b.setEnabled(self.shown is not None and not busy)
        self.export_py.setEnabled(self.shown is not None and not busy and bool(self.shown.models))
        if has_project and self.model_a.count() == 0:
            self.info.setText("No trained model yet: train one in the Models workspace.")

    def set_recording(self, rec_id: str) -> None:
        """Offer the session's recording as the utterance to replay (nothing runs by itself)."""
        if rec_id and self.utterance.findText(rec_id) >= 0:
            self.utterance.setCurrentText(rec_id)

    # ---- synthesis (worker) ---------------------------------------------------------------------
    def chosen_models(self) -> list[str]:
        out = [self.model_a.currentText()] if self.model_a.currentText() else []
        b = self.model_b.currentText()
        if b and b != NONE and b not in out:
            out.append(b)
        return out

    def synthesise(self) -> None:
        """Prepare what to show in the worker: speech or utterance, each model's track."""
        if self.ctx.project is None or self.ctx.runner.busy:
            return
        project, models = self.ctx.project, self.chosen_models()
        rec = self.utterance.currentText() if self.use_utt.isChecked() else None
        text = self.text.text()
        self.stop()
        self.ctx.runner.run("Synthesising", lambda job: sj.prepare(project, models, text, rec, job),
                            on_done=self.show_result, on_failed=self._failed)

    def _failed(self, outcome) -> None:
        self.info.setText(error_text(outcome.error, outcome.trace))
        self.ctx.status(f"{outcome.label} failed", 6000)

    def show_result(self, shown: sj.Shown) -> None:
        """Show a prepared result: panels, geometry at every frame, audio, plot."""
        from core.render import frame_times, markers_from_channels, sample_channels, shared_rest
        self.stop()
        self.shown = shown
        titles = (["recording"] if shown.video is not None else []) + \
                 (["measured"] if shown.measured is not None else []) + [n for n, _ in shown.models]
        self._set_panels(titles)
        self._times = frame_times(shown.duration, shown.fps)
        self.n_frames = len(self._times)
        rest = shared_rest(shown.measured, [t for _, t in shown.models], shown.markers)
        tracks = ([shown.measured] if shown.measured is not None else []) + [t for _, t in shown.models]
        self._geometry = [markers_from_channels(sample_channels(t, self._times), rest) for t in tracks]
        self._video = None
        if shown.video is not None:
            from core.tracking import VideoReader
            try:
                self._video = VideoReader(shown.video, cache_size=32)
            except Exception as exc:            # noqa: BLE001 - show the faces anyway
                self.ctx.status(f"cannot read the recording's video: {exc}", 6000)
                self._set_panels(titles[1:])
        self.player.set_audio(shown.audio, shown.rate or 16000)
        self.slider.blockSignals(True)
        self.slider.setRange(0, max(self.n_frames - 1, 0))
        self.slider.blockSignals(False)
        n_ph = sum(1 for p in shown.phones if p.label != "sil")
        what = f"utterance {shown.rec_id}" if shown.rec_id else "espeak-ng"
        self.info.setText(f"“{shown.text}”: {n_ph} phones from {what}, {shown.duration:.2f} s"
                          + "".join(f"\n⚠ {w}" for w in shown.warnings))
        self.plot.set_phones(shown.phones)
        self.plot.set_duration(shown.duration)
        self._plot()
        self._update_enabled()
        self.frame = -1
        self._fit_splitter()
        self.set_frame(0)

    def _fit_splitter(self) -> None:
        """Give the faces the height their 4:3 width needs, the plot the rest."""
        total = sum(self.splitter.sizes())
        if total <= 0 or not self.panels:
            return
        w = self.panels_box.width() / max(len(self.panels), 1)
        want = int(w * 0.75) + 70                 # image + title + transport row
        top = int(min(max(want, 0.25 * total), 0.7 * total))
        self.splitter.setSizes([top, total - top])

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if self.shown is not None:
            self._fit_splitter()
            self.set_frame(self.frame)

    # ---- frames and playback --------------------------------------------------------------------
    def _face_image(self, i: int, panel: ImagePanel, k: int) -> np.ndarray:
        from core.render import FacePainter
        size = panel.draw_size()
        painter = self._painters.get(i)
        if painter is None or (painter.w, painter.h) != size:
            painter = self._painters[i] = FacePainter(size)
        rel, ev = self._geometry[i]
        return painter.frame(rel[k], float(ev[k]))

    def set_frame(self, n: int) -> None:
        """Show frame n of every panel; the plot's cursor and the slider follow."""
        if self.shown is None or self.n_frames == 0:
            return
        k = int(min(max(n, 0), self.n_frames - 1))
        self.frame = k
        t = float(self._times[k])
        faces = self.panels[1:] if self._video is not None else self.panels
        if self._video is not None:
            from core.render.sidebyside import letterbox
            idx = min(int(round(t * self._video.fps)), max(self._video.n_frames - 1, 0))
            try:
                img = self._video.frame(idx)
                self.panels[0].set_image(letterbox(img, self.panels[0].draw_size()))
            except Exception:                   # noqa: BLE001 - past the video's end
                self.panels[0].set_image(None)
        for i, panel in enumerate(faces):
            panel.set_image(self._face_image(i, panel, k))
        self.slider.blockSignals(True)
        self.slider.setValue(k)
        self.slider.blockSignals(False)
        ph = next((p.label for p in self.shown.phones if p.start <= t < p.end), "")
        self.time_label.setText(f"{t:6.2f} s  frame {k + 1}/{self.n_frames}  {ph}")
        self.plot.set_cursor(t)

    def step(self, d: int) -> None:
        self.stop()
        self.set_frame(self.frame + d)

    def toggle_play(self) -> None:
        if self._timer.isActive():
            self.stop()
        else:
            self.play()

    def play(self) -> None:
        """Play from the current frame with the audio (silently when there is no device)."""
        if self.shown is None:
            return
        if self.frame >= self.n_frames - 1:
            self.set_frame(0)
        self._clock_t0 = float(self._times[self.frame])
        self.player.play(self._clock_t0)
        self._clock.start()
        self._timer.start()
        self.play_button.setText("❚❚ Pause")

    def stop(self) -> None:
        self._timer.stop()
        self.player.stop()
        self.play_button.setText("▶ Play")

    def clock(self) -> float:
        """Where playback is: the audio device's position, else the wall clock."""
        if self.player.playing:
            return self.player.position()
        return self._clock_t0 + self._clock.elapsed() / 1000.0

    def _tick(self) -> None:
        t = self.clock()
        k = int(np.floor(t * self._fps + 1e-6))
        if k >= self.n_frames:
            self.set_frame(self.n_frames - 1)
            self.stop()
        elif k != self.frame:
            self.set_frame(k)

    # ---- plot -------------------------------------------------------------------------------------
    def _step_channel(self, d: int) -> None:
        self.channel.setCurrentIndex((self.channel.currentIndex() + d) % self.channel.count())

    def _plot(self) -> None:
        if self.shown is None:
            return
        ch = self.channel.currentText()
        curves = []
        if self.shown.measured is not None and ch in self.shown.measured.channels:
            m = self.shown.measured
            curves.append(("measured", m.times, m.channel(ch), COLOURS["measured"]))
        for i, (name, tr) in enumerate(self.shown.models):
            if ch in tr.channels:
                curves.append((name, tr.times, tr.channel(ch), COLOURS[i % 2]))
        self.plot.set_curves(curves, unit=f"{ch} (px)")
        self.key.setText(colour_key([(n, c) for n, _, _, c in curves]))

    # ---- export (worker) ----------------------------------------------------------------------------
    def export(self, kind: str) -> None:
        """Ask where, then write the mp4 / csv / Blender script in the worker."""
        if self.shown is None or self.ctx.runner.busy:
            return
        shown, project = self.shown, self.ctx.project
        base = shown.rec_id or "synthesis"
        filters = {"mp4": "MPEG-4 video (*.mp4)", "csv": "CSV (*.csv)", "py": "Blender script (*.py)"}
        path = self.ctx.prompts.export_path(self, f"Export {kind}", f"{base}.{kind}", filters[kind])
        if path is None:
            return
        path = Path(path)
        if path.suffix.lower() != f".{kind}":
            path = path.with_name(path.name + f".{kind}")
        if kind == "mp4":
            fn = lambda job: sj.export_mp4(shown, path, job)          # noqa: E731
        elif kind == "csv":
            fn = lambda job: sj.export_csv(shown, path, job)          # noqa: E731
        else:
            model = shown.models[0][0]
            fn = lambda job: sj.export_blender(shown, path, model, project, job)  # noqa: E731
        self.ctx.runner.run(f"Exporting {path.name}", fn, on_done=self._exported,
                            on_failed=self._failed)

    def _exported(self, result) -> None:
        path, warnings = result if isinstance(result, tuple) else (result, [])
        self.ctx.status(f"wrote {path}", 6000)
        self.info.setText(f"Wrote {path}" + "".join(f"\n⚠ {w}" for w in warnings))

    def hideEvent(self, event) -> None:
        self.stop()
        super().hideEvent(event)
