"""The main window: recordings list, workspace tabs, menus, status bar with job progress/cancel."""
from __future__ import annotations

import sys
from pathlib import Path

from PySide6.QtCore import QByteArray, Qt, QTimer
from PySide6.QtGui import QAction, QColor, QKeySequence, QPalette
from PySide6.QtWidgets import (QApplication, QDockWidget, QLabel, QMainWindow, QMenu,
                               QProgressBar, QPushButton, QSplitter, QTabWidget, QWidget)

from app import workspaces
from app.context import AppContext
from app.session_models import recording_rows
from widgets.help_overlay import HelpOverlay
from widgets.recordings_list import RecordingsList

GENERAL_SHORTCUTS = [("Ctrl+N / Ctrl+O", "new / open project"), ("Ctrl+I", "import corpus folder"),
                     ("Ctrl+Z / Ctrl+Shift+Z", "undo / redo"), ("F1 or ?", "this help")]


def apply_theme(app: QApplication) -> None:
    """A dark Fusion theme that reads well on video and plots."""
    app.setStyle("Fusion")
    pal = QPalette()
    c = {"window": "#1f2228", "base": "#16181d", "alt": "#1b1e24", "text": "#e8eaed",
         "button": "#2a2e36", "hl": "#3d6fd8", "dis": "#6b7079"}
    pal.setColor(QPalette.ColorRole.Window, QColor(c["window"]))
    pal.setColor(QPalette.ColorRole.WindowText, QColor(c["text"]))
    pal.setColor(QPalette.ColorRole.Base, QColor(c["base"]))
    pal.setColor(QPalette.ColorRole.AlternateBase, QColor(c["alt"]))
    pal.setColor(QPalette.ColorRole.ToolTipBase, QColor("#2a2e36"))
    pal.setColor(QPalette.ColorRole.ToolTipText, QColor(c["text"]))
    pal.setColor(QPalette.ColorRole.Text, QColor(c["text"]))
    pal.setColor(QPalette.ColorRole.Button, QColor(c["button"]))
    pal.setColor(QPalette.ColorRole.ButtonText, QColor(c["text"]))
    pal.setColor(QPalette.ColorRole.Highlight, QColor(c["hl"]))
    pal.setColor(QPalette.ColorRole.HighlightedText, QColor("#ffffff"))
    pal.setColor(QPalette.ColorRole.PlaceholderText, QColor(c["dis"]))
    for role in (QPalette.ColorRole.Text, QPalette.ColorRole.ButtonText,
                 QPalette.ColorRole.WindowText):
        pal.setColor(QPalette.ColorGroup.Disabled, role, QColor(c["dis"]))
    app.setPalette(pal)
    font = app.font()
    font.setPointSizeF(9.5)
    app.setFont(font)
    app.setStyleSheet("QToolBar { border: none; spacing: 4px; } "
                      "QToolButton { padding: 3px 7px; border-radius: 3px; } "
                      "QToolButton:hover { background: #343944; } "
                      # the "more" button of a toolbar too narrow for its actions: keep its arrow
                      "QToolButton#qt_toolbar_ext_button { padding: 0px; min-width: 16px; "
                      "background: #2a2e36; } "
                      "QDockWidget::title { padding: 4px; background: #262a31; } "
                      "QTabBar::tab { padding: 5px 14px; } "
                      "QStatusBar QLabel { padding: 0 4px; }")


def show_toolbar_overflow(root: QWidget) -> None:
    """Give every toolbar's "more" button (shown when the window is too narrow for all its
    actions) a light » that reads on the dark theme; Fusion's own arrow is near-black."""
    from PySide6.QtGui import QIcon, QPainter, QPixmap
    from PySide6.QtWidgets import QToolBar, QToolButton
    pm = QPixmap(12, 16)
    pm.fill(Qt.GlobalColor.transparent)
    p = QPainter(pm)
    p.setPen(QColor("#e8eaed"))
    p.drawText(pm.rect(), Qt.AlignmentFlag.AlignCenter, "»")
    p.end()
    for tb in root.findChildren(QToolBar):
        ext = tb.findChild(QToolButton, "qt_toolbar_ext_button")
        if ext is not None:
            ext.setIcon(QIcon(pm))
            ext.setToolTip("more actions (the window is too narrow to show them all)")


def create_app(argv: list[str] | None = None) -> QApplication:
    """The QApplication (made once), themed."""
    app = QApplication.instance()
    if app is None:
        app = QApplication(list(argv) if argv is not None else sys.argv[:1])
        app.setApplicationName("VisemeLab")
        app.setOrganizationName("VisemeLab")
        apply_theme(app)
    return app


