"""Every model family behind one API: the registry, `train_model`, `save_model`, `load_model`.

- `ALGORITHMS` / `NAMES` / `resolve` / `family` (core.models.registry): what `--algorithm`
  accepts; `best` is the family the experiment suite chose (`BEST`).
- `train_model(algorithm, utterances, params=None, ...)` trains any family and records what it
  was trained on (ids, channels, per-channel statistics, `database_version` when given).
- `load_model(path)` reads any model file (tree JSON, or the checked npz array format) and
  returns a predictor that `core.evaluation.synthesise_any` and `core.synthesis.synthesise`
  take; `save_model(model, path)` writes one. Nothing executes code on load.
- `model_metadata(model)` gives the same record for every family.
"""
from __future__ import annotations

import os
from typing import Sequence

from ..errors import BadInput, ModelError
from ..jobs import Job
from ..model import Utterance, VisemeDB
from .base import channel_stats, db_values, frame_values, training_record
from .files import ARRAYS_SCHEMA, arrays_bytes, is_npz, read_arrays, read_raw, save_arrays
from .params import BaselineParams, BlendParams, EnsembleParams, NoParams
from .registry import (ALGORITHMS, BASELINES, BEST, BEST_ALIAS, FAMILIES, NAMES, NEW, THESIS,
                       Family, family, label, resolve)

__all__ = ["ALGORITHMS", "NAMES", "THESIS", "BASELINES", "NEW", "BEST", "BEST_ALIAS",
           "FAMILIES", "Family", "family", "label", "resolve", "train_model", "save_model",
           "load_model", "load_model_bytes", "model_bytes", "model_text", "load_model_text", "model_from_json", "model_metadata", "make_params",
           "channel_stats", "BaselineParams", "BlendParams", "EnsembleParams", "NoParams", "ARRAYS_SCHEMA"]


def _classes() -> dict:
    from .baseline_models import DTRModel, StaticModel
    from .blend import BlendModel
    from .trivi import TrivisemeForest
    from .window import WindowModel
    return {"window": WindowModel, "trivi-forest": TrivisemeForest, "blend": BlendModel,
            "dtr": DTRModel, "static": StaticModel}


def make_params(algorithm: str, **settings):
    """The params of a family from generic settings (min_occupancy, min_improvement, eps_rel,
    seed, n_estimators, ...), checked now, before any data is read (BadInput if out of range)."""
    return family(algorithm).make_params(**settings)


def train_model(algorithm: str, utterances: Sequence[Utterance] = (), params=None,
                channels: Sequence[str] | None = None, db: VisemeDB | None = None,
                job: Job | None = None, database_version=None):
    """Train one model of any family (`best` resolved) on the utterances (and/or their db).

    Trees and the DTR read the viseme database (built from the utterances when not given), the
    window model and the static viseme read the frames, the triviseme forest and the blend
    both.
    """
    name = resolve(algorithm)
    fam = FAMILIES[name]
    params = (params if params is not None else fam.make_params()).validate()
    if not isinstance(params, fam.params):
        raise BadInput(f"{name} takes {fam.params.__name__}, got {type(params).__name__}")
    utts = list(utterances)
    if db is None and fam.needs_db:
        from ..visemes import build_database
        db, _ = build_database(utts, tuple(channels) if channels else None)
    if db is not None and channels:
        missing = [c for c in channels if c not in db.channels]
        if missing:
            raise BadInput(f"channel(s) {missing} not in the database", where="channels",
                           hint=f"the database has {list(db.channels)}")
    if name in THESIS:
        from ..trees import train
        model = train(db, name, params, job=job, channels=channels)
        chans = tuple(model.channels)
        vals = frame_values(utts, chans) if utts else db_values(db)
        model.training.update(training_record(
            model.training.get("utterances", []), chans, "frames" if len(vals) else "database",
            vals if len(vals) else db_values(db), database_version,
            n_trivisemes=model.training.get("n_trivisemes", len(db))))
        return model
    if name == "window":
        from .window import train_window
        return train_window(utts, params, channels, job, database_version)
    if name == "trivi-forest":
        from .trivi import train_trivi
        if channels:
            db = _db_channels(db, channels)
        return train_trivi(utts, params, db, job, database_version)
    if name == "blend":
        from .blend import train_blend
        if channels:
            db = _db_channels(db, channels)
        return train_blend(utts, params, db, channels, job, database_version)
    if name == "dtr":
        from .baseline_models import train_dtr
        if channels:
            db = _db_channels(db, channels)
        job = job or Job()
        job.step(0, 1, "dtr: training")
        m = train_dtr(db, params, utts, database_version=database_version)
        job.step(1, 1, f"dtr: {len(m.channels)}/{len(m.channels)} channels trained")
        return m
    from .baseline_models import train_static
    return train_static(utts, params, channels, database_version)


