"""The alignment workspace's actions: keyboard and menu commands, edits, playback, files, and
automatic alignment. A mixin of `AlignmentWorkspace`, kept apart so each module stays small.

Each edit builds its command first (core.alignment.edit raises BadInput for an impossible edit,
which is shown and nothing is pushed), so a refused edit leaves the project unchanged.
"""
from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QUndoCommand

from app.commands import alignment as cmd
from core.alignment import edit as ae
from core.errors import BadInput

SHORTCUTS = [
    ("Space", "play the selection (none: from the cursor) / stop"),
    ("Shift+P", "play the interval under the cursor"), ("Shift+Space", "play from the cursor"),
    ("Esc", "stop / clear the selection"),
    ("← / →", "previous / next boundary"), ("Alt+← / Alt+→", "nudge the boundary one frame"),
    ("Shift+← / Shift+→", "cursor one frame back / forward"), ("↑ / ↓", "phone / word tier"),
    ("Z / F", "zoom to the selection / whole recording"), ("+ / −", "zoom in / out"),
    ("Enter or F2", "edit the label (X-SAMPA completion)"), ("S", "split at the cursor"),
    ("M", "merge with the next interval"), ("I", "insert an interval over the selection"),
    ("Delete", "delete the interval"), ("G", "snap: off / video frames / zero crossings"),
    ("Ctrl+Shift+A", "align automatically"), ("drag a boundary", "move it (one undo step)"),
    ("drag / wheel / Shift+drag", "select / zoom / scroll"),
]


