"""Alignment review in the GUI: doubtful phones coloured and stepped through worst-first with
N/P, the video witness flag and its undoable snap, and asking before replacing a hand-made
alignment."""
from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt

from core.alignment.confidence import DOUBTFUL, TIER_NAME, confidence_tier
from core.alignment.edit import copy_alignment, move_linked
from core.alignment.witness import BILABIALS, closures, mouth_opening
from core.store import Project
from tests.app.test_alignment_workspace import REC, _stored, align_path, aligning  # noqa: F401


def _with_confidence(ws, align_path, conf):
    """Store the current alignment with a confidence tier (as the aligner writes it)."""
    al = copy_alignment(ws.alignment)
    al.other_tiers = [t for t in al.other_tiers if t.name != TIER_NAME]
    al.other_tiers.append(confidence_tier(al.phones, conf, al.xmin, al.xmax))
    with Project.open(align_path) as p:
        p.save_alignment(REC, al)
    ws._on_alignment_changed(REC)
    return al


def test_n_and_p_step_through_doubtful_phones_worst_first(aligning, qtbot, align_path):
    w, ws = aligning
    n = len(ws.alignment.phones)
    rng = np.random.default_rng(4)
    conf = [round(float(c), 2) for c in rng.uniform(0.0, 1.0, n)]
    al = _with_confidence(ws, align_path, conf)
    expected = sorted((i for i in range(n) if conf[i] < DOUBTFUL and al.phones[i].label != "sil"),
                      key=lambda i: (conf[i], i))
    assert len(expected) >= 3
    assert ws.tiers["phones"].confidence_of(expected[0]) == conf[expected[0]]
    seen = []
    for _ in expected:
        qtbot.keyClick(ws.view, Qt.Key.Key_N)
        seen.append(ws.tiers["phones"].selected)
    assert seen == expected
    qtbot.keyClick(ws.view, Qt.Key.Key_N)                 # past the last: stays there
    assert ws.tiers["phones"].selected == expected[-1]
    qtbot.keyClick(ws.view, Qt.Key.Key_P)
    assert ws.tiers["phones"].selected == expected[-2]
    iv = al.phones[expected[-2]]
    assert ws.selection == (iv.start, iv.end)
    img = ws.tiers["phones"].grab().toImage()             # doubtful phones are painted
    assert not img.isNull()


def test_auto_align_asks_before_replacing_a_hand_made_alignment(aligning, qtbot, align_path,
                                                               prompts):
    w, ws = aligning
    before = _stored(align_path)
    prompts.confirm_answer = False
    ws.auto_align()              # the demo alignment was imported: a person's
    assert prompts.confirms and "imported or edited by hand" in prompts.confirms[-1][1]
    assert not w.ctx.runner.busy
    assert _stored(align_path).phones == before.phones and w.ctx.undo_stack.count() == 0


def test_video_witness_flags_a_shifted_bilabial_and_v_snaps_it_back(aligning, qtbot,
                                                                   align_path):
    w, ws = aligning
    assert ws.session.track is not None
    t, a = mouth_opening(ws.session.track)
    events = [e for e in closures(t, a) if e[0] is not None]
    al = ws.alignment
    target = None
    for i, p in enumerate(al.phones[1:], 1):
        if p.label in BILABIALS and al.phones[i - 1].label not in BILABIALS | {"sil"} and any(
                abs(p.start - on) < 0.03 for on, _ in events):
            target = i
            break
    assert target is not None, "the demo has a bilabial whose onset the lips show"
    assert not any(f.phone == target and f.edge == "start" for f in ws.witness)
    start = al.phones[target].start
    room = al.phones[target].duration - 0.005
    shift = min(2.5 / ws.fps, room)
    moved, _ = move_linked(al, "phones", start, start + shift)
    with Project.open(align_path) as p:
        p.save_alignment(REC, moved)
    ws._on_alignment_changed(REC)
    flag = next(f for f in ws.witness if f.phone == target and f.edge == "start")
    assert flag.video_time is not None and abs(flag.video_time - start) < 1.0 / ws.fps
    assert target in ws.tiers["phones"].flagged
    assert ws.mouth.curve.xData is not None and len(ws.mouth.spans) >= 1   # under the tiers
    ws.set_cursor(flag.time)
    qtbot.keyClick(ws.view, Qt.Key.Key_V)
    fixed = _stored(align_path).phones[target].start
    assert abs(fixed - flag.video_time) < 1e-6 and w.ctx.undo_stack.count() == 1
    w.ctx.undo_stack.undo()
    assert _stored(align_path).phones[target].start == moved.phones[target].start