PROGRESS_WIDTH, JOB_LABEL_WIDTH = 300, 240
"""Pixels of the status bar's progress bar and job label (their texts are elided to fit)."""


class MainWindow(QMainWindow):
    """Shell around the workspaces; every long job shows in the status bar with Cancel."""

    def __init__(self, ctx: AppContext | None = None):
        super().__init__()
        self.ctx = ctx if ctx is not None else AppContext()
        self.ctx.window = self
        self.setWindowTitle("VisemeLab")
        self.resize(1440, 900)
        self._rows_cache: dict = {}
        self._build_recordings()
        self._build_workspaces()
        show_toolbar_overflow(self)
        self._build_status()
        self._build_menus()
        self.help = HelpOverlay(self)
        self.help.set_sections([("General", GENERAL_SHORTCUTS)] + [
            (ws.title, ws.shortcut_help()) for ws in self.workspaces.values()
            if hasattr(ws, "shortcut_help")])
        self._refresh_timer = QTimer(self)
        self._refresh_timer.setSingleShot(True)
        self._refresh_timer.timeout.connect(self.refresh_recordings)
        c = self.ctx
        c.sigProjectChanged.connect(self._on_project_changed)
        c.sigRecordingsChanged.connect(self._invalidate_all)
        c.sigMarkersChanged.connect(self._invalidate_markers)
        c.sigAlignmentChanged.connect(self._invalidate_all)
        c.sigDatabaseChanged.connect(self._invalidate_all)
        c.sigMediaChanged.connect(self._invalidate_all)
        c.sigStatusMessage.connect(self._show_status)
        c.sigRecentChanged.connect(self._fill_recent)
        c.session.sigRecordingChanged.connect(self.recordings.select)
        c.session.sigRecordingChanged.connect(self._show_recording_info)
        c.sigCorrectionsChanged.connect(self._recording_info_changed)
        c.sigRecordingsChanged.connect(self._recording_info_changed)
        c.sigMediaChanged.connect(self._recording_info_changed)
        self._restore_layout()
        self._on_project_changed()

    # ---- building -----------------------------------------------------------------------------
    def _build_recordings(self) -> None:
        self.recordings = RecordingsList()
        self.recordings.sigRecordingSelected.connect(self.open_recording)
        self.rec_info = QLabel("")
        self.rec_info.setWordWrap(True)
        self.rec_info.setAlignment(Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignLeft)
        self.rec_info.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.rec_info.setContentsMargins(6, 6, 6, 6)
        panel = QSplitter(Qt.Orientation.Vertical)
        panel.addWidget(self.recordings)
        panel.addWidget(self.rec_info)
        panel.setSizes([520, 260])
        dock = QDockWidget("Recordings", self)
        dock.setObjectName("recordings_dock")
        dock.setWidget(panel)
        dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                         | QDockWidget.DockWidgetFeature.DockWidgetFloatable)
        self.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, dock)
        self.resizeDocks([dock], [430], Qt.Orientation.Horizontal)
        self.recordings_dock = dock

    def _build_workspaces(self) -> None:
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.workspaces: dict[str, QWidget] = {}
        for name, cls in workspaces.available():
            ws = cls(self.ctx)
            self.workspaces[name] = ws
            self.tabs.addTab(ws, ws.title)
        self.tabs.currentChanged.connect(self._tab_changed)
        self.setCentralWidget(self.tabs)

    def _build_status(self) -> None:
        sb = self.statusBar()
        self.progress = QProgressBar()
        self.progress.setFixedWidth(PROGRESS_WIDTH)
        self.progress.setTextVisible(True)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.clicked.connect(self.ctx.runner.cancel)
        self.job_label = QLabel("")
        sb.addPermanentWidget(self.job_label)
        sb.addPermanentWidget(self.progress)
        sb.addPermanentWidget(self.cancel_button)
        self._set_job_widgets(False)
        r = self.ctx.runner
        r.sigStarted.connect(self._job_started)
        r.sigProgress.connect(self._job_progress)
        r.sigFinished.connect(self._job_finished)

    def _menu_action(self, menu: QMenu, text: str, slot, keys=None) -> QAction:
        a = QAction(text, self)
        if keys:
            a.setShortcuts([QKeySequence(k) for k in keys])
        a.triggered.connect(lambda _checked=False: slot())
        menu.addAction(a)
        return a

    def _build_menus(self) -> None:
        mb = self.menuBar()
        f = mb.addMenu("&File")
        self._menu_action(f, "&New project…", self.new_project, ["Ctrl+N"])
        self._menu_action(f, "&Open project…", self.open_project_dialog, ["Ctrl+O"])
        self.recent_menu = f.addMenu("Open &recent")
        f.addSeparator()
        self.act_import = self._menu_action(f, "&Import corpus folder…", self.import_corpus,
                                            ["Ctrl+I"])
        self.act_build = self._menu_action(f, "&Build viseme database", self.build_database,
                                           ["Ctrl+B"])
        self.act_relink = self._menu_action(f, "Re&link missing media…", self.relink_media)
        f.addSeparator()
        self.act_rate = self._menu_action(f, "&Rate an A/B test…", self.rate_abtest)
        f.addSeparator()
        self.act_close = self._menu_action(f, "&Close project", self.ctx.close_project)
        self._menu_action(f, "&Quit", self.close, ["Ctrl+Q"])
        e = mb.addMenu("&Edit")
        self.act_undo = self.ctx.undo_stack.createUndoAction(self, "&Undo")
        self.act_undo.setShortcuts([QKeySequence("Ctrl+Z")])
        self.act_redo = self.ctx.undo_stack.createRedoAction(self, "&Redo")
        self.act_redo.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        e.addAction(self.act_undo)
        e.addAction(self.act_redo)
        self.addAction(self.act_undo)
        self.addAction(self.act_redo)
        self.workspace_menus: dict[str, QMenu] = {}
        for name, ws in self.workspaces.items():
            if not hasattr(ws, "menu_actions"):
                continue
            m = mb.addMenu(ws.title)
            for a in ws.menu_actions():
                m.addSeparator() if a is None else m.addAction(a)
            self.workspace_menus[name] = m
        h = mb.addMenu("&Help")
        self.act_help = self._menu_action(h, "&Keyboard shortcuts", self.toggle_help,
                                          ["F1", "?"])
        self.addAction(self.act_help)
        self._fill_recent()
        self._tab_changed(self.tabs.currentIndex())

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        recent = self.ctx.recent_projects()
        for p in recent:
            a = self.recent_menu.addAction(p)
            a.triggered.connect(lambda _c=False, p=p: self.open_project(p))
        self.recent_menu.setEnabled(bool(recent))

    # ---- settings -----------------------------------------------------------------------------
    def _restore_layout(self) -> None:
        s = self.ctx.settings
        geo, state = s.value("window/geometry"), s.value("window/state")
        if isinstance(geo, QByteArray) and not geo.isEmpty():
            self.restoreGeometry(geo)
        self._layout_restored = isinstance(state, QByteArray) and not state.isEmpty()
        if self._layout_restored:
            self.restoreState(state)
        splitter = s.value("tracking/splitter")
        ws = self.workspaces.get("tracking")
        if ws is not None and isinstance(splitter, QByteArray) and not splitter.isEmpty():
            ws.splitter.restoreState(splitter)

    def showEvent(self, event) -> None:
        super().showEvent(event)
        if not getattr(self, "_dock_sized", False) and not self._layout_restored:
            # a first start: the recordings take about a quarter of the window, so a small
            # screen (1024 px) still leaves the workspace room for its toolbars and views
            self._dock_sized = True
            width = int(min(max(self.width() * 0.25, 240), 430))
            self.resizeDocks([self.recordings_dock], [width], Qt.Orientation.Horizontal)

    def save_layout(self) -> None:
        s = self.ctx.settings
        s.setValue("window/geometry", self.saveGeometry())
        s.setValue("window/state", self.saveState())
        ws = self.workspaces.get("tracking")
        if ws is not None:
            s.setValue("tracking/splitter", ws.splitter.saveState())
        s.sync()

    def closeEvent(self, event) -> None:
        self.save_layout()
        self.ctx.runner.shutdown()
        for ws in self.workspaces.values():
            if hasattr(ws, "stop"):
                ws.stop()
        self.ctx.close_project()
        super().closeEvent(event)

    # ---- project ------------------------------------------------------------------------------
    def _on_project_changed(self) -> None:
        p = self.ctx.project
        self.setWindowTitle(f"VisemeLab — {Path(p.path).name}" if p else "VisemeLab")
        for a in (self.act_import, self.act_build, self.act_relink, self.act_close):
            a.setEnabled(p is not None or a is self.act_import)
        self._rows_cache.clear()
        self.refresh_recordings()
        if p is not None and self.recordings.ids and not self.ctx.session.rec_id:
            self.open_recording(self.recordings.ids[0])

    def _guard(self, fn, *args) -> bool:
        """Run fn, showing a VisemeLab error to the user instead of raising it."""
        from core.errors import VisemeLabError
        try:
            fn(*args)
            return True
        except VisemeLabError as exc:
            self.ctx.prompts.error(self, "VisemeLab", str(exc))
            return False

    def new_project(self) -> None:
        path = self.ctx.prompts.new_project_path(self)
        if path is not None:
            self._guard(self.ctx.new_project, path)

    def open_project_dialog(self) -> None:
        path = self.ctx.prompts.open_project_path(self)
        if path is not None:
            self.open_project(path)

    def open_project(self, path) -> bool:
        if self.ctx.runner.busy:
            self.ctx.status("a job is running: cancel it before opening another project")
            return False
        return self._guard(self.ctx.open_project, path)

    def rate_abtest(self):
        """Open the rater window on an A/B test folder for a rater (as `abtest run`)."""
        from core.abtest import AbTest, RaterSession
        from core.errors import VisemeLabError
        answer = self.ctx.prompts.abtest_rater(self)
        if answer is None:
            return None
        folder, rater = answer
        try:
            test = AbTest.open(folder)
            session = RaterSession(test.folder, test.design, rater)
            test.check_stimuli(session.order)
        except VisemeLabError as exc:
            self.ctx.prompts.error(self, "VisemeLab", str(exc))
            return None
        if session.finished:
            self.ctx.prompts.error(self, "VisemeLab",
                                   f"{rater} has answered every trial of {folder}: the test is "
                                   "finished for this rater")
            return None
        from app.abtest_window import RaterWindow
        self.rater_window = RaterWindow(test, session)
        self.rater_window.show()
        return self.rater_window

    def relink_media(self) -> None:
        if self.ctx.project is not None:
            still = self.ctx.relink_missing_media()
            if not still:
                self.ctx.status("all media found")

    def open_recording(self, rec_id: str) -> None:
        self.ctx.session.set_recording(rec_id)
        ws = self.tabs.currentWidget()
        if ws is not None and hasattr(ws, "view"):
            ws.view.setFocus()

    def set_workspace(self, name: str) -> QWidget:
        ws = self.workspaces[name]
        self.tabs.setCurrentWidget(ws)
        return ws

    def _tab_changed(self, index: int) -> None:
        current = self.tabs.widget(index)
        for name, menu in self.workspace_menus.items() if hasattr(self, "workspace_menus") else ():
            menu.menuAction().setVisible(self.workspaces[name] is current)

    def _recording_info_changed(self, rec_id: str | None = None) -> None:
        """Keep the recording panel true: its corrections, transcript or media changed."""
        if rec_id in (None, self.ctx.session.rec_id) and self.ctx.session.rec_id:
            self._show_recording_info(self.ctx.session.rec_id)

    def _show_recording_info(self, rec_id: str) -> None:
        s = self.ctx.session
        rec = s.recording
        if rec is None:
            self.rec_info.setText("")
            return
        size = f"{rec.frame_size[0]}×{rec.frame_size[1]}" if rec.frame_size else "?"
        rows = [("recording", rec.id), ("transcript", rec.transcript or "—"),
                ("duration", f"{rec.duration:.2f} s" if rec.duration else "—"),
                ("video", f"{size} @ {rec.fps:g} fps"), ("file", rec.video or "—"),
                ("source", rec.source or "—")]
        if s.media_error:
            rows.append(("status", f"<span style='color:#ff9f43'>{s.media_error}</span>"))
        if self.ctx.project is not None:
            n = len(self.ctx.project.corrections(rec.id))
            rows.append(("corrections", f"{n} logged"))
        self.rec_info.setText("<table cellspacing=2>" + "".join(
            f"<tr><td style='color:#8a8f98'>{k}&nbsp;</td><td>{v}</td></tr>" for k, v in rows)
            + "</table>")

    # ---- recordings list ----------------------------------------------------------------------
    def _invalidate_all(self, *_a) -> None:
        self._invalidate(None)

    def _invalidate_markers(self, rec_id: str, _frames=None) -> None:
        self._invalidate(rec_id)

    def _invalidate(self, rec_id: str | None) -> None:
        if rec_id is None:
            self._rows_cache.clear()
        else:
            self._rows_cache.pop(rec_id, None)
        self._refresh_timer.start(0)

    def refresh_recordings(self) -> None:
        p = self.ctx.project
        rows = recording_rows(p, self._rows_cache) if p is not None else []
        self.recordings.set_rows(rows, current=self.ctx.session.rec_id)

    # ---- long jobs ----------------------------------------------------------------------------
    def import_corpus(self) -> None:
        if self.ctx.runner.busy:
            return
        if self.ctx.project is None:
            path = self.ctx.prompts.new_project_path(self)
            if path is None or not self._guard(self.ctx.new_project, path):
                return
        folder = self.ctx.prompts.corpus_folder(self)
        if folder is None:
            return

        def read(job):
            from core.importers.corpus import read_corpus
            return read_corpus(folder, strict=False, job=job)

        def confirm(preview) -> None:
            if not self.ctx.prompts.confirm_import(self, folder, preview):
                QTimer.singleShot(0, self, lambda: self.ctx.status(  # after "Reading …: finished"
                    "import cancelled; the project is unchanged"))
                return
            project = self.ctx.project
            there = {r.id for r in project.recordings()} if project is not None else set()
            clash = [u.recording.id for u in preview.utterances if u.recording.id in there]
            if clash and not self.ctx.prompts.confirm(
                    self, "Replace recordings?",
                    f"{len(clash)} recording(s) of this folder are already in the project "
                    f"({', '.join(clash[:6])}{' …' if len(clash) > 6 else ''}).\n\nReplace "
                    "them? Their markers, corrections, alignments and features in the project "
                    "are replaced by the folder's (Undo does not bring them back, and the undo "
                    "history is cleared)."):
                QTimer.singleShot(0, self, lambda: self.ctx.status(  # after "Reading …: finished"
                    "import cancelled; the project is unchanged"))
                return
            from core.project_ops import import_corpus
            from core.tracking.method import set_corpus_method

            def do_import(p, job):
                rep = import_corpus(p, folder, job=job, replace_existing=bool(clash))
                set_corpus_method(p, folder)     # markers | markerless, from corpus.json
                return rep
            self.ctx.run_replacing(f"Importing {Path(folder).name}", do_import,
                                   on_done=lambda rep: self.ctx.status(f"imported {folder}"),
                                   on_failed=self._job_failed,
                                   replaced=lambda rep: bool(rep.replaced))
        self.ctx.runner.run(f"Reading {Path(folder).name}", read, on_done=confirm,
                            on_failed=self._job_failed)

    def build_database(self) -> None:
        if self.ctx.project is None or self.ctx.runner.busy:
            return
        from core.project_ops import build_database
        self.ctx.run_replacing("Building the viseme database",
                               lambda p, job: build_database(p, job=job),
                               on_done=lambda rep: self.ctx.status("viseme database built"),
                               on_failed=self._job_failed)

    def _job_failed(self, outcome) -> None:
        from app.dialogs import error_text
        self.ctx.prompts.error(self, outcome.label, error_text(outcome.error, outcome.trace))

    def _set_job_widgets(self, visible: bool) -> None:
        for w in (self.progress, self.cancel_button, self.job_label):
            w.setVisible(visible)

    def _job_started(self, label: str) -> None:
        fm = self.job_label.fontMetrics()
        self.job_label.setText(fm.elidedText(label, Qt.TextElideMode.ElideMiddle, JOB_LABEL_WIDTH))
        self.job_label.setToolTip(label)
        self.progress.setRange(0, 0)
        self._set_job_widgets(True)
        self.cancel_button.setEnabled(True)

    def _job_progress(self, done: int, total: int, message: str) -> None:
        if total > 0:
            self.progress.setRange(0, total)
            self.progress.setValue(min(done, total))
        if message:   # one line: the message is shortened to fit the bar, whole in the tooltip
            fm = self.progress.fontMetrics()
            room = self.progress.width() - 16 - fm.horizontalAdvance("100%  ")
            short = fm.elidedText(message.replace("%", " pc"), Qt.TextElideMode.ElideRight, room)
            self.progress.setFormat(f"%p%  {short}")
            self.progress.setToolTip(message)

    def _job_finished(self, outcome) -> None:
        self._set_job_widgets(False)
        self.progress.setFormat("%p%")
        text = {"done": "finished", "cancelled": "cancelled — nothing was changed",
                "failed": "failed"}[outcome.kind]
        self.ctx.status(f"{outcome.label}: {text}")

    def _show_status(self, text: str, timeout: int) -> None:
        self.statusBar().showMessage(text, timeout)

    def toggle_help(self) -> None:
        self.help.toggle()
