"""Alignment workspace: waveform, spectrogram, phone and word tiers on one time axis, the video
frame at the cursor, a validation panel, playback, and automatic alignment.

Every edit is a command (`app/commands/alignment.py`) that writes the store at once; the views
redraw from what the store holds when it says the alignment changed. Time-axis state (cursor,
selection, active tier) lives here; the widgets only show it.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (QComboBox, QFileDialog, QLabel, QLineEdit, QScrollBar, QSplitter,
                               QToolBar, QVBoxLayout, QWidget, QHBoxLayout)

from app.audio_player import AudioPlayer
from app.commands import alignment as cmd
from app.workspaces.alignment_actions import AlignmentActions
from app.workspaces.alignment_review import AlignmentReview
from app.workspaces.alignment_view import SNAP_LABELS, TIERS, AlignmentView
from core.alignment import edit as ae
from core.errors import BadInput, VisemeLabError
from core.model import Alignment
from core.phonetics import Inventory
from core.spectrogram import compute_spectrogram
from core.textgrid_io import validate_alignment
from widgets.actions import make_action
from widgets.spectrogram_view import SpectrogramView
from widgets.tier_editor import TierEditor
from widgets.mouth_view import MouthView
from widgets.validation_panel import ValidationPanel
from widgets.video_view import VideoView
from widgets.waveform_view import WaveformView



class AlignmentWorkspace(QWidget, AlignmentView, AlignmentActions, AlignmentReview):
    """Check and correct the phone alignment of one recording."""

    title = "Alignment"

    def __init__(self, ctx, parent: QWidget | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.session = ctx.session
        self.inventory = Inventory.default()
        self.rec_id = ""
        self.alignment: Alignment | None = None
        self.samples = None            # mono float samples of the recording, native rate
        self.sr = 0
        self.duration = 0.0
        self.audio_error = ""
        self.fps = 25.0
        self.n_frames = 0
        self.cursor = 0.0
        self.selection: tuple[float, float] | None = None
        self.active_tier = "phones"
        self.hot: float | None = None           # the boundary the keyboard nudges
        self.snap_mode = "frames"
        self.problems: list = []
        self._frame_guard = False
        self._fit_video = True          # zoom the video to the face once per recording
        self._pending: str | None = None   # recording to load when the tab is next shown
        self.player = AudioPlayer(self)
        self._build_widgets()
        self._build_actions()
        self._build_review_actions()
        self.player.sigPosition.connect(self._play_position)
        self.player.sigStateChanged.connect(self._play_state)
        self.player.sigMessage.connect(lambda text: self.ctx.status(text, 6000))
        self.session.sigRecordingChanged.connect(self._on_recording)
        self.session.sigFrameChanged.connect(self._on_session_frame)
        self.session.sigTrackChanged.connect(lambda _f: (self._draw_video(),
                                                         self._refresh_review()))
        ctx.sigAlignmentChanged.connect(self._on_alignment_changed)
        ctx.background.sigDone.connect(self._on_background)
        ctx.sigRecordingsChanged.connect(self._on_recordings_changed)
        ctx.sigProjectChanged.connect(lambda: self._on_recording(self.session.rec_id))
        ctx.runner.sigBusyChanged.connect(self._update_enabled)
        self._on_recording(self.session.rec_id)

    # ---- layout -------------------------------------------------------------------------------
    def _build_widgets(self) -> None:
        self.waveform = WaveformView()
        self.spectrogram = SpectrogramView()
        self.tiers = {name: TierEditor(name) for name in TIERS}
        self.tiers["phones"].known_labels = frozenset(self.inventory.phones)
        self.tiers["words"].show_time_axis(True)
        self.tiers["words"].setFixedHeight(40 + 38)
        self.mouth = MouthView()
        self.plots = [self.waveform, self.spectrogram, *self.tiers.values(), self.mouth]
        for p in self.plots[1:]:
            p.link_to(self.waveform)
        self.view = self.tiers["phones"]          # the shell focuses `view` on opening a recording
        self.scroll = QScrollBar(Qt.Orientation.Horizontal)
        self.scroll.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.video = VideoView()
        self.video.setMinimumSize(240, 180)
        self.video.viewport().installEventFilter(self)
        self.validation = ValidationPanel()
        self.info = QLabel("")
        self.info.setTextFormat(Qt.TextFormat.RichText)
        self.info.setWordWrap(True)
        self.transcript = QLineEdit()
        self.transcript.setPlaceholderText("transcript: the words spoken (used by Align)")
        self.transcript.setClearButtonEnabled(True)
        self.transcript.setMinimumWidth(220)     # the words stay readable in a small window
        self.snap_box = QComboBox()
        for mode in ae.SNAP_MODES:
            self.snap_box.addItem(SNAP_LABELS[mode], mode)
        self.snap_box.setCurrentIndex(ae.SNAP_MODES.index(self.snap_mode))
        self.snap_box.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.toolbar = QToolBar("Alignment")
        self.toolbar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        self.where = QLabel("")
        self.where.setMinimumWidth(self.where.fontMetrics().horizontalAdvance(
            "  00.000 s   frame 0000  "))     # room for the time and frame, no more

        plots = QWidget()
        pl = QVBoxLayout(plots)
        pl.setContentsMargins(0, 0, 0, 0)
        pl.setSpacing(1)
        pl.addWidget(self.waveform, 2)
        pl.addWidget(self.spectrogram, 3)
        for t in self.tiers.values():
            pl.addWidget(t)
        pl.addWidget(self.mouth)
        pl.addWidget(self.scroll)
        side = QSplitter(Qt.Orientation.Vertical)
        side.addWidget(self.video)
        box = QWidget()
        bl = QVBoxLayout(box)
        bl.setContentsMargins(4, 4, 0, 0)
        bl.addWidget(self.info)
        bl.addWidget(self.validation, 1)
        side.addWidget(box)
        side.setSizes([300, 400])
        split = QSplitter(Qt.Orientation.Horizontal)
        split.addWidget(plots)
        split.addWidget(side)
        split.setStretchFactor(0, 4)
        split.setStretchFactor(1, 1)
        split.setSizes([1000, 360])
        self.splitter = split
        trow = QHBoxLayout()
        trow.setContentsMargins(2, 0, 2, 0)
        trow.addWidget(QLabel("Transcript"))
        trow.addWidget(self.transcript, 1)
        self.file_bar = QToolBar("Alignment files")
        self.file_bar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        trow.addWidget(self.file_bar)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 4)
        lay.setSpacing(3)
        lay.addWidget(self.toolbar)
        lay.addLayout(trow)
        lay.addWidget(split, 1)

        for p in self.plots:
            p.vb.sigClicked.connect(lambda t, _m, p=p: self._plot_clicked(p, t))
            p.vb.sigRangeSelecting.connect(self._range_selecting)
            p.vb.sigRangeSelected.connect(self._range_selected)
        for name, t in self.tiers.items():
            t.sigIntervalClicked.connect(lambda i, x, n=name: self.select_interval(n, i, x))
            t.sigIntervalDoubleClicked.connect(lambda i, n=name: self.edit_label(n, i))
            t.sigBoundaryDragged.connect(lambda b, x, n=name: self._boundary_dragged(n, b, x))
            t.sigBoundaryDragFinished.connect(lambda b, x, n=name: self.move_boundary(n, b, x))
            t.sigLabelEdited.connect(lambda i, text, n=name: self.relabel(n, i, text))
            t.snap_fn = self.snap
        self.waveform.vb.sigXRangeChanged.connect(self._view_changed)
        self.scroll.valueChanged.connect(self._scrolled)
        self.validation.sigProblemActivated.connect(self.jump_to_problem)
        self.snap_box.currentIndexChanged.connect(
            lambda k: self.set_snap_mode(self.snap_box.itemData(k)))
        self.transcript.editingFinished.connect(self._transcript_edited)

    def _action(self, text: str, slot, keys=(), tip: str = "", short: str = "") -> QAction:
        return make_action(self, text, slot, keys, tip, short)

    def menu_actions(self) -> list[QAction | None]:
        return [self.act_play, self.act_play_interval, self.act_play_from, self.act_stop, None,
                self.act_prev_b, self.act_next_b, self.act_nudge_l, self.act_nudge_r,
                self.act_frame_l, self.act_frame_r, self.act_tier_up, self.act_tier_down, None,
                self.act_zoom_sel, self.act_zoom_all, self.act_zoom_in, self.act_zoom_out, None,
                self.act_edit, self.act_split, self.act_merge, self.act_insert, self.act_delete,
                self.act_snap, None, *self.review_actions(), None,
                self.act_align, self.act_align_all, self.act_align_calibrated, self.act_pron, None,
                self.act_import, self.act_export]

    def eventFilter(self, obj, event) -> bool:
        """Keep the video zoomed on the face as it resizes, until the user zooms or pans it."""
        from PySide6.QtCore import QEvent
        if obj is self.video.viewport():
            kind = event.type()
            if kind in (QEvent.Type.Wheel, QEvent.Type.MouseButtonPress):
                self._fit_video = False
            elif kind == QEvent.Type.Resize and self._fit_video and self.session.track is not None:
                self.video.fit_markers(margin=2.0)
        return False

    # ---- workspace API ------------------------------------------------------------------------
    def set_recording(self, rec_id: str) -> None:
        self.session.set_recording(rec_id)
        if self.rec_id != (rec_id or "") and self._pending != rec_id:
            self._on_recording(rec_id)

    def set_frame(self, n: int) -> None:
        if self._pending is not None:       # not loaded yet: the session keeps the frame
            self.session.set_frame(int(n))
            return
        self.set_cursor(int(n) / self.fps)

    def stop(self) -> None:
        self.player.stop()

    def settle(self) -> None:
        """Let the background spectrogram arrive (screenshots, tests)."""
        self.ctx.background.settle()

    # ---- loading ------------------------------------------------------------------------------
    def showEvent(self, event) -> None:
        super().showEvent(event)
        if self._pending is not None:
            self._on_recording(self._pending)

    def _on_recording(self, rec_id: str) -> None:
        self.player.stop()
        if not self.isVisible() and (rec_id or ""):
            self._pending = rec_id      # load audio and spectrogram when the tab is shown
            self.rec_id = ""
            return
        self._pending = None
        project = self.ctx.project
        self.rec_id = rec_id or ""
        rec = project.recording(self.rec_id) if (project and self.rec_id) else None
        self.fps = float(rec.fps) if rec is not None and rec.fps else 25.0
        self.n_frames = int(rec.n_frames) if rec is not None else 0
        self._load_audio(rec)
        self.alignment = project.load_alignment(self.rec_id) if rec is not None else None
        self.transcript.blockSignals(True)
        self.transcript.setText(rec.transcript if rec is not None else "")
        self.transcript.setEnabled(rec is not None)
        self.transcript.blockSignals(False)
        al = self.alignment
        self.duration = max(self.duration, al.xmax if al else 0.0,
                            (self.n_frames / self.fps) if self.n_frames else 0.0)
        if self.duration <= 0:
            self.duration = 1.0
        for p in self.plots:
            p.set_duration(self.duration)
        for t in self.tiers.values():
            t.frame_rate = self.fps
        frame = self.session.frame if self.session.rec_id == self.rec_id else 0
        self.cursor, self.selection, self.hot = min(frame / self.fps, self.duration), None, None
        self._fit_video = True
        self.zoom_all()
        self._refresh_alignment()
        self._show_cursor()
        self._update_enabled()

    def _load_audio(self, rec) -> None:
        from core.alignment import read_audio
        self.samples, self.sr, self.audio_error = None, 0, ""
        self.duration = float(rec.duration) if rec is not None and rec.duration else 0.0
        if rec is None:
            self.audio_error = "no recording open" if self.ctx.project else "no project open"
        elif not rec.audio:
            self.audio_error = "this recording has no audio"
        else:
            try:
                path = self.ctx.project.media_path(rec.id, "audio")
                if path is None or not path.exists():
                    raise BadInput("audio file is missing", file=str(path or rec.audio))
                self.samples, self.sr = read_audio(path)
                self.duration = len(self.samples) / self.sr
            except BadInput as exc:
                self.audio_error = str(exc)
        self.waveform.set_duration(max(self.duration, 1e-3))
        self.waveform.set_audio(self.samples, self.sr or 16000, self.audio_error)
        self.spectrogram.set_spectrogram(None)     # computed in the background, shown when done
        if self.samples is not None:
            samples, sr = self.samples, self.sr
            self.ctx.background.submit(("spectrogram", id(self)),
                                       lambda: (samples, compute_spectrogram(samples, sr)))
        self.player.set_audio(self.samples, self.sr or 16000)

    def _on_background(self, key, result) -> None:
        if key == ("spectrogram", id(self)) and isinstance(result, tuple) \
                and result[0] is self.samples:     # still the audio it was computed for
            self.spectrogram.set_spectrogram(result[1])

    def _on_alignment_changed(self, rec_id: str) -> None:
        if rec_id == self.rec_id and self.ctx.project is not None:
            self.alignment = self.ctx.project.load_alignment(rec_id)
            if self.alignment is not None and self.alignment.xmax > self.duration + 1e-6:
                self.duration = self.alignment.xmax
                for p in self.plots:
                    p.set_duration(self.duration)
            self._refresh_alignment()

    def _on_recordings_changed(self) -> None:
        p = self.ctx.project
        if p is None or not self.rec_id:
            return
        try:
            rec = p.recording(self.rec_id)
        except VisemeLabError:
            return
        if rec.transcript != self.transcript.text() and not self.transcript.hasFocus():
            self.transcript.setText(rec.transcript)

    def _refresh_alignment(self) -> None:
        al = self.alignment
        for name, t in self.tiers.items():
            if al is None:
                t.set_intervals([], 0.0, self.duration)
            else:
                t.set_intervals(getattr(al, name), al.xmin, al.xmax)
        self.tiers["phones"].placeholder = "" if al is not None else (
            "no alignment yet — Align (Ctrl+Shift+A) or Import TextGrid (Ctrl+Shift+I)")
        self.problems = [] if al is None else validate_alignment(
            al, track_end=self.duration if self.samples is not None else None)
        self.validation.set_problems(self.problems)
        self._refresh_review()
        if al is None and self.rec_id:
            self.validation.title.setText("<b>Checks</b>  no alignment yet")
        if self.hot is not None and al is not None and self.hot not in ae.boundary_times(
                getattr(al, self.active_tier), al.xmin, al.xmax):
            self.hot = None
        self._show_cursor()

    # ---- file choice (interactive) ------------------------------------------------------------
    def _ask_path(self, save: bool, title: str) -> str | None:
        start = str(self.ctx.project.root) if self.ctx.project else ""
        if save:
            start = str(Path(start) / f"{self.rec_id}.TextGrid")
            path, _ = QFileDialog.getSaveFileName(self.window(), title, start,
                                                  "TextGrid (*.TextGrid)")
        else:
            path, _ = QFileDialog.getOpenFileName(self.window(), title, start,
                                                  "TextGrid (*.TextGrid);;All files (*)")
        return path or None

    def _transcript_edited(self) -> None:
        p = self.ctx.project
        if p is None or not self.rec_id:
            return
        text = " ".join(self.transcript.text().split())
        if text != p.recording(self.rec_id).transcript:
            self.ctx.undo_stack.push(cmd.SetTranscript(p, self.rec_id, text))
