"""The trained model (one tree per channel): prediction, provenance, and its versioned JSON file.

The JSON is deterministic (sorted keys, Python float repr, no set or dict-order dependence), so
the same data and seed give byte-identical files. `from_json` checks every field it relies on
and raises ModelError saying which one is wrong; never pickle.

Layout (version 1):
  {"schema": "visemelab.model", "version": 1, "algorithm": "md-cart", "n_points": 10,
   "params": {"min_occupancy", "min_improvement", "eps_rel", "seed"}, "channels": [...],
   "questions": [{"position": "C", "kind": "attr", "name": "vowel"}, ...],   # used ones only
   "trees": [{"channel", "root_deviation", "threshold", "eps",
              "nodes": [{"count", "mean": [10], "question": i, "yes": j, "no": k,
                         "forced", "delta_d", "score"?}          # a split (node 0 is the root)
                        | {"count", "mean": [10], "std": [10],
                           "members": [["utt id", centre index], ...]}]}],   # a leaf
   "training": {"n_trivisemes", "utterances": [...]}, "warnings": [...]}
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import BadInput, ModelError
from ..jsoncheck import JsonCheck
from ..jsonvalues import plain as _plain
from ..model import N_POINTS
from .framework import ALGORITHMS, TreeParams

SCHEMA = "visemelab.model"
VERSION = 1


@dataclass
class Node:
    """A tree node: a split (question index, children) or a leaf (std and member ids)."""

    count: int
    mean: np.ndarray                               # (n_points,)
    question: int | None = None                    # index into Model.questions
    yes: int | None = None
    no: int | None = None
    forced: bool = False
    delta_d: float | None = None
    score: float | None = None
    std: np.ndarray | None = None                  # leaves only
    members: tuple[tuple[str, int], ...] = ()      # leaves only: (utterance id, centre index)

    @property
    def is_leaf(self) -> bool:
        return self.question is None


@dataclass
class Leaf:
    """Where a prediction came from: one leaf of one channel's tree."""

    channel: str
    node: int
    mean: np.ndarray
    std: np.ndarray
    count: int
    members: tuple[tuple[str, int], ...]


@dataclass
class Tree:
    """The tree of one channel; nodes[0] is the root."""

    channel: str
    nodes: list[Node]
    root_deviation: float = 0.0
    threshold: float = 0.0
    eps: float = 0.0

    def __post_init__(self) -> None:
        k = len(self.nodes)
        self._q = np.array([-1 if n.question is None else n.question for n in self.nodes], dtype=np.int64)
        self._yes = np.array([-1 if n.yes is None else n.yes for n in self.nodes], dtype=np.int64)
        self._no = np.array([-1 if n.no is None else n.no for n in self.nodes], dtype=np.int64)
        self._means = np.stack([n.mean for n in self.nodes]) if k else np.zeros((0, N_POINTS))

    def route(self, answers: np.ndarray) -> np.ndarray:
        """(N,) leaf node id of every row of the answer matrix (N, len(model questions))."""
        n = answers.shape[0]
        cur = np.zeros(n, dtype=np.int64)
        rows = np.arange(n)
        while True:
            q = self._q[cur]
            inner = q >= 0
            if not inner.any():
                return cur
            r, qi = rows[inner], q[inner]
            ans = answers[r, qi]
            cur[inner] = np.where(ans, self._yes[cur[inner]], self._no[cur[inner]])

    @property
    def leaves(self) -> list[int]:
        return [i for i, n in enumerate(self.nodes) if n.is_leaf]

    @property
    def depth(self) -> int:
        depth = {0: 0}
        for i, n in enumerate(self.nodes):
            if not n.is_leaf:
                depth[n.yes] = depth[n.no] = depth[i] + 1
        return max(depth.values())


