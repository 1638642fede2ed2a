"""The model families `--algorithm` names: the thesis's trees, the baselines and the newer ones.

`best` is an alias, not a family: the family the experiment suite chose (docs/models.md gives
the figures behind the choice). `resolve("best")` names the family it stands for.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal

from ..errors import BadInput
from ..trees import TreeParams
from .params import BaselineParams, BlendParams, EnsembleParams, NoParams

Kind = Literal["thesis", "baseline", "new"]


@dataclass(frozen=True)
class Family:
    """One model family: its name, label, what kind it is and its hyperparameter class."""

    name: str
    label: str
    kind: Kind
    params: type
    defaults: dict
    description: str
    needs_db: bool = True                    # trains on the viseme database (else on frames)

    def make_params(self, **given):
        """The family's params from generic settings; settings it does not have are ignored."""
        names = {f.name for f in fields(self.params)}
        kw = dict(self.defaults)
        kw.update({k: v for k, v in given.items() if k in names and v is not None})
        return self.params(**kw).validate()


_FAMILIES: tuple[Family, ...] = (
    Family("md-cart", "MD-CART (thesis)", "thesis", TreeParams, {},
           "the thesis's tree: splits maximise the decrease in mean distance"),
    Family("km-cart", "KM-CART (thesis)", "thesis", TreeParams, {},
           "the thesis's tree: splits by 2-means clustering of the trajectories"),
    Family("ss-cart", "SS-CART (thesis)", "thesis", TreeParams, {},
           "the thesis's tree: splits maximise the regularised sum-of-squares criterion"),
    Family("window", "context window (ExtraTrees)", "new", EnsembleParams,
           {"n_estimators": 40, "min_occupancy": 2, "max_features": 0.3, "train_rate": 50.0,
            "normalise": "utterance-residual"},
           "frame model: the phonetic attributes of the phones active from -200 to +200 ms "
           "around each instant, its position in and the duration of its phone -> all "
           "channels at once, at any rate", needs_db=False),
    Family("trivi-forest", "triviseme forest (ExtraTrees, +/-2 phones)", "new", EnsembleParams,
           {"n_estimators": 30, "min_occupancy": 2, "max_features": 0.5},
           "dynamic visemes predicted from +/-2 phones of context and their durations, "
           "blended like the trees' visemes"),
    Family("blend", "blend of window and trivi-forest (weights by CV)", "new", BlendParams, {},
           "the context-window model and the triviseme forest averaged per channel, the "
           "weights measured on held-out halves of the training utterances"),
    Family("dtr", "DecisionTreeRegressor (baseline)", "baseline", BaselineParams, {},
           "scikit-learn's regression tree on one-hot triphone context (the peer)"),
    Family("static", "static viseme (baseline)", "baseline", NoParams, {},
           "each phone's mean value, held flat over the phone", needs_db=False),
)

FAMILIES: dict[str, Family] = {f.name: f for f in _FAMILIES}
ALGORITHMS: tuple[str, ...] = tuple(FAMILIES)
"""Every trainable family, thesis's first."""
THESIS: tuple[str, ...] = tuple(f.name for f in _FAMILIES if f.kind == "thesis")
BASELINES: tuple[str, ...] = tuple(f.name for f in _FAMILIES if f.kind == "baseline")
NEW: tuple[str, ...] = tuple(f.name for f in _FAMILIES if f.kind == "new")

BEST_ALIAS = "best"
BEST = "blend"
"""The family `best` stands for, chosen by the experiment suite (figures in docs/models.md)."""
NAMES: tuple[str, ...] = (BEST_ALIAS,) + ALGORITHMS
"""Everything `--algorithm` accepts."""


def resolve(name: str) -> str:
    """The family a name stands for (`best` → its family); BadInput listing the names if unknown."""
    n = str(name).strip().lower()
    if n == BEST_ALIAS:
        return BEST
    if n not in FAMILIES:
        raise BadInput(f"unknown algorithm {name!r}", where="algorithm",
                       hint=f"choose one of {', '.join(NAMES)} (best = {BEST})")
    return n


def family(name: str) -> Family:
    """The Family of a name (aliases resolved)."""
    return FAMILIES[resolve(name)]


def label(name: str) -> str:
    """A reader's label: the thesis's trees say so, `best` names its family."""
    n = str(name).strip().lower()
    if n == BEST_ALIAS:
        return f"best = {FAMILIES[BEST].label}"
    return FAMILIES[n].label if n in FAMILIES else str(name)


def with_seed(params, seed: int):
    """A copy of params with another seed (every params class has one)."""
    return replace(params, seed=int(seed))
