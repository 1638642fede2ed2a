"""What the analysis workspace computes (no Qt): one job reads the project and runs core.analysis."""
from __future__ import annotations

from core.synthesis import DEFAULT_BETA
from dataclasses import dataclass, field
from typing import Literal

from core.analysis import (MEASURED, difference, difference_plot, ensemble, ensemble_plot,
                           make_selection)
from core.analysis.models import model_from_json
from core.analysis.scores import closure_report, lag_report, phone_error_table
from core.errors import BadInput
from core.jobs import Job
from core.plots import PlotData


@dataclass
class AnalysisRequest:
    """The pickers' state: what to collect and which stored models to compare."""

    channel: str
    phone: str = ""
    context: str = ""
    attribute: str = ""
    margin: float = 0.25
    velocity: bool = False
    models: tuple[str, ...] = ()
    what: Literal["all", "ensemble"] = "all"


@dataclass
class AnalysisResult:
    """Everything the workspace shows; messages say why a part is missing."""

    request: AnalysisRequest
    ensemble: object = None
    ensemble_plot: PlotData | None = None
    difference_plot: PlotData | None = None
    errors: list | None = None
    closure: object = None
    lags: list | None = None
    utterances: list | None = None           # what was read, so the next run can reuse it
    messages: dict[str, str] = field(default_factory=dict)   # part → why it is not there


def _sub(job: Job, lo: float, hi: float, label: str) -> Job:
    def progress(done: int, total: int, msg: str) -> None:
        frac = lo + (hi - lo) * (done / total if total else 0.0)
        job.step(int(frac * 1000), 1000, f"{label}{msg}")
    return Job(progress=progress, cancel_event=job.cancel_event)


def load_models(project, names) -> list[tuple[str, object]]:
    """(name, predictor) of the named stored models."""
    return [(n, model_from_json(project.load_model(n), n)) for n in names]


def load_utterances(project, job: Job) -> list:
    recs = project.recordings()
    out = []
    for k, r in enumerate(recs):
        job.step(k, len(recs), f"loading {r.id}")
        out.append(project.utterance(r.id))
    return out


def analysis_job(project, req: AnalysisRequest, job: Job, utterances=None) -> AnalysisResult:
    """Ensemble (+ differences) of the request; with what="all" also errors, closure and lag."""
    sel = make_selection(req.phone or None, req.context or None, req.attribute or None)
    models = load_models(project, req.models)
    utts = utterances if utterances is not None else load_utterances(project, _sub(job, 0, 0.2,
                                                                                   ""))
    res = AnalysisResult(req, utterances=utts)
    ens = ensemble(utts, req.channel, sel, models, context=req.margin,
                   quantity="velocity" if req.velocity else "value",
                   beta=DEFAULT_BETA, job=_sub(job, 0.2, 0.4, ""))
    res.ensemble, res.ensemble_plot = ens, ensemble_plot(ens)
    labels = [n for n, _ in models]
    diffs = [difference(ens, m, MEASURED) for m in labels]
    if len(labels) >= 2:
        diffs.append(difference(ens, labels[1], labels[0]))
    if diffs:
        res.difference_plot = difference_plot(ens, diffs)
    else:
        res.messages["difference"] = "Tick a model to see synthesised − measured"
    if req.what == "all":
        if not models:
            for part in ("errors", "closure", "lag"):
                res.messages[part] = "Tick at least one model"
        else:
            cache: dict = {}                 # each utterance synthesised once per model
            for part, lo, hi, fn in (
                    ("errors", 0.4, 0.6, lambda j: phone_error_table(utts, models, req.channel,
                                                                      job=j, cache=cache)),
                    ("closure", 0.6, 0.75, lambda j: closure_report(utts, models, job=j,
                                                                    cache=cache)),
                    ("lag", 0.75, 1.0, lambda j: lag_report(utts, models, job=j,
                                                            cache=cache))):
                try:
                    setattr(res, {"errors": "errors", "closure": "closure", "lag": "lags"}[part],
                            fn(_sub(job, lo, hi, f"{part}: ")))
                except BadInput as exc:
                    res.messages[part] = str(exc)
    job.step(1000, 1000, f"{len(ens.tokens)} tokens")
    return res
