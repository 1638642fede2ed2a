"""Alignment workspace: waveform, spectrogram, phone and word tiers on one time axis, the video
frame at the cursor, a validation panel, playback, and automatic alignment.

Every edit is a command (`app/commands/alignment.py`) that writes the store at once; the views
redraw from what the store holds when it says the alignment changed. Time-axis state (cursor,
selection, active tier) lives here; the widgets only show it.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import (QComboBox, QFileDialog, QLabel, QLineEdit, QScrollBar, QSplitter,
                               QToolBar, QVBoxLayout, QWidget, QHBoxLayout)

from app.audio_player import AudioPlayer
from app.commands import alignment as cmd
from app.workspaces.alignment_actions import AlignmentActions
from core import alignment_edit as ae
from core.errors import BadInput, VisemeLabError
from core.model import Alignment
from core.phonetics import Inventory
from core.textgrid_io import validate_alignment
from widgets.spectrogram_view import SpectrogramView
from widgets.tier_editor import TierEditor
from widgets.validation_panel import ValidationPanel
from widgets.video_view import VideoView
from widgets.waveform_view import WaveformView

TIERS = ("phones", "words")
SNAP_LABELS = {"off": "no snapping", "frames": "snap to video frames",
               "zero": "snap to zero crossings"}


class AlignmentWorkspace(QWidget, AlignmentActions):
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
        self.player = AudioPlayer(self)
        self._build_widgets()
        self._build_actions()
        self.player.sigPosition.connect(self._play_position)
        self.player.sigStateChanged.connect(self._play_state)
        self.player.sigMessage.connect(lambda text: self.ctx.status(text, 6000))
        self.session.sigRecordingChanged.connect(self._on_recording)
        self.session.sigFrameChanged.connect(self._on_session_frame)
        self.session.sigTrackChanged.connect(lambda _f: self._draw_video())
        ctx.sigAlignmentChanged.connect(self._on_alignment_changed)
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
        self.tiers["words"].setFixedHeight(34 + 38)
        self.plots = [self.waveform, self.spectrogram, *self.tiers.values()]
        for p in self.plots[1:]:
            p.link_to(self.waveform)
        self.view = self.tiers["phones"]          # the shell focuses `view` on opening a recording
        self.scroll = QScrollBar(Qt.Orientation.Horizontal)
        self.scroll.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.video = VideoView()
        self.video.setMinimumSize(240, 180)
        self.validation = ValidationPanel()
        self.info = QLabel("")
        self.info.setTextFormat(Qt.TextFormat.RichText)
        self.info.setWordWrap(True)
        self.transcript = QLineEdit()
        self.transcript.setPlaceholderText("transcript: the words spoken (used by Align)")
        self.transcript.setClearButtonEnabled(True)
        self.snap_box = QComboBox()
        for mode in ae.SNAP_MODES:
            self.snap_box.addItem(SNAP_LABELS[mode], mode)
        self.snap_box.setCurrentIndex(ae.SNAP_MODES.index(self.snap_mode))
        self.snap_box.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.toolbar = QToolBar("Alignment")
        self.toolbar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        self.where = QLabel("")
        self.where.setMinimumWidth(260)

        plots = QWidget()
        pl = QVBoxLayout(plots)
        pl.setContentsMargins(0, 0, 0, 0)
        pl.setSpacing(1)
        pl.addWidget(self.waveform, 2)
        pl.addWidget(self.spectrogram, 3)
        for t in self.tiers.values():
            pl.addWidget(t)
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
        a = QAction(text, self)
        if short:
            a.setIconText(short)
        if keys:
            a.setShortcuts([QKeySequence(k) for k in keys])
        a.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
        a.setToolTip(f"{tip or text}" + (f"  ({keys[0]})" if keys else ""))
        a.triggered.connect(lambda _checked=False: slot())
        self.addAction(a)
        return a

    def menu_actions(self) -> list[QAction | None]:
        return [self.act_play, self.act_play_interval, self.act_play_from, self.act_stop, None,
                self.act_prev_b, self.act_next_b, self.act_nudge_l, self.act_nudge_r,
                self.act_frame_l, self.act_frame_r, self.act_tier_up, self.act_tier_down, None,
                self.act_zoom_sel, self.act_zoom_all, self.act_zoom_in, self.act_zoom_out, None,
                self.act_edit, self.act_split, self.act_merge, self.act_insert, self.act_delete,
                self.act_snap, None, self.act_align, self.act_align_all, self.act_import,
                self.act_export]

    # ---- workspace API ------------------------------------------------------------------------
    def set_recording(self, rec_id: str) -> None:
        self.session.set_recording(rec_id)
        if self.rec_id != (rec_id or ""):
            self._on_recording(rec_id)

    def set_frame(self, n: int) -> None:
        self.set_cursor(int(n) / self.fps)

    def stop(self) -> None:
        self.player.stop()

    # ---- loading ------------------------------------------------------------------------------
    def _on_recording(self, rec_id: str) -> None:
        self.player.stop()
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
        self.cursor, self.selection, self.hot = 0.0, None, None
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
            path = self.ctx.project.media_path(rec.id, "audio")
            try:
                if path is None or not path.exists():
                    raise BadInput("audio file is missing", file=str(path or rec.audio))
                self.samples, self.sr = read_audio(path)
                self.duration = len(self.samples) / self.sr
            except BadInput as exc:
                self.audio_error = str(exc)
        self.waveform.set_duration(max(self.duration, 1e-3))
        self.waveform.set_audio(self.samples, self.sr or 16000, self.audio_error)
        self.spectrogram.set_audio(self.samples, self.sr or 16000)
        self.player.set_audio(self.samples, self.sr or 16000)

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
        if al is None and self.rec_id:
            self.validation.title.setText("<b>Checks</b>  no alignment yet")
        if self.hot is not None and al is not None and self.hot not in ae.boundary_times(
                getattr(al, self.active_tier), al.xmin, al.xmax):
            self.hot = None
        self._show_cursor()

    # ---- cursor, selection, view --------------------------------------------------------------
    def tier(self, name: str | None = None) -> list:
        al = self.alignment
        return [] if al is None else getattr(al, name or self.active_tier)

    def selected_index(self, tier: str | None = None) -> int | None:
        return ae.interval_at(self.tier(tier), self.cursor) if self.alignment else None

    def frame_at(self, t: float) -> int:
        f = int(t * self.fps + 1e-6)
        return min(max(f, 0), max(self.n_frames - 1, 0))

    def set_cursor(self, t: float, keep_selection: bool = False, keep_hot: bool = False) -> None:
        self.cursor = float(min(max(t, 0.0), self.duration))
        if not keep_selection:
            self.selection = None
        if not keep_hot:
            self.hot = None
        self._show_cursor()
        self._ensure_visible(self.cursor)

    def set_selection(self, t0: float, t1: float) -> None:
        t0, t1 = sorted((max(t0, 0.0), min(t1, self.duration)))
        self.selection = (t0, t1) if t1 - t0 > 1e-4 else None
        self._show_cursor()

    def set_active_tier(self, name: str) -> None:
        if name in TIERS and name != self.active_tier:
            self.active_tier = name
            self.hot = None
            self._show_cursor()

    def select_interval(self, tier: str, index: int, t: float | None = None) -> None:
        ivs = self.tier(tier)
        if not 0 <= index < len(ivs):
            return
        iv = ivs[index]
        self.active_tier = tier
        self.set_cursor(iv.start + iv.duration / 2 if t is None else t)
        self.set_selection(iv.start, iv.end)

    def _plot_clicked(self, plot, t: float) -> None:
        if plot in self.tiers.values():
            return        # tiers report intervals (sigIntervalClicked)
        self.set_cursor(t)
        self.view.setFocus()

    def _range_selecting(self, t0: float, t1: float) -> None:
        self.selection = (t0, t1)
        for p in self.plots:
            p.set_selection(self.selection)

    def _range_selected(self, t0: float, t1: float) -> None:
        self.set_cursor(t0)
        self.set_selection(t0, t1)
        self.view.setFocus()

    def _show_cursor(self) -> None:
        idx = {n: (ae.interval_at(self.tier(n), self.cursor) if self.alignment else None)
               for n in TIERS}
        for p in self.plots:
            p.set_cursor(self.cursor)
            p.set_selection(self.selection)
        for name, t in self.tiers.items():
            t.set_active(name == self.active_tier)
            t.set_selected(idx[name] if name == self.active_tier else None)
            t.set_hot_boundary(self.hot if name == self.active_tier else None)
        self._show_info(idx[self.active_tier])
        self._set_session_frame()
        self._draw_video()

    def _show_info(self, index: int | None) -> None:
        f = self.frame_at(self.cursor)
        sel = (f"   selection {self.selection[1] - self.selection[0]:.3f} s"
               if self.selection else "")
        self.where.setText(f"  {self.cursor:.3f} s   frame {f}{sel}  ")
        ivs = self.tier()
        if index is None or not ivs:
            self.info.setText(f"<span style='color:#9aa0a6'>{self.audio_error}</span>"
                              if self.audio_error else "")
            return
        iv = ivs[index]
        known = self.active_tier != "phones" or iv.label in self.inventory
        colour = "#e8eaed" if known else "#ff6b6b"
        warn = "" if known else "  <span style='color:#ff6b6b'>unknown X-SAMPA label</span>"
        self.info.setText(f"<span style='color:#9aa0a6'>{self.active_tier[:-1]} {index + 1} of "
                          f"{len(ivs)}</span>  <b style='color:{colour};font-size:13pt'>"
                          f"{iv.label or '∅'}</b>{warn}<br><span style='color:#9aa0a6'>"
                          f"{iv.start:.3f} – {iv.end:.3f} s  ({iv.duration * 1000:.0f} ms)</span>")

    def _set_session_frame(self) -> None:
        f = self.frame_at(self.cursor)
        if self.session.rec_id == self.rec_id and self.session.frame != f:
            self._frame_guard = True
            try:
                self.session.set_frame(f)
            finally:
                self._frame_guard = False

    def _on_session_frame(self, frame: int) -> None:
        if not self._frame_guard and self.frame_at(self.cursor) != frame and self.rec_id:
            self.set_cursor(frame / self.fps)

    def _draw_video(self) -> None:
        s = self.session
        img = s.image(self.frame_at(self.cursor)) if s.rec_id == self.rec_id else None
        if img is not None:
            self.video.set_image(img)
            if s.track is not None:
                xy, st = s.points(self.frame_at(self.cursor))
                self.video.set_markers(s.track.markers, xy, st)
        else:
            rec = s.recording
            size = tuple(rec.frame_size) if rec is not None and rec.frame_size else (640, 480)
            msg = (s.media_error or "no video") if self.rec_id else ""
            self.video.set_image(None, size=size, placeholder=msg)
        self.video.set_hud([f"frame {self.frame_at(self.cursor)}  ·  {self.cursor:.3f} s"]
                           if self.rec_id else [])

    def _ensure_visible(self, t: float) -> None:
        x0, x1 = self.waveform.view_span()
        if not x0 <= t <= x1:
            w = x1 - x0
            self.waveform.show_span(max(0.0, min(t - w / 2, self.duration - w)),
                                    max(0.0, min(t - w / 2, self.duration - w)) + w)

    def _view_changed(self, *_a) -> None:
        x0, x1 = self.waveform.view_span()
        w = max(x1 - x0, 1e-3)
        sb = self.scroll
        sb.blockSignals(True)
        sb.setRange(0, max(int((self.duration - w) * 1000), 0))
        sb.setPageStep(max(int(w * 1000), 1))
        sb.setSingleStep(max(int(w * 100), 1))
        sb.setValue(int(x0 * 1000))
        sb.blockSignals(False)

    def _scrolled(self, value: int) -> None:
        x0, x1 = self.waveform.view_span()
        w = x1 - x0
        self.waveform.show_span(value / 1000, value / 1000 + w)

    def zoom_all(self) -> None:
        self.waveform.show_span(0.0, self.duration)

    def zoom_to_selection(self) -> None:
        span = self.selection
        if span is None:
            i = self.selected_index()
            if i is None:
                self.ctx.status("select a stretch first (drag over the waveform or click an "
                                "interval)")
                return
            iv = self.tier()[i]
            span = (iv.start, iv.end)
        pad = (span[1] - span[0]) * 0.1
        self.waveform.show_span(max(span[0] - pad, 0.0), min(span[1] + pad, self.duration))

    def zoom_by(self, factor: float) -> None:
        x0, x1 = self.waveform.view_span()
        w = min(max((x1 - x0) * factor, 0.01), self.duration)
        c = self.cursor if x0 <= self.cursor <= x1 else (x0 + x1) / 2
        a = min(max(c - (c - x0) * w / (x1 - x0), 0.0), max(self.duration - w, 0.0))
        self.waveform.show_span(a, a + w)

    # ---- snapping -----------------------------------------------------------------------------
    def set_snap_mode(self, mode: str) -> None:
        if mode not in ae.SNAP_MODES:
            return
        self.snap_mode = mode
        k = ae.SNAP_MODES.index(mode)
        if self.snap_box.currentIndex() != k:
            self.snap_box.setCurrentIndex(k)
        self.ctx.status(SNAP_LABELS[mode], 2500)

    def cycle_snap(self) -> None:
        modes = ae.SNAP_MODES
        self.set_snap_mode(modes[(modes.index(self.snap_mode) + 1) % len(modes)])

    def snap(self, t: float) -> float:
        return ae.snap(t, self.snap_mode, fps=self.fps, n_frames=None,
                       samples=self.samples, sr=self.sr or None)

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