@dataclass
class Model:
    """A trained model: one tree per channel over a shared list of phonetic questions."""

    algorithm: str
    params: TreeParams
    channels: tuple[str, ...]
    questions: tuple[Any, ...]                     # core.phonetics.Question
    trees: tuple[Tree, ...]
    n_points: int = N_POINTS
    training: dict = field(default_factory=dict)   # n_trivisemes, utterances
    warnings: list[str] = field(default_factory=list)

    def tree(self, channel: str) -> Tree:
        return self.trees[self.channels.index(channel)]

    @property
    def n_leaves(self) -> list[int]:
        """Leaves per channel tree."""
        return [len(t.leaves) for t in self.trees]

    def answers(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, len(questions)) answers of the model's questions for the triphones."""
        from ..phonetics import answer_matrix
        if not len(triphones):
            return np.zeros((0, len(self.questions)), dtype=bool)
        return np.asarray(answer_matrix([tuple(t) for t in triphones], list(self.questions)),
                          dtype=bool).reshape(len(triphones), len(self.questions))

    def leaf_ids(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, C) leaf node id per triphone and channel; any triphone reaches a leaf."""
        ans = self.answers(triphones)
        if not self.trees:
            return np.zeros((len(triphones), 0), dtype=np.int64)
        return np.stack([t.route(ans) for t in self.trees], axis=1)

    def predict(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, C, n_points) leaf mean trajectories of the triphones, unseen ones included."""
        ids = self.leaf_ids(triphones)
        out = np.empty((len(triphones), len(self.trees), self.n_points))
        for c, t in enumerate(self.trees):
            out[:, c, :] = t._means[ids[:, c]]
        return out

    def leaves_for(self, triphones: Sequence[tuple[str, str, str]]) -> list[tuple[Leaf, ...]]:
        """Per triphone, the leaf of every channel (mean, std, count, member ids): provenance."""
        ids = self.leaf_ids(triphones)
        out = []
        for row in ids:
            leaves = []
            for c, t in enumerate(self.trees):
                nd = t.nodes[int(row[c])]
                leaves.append(Leaf(t.channel, int(row[c]), nd.mean, nd.std, nd.count, nd.members))
            out.append(tuple(leaves))
        return out

    # ---- JSON -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA, "version": VERSION, "algorithm": self.algorithm,
            "params": self.params.as_dict(), "channels": list(self.channels),
            "n_points": int(self.n_points),
            "questions": [{"position": q.position, "kind": q.kind, "name": q.name}
                          for q in self.questions],
            "trees": [_tree_to_dict(t) for t in self.trees],
            "training": _plain(self.training), "warnings": [str(w) for w in self.warnings],
        }

    def to_json(self) -> str:
        """The model as deterministic JSON text (same model → same bytes)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"),
                          allow_nan=False, ensure_ascii=False) + "\n"

    @classmethod
    def from_json(cls, text: str | bytes, file: str | None = None) -> "Model":
        """Parse and validate model JSON; ModelError on another schema or a malformed model."""
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ModelError(f"not a model file: invalid JSON ({exc})", file=file) from exc
        return _model_from_dict(data, file)

    def save(self, path: str | os.PathLike) -> None:
        """Write the JSON atomically (a temporary file renamed into place); BadInput if the
        path is a folder or its folder cannot be made."""
        from ..fileio import atomic_write_text
        atomic_write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Model":
        """Read and validate a model file; ModelError saying what the file is if not a model."""
        p = Path(path)
        if not p.exists():
            raise ModelError("model file not found", file=str(p),
                             hint="train one with `visemelab train ... -o MODEL.json`")
        if p.is_dir():
            raise ModelError("is a folder, not a model file", file=str(p))
        try:
            raw = p.read_bytes()
        except OSError as exc:
            raise ModelError(f"cannot read model file: {exc.strerror or exc}",
                             file=str(p)) from exc
        kind = _other_kind(raw)
        if kind:
            raise ModelError(f"this is {kind}, not a model file", file=str(p),
                             hint="a model is the JSON written by `visemelab train`")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ModelError(f"not a model file: not UTF-8 text (bad byte at offset {exc.start})",
                             file=str(p)) from exc
        return cls.from_json(text, file=str(p))


def _other_kind(raw: bytes) -> str:
    """What a file that is not model JSON looks like ("" when it may be JSON)."""
    head = raw[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if not head:
        return "an empty file"
    if head.startswith(b"SQLite format 3\x00"):
        return "an SQLite file (a .vlab project?)"
    if head.startswith((b"\xff\xfe", b"\xfe\xff")) or b'ooTextFile' in head[:200]:
        return "a Praat TextGrid"
    if b"\x00" in head:
        return "a binary file"
    return ""


def _floats(a) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def _tree_to_dict(t: Tree) -> dict:
    nodes = []
    for n in t.nodes:
        d: dict = {"count": int(n.count), "mean": _floats(n.mean)}
        if n.is_leaf:
            d["std"] = _floats(n.std)
            d["members"] = [[str(u), int(i)] for u, i in n.members]
        else:
            d.update(question=int(n.question), yes=int(n.yes), no=int(n.no), forced=bool(n.forced),
                     delta_d=float(n.delta_d))
            if n.score is not None:
                d["score"] = float(n.score)
        nodes.append(d)
    return {"channel": t.channel, "root_deviation": float(t.root_deviation),
            "threshold": float(t.threshold), "eps": float(t.eps), "nodes": nodes}


# ---- validation -------------------------------------------------------------------------------

class _Check(JsonCheck):
    """Field access that raises ModelError naming the file and the JSON path."""

    error = ModelError


def _model_from_dict(data, file: str | None) -> Model:
    from ..phonetics import ATTRIBUTES, Inventory, Question
    ck = _Check(file)
    if not isinstance(data, dict):
        ck.fail("", "not a model file: the top level is not a JSON object")
    schema = data.get("schema")
    if schema != SCHEMA:
        ck.fail("schema", f"not a VisemeLab model: schema is {json.dumps(schema)}, expected "
                f"\"{SCHEMA}\"", hint="train one with `visemelab train`")
    version = ck.get(data, "version", "", "int")
    if version > VERSION:
        ck.fail("version", f"model version {version} is newer than this VisemeLab reads "
                f"({VERSION})", hint="update VisemeLab")
    if version < 1:
        ck.fail("version", f"invalid model version {version}")
    algorithm = ck.get(data, "algorithm", "", "str")
    if algorithm not in ALGORITHMS:
        ck.fail("algorithm", f"unknown algorithm {algorithm!r}; expected one of {list(ALGORITHMS)}")
    p = ck.get(data, "params", "", "dict")
    params = TreeParams(ck.get(p, "min_occupancy", "params", "int"),
                        ck.get(p, "min_improvement", "params", "num"),
                        ck.get(p, "eps_rel", "params", "num"), ck.get(p, "seed", "params", "int"))
    try:
        params.validate()
    except BadInput as exc:
        ck.fail(f"params.{exc.where}", exc.message)
    channels = ck.get(data, "channels", "", "list")
    for i, c in enumerate(channels):
        ck.typed(c, f"channels[{i}]", "str")
    if len(set(channels)) != len(channels):
        ck.fail("channels", "channel names repeat")
    n_points = ck.get(data, "n_points", "", "int")
    if n_points < 2:
        ck.fail("n_points", f"expected at least 2 points per trajectory, got {n_points}")
    phones = set(Inventory.default().phones)
    questions = []
    for i, q in enumerate(ck.get(data, "questions", "", "list")):
        w = f"questions[{i}]"
        pos = ck.get(q, "position", w, "str")
        kind = ck.get(q, "kind", w, "str")
        name = ck.get(q, "name", w, "str")
        if pos not in ("L", "C", "R"):
            ck.fail(f"{w}.position", f"position must be L, C or R, got {pos!r}")
        if kind == "attr" and name not in ATTRIBUTES:
            ck.fail(f"{w}.name", f"unknown attribute {name!r}")
        elif kind == "phone" and name not in phones:
            ck.fail(f"{w}.name", f"phone {name!r} is not in the inventory")
        elif kind not in ("attr", "phone"):
            ck.fail(f"{w}.kind", f"kind must be 'attr' or 'phone', got {kind!r}")
        questions.append(Question(pos, kind, name))
    trees_data = ck.get(data, "trees", "", "list")
    if len(trees_data) != len(channels):
        ck.fail("trees", f"{len(trees_data)} trees for {len(channels)} channels")
    trees = tuple(_tree_from_dict(ck, t, f"trees[{k}]", channels[k], len(questions), n_points)
                  for k, t in enumerate(trees_data))
    training = ck.get(data, "training", "", "dict", optional=True) or {}
    warns = ck.get(data, "warnings", "", "list", optional=True) or []
    return Model(algorithm, params, tuple(channels), tuple(questions), trees, n_points,
                 training, [str(w) for w in warns])


def _tree_from_dict(ck: _Check, t, where: str, channel: str, n_questions: int,
                    n_points: int) -> Tree:
    ch = ck.get(t, "channel", where, "str")
    if ch != channel:
        ck.fail(f"{where}.channel", f"tree is for channel {ch!r} but channel list says {channel!r}")
    nodes_data = ck.get(t, "nodes", where, "list")
    k = len(nodes_data)
    if k == 0:
        ck.fail(f"{where}.nodes", "a tree needs at least one node")
    nodes: list[Node] = []
    for i, nd in enumerate(nodes_data):
        w = f"{where}.nodes[{i}]"
        count = ck.get(nd, "count", w, "int")
        if count < 1:
            ck.fail(f"{w}.count", f"a node needs at least one member, got {count}")
        mean = ck.vector(nd, "mean", w, n_points)
        if "question" in nd:
            q = ck.get(nd, "question", w, "int")
            if not 0 <= q < n_questions:
                ck.fail(f"{w}.question", f"refers to question {q}, but the model has "
                        f"{n_questions} questions")
            kids = []
            for side in ("yes", "no"):
                c = ck.get(nd, side, w, "int")
                if not 0 < c < k or c == i:
                    ck.fail(f"{w}.{side}", f"child {c} is not another node of this tree (0..{k - 1})")
                kids.append(c)
            nodes.append(Node(count, mean, q, kids[0], kids[1],
                              bool(ck.get(nd, "forced", w, "bool", optional=True)),
                              float(ck.get(nd, "delta_d", w, "num", optional=True) or 0.0),
                              ck.get(nd, "score", w, "num", optional=True)))
        else:
            std = ck.vector(nd, "std", w, n_points)
            if (std < 0).any():
                ck.fail(f"{w}.std", "a standard deviation is negative")
            members = ck.get(nd, "members", w, "list")
            for j, m in enumerate(members):
                if not (isinstance(m, list) and len(m) == 2 and isinstance(m[0], str)
                        and isinstance(m[1], int) and not isinstance(m[1], bool)):
                    ck.fail(f"{w}.members[{j}]", "expected [utterance id, centre index]")
            if members and len(members) != count:
                ck.fail(f"{w}.members", f"{len(members)} members but count is {count}")
            nodes.append(Node(count, mean, std=std, members=tuple((m[0], m[1]) for m in members)))
    parent = [-1] * k
    for i, n in enumerate(nodes):
        if n.is_leaf:
            continue
        for c in (n.yes, n.no):
            if parent[c] != -1 or n.yes == n.no:
                ck.fail(f"{where}.nodes[{i}]", f"node {c} has more than one parent")
            parent[c] = i
        if nodes[n.yes].count + nodes[n.no].count != n.count:
            ck.fail(f"{where}.nodes[{i}].count", "the children's counts do not add up")
    seen, stack = 0, [0]
    while stack:                               # each node has one parent: reach all from the root
        i = stack.pop()
        seen += 1
        if seen > k:
            break
        if not nodes[i].is_leaf:
            stack += [nodes[i].yes, nodes[i].no]
    if seen != k:
        ck.fail(f"{where}.nodes", "the nodes do not form one tree rooted at node 0")
    return Tree(channel, nodes, float(ck.get(t, "root_deviation", where, "num", optional=True) or 0),
                float(ck.get(t, "threshold", where, "num", optional=True) or 0),
                float(ck.get(t, "eps", where, "num", optional=True) or 0))
