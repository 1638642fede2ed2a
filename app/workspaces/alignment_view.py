"""The alignment workspace's time axis: cursor, selection, active tier, zoom and scroll, snapping,
and the video frame and interval details at the cursor. A mixin of `AlignmentWorkspace`."""
from __future__ import annotations

from core.alignment import edit as ae

TIERS = ("phones", "words")
SNAP_LABELS = {"off": "no snapping", "frames": "snap to video frames",
               "zero": "snap to zero crossings"}


class AlignmentView:
    """Mixin: needs the widgets and state AlignmentWorkspace sets up."""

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
        name = getattr(plot, "name", None)
        if name in self.tiers:
            if ae.interval_at(self.tier(name), t) is not None:
                return        # the tier reports the interval (sigIntervalClicked)
            self.active_tier = name       # a click in a gap of the word tier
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
        self.where.setText(f"  {self.cursor:.3f} s   frame {f + 1}{sel}  ")   # counted from 1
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
                if self._fit_video:
                    self.video.fit_markers(margin=2.0)
        else:
            rec = s.recording
            size = tuple(rec.frame_size) if rec is not None and rec.frame_size else (640, 480)
            msg = (s.media_error or "no video") if self.rec_id else ""
            self.video.set_image(None, size=size, placeholder=msg)
        self.video.set_hud([f"frame {self.frame_at(self.cursor) + 1}  ·  {self.cursor:.3f} s"]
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
