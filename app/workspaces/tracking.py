"""Tracking-correction workspace: video with markers, timeline, flagged frames, trajectory plot.

Every edit is a command on the project's undo stack; long re-tracking runs in the worker and its
result is applied as one undoable command. The widgets follow `ctx.session`.
"""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (QComboBox, QHBoxLayout, QLabel, QListWidget, QListWidgetItem,
                               QSplitter, QToolBar, QVBoxLayout, QWidget)

from app.commands.tracking import (AcceptPoints, Group, MoveMarker, ReplaceTrack,
                                   SetTrackingMethod, changed_frames)
from app.workspaces import tracking_jobs as tj
from app.workspaces.tracking_method import MethodMixin
from core.errors import BadInput
from core.model import PointStatus
from core.tracking.method import METHODS
from core.tracking.review import review_frames, review_row
from widgets.actions import make_action
from widgets.flag_list import FlagList
from widgets.timeline import STATUS_NAMES, Timeline
from widgets.trajectory_plot import TrajectoryPlot
from widgets.video_view import STATUS_COLOURS, VideoView, marker_colour

NUDGE_PX = 0.5
SHORTCUTS = [
    ("Space", "play / pause"), ("← / →", "one frame back / forward"),
    ("Shift+← / Shift+→", "10 frames back / forward"), ("N / P", "next / previous flagged frame"),
    ("1 – 6", "select a marker"), ("Alt+arrows", "nudge the marker 0.5 px"),
    ("R", "re-track forward from this frame"), ("I", "interpolate the gap"),
    ("A", "accept the points to review on this frame"),
    ("Ctrl+click", "put the selected marker there"), ("wheel / drag", "zoom / pan the video"), ("F / Z", "whole frame / zoom to markers"),
]


def frame_text(frame: int, n_frames: int) -> str:
    """A frame as the user counts it, from 1: index 14 of 59 frames is "frame 15 / 59"."""
    return f"frame {int(frame) + 1} / {int(n_frames)}"


def is_imported(track) -> bool:
    """True when the track's AUTO points came from a file, not from the tracker.

    An imported CSV without confidences gives every present AUTO point confidence 1 exactly;
    the tracker's confidences vary from point to point, so a whole track of 1.0 is a file's.
    """
    auto = (track.status == PointStatus.AUTO) & np.isfinite(track.xy).all(axis=2)
    return bool(auto.any()) and bool((track.conf[auto] == 1.0).all())


