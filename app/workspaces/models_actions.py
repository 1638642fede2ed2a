"""The models workspace's actions: build the database, train, evaluate, rename, delete, open a
leaf member. A mixin of `ModelsWorkspace`, kept apart so each module stays small.

Long work goes to the worker runner (one job at a time, with progress and cancel in the status
bar); what it returns is applied on the GUI thread, a trained model as an undoable command.
"""
from __future__ import annotations

from app.commands.models import AddModel, DeleteModel, RenameModel, check_new_name, unique_name
from app.workspaces import models_jobs as mj
from core.errors import BadInput
from widgets.metrics_table import fmt


class ModelsActions:
    """Mixin: needs the widgets and state ModelsWorkspace sets up."""

    # ---- long jobs and edits ------------------------------------------------------------------
    def _can_start(self) -> bool:
        if self.ctx.project is None:
            return False
        if self.ctx.runner.busy:
            self.ctx.status(f"wait for “{self.ctx.runner.label}” to finish (or cancel it)")
            return False
        return True

    def build_database(self) -> None:
        """Rebuild the project's viseme database in the worker."""
        if not self._can_start():
            return
        from core.project_ops import build_database
        self.ctx.run_replacing("Building the viseme database",
                               lambda p, job: build_database(p, job=job),
                               on_done=lambda rep: self.ctx.status(
                                   f"viseme database: {rep.n_trivisemes} trivisemes of "
                                   f"{rep.n_utterances} utterances"),
                               on_failed=self._job_failed)

    def _suggest_name(self, *_a) -> str:
        from core.models import resolve
        alg = resolve(str(self.train_panel.algorithm.currentData()))   # best → its family
        names = {m["name"] for m in self._models}
        k = 1
        while f"{alg} {k}" in names:
            k += 1
        self.train_panel.name.setPlaceholderText(f"{alg} {k}")
        return f"{alg} {k}"

    def train(self) -> None:
        """Train with the panel's settings in the worker (again while it runs: cancel)."""
        if self._train_job is not None:
            self._train_job.cancel()
            return
        if not self._can_start():
            return
        project = self.ctx.project
        try:
            settings = self.train_panel.settings()
            name = check_new_name(project, self.train_panel.name.text() or self._suggest_name())
        except BadInput as exc:
            self.ctx.prompts.error(self.window(), "Train", str(exc))
            return

        def done(res: mj.TrainResult) -> None:
            if self.ctx.project is not project:
                return
            final = unique_name([m["name"] for m in project.models()], res.name)
            self._model_cache[final] = (res.meta["sha"], res.model)
            self._show_held_out = True        # the fit view opens on a held-out utterance
            self.ctx.undo_stack.push(AddModel(project, final, res.model_json, res.meta))
            self.train_panel.name.clear()
            self.ctx.status(f"trained {final}: test RMSE "
                            f"{fmt(res.meta['test']['summary'].get('rmse'))}")
        self._train_job = self.ctx.runner.run(
            f"Training {settings.algorithm} “{name}”",
            lambda job: mj.train_job(project, name, settings, job), on_done=done,
            on_failed=self._job_failed)
        self.train_panel.set_running(True)
        self._update_enabled()

    def delete_model(self, name: str) -> None:
        if not name or self.ctx.project is None:
            return
        try:
            self.ctx.undo_stack.push(DeleteModel(self.ctx.project, name))
        except BadInput as exc:
            self.ctx.status(str(exc))
            return
        self.ctx.status(f"deleted {name} (Ctrl+Z brings it back)")

    def rename_model(self, old: str, new: str) -> None:
        if self.ctx.project is None:
            return
        try:
            cmd = RenameModel(self.ctx.project, old, new)
        except BadInput as exc:
            self.ctx.prompts.error(self.window(), "Rename model", str(exc))
            return
        if old in self._model_cache:                     # same JSON under another name
            self._model_cache[cmd.new] = self._model_cache[old]
        self.ctx.undo_stack.push(cmd)

    def _job_failed(self, outcome) -> None:
        from app.dialogs import error_text
        self.ctx.prompts.error(self.window(), outcome.label,
                               error_text(outcome.error, outcome.trace))

    def _update_enabled(self, *_a) -> None:
        busy = self.ctx.runner.busy
        if not busy and self._train_job is not None:
            self._train_job = None
            self.train_panel.set_running(False)
        has_p = self.ctx.project is not None
        for w in (self.db_panel.build, self.act_build):
            w.setEnabled(has_p and not busy)
        ours = self._train_job is not None
        for w in (self.train_panel.train, self.act_train):
            w.setEnabled(has_p and (ours or (not busy and bool(self._utt_ids))))
        for w in (self.eval_panel.evaluate, self.act_eval):
            w.setEnabled(has_p and not busy and self.model is not None)
        for w in (self.models_panel.delete, self.models_panel.rename, self.act_delete,
                  self.act_rename):
            w.setEnabled(bool(self.current_model))

    def evaluate(self) -> None:
        """Score the selected model on the chosen list, in the worker."""
        if self.model is None or not self._can_start():
            return
        subset = self.eval_panel.subset_key
        project, name, model, meta = self.ctx.project, self.current_model, self.model, self.meta

        def done(result: dict) -> None:
            if self.ctx.project is project:
                project.save_evaluation(mj.evaluation_key(name, subset), result)
                self._evaluations[mj.evaluation_key(name, subset)] = result
                if self.current_model == name:
                    self._show_evaluation()
        self.ctx.runner.run(f"Evaluating {name} on the {dict(mj.SUBSETS)[subset]}",
                            lambda job: mj.evaluate_job(project, name, model, meta, subset, job),
                            on_done=done, on_failed=self._job_failed)

    def open_member(self, utt: str, index: int) -> None:
        """Open a leaf member's recording at its centre phone in the tracking workspace."""
        p = self.ctx.project
        if p is None or utt not in {r.id for r in p.recordings()}:
            self.ctx.status(f"{utt} is no longer in the project")
            return
        t = self._db_index.get((utt, int(index)))
        s = self.ctx.session
        s.set_recording(utt)
        if t is not None:
            s.set_frame(int(round(t.times[1] * s.fps)))
        win = self.ctx.window
        if win is not None and "tracking" in getattr(win, "workspaces", {}):
            win.set_workspace("tracking")
