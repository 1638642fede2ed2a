"""Undoable edits of a recording's alignment: move a boundary (one drag, or merged nudges),
split, merge, insert, delete, relabel, import a TextGrid, apply an automatic alignment.

Each command computes its new alignment with `core.alignment.edit` when it is made (so a bad
edit raises BadInput before anything is pushed) and keeps the alignment before and after: redo
and undo write one or the other to the store at once (`Project.save_alignment`), whose
`alignment_changed` event redraws the views.
"""
from __future__ import annotations

from PySide6.QtGui import QUndoCommand

from core.alignment import edit as ae
from core.model import Alignment

NUDGE_BOUNDARY_ID = 1101
"""QUndoCommand.id() of boundary nudges, which merge (tracking's ids are in app.commands)."""


class AlignmentCommand(QUndoCommand):
    """Replace the stored alignment of one recording; undo puts the old one back (None: none)."""

    def __init__(self, project, rec_id: str, old: Alignment | None, new: Alignment | None,
                 text: str, parent: QUndoCommand | None = None):
        super().__init__(text, parent)
        self.project, self.rec_id = project, rec_id
        self.old = None if old is None else ae.copy_alignment(old)
        self.new = None if new is None else ae.copy_alignment(new)

    def redo(self) -> None:
        self.project.save_alignment(self.rec_id, self.new)

    def undo(self) -> None:
        self.project.save_alignment(self.rec_id, self.old)


class MoveBoundary(AlignmentCommand):
    """Move a boundary of the phone or word tier (linked edges of the other tier follow)."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, old_time: float,
                 new_time: float, nudge: bool = False):
        new, self.landed = ae.move_linked(al, tier, old_time, new_time)
        super().__init__(project, rec_id, al, new,
                         f"{'Nudge' if nudge else 'Move'} {tier[:-1]} boundary "
                         f"{old_time:.3f} → {self.landed:.3f} s")
        self.tier, self.nudge, self.first_time = tier, nudge, float(old_time)

    def id(self) -> int:
        return NUDGE_BOUNDARY_ID if self.nudge else -1

    def mergeWith(self, other: QUndoCommand) -> bool:
        """Consecutive nudges of the same boundary are one undo step."""
        if not (isinstance(other, MoveBoundary) and self.nudge and other.nudge
                and other.project is self.project and other.rec_id == self.rec_id
                and other.tier == self.tier and abs(other.first_time - self.landed) < ae.EPS):
            return False
        self.new, self.landed = other.new, other.landed
        self.setText(f"Nudge {self.tier[:-1]} boundary {self.first_time:.3f} → "
                     f"{self.landed:.3f} s")
        return True


class SplitInterval(AlignmentCommand):
    """Split interval `index` of a tier at time t (the right part labelled `right_label`)."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, index: int, t: float,
                 right_label: str | None = ""):
        iv = getattr(al, tier)[index]
        new = ae.with_tier(al, tier, ae.split(getattr(al, tier), index, t, right_label))
        super().__init__(project, rec_id, al, new, f"Split {iv.label!r} at {t:.3f} s")
        self.tier, self.index = tier, index


class MergeIntervals(AlignmentCommand):
    """Merge interval `index` of a tier with the next one."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, index: int,
                 label: str | None = None):
        ivs = getattr(al, tier)
        new = ae.with_tier(al, tier, ae.merge(ivs, index, label))
        nxt = ivs[index + 1].label
        super().__init__(project, rec_id, al, new, f"Merge {ivs[index].label!r} + {nxt!r}")
        self.tier, self.index = tier, index


class InsertInterval(AlignmentCommand):
    """Insert an interval [t0, t1] with `label` into a tier."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, t0: float, t1: float,
                 label: str = ""):
        ivs, self.index = ae.insert(getattr(al, tier), t0, t1, label, al.xmin, al.xmax)
        super().__init__(project, rec_id, al, ae.with_tier(al, tier, ivs),
                         f"Insert {label!r} {min(t0, t1):.3f}–{max(t0, t1):.3f} s")
        self.tier = tier


class DeleteInterval(AlignmentCommand):
    """Delete interval `index` of a tier; its neighbours take its time."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, index: int,
                 give_to: str = "both"):
        iv = getattr(al, tier)[index]
        new = ae.with_tier(al, tier, ae.delete(getattr(al, tier), index, give_to))
        super().__init__(project, rec_id, al, new, f"Delete {iv.label!r} at {iv.start:.3f} s")
        self.tier, self.index = tier, index


class RelabelInterval(AlignmentCommand):
    """Give interval `index` of a tier a new label."""

    def __init__(self, project, rec_id: str, al: Alignment, tier: str, index: int, label: str):
        old = getattr(al, tier)[index].label
        new = ae.with_tier(al, tier, ae.relabel(getattr(al, tier), index, label))
        super().__init__(project, rec_id, al, new, f"Relabel {old!r} → {label.strip()!r}")
        self.tier, self.index = tier, index


class ReplaceAlignment(AlignmentCommand):
    """Replace the whole alignment: an imported TextGrid or an automatic alignment."""

    def __init__(self, project, rec_id: str, old: Alignment | None, new: Alignment, text: str,
                 parent: QUndoCommand | None = None):
        super().__init__(project, rec_id, old, new, text, parent)


class SetTranscript(QUndoCommand):
    """Change a recording's transcript (what the automatic aligner aligns to)."""

    def __init__(self, project, rec_id: str, text: str):
        super().__init__(f"Transcript of {rec_id}")
        self.project, self.rec_id = project, rec_id
        self.old = project.recording(rec_id).transcript
        self.new = " ".join(text.split())

    def _set(self, text: str) -> None:
        rec = self.project.recording(self.rec_id)
        rec.transcript = text
        self.project.update_recording(rec)

    def redo(self) -> None:
        self._set(self.new)

    def undo(self) -> None:
        self._set(self.old)


class ReplaceAlignments(QUndoCommand):
    """Replace the alignments of several recordings in one undo step (a batch alignment); a
    single command rather than a macro of child commands, which it keeps no Python wrappers of."""

    def __init__(self, project, changes: list[tuple[str, Alignment | None, Alignment]],
                 text: str):
        super().__init__(text)
        self.project = project
        self.changes = [(r, None if o is None else ae.copy_alignment(o), ae.copy_alignment(n))
                        for r, o, n in changes]

    def redo(self) -> None:
        with self.project.transaction():
            for rec_id, _, new in self.changes:
                self.project.save_alignment(rec_id, new)

    def undo(self) -> None:
        with self.project.transaction():
            for rec_id, old, _ in self.changes:
                self.project.save_alignment(rec_id, old)