class TrackingWorkspace(MethodMixin, QWidget):
    """Correct tracked markers frame by frame."""

    title = "Tracking"

    def __init__(self, ctx, parent: QWidget | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.session = ctx.session
        self.plot_mode = "marker"
        self._fit_pending = False      # zoom to the markers once the new recording's track shows
        self._imported = False         # the track's AUTO points came from a file, not the tracker
        self._build_widgets()
        self._build_actions()
        self.play_timer = QTimer(self)
        self.play_timer.timeout.connect(self._play_tick)
        s = self.session
        s.sigRecordingChanged.connect(self._on_recording)
        s.sigFrameChanged.connect(self._on_frame)
        s.sigTrackChanged.connect(self._on_track)
        s.sigSelectedMarkerChanged.connect(self._on_selected)
        s.sigStagedChanged.connect(self._draw_markers)
        ctx.runner.sigBusyChanged.connect(self._update_enabled)
        ctx.sigProjectChanged.connect(self._update_enabled)
        ctx.sigProjectChanged.connect(self._draw)
        ctx.sigProjectChanged.connect(self._show_method)
        ctx.sigRecordingsChanged.connect(self._show_method)   # a method chosen, or undone
        self._on_recording(s.rec_id)

    # ---- layout -------------------------------------------------------------------------------
    def _build_widgets(self) -> None:
        self.view = VideoView()
        self.timeline = Timeline()
        self.plot = TrajectoryPlot()
        self.flags = FlagList()
        self.marker_list = QListWidget()
        self.marker_list.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.marker_list.setMaximumHeight(6 * 19 + 8)
        self.plot_choice = QComboBox()
        self.plot_choice.addItems(["selected marker x / y", "feature channels"])
        self.plot_choice.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.toolbar = QToolBar("Tracking")
        self.toolbar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        self.frame_label = QLabel("")
        self.frame_label.setMinimumWidth(190)
        self.method_choice = QComboBox()
        self.method_choice.addItems(list(METHODS))
        self.method_choice.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.method_choice.setToolTip("Tracking method of this recording: white face markers, "
                                      "or face landmarks (markerless, MediaPipe)")
        self.method_choice.activated.connect(self._method_chosen)
        self.method_note = QLabel("")
        self._guesses: dict[tuple[str, str], str] = {}   # (project, rec_id) -> method seen

        right = QWidget()
        right.setMinimumWidth(290)       # the flag list's reasons keep a column to wrap in
        rl = QVBoxLayout(right)
        rl.setContentsMargins(6, 0, 0, 0)
        row = QHBoxLayout()                   # one row: the panel is no taller than before
        title = QLabel("<b>Markers</b>  (1–6)")
        self.method_choice.setMaximumHeight(title.sizeHint().height())
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(title)
        row.addStretch(1)
        row.addWidget(self.method_note)
        row.addWidget(self.method_choice)
        rl.addLayout(row)
        rl.addWidget(self.marker_list)
        self.flag_title = QLabel("<b>To review</b>")
        rl.addWidget(self.flag_title)
        rl.addWidget(self.flags, 1)
        rl.addWidget(QLabel("<b>Plot</b>"))
        rl.addWidget(self.plot_choice)
        legend = QLabel("  ".join(
            f"<span style='color:{STATUS_COLOURS[k]}'>■</span>&nbsp;{STATUS_NAMES[k]}"
            for k in range(5)))
        legend.setWordWrap(True)
        legend.setToolTip("Point status colours (timeline, marker rings, plot dots)")
        rl.addWidget(legend)
        top = QSplitter(Qt.Orientation.Horizontal)
        top.addWidget(self.view)
        top.addWidget(right)
        top.setStretchFactor(0, 4)
        top.setStretchFactor(1, 1)
        top.setSizes([900, 280])
        bottom = QWidget()
        bl = QVBoxLayout(bottom)
        bl.setContentsMargins(0, 0, 0, 0)
        bl.setSpacing(2)
        bl.addWidget(self.timeline)
        bl.addWidget(self.plot, 1)
        split = QSplitter(Qt.Orientation.Vertical)
        split.addWidget(top)
        split.addWidget(bottom)
        split.setStretchFactor(0, 3)
        split.setStretchFactor(1, 2)
        split.setSizes([560, 300])
        self.splitter = split
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 4)
        lay.setSpacing(2)
        lay.addWidget(self.toolbar)
        lay.addWidget(split, 1)

        self.view.sigMarkerClicked.connect(self.session.select_marker)
        self.view.sigMarkerDragged.connect(lambda i, x, y: self.session.stage(i, (x, y)))
        self.view.sigMarkerDragFinished.connect(self._drag_finished)
        self.view.sigPlaceRequested.connect(self._place_selected)
        self.timeline.sigFrameRequested.connect(self.session.set_frame)
        self.timeline.sigResized.connect(self._align_timeline)
        self.plot.sigViewResized.connect(self._align_timeline)
        self.flags.sigFrameRequested.connect(self.session.set_frame)
        self.plot.sigFrameRequested.connect(self.session.set_frame)
        self.marker_list.currentRowChanged.connect(self.session.select_marker)
        self.plot_choice.currentIndexChanged.connect(self._plot_mode_changed)

    def _align_timeline(self) -> None:
        """Line the status timeline's time axis up with the trajectory plot's, pixel for pixel."""
        if self.timeline.isVisible() and self.plot.isVisible():
            self.timeline.set_margins(*self.plot.x_margins_in(self.timeline))

    def _action(self, text: str, slot, keys=(), tip: str = "", short: str = "") -> QAction:
        return make_action(self, text, slot, keys, tip, short)

    def _build_actions(self) -> None:
        s = self.session
        self.act_play = self._action("Play", self.toggle_play, ["Space"], "Play / pause", "▶ Play")
        self.act_prev = self._action("Previous frame", lambda: s.step(-1), ["Left"], short="◀")
        self.act_next = self._action("Next frame", lambda: s.step(1), ["Right"], short="▶")
        self.act_back10 = self._action("Back 10 frames", lambda: s.step(-10), ["Shift+Left"])
        self.act_fwd10 = self._action("Forward 10 frames", lambda: s.step(10), ["Shift+Right"])
        self.act_next_flag = self._action("Next flagged frame", lambda: self.goto_flagged(1),
                                          ["N"], short="flag ▶▶")
        self.act_prev_flag = self._action("Previous flagged frame", lambda: self.goto_flagged(-1),
                                          ["P"], short="◀◀ flag")
        self.act_retrack = self._action("Re-track forward", self.retrack_forward, ["R"],
                                        "Re-track forward from this frame", "Re-track ▶")
        self.act_retrack_all = self._action("Re-track recording", self.retrack_whole, [],
                                            "Re-track the whole recording (corrections kept)",
                                            "Re-track all")
        self.act_interp = self._action("Interpolate gap", self.interpolate_gap, ["I"],
                                       "Interpolate the gap of missing/flagged frames here",
                                       "Interpolate")
        self.act_accept = self._action("Accept flagged frame", self.accept_frame, ["A"],
                                       "Accept this frame's flagged and interpolated points",
                                       "Accept")
        self.act_track_untracked = self._action("Track untracked", self.track_untracked, [],
                                                "Run tracking on every untracked recording",
                                                "Track untracked")
        self.act_select = [self._action(f"Select marker {k + 1}",
                                        lambda k=k: s.select_marker(k), [str(k + 1)])
                           for k in range(6)]
        self.act_nudge = [self._action(f"Nudge {name}", lambda d=d: self.nudge(*d), [key])
                          for name, key, d in (("left", "Alt+Left", (-NUDGE_PX, 0)),
                                               ("right", "Alt+Right", (NUDGE_PX, 0)),
                                               ("up", "Alt+Up", (0, -NUDGE_PX)),
                                               ("down", "Alt+Down", (0, NUDGE_PX)))]
        self.act_fit = self._action("Show whole frame", self.view.fit, ["F"])
        self.act_fit_markers = self._action("Zoom to markers", self.view.fit_markers, ["Z"])
        tb = self.toolbar
        for a in (self.act_prev_flag, self.act_prev, self.act_play, self.act_next,
                  self.act_next_flag):
            tb.addAction(a)
        tb.addWidget(self.frame_label)
        tb.addSeparator()
        for a in (self.act_accept, self.act_interp, self.act_retrack, self.act_retrack_all,
                  self.act_track_untracked):
            tb.addAction(a)

    def menu_actions(self) -> list[QAction | None]:
        return [self.act_play, self.act_prev, self.act_next, self.act_back10, self.act_fwd10,
                self.act_next_flag, self.act_prev_flag, None, self.act_accept, self.act_interp,
                self.act_retrack, self.act_retrack_all, self.act_track_untracked, None,
                *self.act_nudge, None, self.act_fit, self.act_fit_markers]

    def shortcut_help(self) -> list[tuple[str, str]]:
        return list(SHORTCUTS)

    # ---- workspace API ------------------------------------------------------------------------
    def set_recording(self, rec_id: str) -> None:
        self.session.set_recording(rec_id)

    def set_frame(self, n: int) -> None:
        self.session.set_frame(n)

    # ---- reacting to the session --------------------------------------------------------------
    def _on_recording(self, rec_id: str) -> None:
        self.stop()
        s = self.session
        rec = s.recording
        size = rec.frame_size if rec is not None and rec.frame_size else (640, 480)
        self.view._user_zoomed = False
        self.view.set_image(None, size=tuple(size), placeholder="")
        self.view.fit()
        self._fit_pending = True
        self.plot.set_fps(s.fps)
        self._show_method()
        self._draw()
        self._update_enabled()

    def _on_track(self, frames) -> None:
        s, t = self.session, self.session.track
        if t is None:
            self.timeline.set_status(None)
            self.flags.set_rows([])
            self.plot.clear()
            self.marker_list.clear()
        else:
            self._imported = is_imported(t)
            self.timeline.set_status(t.status, s.fps, t.markers, t.times,
                                     review=review_frames(t))
            rows = s.flag_rows()
            self.flags.set_rows(rows)
            self.flag_title.setText(f"<b>To review</b>  ({len(rows)} frames)")
            if self.marker_list.count() != len(t.markers):
                self.marker_list.blockSignals(True)
                self.marker_list.clear()
                for i, m in enumerate(t.markers):
                    it = QListWidgetItem(f"{i + 1}  {m}")
                    it.setForeground(marker_colour(i))
                    self.marker_list.addItem(it)
                self.marker_list.setCurrentRow(s.selected)
                self.marker_list.blockSignals(False)
            self._update_plot()
        self.flags.set_frame(s.frame)
        self._draw()
        self._update_enabled()

    def _on_frame(self, frame: int) -> None:
        self.timeline.set_frame(frame)
        self.plot.set_frame(frame, self.session.time_of(frame))
        self.flags.set_frame(frame)
        self._draw()

    def _on_selected(self, index: int) -> None:
        self.view.set_selected(index)
        self.marker_list.blockSignals(True)
        self.marker_list.setCurrentRow(index)
        self.marker_list.blockSignals(False)
        self._update_plot()
        self._draw_hud()

    def _plot_mode_changed(self, k: int) -> None:
        self.plot_mode = "marker" if k == 0 else "features"
        self._update_plot()

    def _update_plot(self) -> None:
        s, t = self.session, self.session.track
        if t is None:
            self.plot.clear()
            return
        if self.plot_mode == "features":
            from core.features import features_from_markers
            try:
                ft = features_from_markers(t)
            except Exception:
                self.plot.clear()
                return
            self.plot.set_channels(ft.times, ft.channels, ft.values)
        elif 0 <= s.selected < len(t.markers):
            self.plot.set_marker(t.markers[s.selected], s.selected, t.times,
                                 t.xy[:, s.selected], t.status[:, s.selected])
        self.plot.set_frame(s.frame, s.time_of(s.frame))

    # ---- drawing ------------------------------------------------------------------------------
    def _draw(self) -> None:
        s = self.session
        img = s.image()
        if img is not None:
            self.view.set_image(img)
        else:
            rec = s.recording
            size = tuple(rec.frame_size) if rec is not None and rec.frame_size else None
            if rec is not None:
                msg = s.media_error
            elif self.ctx.project is None:
                msg = ("Open a project (File ▸ Open, Ctrl+O)\n"
                       "or import a corpus folder (File ▸ Import, Ctrl+I)")
            else:
                msg = "Pick a recording from the list"
            self.view.set_image(None, size=size, placeholder=msg)
        self._draw_markers()
        self._draw_hud()
        if self._fit_pending and s.track is not None:
            self._fit_pending = False
            self.view.fit_markers()

    def _draw_markers(self) -> None:
        s = self.session
        if s.track is None:
            self.view.set_markers((), np.zeros((0, 2)), np.zeros(0))
            return
        xy, st = s.points()
        self.view.set_markers(s.track.markers, xy, st)
        self.view.set_selected(s.selected)

    def _draw_hud(self) -> None:
        s, t = self.session, self.session.track
        if not s.rec_id:
            self.view.set_hud([])
            self.frame_label.setText("")
            return
        n = s.n_frames
        shown = frame_text(s.frame, n)      # 1-based, as a player counts: "frame 1 / 59"
        head = f"{s.rec_id}   {shown}   {s.time_of(s.frame):.2f} s"
        self.frame_label.setText(f"  {shown}  ({s.time_of(s.frame):.2f} s)  ")
        lines = [head]
        if t is not None and 0 <= s.frame < t.n_frames and 0 <= s.selected < len(t.markers):
            st = int(t.status[s.frame, s.selected])
            xy = t.xy[s.frame, s.selected]
            pos = "—" if np.isnan(xy).any() else f"({xy[0]:.1f}, {xy[1]:.1f})"
            if st == PointStatus.AUTO and self._imported:
                how = "imported (no tracker confidence)"
            else:
                how = f"{STATUS_NAMES[st]}  conf {float(t.conf[s.frame, s.selected]):.2f}"
            lines.append(f"{s.selected + 1} {t.markers[s.selected]}  {pos}  {how}")
            row = review_row(t, s.frame)
            if row is not None:
                lines.append("to review:")
                lines.extend(f"  {who}: {', '.join(rs)}" for who, rs in row.reasons)
        elif t is None:
            lines.append("not tracked: use “Track untracked”")
        self.view.set_hud(lines)

    # ---- playback -----------------------------------------------------------------------------
    def toggle_play(self) -> None:
        if self.play_timer.isActive():
            self.stop()
        elif self.session.n_frames:
            if self.session.frame >= self.session.n_frames - 1:
                self.session.set_frame(0)
            self.play_timer.start(int(1000 / self.session.fps))
            self.act_play.setIconText("❚❚ Pause")

    def stop(self) -> None:
        self.play_timer.stop()
        self.act_play.setIconText("▶ Play")

    @property
    def playing(self) -> bool:
        return self.play_timer.isActive()

    def _play_tick(self) -> None:
        s = self.session
        if s.frame >= s.n_frames - 1:
            self.stop()
        else:
            s.step(1)

    def goto_flagged(self, direction: int) -> None:
        f = self.session.next_flagged(direction)
        if f is None:
            self.ctx.status("no more flagged frames " + ("after" if direction > 0 else "before")
                            + f" frame {self.session.frame + 1}")
        else:
            self.session.set_frame(f)

    # ---- edits --------------------------------------------------------------------------------
    def _editable(self) -> bool:
        s = self.session
        if self.ctx.project is None or s.track is None:
            return False
        if self.ctx.runner.busy:
            self.ctx.status(f"wait for “{self.ctx.runner.label}” to finish (or cancel it)")
            return False
        return True

    def _drag_finished(self, marker: int, x: float, y: float) -> None:
        s = self.session
        if not self._editable():
            s.clear_staged()
            self._draw_markers()
            return
        self.ctx.undo_stack.push(MoveMarker(self.ctx.project, s.rec_id, s.track, s.frame,
                                            marker, (x, y)))

    def _place_selected(self, x: float, y: float) -> None:
        """Ctrl+click: put the selected marker there (how a missing point is given a position)."""
        s = self.session
        if self._editable() and 0 <= s.selected < len(s.track.markers):
            self.ctx.undo_stack.push(MoveMarker(self.ctx.project, s.rec_id, s.track, s.frame,
                                                s.selected, (x, y)))

    def nudge(self, dx: float, dy: float) -> None:
        s = self.session
        if not self._editable() or not (0 <= s.selected < len(s.track.markers)):
            return
        xy = s.track.xy[s.frame, s.selected]
        if np.isnan(xy).any():
            self.ctx.status("the marker is missing in this frame: drag it into place")
            return
        self.ctx.undo_stack.push(MoveMarker(self.ctx.project, s.rec_id, s.track, s.frame,
                                            s.selected, tj.nudge_xy(xy, dx, dy), nudge=True))

    def accept_frame(self) -> None:
        s = self.session
        if not self._editable():
            return
        cmd = AcceptPoints(self.ctx.project, s.rec_id, s.track, s.frame)
        if cmd.empty:
            self.ctx.status(f"frame {s.frame + 1} has nothing to accept (a missing point "
                            "needs a position first: Ctrl+click or drag it)")
            return
        self.ctx.undo_stack.push(cmd)

    def interpolate_gap(self) -> None:
        from core.tracking import interpolate_gaps
        s = self.session
        if not self._editable():
            return
        gap = tj.gap_around(s.track, s.frame)
        if not gap:
            self.ctx.status(f"frame {s.frame + 1} is not in a gap (no missing or flagged points)")
            return
        new = interpolate_gaps(s.track.copy(), frames=gap)
        self.ctx.undo_stack.push(ReplaceTrack(self.ctx.project, s.rec_id, s.track, new,
                                              f"Interpolate frames {gap[0]}–{gap[-1]}"))

    def _video_path(self):
        s = self.session
        if self.ctx.project is None or not s.rec_id:
            return None
        try:
            path = self.ctx.project.media_path(s.rec_id, "video")
        except BadInput:
            path = None
        if path is None or not path.exists():
            self.ctx.status("the video is missing: relink it first (File ▸ Relink media)")
            return None
        return path

    def retrack_forward(self) -> None:
        self._retrack(self.session.frame, f"Re-track forward from frame {self.session.frame + 1}")

    def retrack_whole(self) -> None:
        self._retrack(0, "Re-track whole recording")

    def _retrack(self, frame: int, label: str) -> None:
        from core.errors import BadInput
        from core.tracking.method import check_fits, worse_than
        s = self.session
        if not self._editable():
            return
        video = self._video_path()
        if video is None:
            return
        method = self.method()[0]
        try:
            question = check_fits(video, method)
        except BadInput as exc:                  # e.g. markers on a markerless video: refused
            self.ctx.status(f"{label}: refused — {exc.message}")
            self.ctx.prompts.error(self.window(), f"{label} refused", str(exc))
            return
        if question and not self.ctx.prompts.confirm(self.window(), label, question):
            self.ctx.status(f"{label}: not started")
            return
        rec_id, old, project = s.rec_id, s.track.copy(), self.ctx.project
        label = f"{label} ({method})"

        def apply(new) -> None:
            if self.ctx.project is not project:
                return
            now = project.load_markers(rec_id)
            if now is None or changed_frames(old, now):   # e.g. an undo while it ran
                self._later_status(f"{label}: the track changed meanwhile; result not applied")
                return
            why = worse_than(old, new)
            if why and not self.ctx.prompts.confirm(
                    self.window(), label, f"The re-tracked result looks worse: {why}.\n"
                    "Replace the current track with it? (Undo brings the current one back.)"):
                self._later_status(f"{label}: not applied, the current track is kept")
                return
            self.ctx.undo_stack.push(ReplaceTrack(project, rec_id, old, new, label))
            n = int(review_frames(new).sum())
            self._later_status(f"{label}: applied; {n} frame(s) to review")
        self.ctx.runner.run(label, lambda job: tj.retrack_from(video, old, frame, "forward", job,
                                                               method),
                            on_done=apply, on_failed=self._job_failed)

    def _later_status(self, text: str) -> None:
        """A status message shown after the runner's own "…: finished"."""
        QTimer.singleShot(0, self, lambda: self.ctx.status(text, 8000))

    def track_untracked(self) -> None:
        project = self.ctx.project
        if project is None or self.ctx.runner.busy:
            return
        tasks = []
        for rec in project.recordings():
            track = project.load_markers(rec.id)
            try:
                path = project.media_path(rec.id, "video") if rec.video else None
            except BadInput:         # a path leading out of the project: asked for on open
                path = None
            if not tj.is_tracked(track) and path is not None and path.exists():
                method = project.tracking_method(rec.id)
                tasks.append(tj.TrackTask(rec.id, path, track, method))
        if not tasks:
            self.ctx.status("every recording with a video is tracked already")
            return

        def apply(outcome) -> None:
            results, failed = outcome
            if self.ctx.project is not project:
                return
            # a recording tracked meanwhile (another window, an undo) keeps what it has
            results = [(t, new, m) for t, new, m in results
                       if not tj.is_tracked(project.load_markers(t.rec_id))]
            if results:
                cmds = [ReplaceTrack(project, t.rec_id, t.old, new, f"Track {t.rec_id}")
                        for t, new, _m in results]
                cmds += [SetTrackingMethod(project, t.rec_id, m) for t, _n, m in results
                         if t.method is None]           # remember the method it was tracked with
                self.ctx.undo_stack.push(Group(f"Track {len(results)} recording(s)", cmds))
            msg = f"tracked {len(results)} recording(s)"
            if failed:
                msg += f"; {len(failed)} could not be tracked: {', '.join(failed)}"
                text = "\n\n".join(f"{rid}: {why}" for rid, why in failed.items())
                self.ctx.prompts.error(self.window(), f"Track {len(tasks)} recording(s)", text)
            self._later_status(msg)
        jobs = tj.default_jobs(len(tasks))
        self.ctx.runner.run(f"Track {len(tasks)} recording(s)",
                            lambda job: tj.track_many(tasks, job, jobs), on_done=apply,
                            on_failed=self._job_failed)

    def _job_failed(self, outcome) -> None:
        from app.dialogs import error_text
        self.ctx.prompts.error(self.window(), outcome.label,
                               error_text(outcome.error, outcome.trace))

    def _update_enabled(self, *_a) -> None:
        has_track = self.session.track is not None and self.ctx.project is not None
        busy = self.ctx.runner.busy
        for a in (self.act_accept, self.act_interp, *self.act_nudge):
            a.setEnabled(has_track and not busy)
        for a in (self.act_retrack, self.act_retrack_all):
            a.setEnabled(has_track and not busy and self.session.frames is not None)
        self.act_track_untracked.setEnabled(self.ctx.project is not None and not busy)
