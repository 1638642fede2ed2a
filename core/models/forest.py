"""Fitted scikit-learn trees as plain arrays: exported, validated, and predicted without pickle.

A forest is its trees' node arrays concatenated (`offsets[t]:offsets[t+1]` are tree t's nodes,
children indices local to the tree). The loader checks every array before scikit-learn sees
it: children come after their parent (so every path ends), each node but the root has one
parent, split features exist, numbers are finite. Prediction rebuilds scikit-learn's own
`Tree` objects from the checked arrays and averages them (its compiled predict).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError

LEAF = -1
UNDEFINED = -2
FIELDS = ("offsets", "left", "right", "feature", "threshold", "value")


@dataclass
class Forest:
    """Trees over n_features inputs predicting n_outputs values each; the mean of the trees."""

    n_features: int
    n_outputs: int
    offsets: np.ndarray                      # (T+1,) int64
    left: np.ndarray                         # (M,) int64, -1 at leaves
    right: np.ndarray                        # (M,) int64
    feature: np.ndarray                      # (M,) int64, -2 at leaves
    threshold: np.ndarray                    # (M,) float64
    value: np.ndarray                        # (M, n_outputs) float64
    importances: np.ndarray | None = None    # (n_features,) impurity importances, if known
    _trees: list = field(default_factory=list, repr=False)

    @property
    def n_trees(self) -> int:
        return len(self.offsets) - 1

    @property
    def n_nodes(self) -> int:
        return int(self.offsets[-1])

    @classmethod
    def from_sklearn(cls, estimators) -> "Forest":
        """From a fitted forest (ExtraTrees/RandomForest) or one DecisionTreeRegressor."""
        ests = list(getattr(estimators, "estimators_", [estimators]))
        trees = [e.tree_ for e in ests]
        offs = np.concatenate([[0], np.cumsum([t.node_count for t in trees])]).astype(np.int64)
        imp = getattr(estimators, "feature_importances_", None)
        out = cls(int(trees[0].n_features), int(trees[0].n_outputs), offs,
                  np.concatenate([t.children_left for t in trees]).astype(np.int64),
                  np.concatenate([t.children_right for t in trees]).astype(np.int64),
                  np.concatenate([t.feature for t in trees]).astype(np.int64),
                  np.concatenate([t.threshold for t in trees]).astype(np.float64),
                  np.concatenate([t.value[:, :, 0] for t in trees]).astype(np.float64),
                  None if imp is None else np.asarray(imp, dtype=np.float64))
        out._trees = trees
        return out

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """The arrays to store, named prefix + field."""
        d = {prefix + k: getattr(self, k) for k in FIELDS}
        if self.importances is not None:
            d[prefix + "importances"] = self.importances
        return d

    @classmethod
    def from_arrays(cls, arrays, prefix: str, n_features: int, n_outputs: int,
                    file: str | None = None) -> "Forest":
        """Read and check a stored forest; ModelError naming the array that is wrong."""
        def need(name: str, kind: str) -> np.ndarray:
            key = prefix + name
            if key not in arrays:
                raise ModelError(f"missing array {key!r}", file=file)
            a = np.asarray(arrays[key])
            if a.dtype.kind != kind:
                raise ModelError(f"array {key!r} has type {a.dtype}, expected "
                                 f"{'integers' if kind == 'i' else 'floats'}", file=file)
            return a
        f = cls(int(n_features), int(n_outputs), need("offsets", "i").astype(np.int64),
                need("left", "i").astype(np.int64), need("right", "i").astype(np.int64),
                need("feature", "i").astype(np.int64),
                need("threshold", "f").astype(np.float64), need("value", "f").astype(np.float64))
        if prefix + "importances" in arrays:
            f.importances = need("importances", "f").astype(np.float64)
        f.check(file, prefix)
        return f

    def check(self, file: str | None = None, prefix: str = "") -> None:
        """Raise ModelError unless the arrays form valid trees."""
        def fail(msg: str):
            raise ModelError(msg, file=file, where=prefix.rstrip(".") or None)
        o = self.offsets
        if o.ndim != 1 or len(o) < 2 or o[0] != 0 or (np.diff(o) < 1).any():
            fail("tree offsets must start at 0 and grow by at least one node a tree")
        m = int(o[-1])
        for name in ("left", "right", "feature", "threshold"):
            if getattr(self, name).shape != (m,):
                fail(f"{name} has shape {getattr(self, name).shape}, expected ({m},)")
        if self.value.shape != (m, self.n_outputs):
            fail(f"value has shape {self.value.shape}, expected ({m}, {self.n_outputs})")
        if not np.isfinite(self.value).all():
            fail("a leaf value is not a finite number")
        if self.importances is not None and self.importances.shape != (self.n_features,):
            fail("importances do not match the features")
        idx = np.arange(m) - np.repeat(o[:-1], np.diff(o))       # local node index
        size = np.repeat(np.diff(o), np.diff(o))
        leaf = self.left == LEAF
        if ((self.right == LEAF) != leaf).any():
            fail("a node has one child")
        inner = ~leaf
        lo, ro, ft = self.left[inner], self.right[inner], self.feature[inner]
        if ((lo <= idx[inner]) | (ro <= idx[inner]) | (lo >= size[inner]) | (ro >= size[inner])
                | (lo == ro)).any():
            fail("a child index is not a later node of the same tree")
        if ((ft < 0) | (ft >= self.n_features)).any():
            fail(f"a split uses a feature outside 0..{self.n_features - 1}")
        if not np.isfinite(self.threshold[inner]).all():
            fail("a split threshold is not a finite number")
        if (self.feature[leaf] != UNDEFINED).any():
            fail("a leaf names a split feature")
        base = np.repeat(o[:-1], np.diff(o))[inner]
        parents = np.bincount(np.concatenate([lo + base, ro + base]), minlength=m)
        roots = np.zeros(m, dtype=bool)
        roots[o[:-1]] = True
        if (parents[roots] != 0).any() or (parents[~roots] != 1).any():
            fail("every node but a root needs exactly one parent")

    def _sklearn_trees(self) -> list:
        if not self._trees:
            from sklearn.tree._tree import NODE_DTYPE, Tree
            for t in range(self.n_trees):
                a, b = int(self.offsets[t]), int(self.offsets[t + 1])
                nodes = np.zeros(b - a, dtype=NODE_DTYPE)
                nodes["left_child"] = self.left[a:b]
                nodes["right_child"] = self.right[a:b]
                nodes["feature"] = self.feature[a:b]
                nodes["threshold"] = self.threshold[a:b]
                if "missing_go_to_left" in nodes.dtype.names:
                    nodes["missing_go_to_left"] = 1
                tree = Tree(self.n_features, np.ones(self.n_outputs, dtype=np.intp),
                            self.n_outputs)
                tree.__setstate__({"max_depth": _depth(self.left[a:b], self.right[a:b]),
                                   "node_count": b - a, "nodes": nodes,
                                   "values": np.ascontiguousarray(
                                       self.value[a:b, :, None], dtype=np.float64)})
                self._trees.append(tree)
        return self._trees

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(N, n_outputs) mean prediction of the trees."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"expected (N, {self.n_features}) inputs, got {X.shape}")
        out = np.zeros((len(X), self.n_outputs), dtype=np.float64)
        if not len(X):
            return out
        for t in self._sklearn_trees():
            out += t.predict(X)[:, :, 0]
        out /= self.n_trees
        return out


def _depth(left: np.ndarray, right: np.ndarray) -> int:
    """Depth of one (checked) tree: children always come after their parent."""
    d = np.zeros(len(left), dtype=np.int64)
    for i in range(len(left)):
        if left[i] >= 0:
            d[left[i]] = d[right[i]] = d[i] + 1
    return int(d.max())
