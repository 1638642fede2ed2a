"""The alignment workspace's review: doubtful phones (coloured by confidence, N/P worst-first),
the video as a witness (mouth opening under the tiers, flags, snap to the lips), and asking
before an automatic alignment replaces one a person made. A mixin of `AlignmentWorkspace`."""
from __future__ import annotations

from app.commands import alignment as cmd
from core.alignment.confidence import confidences_of, doubtful_order
from core.alignment.witness import closures, mouth_opening, snap_to_video, witness_flags
from core.errors import BadInput

REVIEW_SHORTCUTS = [
    ("N / P", "next / previous doubtful phone, worst first"),
    ("V", "snap the boundary the video disagrees with (nearest the cursor) to the lips"),
    ("Shift+V", "snap every boundary the video disagrees with"),
]


class AlignmentReview:
    """Mixin: needs the attributes AlignmentWorkspace sets up."""

    def _build_review_actions(self) -> None:
        A = self._action
        self.doubt_order: list[int] = []
        self.doubt_pos = -1
        self.witness: list = []
        self.act_next_doubt = A("Next doubtful phone", lambda: self.step_doubtful(1), ["N"],
                                "The next doubtful phone, worst first", "Doubtful ▶")
        self.act_prev_doubt = A("Previous doubtful phone", lambda: self.step_doubtful(-1), ["P"])
        self.act_snap_video = A("Snap boundary to the video", self.snap_to_video, ["V"],
                                "Move the boundary the lips disagree with (nearest the cursor) "
                                "to where the video puts it")
        self.act_snap_video_all = A("Snap all boundaries to the video",
                                    lambda: self.snap_to_video(every=True), ["Shift+V"])

    def review_actions(self) -> list:
        return [self.act_next_doubt, self.act_prev_doubt, self.act_snap_video,
                self.act_snap_video_all]

    # ---- refresh ------------------------------------------------------------------------------
    def _refresh_review(self) -> None:
        """Recompute confidence colours, the doubtful order and the video flags."""
        al = self.alignment
        conf = confidences_of(al) if al is not None else None
        self.doubt_order = doubtful_order(conf, al.labels()) if conf is not None else []
        self.doubt_pos = -1
        track = self.session.track if self.session.rec_id == self.rec_id else None
        self.witness = []
        spans: list[tuple[float, float]] = []
        times = opening = None
        msg = "no lip tracks"
        if track is not None:
            try:
                times, opening = mouth_opening(track)
                spans = [(times[0] if a is None else a, times[-1] if b is None else b)
                         for a, b in closures(times, opening)]
                if al is not None:
                    self.witness = witness_flags(al, track, self.fps)
            except BadInput as exc:
                times = opening = None
                msg = str(exc)
        self.mouth.set_curve(times, opening, msg)
        self.mouth.set_spans(spans)
        self.tiers["phones"].set_confidence(conf, frozenset(f.phone for f in self.witness))
        self.act_snap_video.setEnabled(any(f.video_time is not None for f in self.witness))
        self.act_snap_video_all.setEnabled(self.act_snap_video.isEnabled())

    # ---- doubtful phones ----------------------------------------------------------------------
    def step_doubtful(self, direction: int) -> int | None:
        """Select the next (previous) doubtful phone in worst-first order; its index, or None."""
        if not self.doubt_order:
            self.ctx.status("no doubtful phones" if self.alignment is not None and
                            confidences_of(self.alignment) is not None else
                            "no confidences (the alignment was imported or edited by hand)")
            return None
        pos = min(max(self.doubt_pos + direction, 0), len(self.doubt_order) - 1)
        if pos == self.doubt_pos:
            self.ctx.status("the last doubtful phone" if direction > 0 else
                            "the worst doubtful phone")
        self.doubt_pos = pos
        i = self.doubt_order[pos]
        conf = confidences_of(self.alignment)
        self.select_interval("phones", i)
        self._ensure_visible(self.alignment.phones[i].start)
        self.ctx.status(f"doubtful {pos + 1} of {len(self.doubt_order)}: "
                        f"/{self.alignment.phones[i].label}/ confidence {conf[i]:.2f}", 6000)
        return i

    # ---- the video as a witness ---------------------------------------------------------------
    def snap_to_video(self, every: bool = False) -> bool:
        """Move the flagged boundary nearest the cursor (every: all of them) to the lips' time,
        as one undo step."""
        if not self._editable() or self.alignment is None:
            return False
        flags = [f for f in self.witness if f.video_time is not None]
        if not flags:
            self.ctx.status("the video agrees with every bilabial boundary")
            return False
        if not every:
            flags = [min(flags, key=lambda f: abs(f.time - self.cursor))]
        new = snap_to_video(self.alignment, flags)
        text = (f"Snap {len(flags)} boundaries to the video" if every else
                f"Snap boundary {flags[0].time:.3f} → {flags[0].video_time:.3f} s to the video")
        self.ctx.undo_stack.push(cmd.ReplaceAlignment(self.ctx.project, self.rec_id,
                                                      self.alignment, new, text))
        self.ctx.status(text, 6000)
        return True

    # ---- asking before replacing --------------------------------------------------------------
    def may_replace(self, rec_ids: list[str]) -> bool:
        """Ask before an automatic alignment replaces alignments a person made (imported or
        edited by hand); True when there are none or the user agrees."""
        from core.alignment.project import hand_made
        hand = hand_made(self.ctx.project, rec_ids)
        if not hand:
            return True
        names = ", ".join(hand[:5]) + (" …" if len(hand) > 5 else "")
        return self.ctx.prompts.confirm(
            self.window(), "Replace hand-made alignment?",
            f"{len(hand)} recording(s) ({names}) have an alignment that was imported or edited "
            "by hand. Replace it with the automatic alignment? (Edit ▸ Undo brings it back.)")
