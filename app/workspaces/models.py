"""Models workspace: build the viseme database, train trees, evaluate, inspect fits and trees.

Long work (building, training + testing, evaluating) runs in the worker; a trained model is
stored through an undoable command. The fit view, the metrics table and the tree browser only
show what this workspace reads from the store, and redraw when the store says it changed.
"""
from __future__ import annotations

from PySide6.QtCore import QCoreApplication, Qt, QTimer
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QGroupBox, QScrollArea, QSplitter, QVBoxLayout, QWidget

from app.workspaces import models_jobs as mj
from app.workspaces.models_actions import ModelsActions
from app.workspaces.models_loader import ModelLoader
from app.workspaces.stale_watch import StaleWatcher
from app.workspaces.models_panels import (STYLE, DatabasePanel, EvaluationPanel, FitPanel,
                                          ModelsPanel, TrainPanel, model_rows)
from core.errors import BadInput
from core.synthesis import DEFAULT_BETA
from widgets.actions import make_action
from widgets.importance_view import ImportanceView
from widgets.stale_banner import StaleBanner
from widgets.tree_browser import MemberRow, TreeBrowser
from widgets.palette import MUTED

SHORTCUTS = [
    ("↑ / ↓", "previous / next utterance (fit view)"), ("← / →", "previous / next channel"),
    ("Shift+← / Shift+→", "cursor to the previous / next phone; the tree shows its leaf"),
    ("PgUp / PgDn", "previous / next stored model"), ("F", "whole utterance"),
    ("Ctrl+T", "train (again: cancel)"), ("Ctrl+E", "evaluate the model"),
    ("F2 / Del", "rename / delete the selected model (undoable)"),
    ("click a red viseme", "show its leaf in the tree"), ("Enter on a member", "open it in Tracking"),
]


