"""What the forest families (window, trivi-forest) share: a forest with an articulation gain and
an offset added back, the phones it saw, its importances and its arrays in a model file."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..model import Interval
from .base import ModelBase
from .forest import Forest


def group_importances(forest: Forest, groups: Sequence[str]) -> list[tuple[str, float]]:
    """Importances summed per group, groups in first-appearance order."""
    imp = forest.importances if forest.importances is not None else np.zeros(len(groups))
    total = float(imp.sum()) or 1.0
    out: dict[str, float] = {}
    for g, v in zip(groups, imp):
        out[g] = out.get(g, 0.0) + float(v) / total
    return list(out.items())


def top_importances(forest: Forest, names: Sequence[str], top: int) -> list[tuple[str, float]]:
    """The `top` most important single features (name, importance), largest first."""
    imp = forest.importances if forest.importances is not None else np.zeros(len(names))
    order = np.argsort(-imp, kind="stable")[:top]
    return [(names[i], float(imp[i])) for i in order]


@dataclass
class ForestModel(ModelBase):
    """A forest family's model; subclasses name their features (`feature_names`) and add `seen`."""

    forest: Forest | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (C,) added back
    centre: np.ndarray = field(default_factory=lambda: np.zeros(0))   # gain centre
    gain: np.ndarray = field(default_factory=lambda: np.zeros(0))     # articulation gain

    def feature_names(self):
        """The features' names and groups (an object with `.names` and `.groups`)."""
        raise NotImplementedError

    def unseen(self, phones: Sequence[Interval]) -> list[str]:
        """Labels of phones the training data never held (predicted from their attributes)."""
        seen = set(self.seen)
        return sorted({p.label for p in phones if p.label not in seen})

    def importance_groups(self) -> list[tuple[str, float]]:
        """(feature group, share of the forest's importance), groups in feature order."""
        return group_importances(self.forest, self.feature_names().groups)

    def importance_attributes(self, top: int = 12) -> list[tuple[str, float]]:
        """The most important single features, largest first."""
        return top_importances(self.forest, self.feature_names().names, top)

    def forest_arrays(self) -> dict[str, np.ndarray]:
        """The forest, offset, centre and gain as a model file's arrays."""
        arrays = self.forest.arrays("forest.")
        for key in ("offset", "centre", "gain"):
            arrays[key] = np.asarray(getattr(self, key), dtype=np.float64)
        return arrays
