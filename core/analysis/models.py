"""Model files for the analysis: loaded through one function, labelled by their file names."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..errors import BadInput


def load_model_file(path: str | Path):
    """A predictor from a model file (any family core knows how to read)."""
    try:
        from ..models import load_model          # h10's loader for every model family, if present
    except ImportError:
        load_model = None
    p = Path(path)
    if not p.is_file():
        raise BadInput("no such model file", file=str(p))
    if load_model is not None:
        return load_model(p)
    from ..trees import Model
    return Model.load(p)


def model_from_json(text: str, name: str = ""):
    """A predictor from a stored model's JSON text (a project's model)."""
    try:
        from ..models import model_from_json as from_json   # h10's reader, if present
    except ImportError:
        from_json = None
    if from_json is not None:
        return from_json(text)
    from ..trees import Model
    return Model.from_json(text, file=name or None)


def model_labels(paths: Sequence[str | Path]) -> list[str]:
    """A short distinct label per model file: its stem, or its name when stems clash."""
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    names = [Path(p).name for p in paths]
    if len(set(names)) == len(names):
        return names
    return [str(p) for p in paths]


def load_models(paths: Sequence[str | Path]) -> list[tuple[str, object]]:
    """(label, predictor) of each model file, in the order given."""
    return list(zip(model_labels(paths), [load_model_file(p) for p in paths]))
