"""Rebuilding stale results (no Qt): the database, then every stale model with its stored settings."""
from __future__ import annotations

from app.workspaces.models_jobs import TrainResult, TrainSettings, sub_job, train_job
from core.errors import BadInput
from core.jobs import Job

TREE_ALGORITHMS = ("md-cart", "km-cart", "ss-cart")


def settings_from_meta(meta: dict) -> TrainSettings:
    """The training settings a stored model was made with (defaults where it did not say)."""
    from core.models import FAMILIES, make_params
    from core.synthesis import DEFAULT_BETA
    alg = str(meta.get("algorithm", ""))
    if alg not in FAMILIES:
        raise BadInput(f"cannot retrain a model of algorithm {alg or '(unknown)'!r} here")
    params = meta.get("params") or {}
    split = meta.get("split") or {}
    return TrainSettings(algorithm=alg, params=make_params(alg, **params),
                         test_fraction=float(split.get("test_fraction", 0.1)),
                         split_seed=int(split.get("seed", 0)),
                         beta=float(meta.get("beta", DEFAULT_BETA)))


def retrain_job(project, names: list[str], job: Job) -> tuple[list[TrainResult], list[str]]:
    """Retrain each named model on the current database with its own settings.

    Returns (results, skipped messages); models that cannot be retrained are skipped, not fatal.
    """
    metas = {m["name"]: m["meta"] for m in project.models()}
    results, skipped = [], []
    for k, name in enumerate(names):
        if name not in metas:
            continue
        try:
            settings = settings_from_meta(metas[name])
        except (BadInput, TypeError) as exc:
            skipped.append(f"{name}: {exc}")
            continue
        lo, hi = k / len(names), (k + 1) / len(names)
        results.append(train_job(project, name, settings, sub_job(job, lo, hi, f"{name}: ")))
    job.step(1000, 1000, "retrained")
    return results, skipped