def _db_channels(db: VisemeDB, channels: Sequence[str]) -> VisemeDB:
    """The database restricted to some channels, in the order given."""
    from ..model import Triviseme
    idx = [db.channels.index(c) for c in channels]
    return VisemeDB(tuple(channels), [Triviseme(t.utterance, t.index, t.left, t.centre, t.right,
                                                t.times, t.traj[idx]) for t in db.items])


def model_bytes(model) -> bytes:
    """The file content of a model: tree JSON, or the npz array format."""
    if hasattr(model, "to_json"):
        return model.to_json().encode("utf-8")
    return arrays_bytes(*model.to_file())


STORED_SCHEMA = "visemelab.stored-arrays"
"""JSON wrapper of an npz model stored in a project (the store keeps JSON text)."""


def model_text(model) -> str:
    """A model as text for a project: tree JSON as is, an npz model base64-wrapped in JSON."""
    import base64
    import json
    if hasattr(model, "to_json"):
        return model.to_json()
    return json.dumps({"schema": STORED_SCHEMA, "version": 1, "algorithm": model.algorithm,
                       "base64": base64.b64encode(model_bytes(model)).decode("ascii")})


def load_model_text(text: str, file: str | None = None):
    """A model from `model_text` output (tree JSON or a wrapped npz); ModelError otherwise."""
    import base64
    import binascii
    import json
    try:
        head = json.loads(text) if text.lstrip().startswith("{") and STORED_SCHEMA in text[:200] \
            else None
    except ValueError:
        head = None
    if isinstance(head, dict) and head.get("schema") == STORED_SCHEMA:
        try:
            raw = base64.b64decode(str(head.get("base64", "")), validate=True)
        except (binascii.Error, ValueError) as exc:
            raise ModelError(f"stored model is damaged: {exc}", file=file) from exc
        return load_model_bytes(raw, file)
    return load_model_bytes(text.encode("utf-8"), file)


model_from_json = load_model_text
"""The reader of a project's stored model text (the name core.analysis asks for)."""


def save_model(model, path: str | os.PathLike) -> None:
    """Write a model of any family atomically (trees: JSON; the others: npz arrays)."""
    if hasattr(model, "save") and hasattr(model, "to_json"):
        model.save(path)
        return
    h, arrays = model.to_file()
    save_arrays(path, h, arrays)


def load_model_bytes(raw: bytes, file: str | None = None):
    """A model from file content; ModelError (exit 2) for anything that is not a valid model."""
    if is_npz(raw):
        header, arrays = read_arrays(raw, file)
        alg = header.get("algorithm")
        cls = _classes().get(alg) if isinstance(alg, str) else None
        if cls is None:
            raise ModelError(f"unknown algorithm {alg!r} in the model header", file=file,
                             where="header.algorithm",
                             hint=f"this VisemeLab reads {', '.join(ALGORITHMS)}")
        try:
            return cls.from_file(header, arrays, file)
        except ModelError:
            raise
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            raise ModelError(f"malformed {alg} model: {exc}", file=file) from exc
    from ..trees import Model
    from ..trees.model_io import _other_kind
    kind = _other_kind(raw)
    if kind:
        raise ModelError(f"this is {kind}, not a model file", file=file,
                         hint="a model is the file written by `visemelab train`")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ModelError(f"not a model file: not UTF-8 text (bad byte at offset {exc.start})",
                         file=file) from exc
    return Model.from_json(text, file=file)


def load_model(path: str | os.PathLike):
    """Read and validate a model file of any family (the one loader)."""
    return load_model_bytes(read_raw(path), str(path))


def model_metadata(model) -> dict:
    """algorithm, label, params, channels, training ids, channel statistics and
    database_version (None when unknown) of a model of any family."""
    tr = dict(getattr(model, "training", {}) or {})
    alg = model.algorithm
    return {"algorithm": alg, "label": label(alg), "params": model.params.as_dict(),
            "channels": list(model.channels), "training_ids": list(tr.get("utterances", [])),
            "channel_stats": tr.get("channel_stats", {}),
            "database_version": tr.get("database_version"),
            "warnings": list(getattr(model, "warnings", []))}


def describe(model) -> str:
    """One line about a model: family label and what it was trained on."""
    md = model_metadata(model)
    return f"{md['label']}, trained on {len(md['training_ids'])} utterances"

