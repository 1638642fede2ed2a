"""The Tracking workspace's per-recording tracking method (markers | markerless): shown,
guessed from the video when not chosen, and chosen as an undoable edit stored in the project."""
from __future__ import annotations

from app.commands.tracking import SetTrackingMethod
from core.tracking.method import METHODS


class MethodMixin:
    """Methods of TrackingWorkspace that deal with its Method box (`method_choice`)."""

    def method(self) -> tuple[str, bool]:
        """(method, stored) of the current recording (guessed from its video when not stored)."""
        s, project = self.session, self.ctx.project
        if project is None or not s.rec_id:
            return "markers", False
        stored = project.tracking_method(s.rec_id)
        if stored in METHODS:
            return stored, True
        key = (str(project.path), s.rec_id)
        if key not in self._guesses:
            from core.tracking.method import has_markers
            video = project.media_path(s.rec_id, "video")
            try:
                guess = "markers" if video is None or has_markers(video) else "markerless"
            except Exception:                     # unreadable video: nothing to guess from
                guess = "markers"
            self._guesses[key] = guess
        return self._guesses[key], False

    def _show_method(self) -> None:
        has = self.ctx.project is not None and bool(self.session.rec_id)
        method, stored = self.method() if has else ("markers", False)
        self.method_choice.blockSignals(True)
        self.method_choice.setCurrentText(method)
        self.method_choice.blockSignals(False)
        guessed = has and not stored
        self.method_note.setText("<i>guess</i>" if guessed else "")
        self.method_note.setVisible(guessed)
        self.method_choice.setToolTip(
            "Tracking method of this recording: white face markers, or face landmarks "
            "(markerless, MediaPipe)" + ("; not chosen yet, guessed from the video" if guessed
                                         else ""))

    def _method_chosen(self, k: int) -> None:
        s = self.session
        if self.ctx.project is None or not s.rec_id:
            return
        method = METHODS[k]
        if self.ctx.project.tracking_method(s.rec_id) != method:
            self.ctx.undo_stack.push(SetTrackingMethod(self.ctx.project, s.rec_id, method))
        self._show_method()

