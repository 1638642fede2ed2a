"""core.trees end to end on small hand-made databases: train, predict, provenance, JSON."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import BadInput, Cancelled, ModelError
from core.jobs import Job
from core.model import Triviseme, VisemeDB
from core.trees import ALGORITHMS, Model, TreeParams, TreeWarning, train

BILABIAL = ("p", "b", "m")
ALVEOLAR = ("t", "d", "s")
VOWELS = ("A:", "i:", "u:", "{", "@")
CONSONANTS = BILABIAL + ALVEOLAR + ("k", "f", "l")


def make_db(triphones, traj_fn, channels=("ch_a", "ch_b")) -> VisemeDB:
    items = []
    for i, tp in enumerate(triphones):
        t0 = 0.1 * i
        traj = np.stack([traj_fn(tp, i, c) for c in range(len(channels))])
        items.append(Triviseme(f"u{i // 10:02d}", i % 10, *tp, times=(t0, t0 + 0.05, t0 + 0.1, t0 + 0.15),
                               traj=traj))
    return VisemeDB(tuple(channels), items)


def bilabial_db(seed=0) -> VisemeDB:
    """Consonant centres between silences: only whether the centre is bilabial matters."""
    rng = np.random.default_rng(seed)
    cent = [BILABIAL[i % 3] if i % 2 == 0 else ALVEOLAR[i % 3] for i in range(48)]
    tps = [("sil", c, "sil") for c in cent]

    def traj(tp, i, c):
        shape = np.linspace(0.0, 1.0, 10)
        v = (4.0 - shape) if tp[1] in BILABIAL else (1.0 + shape)
        return 100.0 * c + v + 0.01 * rng.normal(size=10)
    return make_db(tps, traj)


def random_db(n=300, seed=1) -> VisemeDB:
    rng = np.random.default_rng(seed)
    phones = VOWELS + CONSONANTS + ("sil",)
    seq = [phones[k] for k in rng.integers(0, len(phones), n + 2)]
    tps = [tuple(seq[i:i + 3]) for i in range(n)]
    eff = {p: rng.normal(size=10) for p in phones}

    def traj(tp, i, c):
        return 150.0 * (c + 1) + eff[tp[1]] * 3 + eff[tp[0]] + eff[tp[2]] + 0.3 * rng.normal(size=10)
    return make_db(tps, traj)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_perfect_split_by_one_attribute(algorithm):
    db = bilabial_db()
    m = train(db, algorithm, TreeParams(min_occupancy=3, min_improvement=0.01))
    ids = m.leaf_ids([("sil", c, "sil") for c in BILABIAL + ALVEOLAR])
    for c, tree in enumerate(m.trees):
        root = tree.nodes[0]
        q = m.questions[root.question]
        assert q.position == "C" and not root.forced       # every forced tier was skipped
        # the root question separates bilabial from alveolar centres exactly, then stops
        assert tree.nodes[root.yes].is_leaf and tree.nodes[root.no].is_leaf
        assert len(set(ids[:3, c])) == 1 and len(set(ids[3:, c])) == 1 and ids[0, c] != ids[3, c]
        assert tree.nodes[root.yes].count == tree.nodes[root.no].count == 24
    yes = m.predict([("sil", "p", "sil")])[0]
    no = m.predict([("sil", "t", "sil")])[0]
    np.testing.assert_allclose(yes[0], 4.0 - np.linspace(0, 1, 10), atol=0.01)
    np.testing.assert_allclose(no[1], 101.0 + np.linspace(0, 1, 10), atol=0.01)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_trained_tree_respects_occupancy_and_forced_tiers(algorithm):
    db = random_db()
    m = train(db, algorithm, TreeParams(min_occupancy=6, min_improvement=0.002))
    for tree in m.trees:
        leaves = [tree.nodes[i] for i in tree.leaves]
        assert len(leaves) > 4
        assert min(n.count for n in leaves) >= 6
        assert sum(n.count for n in leaves) == len(db)
        root = tree.nodes[0]
        assert root.forced and m.questions[root.question].text and \
            (m.questions[root.question].position, m.questions[root.question].name) == ("C", "vowel")
        for c in (root.yes, root.no):
            q = m.questions[tree.nodes[c].question]
            assert tree.nodes[c].forced and (q.position, q.name) == ("L", "vowel")


def test_unseen_triphone_gets_a_leaf_and_provenance():
    db = random_db()
    m = train(db, "md-cart")
    seen = set(db.triphones())
    unseen = ("u:", "l", "A:")
    assert unseen not in seen
    pred = m.predict([unseen, db.triphones()[0]])
    assert pred.shape == (2, 2, 10) and np.isfinite(pred).all()
    prov = m.leaves_for([unseen])[0]
    assert [lf.channel for lf in prov] == ["ch_a", "ch_b"]
    for c, lf in enumerate(prov):
        np.testing.assert_array_equal(pred[0, c], lf.mean)
        assert lf.count == len(lf.members) >= 5
        members = {(t.utterance, t.index): t for t in db.items}
        traj = np.stack([members[tuple(mm)].traj[c] for mm in lf.members])
        np.testing.assert_allclose(lf.mean, traj.mean(axis=0))
        np.testing.assert_allclose(lf.std, traj.std(axis=0))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_training_is_deterministic_and_json_round_trips(algorithm, tmp_path):
    db = random_db()
    a = train(db, algorithm, TreeParams(min_occupancy=3, min_improvement=0.001)).to_json()
    b = train(db, algorithm, TreeParams(min_occupancy=3, min_improvement=0.001)).to_json()
    assert a == b
    m = Model.from_json(a)
    assert m.to_json() == a
    tps = db.triphones()[:50] + [("u:", "l", "A:"), ("sil", "sil", "sil")]
    np.testing.assert_array_equal(m.predict(tps), train(db, algorithm, TreeParams(3, 0.001)).predict(tps))
    path = tmp_path / "model.json"
    m.save(path)
    assert path.read_text(encoding="utf-8") == a
    np.testing.assert_array_equal(Model.load(path).predict(tps), m.predict(tps))
    data = json.loads(a)
    assert data["schema"] == "visemelab.model" and data["version"] == 1
    assert data["algorithm"] == algorithm and data["params"]["min_occupancy"] == 3


def test_no_split_possible_warns_and_gives_single_leaves():
    db = bilabial_db()
    with pytest.warns(TreeWarning, match="single leaf"):
        m = train(db, "ss-cart", TreeParams(min_occupancy=100))
    assert all(len(t.nodes) == 1 for t in m.trees) and len(m.warnings) == 2
    np.testing.assert_allclose(m.predict([("sil", "m", "sil")])[0],
                               np.stack([db.trajectories(c).mean(axis=0) for c in db.channels]))
    assert Model.from_json(m.to_json()).warnings == m.warnings


def test_channel_subset_and_progress():
    db = random_db()
    steps = []
    m = train(db, "km-cart", channels=["ch_b"], job=Job(progress=lambda d, t, s: steps.append((d, t))))
    assert m.channels == ("ch_b",) and m.predict(db.triphones()[:4]).shape == (4, 1, 10)
    assert steps[0] == (0, 1) and steps[-1] == (1, 1)
    job = Job()
    job.cancel()
    with pytest.raises(Cancelled):
        train(db, "md-cart", job=job)


def test_bad_training_input():
    db = random_db(30)
    with pytest.raises(BadInput, match="empty"):
        train(VisemeDB(db.channels, []), "md-cart")
    with pytest.raises(BadInput, match="algorithm"):
        train(db, "xx-cart")
    with pytest.raises(BadInput, match="not in the database"):
        train(db, "md-cart", channels=["nope"])
    with pytest.raises(BadInput):
        train(db, "md-cart", TreeParams(min_occupancy=0))


@pytest.fixture(scope="module")
def model_text() -> str:
    return train(random_db(), "md-cart", TreeParams(min_occupancy=4)).to_json()


def edit(text, fn):
    d = json.loads(text)
    fn(d)
    return json.dumps(d)


def _set(path, value):
    def fn(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        obj[path[-1]] = value
    return fn


def _inner(d):
    return next(i for i, n in enumerate(d["trees"][0]["nodes"]) if "question" in n)


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(schema="visemelab.project"), "schema"),
    (lambda d: d.pop("schema"), "schema"),
    (lambda d: d.update(version=7), "newer"),
    (lambda d: d.pop("trees"), "missing field 'trees'"),
    (lambda d: d.update(channels=["ch_a"]), "2 trees for 1 channels"),
    (lambda d: d["trees"][0]["nodes"][0].update(question=9999), "refers to question 9999"),
    (lambda d: d["trees"][0]["nodes"][0].update(yes=0), "child 0"),
    (lambda d: d["trees"][0]["nodes"][0].update(yes=d["trees"][0]["nodes"][0]["no"]), "parent"),
    (lambda d: d["trees"][0]["nodes"][-1].update(mean=[1.0, 2.0]), "expected 10 numbers"),
    (lambda d: d["trees"][0]["nodes"][-1].update(std="wide"), "expected list"),
    (lambda d: d["trees"][0]["nodes"][-1].update(count=-3), "at least one member"),
    (lambda d: d["questions"][0].update(name="sparkly"), "unknown attribute|not in the inventory"),
    (lambda d: d["questions"][0].update(position="X"), "position"),
    (lambda d: d.update(algorithm="zz-cart"), "unknown algorithm"),
    (lambda d: d["params"].update(min_occupancy="five"), "expected int"),
    (lambda d: d["trees"][1]["nodes"].clear(), "at least one node"),
])
def test_bad_model_json_is_a_model_error(model_text, change, message):
    with pytest.raises(ModelError, match=message):
        Model.from_json(edit(model_text, change))


def test_model_error_for_non_json_and_unreadable(tmp_path):
    with pytest.raises(ModelError, match="invalid JSON"):
        Model.from_json("{not json")
    with pytest.raises(ModelError, match="not a model file"):
        Model.from_json("[1, 2]")
    p = tmp_path / "m.json"
    p.write_text('{"schema": "other"}')
    with pytest.raises(ModelError) as ei:
        Model.load(p)
    assert str(p) in str(ei.value)
    with pytest.raises(ModelError, match="model file not found"):
        Model.load(tmp_path / "missing.json")