class AlignmentActions:
    """Mixin: needs the attributes AlignmentWorkspace sets up."""

    def _build_actions(self) -> None:
        A = self._action
        self.act_play = A("Play", self.toggle_play, ["Space"],
                          "Play the selection, or from the cursor / stop", "▶ Play")
        self.act_play_interval = A("Play interval", self.play_interval, ["Shift+P"],
                                   "Play the interval under the cursor", "▶ Interval")
        self.act_play_from = A("Play from cursor", self.play_from_cursor, ["Shift+Space"])
        self.act_stop = A("Stop", self.escape, ["Esc"], "Stop playback / clear the selection",
                          "■ Stop")
        self.act_prev_b = A("Previous boundary", lambda: self.goto_boundary(-1), ["Left"],
                            short="◀|")
        self.act_next_b = A("Next boundary", lambda: self.goto_boundary(1), ["Right"],
                            short="|▶")
        self.act_nudge_l = A("Nudge boundary left", lambda: self.nudge(-1), ["Alt+Left"],
                             "Move the boundary one video frame earlier")
        self.act_nudge_r = A("Nudge boundary right", lambda: self.nudge(1), ["Alt+Right"],
                             "Move the boundary one video frame later")
        self.act_frame_l = A("Cursor one frame back", lambda: self.step_cursor(-1),
                             ["Shift+Left"])
        self.act_frame_r = A("Cursor one frame forward", lambda: self.step_cursor(1),
                             ["Shift+Right"])
        self.act_tier_up = A("Phone tier", lambda: self.set_active_tier("phones"), ["Up"])
        self.act_tier_down = A("Word tier", lambda: self.set_active_tier("words"), ["Down"])
        self.act_zoom_sel = A("Zoom to selection", self.zoom_to_selection, ["Z"], short="Zoom")
        self.act_zoom_all = A("Whole recording", self.zoom_all, ["F"], short="All")
        self.act_zoom_in = A("Zoom in", lambda: self.zoom_by(0.5), ["+", "="])
        self.act_zoom_out = A("Zoom out", lambda: self.zoom_by(2.0), ["-"])
        self.act_edit = A("Edit label", lambda: self.edit_label(), ["Return", "Enter", "F2"],
                          "Edit the label of the interval under the cursor", "Label")
        self.act_split = A("Split at cursor", self.split_at_cursor, ["S"], short="Split")
        self.act_merge = A("Merge with next", self.merge_with_next, ["M"], short="Merge")
        self.act_insert = A("Insert interval", self.insert_interval, ["I"],
                            "Insert an interval over the selection", "Insert")
        self.act_delete = A("Delete interval", self.delete_interval, ["Delete", "Backspace"],
                            short="Delete")
        self.act_snap = A("Cycle snapping", self.cycle_snap, ["G"])
        self.act_align = A("Align automatically", self.auto_align, ["Ctrl+Shift+A"],
                           "Align the transcript to the audio (pocketsphinx)", "⚙ Align")
        self.act_align_all = A("Align all unaligned recordings", self.align_all, [],
                               "Align every recording with a transcript but no alignment")
        self.act_align_calibrated = A(
            "Align pending with calibration", self.align_pending_calibrated, [],
            "Learn this project's labelling convention from its hand-made alignments (at least "
            "3 recordings), then align the recordings without an alignment with it")
        self.act_import = A("Import TextGrid…", lambda: self.import_textgrid(), ["Ctrl+Shift+I"],
                            short="Import…")
        self.act_pron = A("Pronunciation list…", self.choose_pronunciations, [],
                          "Extra pronunciations for words the dictionary lacks "
                          "(`word PH PH ...`, ARPAbet)")
        self.act_export = A("Export TextGrid…", lambda: self.export_textgrid(), ["Ctrl+Shift+E"],
                            short="Export…")
        tb = self.toolbar
        for a in (self.act_prev_b, self.act_play, self.act_play_interval, self.act_stop,
                  self.act_next_b):
            tb.addAction(a)
        tb.addWidget(self.where)
        tb.addSeparator()
        for a in (self.act_zoom_sel, self.act_zoom_all):
            tb.addAction(a)
        tb.addSeparator()
        for a in (self.act_edit, self.act_split, self.act_merge, self.act_insert, self.act_delete):
            tb.addAction(a)
        self.file_bar.addWidget(self.snap_box)
        self.file_bar.addSeparator()
        for a in (self.act_align, self.act_import, self.act_export):
            self.file_bar.addAction(a)

    def shortcut_help(self) -> list[tuple[str, str]]:
        from app.workspaces.alignment_review import REVIEW_SHORTCUTS
        return list(SHORTCUTS) + list(REVIEW_SHORTCUTS)

    # ---- guards -------------------------------------------------------------------------------
    def _editable(self) -> bool:
        if self.ctx.project is None or not self.rec_id:
            self.ctx.status("open a recording first")
            return False
        if self.ctx.runner.busy:
            self.ctx.status(f"wait for “{self.ctx.runner.label}” to finish (or cancel it)")
            return False
        return True

    def _push(self, make) -> bool | QUndoCommand | None:
        """Build a command (BadInput → shown, nothing pushed) and push it; the command, or None.

        Do not use a returned nudge after the push: a merged command is deleted by Qt.
        """
        if not self._editable():
            return None
        if self.alignment is None:
            self.ctx.status("no alignment yet: align automatically or import a TextGrid")
            return None
        try:
            command = make()
        except BadInput as exc:
            self.ctx.status(str(exc), 6000)
            return None
        self.ctx.undo_stack.push(command)
        return command

    def _error(self, title: str, exc, trace: str = "") -> None:
        from app.dialogs import error_text
        self.ctx.prompts.error(self.window(), title, error_text(exc, trace))

    def _update_enabled(self, *_a) -> None:
        has = self.ctx.project is not None and bool(self.rec_id)
        busy = self.ctx.runner.busy
        for a in (self.act_edit, self.act_split, self.act_merge, self.act_insert,
                  self.act_delete, self.act_nudge_l, self.act_nudge_r, self.act_export):
            a.setEnabled(has and not busy)
        self.act_align.setEnabled(has and not busy)
        self.act_import.setEnabled(has and not busy)
        self.act_align_all.setEnabled(self.ctx.project is not None and not busy)
        self.act_align_calibrated.setEnabled(self.ctx.project is not None and not busy)

    # ---- edits --------------------------------------------------------------------------------
    def _boundary_dragged(self, tier: str, b: float, t: float) -> None:
        other = "words" if tier == "phones" else "phones"
        ivs = self.tier(other)
        linked = any(abs(iv.start - b) < ae.EPS or abs(iv.end - b) < ae.EPS for iv in ivs)
        self.tiers[other].set_staged((b, t) if linked else None)

    def move_boundary(self, tier: str, b: float, t: float, nudge: bool = False) -> None:
        """Move boundary b of `tier` to t (already snapped): one undo step."""
        for ed in self.tiers.values():
            ed.set_staged(None)
        landed: list[float] = []

        def make():
            c = cmd.MoveBoundary(self.ctx.project, self.rec_id, self.alignment, tier, b, t,
                                 nudge=nudge)
            landed.append(c.landed)      # read now: a merged nudge is deleted by the push
            return c
        if self._push(make) is not None:
            self.active_tier = tier
            self.hot = landed[0]
            self.set_cursor(self.hot, keep_hot=True)

    def _boundary_here(self) -> float | None:
        ivs = self.tier()
        if self.hot is not None:
            return self.hot
        if not ivs:
            return None
        al = self.alignment
        return ae.nearest_boundary(ivs, self.cursor, al.xmin, al.xmax,
                                   max_dist=max(8 * self.waveform.vb.pixel_width(), 0.002))

    def goto_boundary(self, direction: int) -> None:
        al = self.alignment
        if al is None:
            return
        b = ae.next_boundary(self.tier(), self.cursor, direction, al.xmin, al.xmax)
        if b is None:
            self.ctx.status("no more boundaries " + ("after" if direction > 0 else "before")
                            + " the cursor")
            return
        self.hot = b
        self.set_cursor(b, keep_hot=True)

    def nudge(self, direction: int) -> None:
        """Move the boundary at the cursor one video frame (consecutive nudges: one undo step)."""
        b = self._boundary_here()
        if b is None:
            self.ctx.status("no boundary at the cursor: go to one with ← / →")
            return
        self.move_boundary(self.active_tier, b, ae.step_frame(b, self.fps, direction), nudge=True)

    def step_cursor(self, direction: int) -> None:
        self.set_cursor(ae.step_frame(self.cursor, self.fps, direction))

    def split_at_cursor(self) -> None:
        i = self.selected_index()
        t = self.snap(self.cursor)
        if i is None:
            return
        c = self._push(lambda: cmd.SplitInterval(self.ctx.project, self.rec_id, self.alignment,
                                                 self.active_tier, i, t, right_label=""))
        if c is not None:
            self.select_interval(self.active_tier, i + 1)
            self.edit_label(self.active_tier, i + 1)

    def merge_with_next(self) -> None:
        i = self.selected_index()
        if i is not None:
            if self._push(lambda: cmd.MergeIntervals(self.ctx.project, self.rec_id,
                                                     self.alignment, self.active_tier, i)):
                self.select_interval(self.active_tier, i)

    def insert_interval(self) -> None:
        if self.selection is None:
            self.ctx.status("select the stretch to insert first (drag over the waveform)")
            return
        t0, t1 = (self.snap(v) for v in self.selection)
        c = self._push(lambda: cmd.InsertInterval(self.ctx.project, self.rec_id, self.alignment,
                                                  self.active_tier, t0, t1, ""))
        if c is not None:
            self.select_interval(self.active_tier, c.index)
            self.edit_label(self.active_tier, c.index)

    def delete_interval(self) -> None:
        i = self.selected_index()
        if i is not None:
            self._push(lambda: cmd.DeleteInterval(self.ctx.project, self.rec_id, self.alignment,
                                                  self.active_tier, i))

    def label_warning(self, tier: str, label: str) -> str:
        """Why `label` is suspicious on `tier` ("" when fine)."""
        if tier != "phones":
            return ""
        label = label.strip()
        if not label:
            return "empty label"
        if label in self.inventory:
            return ""
        near = self.inventory.nearest(label)
        return f"unknown X-SAMPA label {label!r}" + (f" (nearest: {near!r})" if near else "")

    def edit_label(self, tier: str | None = None, index: int | None = None) -> None:
        tier = tier or self.active_tier
        index = self.selected_index(tier) if index is None else index
        if index is None or self.alignment is None or not self._editable():
            return
        self.active_tier = tier
        self._show_cursor()
        completions = list(self.inventory.phones) if tier == "phones" else None
        self.tiers[tier].edit_label(index, completions, lambda s: self.label_warning(tier, s))

    def relabel(self, tier: str, index: int, label: str) -> None:
        ivs = self.tier(tier)
        if not 0 <= index < len(ivs) or ivs[index].label == label.strip():
            return
        if self._push(lambda: cmd.RelabelInterval(self.ctx.project, self.rec_id, self.alignment,
                                                  tier, index, label)):
            warn = self.label_warning(tier, label)
            if warn:
                self.ctx.status(f"{warn}: it is flagged under Checks", 8000)

    def jump_to_problem(self, t: float, tier: str) -> None:
        self.active_tier = "phones"
        i = ae.interval_at(self.tier("phones"), t + 1e-6)
        if i is not None:
            self.select_interval("phones", i)
        else:
            self.set_cursor(t)
        x0, x1 = self.waveform.view_span()
        if not (x0 <= t <= x1) or x1 - x0 > 3.0:
            w = min(max(x1 - x0, 0.1), 1.0)
            a = min(max(t - w / 2, 0.0), max(self.duration - w, 0.0))
            self.waveform.show_span(a, a + w)

    # ---- playback -----------------------------------------------------------------------------
    def toggle_play(self) -> None:
        if self.player.playing:
            self.player.stop()
        elif self.selection is not None:
            self.player.play(*self.selection)
        else:
            self.player.play(self.cursor)

    def play_interval(self) -> None:
        i = self.selected_index()
        if i is None:
            self.ctx.status("no interval under the cursor")
            return
        iv = self.tier()[i]
        self.player.play(iv.start, iv.end)

    def play_from_cursor(self) -> None:
        self.player.play(self.cursor)

    def escape(self) -> None:
        if self.player.playing:
            self.player.stop()
        elif self.selection is not None:
            self.selection = None
            self._show_cursor()

    def _play_position(self, t: float) -> None:
        for p in self.plots:
            p.set_play_position(t)

    def _play_state(self, playing: bool) -> None:
        self.act_play.setIconText("■ Stop" if playing else "▶ Play")
        if not playing:
            for p in self.plots:
                p.set_play_position(None)

    # ---- files --------------------------------------------------------------------------------
    def import_textgrid(self, path=None, phone_tier: str | None = None,
                        word_tier: str | None = None, alphabet: str = "auto") -> bool:
        """Replace the alignment by a TextGrid's (one undo step); refused files change nothing."""
        from core.alignment.textgrids import guess_tiers, import_textgrid
        if not self._editable():
            return False
        if path is None:                  # interactive: ask for the file, then its tiers
            path = self._ask_path(False, "Import TextGrid")
            if not path:
                return False
            from app.workspaces.alignment_dialogs import ask_import_options
            try:
                names, p_guess, w_guess = guess_tiers(path)
            except BadInput as exc:
                self._error("Import TextGrid", exc)
                return False
            choice = ask_import_options(self.window(), Path(path).name, names, p_guess, w_guess)
            if choice is None:
                return False
            phone_tier, word_tier, alphabet = choice.phone_tier, choice.word_tier, choice.alphabet
        try:
            al, problems = import_textgrid(path, phone_tier, word_tier, alphabet,
                                           track_end=self.duration if self.samples is not None
                                           else None)
        except BadInput as exc:
            self._error("Import TextGrid", exc)
            return False
        self.ctx.undo_stack.push(cmd.ReplaceAlignment(self.ctx.project, self.rec_id,
                                                      self.alignment, al,
                                                      f"Import {Path(path).name}"))
        n_err = sum(1 for p in problems if p.severity == "error")
        self.ctx.status(f"imported {Path(path).name} (tier {al.phone_tier!r}, "
                        f"{len(al.phones)} phones)" + (f"; {n_err} problem(s) under Checks"
                                                       if n_err else ""), 8000)
        return True

    def export_textgrid(self, path=None) -> bool:
        from core.alignment.textgrids import export_textgrid
        if self.alignment is None:
            self.ctx.status("no alignment to export")
            return False
        path = path or self._ask_path(True, "Export TextGrid")
        if not path:
            return False
        try:
            export_textgrid(self.alignment, path)
        except (BadInput, OSError) as exc:
            self._error("Export TextGrid", exc)
            return False
        self.ctx.status(f"wrote {path}")
        return True

    # ---- automatic alignment ------------------------------------------------------------------
    def _pronunciations(self) -> dict[str, str] | None:
        from core.alignment import read_pronunciations
        path = self.ctx.settings.value("alignment/pronunciations", "")
        return read_pronunciations(path) if path else None

    def choose_pronunciations(self, path: str | None = None) -> None:
        """Use a pronunciation list for automatic alignment (checked now; remembered)."""
        from PySide6.QtWidgets import QFileDialog

        from core.alignment import read_pronunciations
        if path is None:
            path, _ = QFileDialog.getOpenFileName(self.window(), "Pronunciation list", "",
                                                  "Pronunciations (*.dict *.txt);;All files (*)")
            if not path:
                return
        try:
            n = len(read_pronunciations(path))
        except BadInput as exc:
            self._error("Pronunciation list", exc)
            return
        self.ctx.settings.setValue("alignment/pronunciations", str(path))
        self.ctx.status(f"using {n} extra pronunciation(s) from {Path(path).name}")

    def auto_align(self) -> None:
        """Align this recording's transcript in the worker; the result is one undo step."""
        from core.alignment.project import align_recording
        if not self._editable():
            return
        project, rec_id, old = self.ctx.project, self.rec_id, self.alignment
        if old is not None and not self.may_replace([rec_id]):
            self.ctx.status("kept the alignment made by hand")
            return
        try:
            pron = self._pronunciations()
        except BadInput as exc:
            self._error("Align", exc)
            return

        def apply(result) -> None:
            al, report = result
            if self.ctx.project is project:
                self.ctx.undo_stack.push(cmd.ReplaceAlignment(project, rec_id, old, al,
                                                              f"Align {rec_id}"))
                self.ctx.status(f"aligned {rec_id}: {report.n_words} words, {report.n_phones} "
                                "phones" + ("; " + "; ".join(report.warnings)
                                            if report.warnings else ""), 8000)
        self.ctx.runner.run(f"Aligning {rec_id}",
                            lambda job: align_recording(project, rec_id, pron, job=job),
                            on_done=apply,
                            on_failed=lambda o: self._error(o.label, o.error, o.trace))

    def _batch_start(self, title: str):
        """(project, pronunciations) for a batch alignment, or None (no project, a job running,
        or a bad pronunciation dictionary, which is shown)."""
        project = self.ctx.project
        if project is None or self.ctx.runner.busy:
            return None
        try:
            return project, self._pronunciations()
        except BadInput as exc:
            self._error(title, exc)
            return None

    def align_all(self) -> None:
        """Align every recording with a transcript and audio but no alignment, in parallel (one
        undo step); asks whether to align again those that have one (saying which a person
        made)."""
        import os

        from core.alignment.project import align_batch, hand_made, plan_batch
        start = self._batch_start("Align")
        if start is None:
            return
        project, pron = start
        todo, skipped = plan_batch(project)
        if skipped:
            hand = hand_made(project, list(skipped))
            if self.ctx.prompts.confirm(
                    self.window(), "Align again?",
                    f"{len(skipped)} recording(s) already have an alignment"
                    + (f", {len(hand)} of them imported or edited by hand "
                       f"({', '.join(hand[:5])}{' …' if len(hand) > 5 else ''})" if hand else "")
                    + ". Align them again too, replacing it? (Edit ▸ Undo brings it back.) "
                      "No aligns only the recordings without one."):
                todo = todo + list(skipped)
        if not todo:
            self.ctx.status("every recording with a transcript is aligned")
            return
        old = {r: project.load_alignment(r) for r in todo}
        jobs = max(1, min(len(todo), os.cpu_count() or 1))

        def apply(result) -> None:
            done, failed, warnings = result
            if self.ctx.project is not project:
                return
            if done:
                self.ctx.undo_stack.push(cmd.ReplaceAlignments(
                    project, [(r, old.get(r), al) for r, al in done.items()],
                    f"Align {len(done)} recording(s)"))
            text = f"aligned {len(done)} recording(s)"
            if warnings:
                text += f"; warnings for {len(warnings)}: " + "; ".join(
                    f"{k}: {v[0]}" for k, v in list(warnings.items())[:3])
            if failed:
                self._error("Align", text + f"; {len(failed)} failed:\n" + "\n".join(
                    f"{k}: {v}" for k, v in failed.items()))
            else:
                self.ctx.status(text, 10000)
        self.ctx.runner.run(f"Aligning {len(todo)} recording(s)",
                            lambda job: align_batch(project, todo, pron, job=job, jobs=jobs),
                            on_done=apply,
                            on_failed=lambda o: self._error(o.label, o.error, o.trace))

    def align_pending_calibrated(self) -> None:
        """Fit the calibration from the project's hand-made alignments (aligned again in the
        background), then align the recordings without an alignment with it (one undo step);
        the calibration is stored in the project."""
        import os

        from core.alignment.project import align_pending_calibrated, plan_batch
        start = self._batch_start("Align with calibration")
        if start is None:
            return
        project, pron = start
        if not plan_batch(project)[0]:
            self.ctx.status("every recording with a transcript is aligned")
            return
        jobs = max(1, os.cpu_count() or 1)

        def apply(result) -> None:
            if self.ctx.project is not project:
                return
            cal, done = result["calibration"], result["done"]
            project.set_alignment_calibration(cal.to_json())
            if done:
                self.ctx.undo_stack.push(cmd.ReplaceAlignments(
                    project, [(r, project.load_alignment(r), al) for r, al in done.items()],
                    f"Align {len(done)} recording(s) with calibration"))
            text = (f"aligned {len(done)} recording(s) with the calibration from "
                    f"{cal.n_recordings} hand-made alignment(s) ({cal.n_boundaries} boundaries; "
                    + ", ".join(f"{c} {v.shift_s * 1000:+.1f} ms"
                                for c, v in cal.classes.items()) + ")")
            failed = {**result["failed"], **{k: f"not used for the calibration: {v}"
                                             for k, v in result["fit_failed"].items()}}
            if failed:
                self._error("Align with calibration", text + f"; {len(failed)} failed:\n"
                            + "\n".join(f"{k}: {v}" for k, v in failed.items()))
            else:
                self.ctx.status(text, 15000)
        self.ctx.runner.run("Calibrating and aligning",
                            lambda job: align_pending_calibrated(project, pron, job=job,
                                                                 jobs=jobs),
                            on_done=apply,
                            on_failed=lambda o: self._error(o.label, o.error, o.trace))