class ModelsWorkspace(QWidget, ModelsActions):
    """Database → training → evaluation → fit and tree inspection, on the open project."""

    title = "Models"

    def __init__(self, ctx, parent: QWidget | None = None):
        super().__init__(parent)
        self.ctx = ctx
        self.current_model = ""          # name of the selected stored model
        self.model = None                # its core.trees.Model
        self.meta: dict = {}             # its stored metadata (settings, split, test scores)
        self.utterance = ""              # utterance and channel in the fit view
        self.channel = ""
        self.fit_data = None             # the FitPlotData shown
        self._models: list[dict] = []
        self._evaluations: dict[str, dict] = {}                  # stored name → result
        self._model_cache: dict[str, tuple[str, object]] = {}   # name → (sha, Model)
        self._utts: dict[str, object] = {}                       # id → Utterance
        self._db = None
        self._db_index: dict[tuple[str, int], object] = {}       # (utt, centre) → Triviseme
        self._utt_ids: list[str] = []                             # utterances in the database
        self._dirty = True               # reload from the store when next shown
        self._stale = False              # redraw the fit and tree when next shown
        self._train_job = None           # the Job of our training run, while it runs
        self._show_held_out = False      # a new model: open the fit view on a held-out utterance
        self.loader = ModelLoader(self)
        self.loader.sigLoaded.connect(self._model_loaded)
        self._build_widgets()
        self._build_actions()
        ctx.sigProjectChanged.connect(self._on_project)
        ctx.sigDatabaseChanged.connect(self._on_database)
        ctx.sigModelsChanged.connect(self._on_models)
        ctx.sigAlignmentChanged.connect(self._on_utterance_data)
        ctx.sigFeaturesChanged.connect(self._on_utterance_data)
        ctx.runner.sigBusyChanged.connect(self._update_enabled)
        ctx.session.sigRecordingChanged.connect(self._follow_session)
        self.stale = StaleWatcher(ctx, self.stale_banner, self)
        self._on_project()

    # ---- layout -------------------------------------------------------------------------------
    def _build_widgets(self) -> None:
        self.setStyleSheet(STYLE)
        self.db_panel = DatabasePanel()
        self.train_panel = TrainPanel()
        self.models_panel = ModelsPanel()
        self.models_table = self.models_panel.table
        side = QWidget()
        sl = QVBoxLayout(side)
        sl.setContentsMargins(0, 0, 4, 0)
        sl.addWidget(self.db_panel)
        sl.addWidget(self.train_panel)
        sl.addWidget(self.models_panel, 1)
        scroll = QScrollArea()
        scroll.setWidget(side)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        natural = side.minimumSizeHint().width() + scroll.verticalScrollBar().sizeHint().width()
        scroll.setMinimumWidth(150)             # small windows scroll sideways instead
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAsNeeded)
        self.fit_panel = FitPanel()
        self.fit = self.fit_panel.fit
        self.eval_panel = EvaluationPanel()
        self.metrics = self.eval_panel.metrics
        self.tree_browser = TreeBrowser()
        self.importance = ImportanceView()
        self.importance.hide()
        tree_box = QGroupBox("Tree")
        self.tree_box = tree_box
        tl = QVBoxLayout(tree_box)
        tl.addWidget(self.tree_browser)
        tl.addWidget(self.importance)
        for w in (self.eval_panel, tree_box):
            w.setMinimumWidth(120)
        bottom = QSplitter(Qt.Orientation.Horizontal)
        bottom.addWidget(self.eval_panel)
        bottom.addWidget(tree_box)
        bottom.setSizes([390, 470])
        right = QSplitter(Qt.Orientation.Vertical)
        right.addWidget(self.fit_panel)
        right.addWidget(bottom)
        right.setStretchFactor(0, 1)
        right.setSizes([480, 420])
        self.splitter = right
        main = QSplitter(Qt.Orientation.Horizontal)
        main.addWidget(scroll)
        main.addWidget(right)
        main.setStretchFactor(1, 1)
        main.setSizes([natural + 2, 1000])
        lay = QVBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 4)
        self.stale_banner = StaleBanner()          # stale database / models, one Rebuild button
        lay.addWidget(self.stale_banner)
        lay.addWidget(main)

        self.db_panel.build.clicked.connect(self.build_database)
        self.train_panel.train.clicked.connect(self.train)
        self.train_panel.algorithm.currentIndexChanged.connect(self._suggest_name)
        self.models_table.sigModelSelected.connect(self.select_model)
        self.models_table.sigRenameRequested.connect(self.rename_model)
        self.models_table.sigDeleteRequested.connect(self.delete_model)
        self.models_panel.delete.clicked.connect(lambda: self.delete_model(self.current_model))
        self.fit_panel.sigUtteranceChanged.connect(self.set_utterance)
        self.fit_panel.sigChannelChanged.connect(self.set_channel)
        self.eval_panel.subset.currentIndexChanged.connect(lambda _i: self._show_evaluation())
        self.eval_panel.evaluate.clicked.connect(self.evaluate)
        self.fit.sigPieceClicked.connect(self._piece_clicked)
        self.fit.sigTimeChanged.connect(self._cursor_moved)
        self.tree_browser.sigLeafSelected.connect(self._leaf_selected)
        self.tree_browser.sigMemberActivated.connect(self.open_member)
        self.tree_browser.sigFindRequested.connect(self.find_leaf)

    def _action(self, text: str, slot, keys=()) -> QAction:
        return make_action(self, text, slot, keys)

    def _build_actions(self) -> None:
        self.act_prev_model = self._action("Previous model", lambda: self.step_model(-1),
                                           ["PgUp"])
        self.act_next_model = self._action("Next model", lambda: self.step_model(1), ["PgDown"])
        self.act_train = self._action("Train / cancel training", self.train, ["Ctrl+T"])
        self.act_eval = self._action("Evaluate model", self.evaluate, ["Ctrl+E"])
        self.act_build = self._action("Build viseme database", self.build_database)
        self.act_delete = self._action("Delete model", lambda: self.delete_model(
            self.current_model))
        self.act_rename = self._action("Rename model", self.models_panel.edit_name)

    def menu_actions(self) -> list[QAction | None]:
        return [self.act_build, None, self.act_train, self.act_eval, None, self.act_rename,
                self.act_delete, None, self.act_prev_model, self.act_next_model, None,
                *self.fit_panel.actions_]

    def shortcut_help(self) -> list[tuple[str, str]]:
        return list(SHORTCUTS)

    # ---- workspace API ------------------------------------------------------------------------
    def set_recording(self, rec_id: str) -> None:
        """Show utterance `rec_id` in the fit view (if it is in the database); the recordings
        list highlights it, as every workspace's current recording."""
        self._ensure_loaded()
        self.ctx.session.set_recording(rec_id)
        if rec_id in self._utt_ids:
            self.set_utterance(rec_id)
        else:
            self.ctx.status(f"{rec_id} is not in the viseme database")

    def set_frame(self, n: int) -> None:
        """Put the fit view's cursor at frame `n` of its utterance."""
        p = self.ctx.project
        rec = p.recording(self.utterance) if p is not None and self.utterance else None
        t = int(n) / (rec.fps if rec is not None and rec.fps else 25.0)
        self.fit.set_time(t)
        self._cursor_moved(t)

    # ---- loading from the store ---------------------------------------------------------------
    def showEvent(self, event) -> None:
        super().showEvent(event)
        if self._dirty:
            QTimer.singleShot(0, self._ensure_loaded)
        elif self._stale:
            self._redraw()
        self.fit.setFocus()

    def _redraw(self) -> None:
        """Rebuild the tree and the fit plot; while hidden, only note that they are due."""
        if not self.isVisible():
            self._stale = True
            return
        self._stale = False
        self._update_tree()
        self._update_fit()

    def _ensure_loaded(self) -> None:
        if self._dirty:
            self._dirty = False
            self._reload_database()
            self._reload_models(force=True)

    def _on_project(self) -> None:
        self._model_cache.clear()
        self._utts.clear()
        self._db, self._db_index, self._utt_ids, self._models = None, {}, [], []
        self.current_model, self.model, self.meta, self.utterance = "", None, {}, ""
        self._dirty = True
        if self.isVisible() or self.ctx.project is None:
            self._ensure_loaded()
        self._update_enabled()

    def _on_database(self) -> None:
        self._dirty = True
        if self.isVisible():
            self._ensure_loaded()

    def _on_models(self) -> None:
        if not self._dirty:
            self._reload_models()
        elif self.isVisible():
            self._ensure_loaded()

    def _on_utterance_data(self, rec_id: str) -> None:
        self._utts.pop(rec_id, None)
        if rec_id == self.utterance and not self._dirty:
            self._redraw()

    def _reload_database(self) -> None:
        p = self.ctx.project
        self._db = p.load_viseme_db() if p is not None else None
        self._db_index = {}
        if self._db is None or len(self._db) == 0:
            self._utt_ids = []
            self.db_panel.show_summary(None, len(p.recordings()) if p is not None else 0)
        else:
            self._utt_ids = self._db.utterance_ids()
            self.db_panel.show_summary(mj.database_summary(self._db, p.viseme_db_report()))

    def _reload_models(self, force: bool = False) -> None:
        p = self.ctx.project
        before = {m["name"] for m in self._models}
        models = p.models() if p is not None else []
        models.sort(key=lambda m: (str(m["meta"].get("trained_at") or m["created"]), m["name"]))
        self._models = models
        self._evaluations = {e["name"]: e["result"] for e in p.evaluations()} if p else {}
        names = [m["name"] for m in models]
        appeared = [n for n in names if n not in before]
        # a model that just appeared (trained, restored, renamed) becomes the selected one
        want = appeared[-1] if appeared else (
            self.current_model if self.current_model in names else (names[-1] if names else ""))
        self.models_table.set_rows(model_rows(models), want)
        self.models_panel.count.setText(f"{len(names)} model(s)" if names else "none yet")
        self._suggest_name()
        self.select_model(want, force=force or want != self.current_model or self.model is None)

    def stop(self) -> None:
        """Let a model still being parsed finish (the window is closing)."""
        self.loader.wait()

    def settle(self) -> None:
        """Finish loading what is shown (for a screenshot): the store, then the model."""
        self._ensure_loaded()
        self.loader.wait()
        QCoreApplication.processEvents()       # deliver the loaded model

    def show_model_file(self, path) -> None:
        """Show a model read from a file, not stored in the project (`gui --model M.json`):
        fit view and tree; utterances it was not trained on count as held-out."""
        from pathlib import Path

        from core.trees import Model
        model = Model.load(path)               # ModelError names the file and what is wrong
        self._ensure_loaded()
        trained_on = [str(u) for u in (model.training or {}).get("utterances", [])]
        self.current_model = Path(path).name
        self.model = model
        self.meta = {"channels": list(model.channels),
                     "split": {"train": trained_on,
                               "test": [u for u in self._utt_ids if u not in set(trained_on)]}}
        self.models_table.blockSignals(True)
        self.models_table.clearSelection()
        self.models_table.blockSignals(False)
        self._show_held_out = True
        self._apply_model()

    # ---- model selection ----------------------------------------------------------------------
    def select_model(self, name: str, force: bool = True) -> None:
        """Make stored model `name` the one the fit view, evaluation and tree show.

        A model not parsed yet is loaded in the background; the views follow when it arrives.
        """
        if name == self.current_model and not force:
            return
        self.current_model = name
        self.meta = next((m["meta"] for m in self._models if m["name"] == name), {})
        sha = str(self.meta.get("sha", ""))
        hit = self._model_cache.get(name)
        self.model = hit[1] if hit is not None and sha and hit[0] == sha else None
        if name and self.model is None and self.ctx.project is not None:
            self.loader.load(self.ctx.project, name, sha)
        if self.models_table.current_name() != name:
            self.models_table.blockSignals(True)
            self.models_table.select(name)
            self.models_table.blockSignals(False)
        self._apply_model()

    def _model_loaded(self, name: str, sha: str, model, error: str) -> None:
        if model is None:
            if name == self.current_model:
                self.ctx.status(f"cannot load model {name}: {error}", 0)
                self._redraw()
            return
        self._model_cache[name] = (sha, model)
        if name == self.current_model and self.model is None \
                and sha == str(self.meta.get("sha", "")):
            self.model = model
            self._apply_model()

    def _apply_model(self) -> None:
        """Point the channel box, utterance list, evaluation, tree and fit at the model."""
        chans = self._channels()
        if self.channel not in chans:
            self.channel = chans[0] if chans else ""
        self.fit_panel.set_channels(chans, self.channel)
        self._fill_utterances()
        self._show_evaluation()
        self._redraw()
        self._update_enabled()

    def step_model(self, delta: int) -> None:
        names = self.models_table.names
        if names:
            k = names.index(self.current_model) if self.current_model in names else -1
            self.models_table.select(names[max(0, min(len(names) - 1, k + delta))])

    def _fill_utterances(self) -> None:
        """Held-out utterances first, each with its test RMSE on the current channel."""
        items = mj.utterance_items(self._utt_ids, self.meta, self.channel)
        ids = [u for u, _label in items]
        held = set((self.meta.get("split") or {}).get("test", []))
        if self._show_held_out and self.meta.get("split"):
            self._show_held_out = False
            if self.utterance not in held and held & set(ids):
                self.utterance = ids[0]            # held-out utterances come first
        if self.utterance not in ids:
            self.utterance = ids[0] if ids else ""
        self.fit_panel.set_utterances(items, self.utterance)

    # ---- fit view -----------------------------------------------------------------------------
    def set_utterance(self, uid: str) -> None:
        if uid != self.utterance and uid in self._utt_ids:
            self.utterance = uid
            self.fit_panel.select(self.fit_panel.utterances, uid)
            if self.isVisible():
                self._update_fit()
            else:
                self._stale = True

    def _channels(self) -> list[str]:
        """The selected model's channels (from its metadata while it is still loading)."""
        if self.model is not None:
            return list(self.model.channels)
        return [str(c) for c in self.meta.get("channels", [])]

    def set_channel(self, channel: str) -> None:
        if channel != self.channel and channel in self._channels():
            self.channel = channel
            self.fit_panel.select(self.fit_panel.channels, channel)
            self._fill_utterances()
            self._redraw()

    def _follow_session(self, rec_id: str) -> None:
        if rec_id and not self._dirty:
            self.set_utterance(rec_id)

    def _utterance_data(self, uid: str):
        u = self._utts.get(uid)
        if u is None:
            u = self._utts[uid] = self.ctx.project.utterance(uid)
        return u

    def _update_fit(self) -> None:
        from core.plots import fit_plot_data
        self.fit_data, msg, tag = None, "", ""
        if self.ctx.project is None:
            msg = "Open a project (File ▸ Open, Ctrl+O)"
        elif not self._utt_ids:
            msg = "No viseme database yet: press “Build database”"
        elif self.model is None and self.current_model and self.loader.busy:
            msg = f"Loading model “{self.current_model}” …"
        elif self.model is None:
            msg = ("No model selected: train one (Ctrl+T) or pick one from the list"
                   if not self.current_model else f"Model “{self.current_model}” did not load")
        elif not self.utterance or not self.channel:
            msg = "Pick an utterance and a channel"
        else:
            try:
                self.fit_data = fit_plot_data(self.model, self._utterance_data(self.utterance),
                                              self.channel,
                                              beta=float(self.meta.get("beta", DEFAULT_BETA)),
                                              model_label=self.current_model)
            except BadInput as exc:
                msg = str(exc)
            held = self.utterance in (self.meta.get("split") or {}).get("test", [])
            tag = (f" <span style='color:{'#ffd166' if held else MUTED}'>"
                   f"{'held-out' if held else 'training'}</span>")
        self.fit.set_data(self.fit_data, msg)
        if self.fit_data is not None:
            self._cursor_moved(self.fit.time)
        self.fit_panel.title.setText(f"<b>Fit</b>  {self.current_model}"
                                     + (f"  ·{tag}" if self.fit_data is not None else ""))

    def _piece_clicked(self, k: int) -> None:
        """A viseme in the fit view was clicked: show the leaf it came from."""
        if self.fit_data is not None and 0 <= k < len(self.fit_data.pieces):
            self._show_leaf_of(self.fit_data.pieces[k].triphone)

    def _cursor_moved(self, t: float) -> None:
        """The tree follows the cursor: the leaf of the viseme centred on the phone under it."""
        k = self.fit.phone_at(t)
        if self.fit_data is not None and 0 <= k < len(self.fit_data.pieces):
            self.fit.highlight_piece(k)
            self._show_leaf_of(self.fit_data.pieces[k].triphone, quiet=True)

    # ---- tree browser -------------------------------------------------------------------------
    def _update_tree(self) -> None:
        """The tree of the channel, or for a forest what it relies on (importances)."""
        forest = self.model is not None and not hasattr(self.model, "trees")
        self.tree_browser.setVisible(not forest)
        self.importance.setVisible(forest)
        self.tree_box.setTitle("What the model uses" if forest else "Tree")
        if forest:
            from core.models import label
            if hasattr(self.model, "importance_groups"):
                self.importance.set_importances(self.model.importance_groups(),
                                                self.model.importance_attributes(),
                                                label(self.model.algorithm))
            else:
                self.importance.set_importances([], [], message=(
                    f"{label(self.model.algorithm)}: no tree to browse"))
        elif self.model is None or self.channel not in self.model.channels:
            self.tree_browser.set_tree(None, (), message="loading the model …"
                                       if self.current_model and self.loader.busy else "")
        else:
            self.tree_browser.set_tree(self.model.tree(self.channel), self.model.questions)

    def _leaf_selected(self, node: int) -> None:
        if node < 0 or self.model is None or not hasattr(self.model, "trees"):
            self.tree_browser.set_members([])
            return
        if not self._db_index and self._db is not None:
            self._db_index = {(t.utterance, int(t.index)): t for t in self._db.items}
        rows = []
        for utt, idx in self.model.tree(self.channel).nodes[node].members:
            t = self._db_index.get((utt, int(idx)))
            rows.append(MemberRow(utt, int(idx), None if t is None else t.triphone,
                                  None if t is None else t.times[1],
                                  None if t is None else t.times[2]))
        self.tree_browser.set_members(rows)

    def _show_leaf_of(self, triphone: tuple[str, str, str], quiet: bool = False) -> None:
        if not hasattr(self.model, "leaves_for"):   # a forest or baseline: no leaves
            return
        c = list(self.model.channels).index(self.channel)
        leaf = self.model.leaves_for([triphone])[0][c]
        self.tree_browser.select_node(leaf.node)
        if quiet:
            return
        left, centre, right = triphone
        self.ctx.status(f"{left}-{centre}+{right} → leaf {leaf.node} of {self.channel} "
                        f"({leaf.count} trivisemes)")

    def find_leaf(self, text: str) -> None:
        """Select the leaf the triphone `l-c+r` (or a lone phone) reaches."""
        if self.model is None or not hasattr(self.model, "leaves_for"):
            return
        try:
            self._show_leaf_of(mj.parse_triphone(text))
        except BadInput as exc:
            self.ctx.status(str(exc))

    # ---- evaluation ---------------------------------------------------------------------------
    def _stored_evaluation(self, subset: str) -> dict | None:
        """The newest evaluation of this very model (same JSON) on `subset`, if any."""
        res = self._evaluations.get(mj.evaluation_key(self.current_model, subset))
        if res is not None and res.get("sha") == self.meta.get("sha"):
            return res
        return self.meta.get("test") if subset == "test" else None

    def _show_evaluation(self) -> None:
        has = bool(self.current_model) and self.ctx.project is not None
        self.eval_panel.show_result(
            self._stored_evaluation(self.eval_panel.subset_key) if has else None, has)