def test_align_all_asks_and_keeps_hand_made_alignments(aligning, qtbot, align_path, prompts):
    w, ws = aligning
    with Project.open(align_path) as p:
        before = {r.id: p.load_alignment(r.id) for r in p.recordings()}
    prompts.confirm_answer = False
    ws.align_all()
    assert prompts.confirms, "asked about the recordings that have an alignment"
    title, text = prompts.confirms[-1]
    assert "imported or edited by hand" in text and REC in text
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=20000)
    with Project.open(align_path) as p:
        assert all(p.load_alignment(r).phones == a.phones for r, a in before.items() if a)
    assert w.ctx.undo_stack.count() == 0


def test_align_pending_with_calibration_refuses_with_too_few_hand_made(aligning, qtbot,
                                                                      align_path, prompts):
    w, ws = aligning
    with Project.open(align_path) as p:          # the one recording with audio: pending, and
        p.save_alignment(REC, None)              # no hand-made alignment left to learn from
    assert ws.act_align_calibrated.isEnabled()
    ws.align_pending_calibrated()
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=20000)
    assert prompts.errors and "too few hand-made alignments" in prompts.errors[-1][1]
    assert w.ctx.undo_stack.count() == 0
    with Project.open(align_path) as p:
        assert p.alignment_calibration() is None


def test_align_pending_with_calibration_is_one_undo_step(make_window, qtbot, tmp_path, prompts):
    from core.alignment.confidence import is_automatic
    from tests.app.test_cli_align import _hand_made, _vtl_project
    path, ids = _vtl_project(tmp_path, 4)
    _hand_made(path, ids[:3])
    w = make_window(path)
    ws = w.set_workspace("alignment")
    ws.align_pending_calibrated()
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=120000)
    assert not prompts.errors
    assert w.ctx.undo_stack.count() == 1
    with Project.open(path) as p:
        assert is_automatic(p.load_alignment(ids[3]))
        cal = p.alignment_calibration()
        assert cal["n_recordings"] == 3 and cal["n_boundaries"] >= 30
    w.ctx.undo_stack.undo()
    with Project.open(path) as p:
        assert p.load_alignment(ids[3]) is None
        assert all(not is_automatic(p.load_alignment(r)) for r in ids[:3])


def test_align_all_is_one_undo_step(make_window, qtbot, tmp_path):
    from tests.app.test_cli_align import _vtl_project
    path, ids = _vtl_project(tmp_path, 2)
    w = make_window(path)
    ws = w.set_workspace("alignment")
    ws.align_all()          # (a macro of child commands crashed here when pushed)
    qtbot.waitUntil(lambda: not w.ctx.runner.busy, timeout=120000)
    assert w.ctx.undo_stack.count() == 1
    with Project.open(path) as p:
        done = {r: p.load_alignment(r) for r in ids}
    assert all(a is not None for a in done.values())
    w.ctx.undo_stack.undo()
    with Project.open(path) as p:
        assert all(p.load_alignment(r) is None for r in ids)
    w.ctx.undo_stack.redo()
    with Project.open(path) as p:
        assert all(p.load_alignment(r).phones == a.phones for r, a in done.items())
