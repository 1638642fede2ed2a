"""Text that must fit at 1024×640: the F1 help, the status-bar progress, the flag reasons, the
alignment toolbar and transcript, and the marker labels over the video."""
from __future__ import annotations

import itertools

from PySide6.QtGui import QFontMetrics
from PySide6.QtWidgets import QToolButton

from widgets.help_overlay import _fonts

SMALL = (1024, 640)


def test_the_help_overlay_shows_every_key_and_description_whole(make_window, project_path,
                                                               qtbot):
    for size in (SMALL, (1600, 1000)):
        w = make_window(project_path, size=size)
        w.toggle_help()
        qtbot.waitUntil(w.help.isVisible)
        lay = w.help.layout()
        assert lay.fits(w.help.width(), w.help.height()), (size, lay.width, lay.height)
        key_font, text_font = _fonts(lay.font_size)
        kfm, tfm = QFontMetrics(key_font), QFontMetrics(text_font)
        rows = [it for col in lay.columns for it in col if it[0] == "row"]
        assert {(k, a) for _, k, a, _ in rows} == set(w.help.rows)     # none left out
        for _, key, action, lines in rows:
            key_h = kfm.boundingRect(0, 0, int(lay.key_width) - 8, 10000, 0x1000, key).height()
            assert key_h <= lay.row_height(lines) - 4, key        # a long key wraps, not cut
            need = tfm.boundingRect(0, 0, int(lay.text_width), 10000, 0x1000, action).height()
            assert need <= lay.row_height(lines) - 4, action      # wrapped, not cut
        w.close()


def test_the_status_bar_progress_stays_on_one_line(make_window, project_path):
    w = make_window(project_path, size=SMALL)
    w._job_started("Importing a-corpus-folder-with-a-very-long-name-indeed-2024-final")
    w._job_progress(3, 10, "demo_0003: frame 37 of 70, 3 markers flagged (occlusion, jump)")
    fm = w.progress.fontMetrics()
    shown = w.progress.format().replace("%p", "30")
    assert fm.horizontalAdvance(shown) <= w.progress.width() - 8
    assert shown.endswith("…") and "frame 37 of 70" in w.progress.toolTip()
    assert fm.horizontalAdvance(w.job_label.text()) <= 260 and "…" in w.job_label.text()
    assert w.statusBar().height() < 2 * fm.height() + 12


def test_flag_reasons_are_shown_whole(tracking, qtbot):
    w, ws = tracking
    w.resize(*SMALL)
    s = ws.session
    t = s.track
    t.flags[(4, 2)] = ["extra_detection", "low_contrast", "bilabial_open"]
    ws.flags.set_rows(s.flag_rows())
    qtbot.wait(20)
    tree = ws.flags
    fm = tree.fontMetrics()
    width = tree.columnWidth(3)
    item = tree.topLevelItem(0)
    lines = item.text(3).splitlines()
    shown = " ".join(ln.strip() for ln in lines)
    assert all(r in shown for r in ("extra detection", "low contrast", "bilabial open"))
    assert len(lines) >= 3
    assert all(fm.horizontalAdvance(ln) + 8 <= width for ln in lines), (width, lines)
    assert tree.visualItemRect(item).height() >= len(lines) * fm.height()


def test_the_alignment_toolbar_and_transcript_fit_a_small_window(make_window, project_path,
                                                                  qtbot):
    w = make_window(project_path, size=SMALL)
    ws = w.set_workspace("alignment")
    w.open_recording("demo_0000")
    qtbot.wait(50)
    assert ws.transcript.width() >= 220 and ws.transcript.isVisible()
    assert w.recordings_dock.width() <= 0.3 * SMALL[0]
    for tb in (ws.toolbar, ws.file_bar):
        hidden = [a for a in tb.actions() if tb.widgetForAction(a) is not None
                  and not tb.widgetForAction(a).isVisible()]
        ext = tb.findChild(QToolButton, "qt_toolbar_ext_button")
        if hidden:                        # what does not fit is one click away, and visibly so
            assert ext.isVisible() and not ext.icon().isNull()
        for a in tb.actions():
            wd = tb.widgetForAction(a)
            if wd is not None and wd.isVisible():
                assert wd.geometry().right() <= tb.width()


def test_marker_labels_do_not_cover_each_other(tracking, qtbot):
    w, ws = tracking
    for size in (SMALL, (1280, 800)):
        w.resize(*size)
        qtbot.wait(30)
        for view in (ws.view, w.workspaces["alignment"].video):
            boxes = view.label_boxes()
            for (i, a), (j, b) in itertools.combinations(boxes.items(), 2):
                assert not a.intersects(b), (size, i, j)
    ws.view.fit()                                           # the whole frame: markers close
    qtbot.wait(20)
    boxes = ws.view.label_boxes()
    assert len(boxes) == 6
    assert not any(a.intersects(b) for a, b in itertools.combinations(boxes.values(), 2))
