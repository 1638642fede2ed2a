"""The thesis protocol and experiments (METHOD §6) on a 20-utterance slice of vtl-speaker-a."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from core.errors import BadInput
from core.experiments import (ExperimentConfig, Settings, Task, make_split, prepare, read_ids,
                              run_experiment, run_tasks, task_seed)
from core.experiments.protocol import training_groups, training_sizes
from tests.conftest import shared_path


def test_split_is_seeded_disjoint_and_equal():
    ids = [f"A_s1_{i:04d}" for i in range(120)]
    s = make_split(ids, 0.1, 12, seed=0)
    assert len(s.test) == 12 and len(s.train) == 108
    assert [len(x) for x in s.subsets] == [9] * 12
    assert not set(s.test) & set(s.train) and sorted(s.test + s.train) == ids
    again = make_split(list(reversed(ids)), 0.1, 12, seed=0)      # order of input irrelevant
    assert again.test == s.test and again.subsets == s.subsets
    assert make_split(ids, 0.1, 12, seed=1).test != s.test
    g = make_split([f"g{i:03d}" for i in range(200)], 0.1, 12, seed=0)
    assert len(g.test) == 20 and len(g.train) == 180 and [len(x) for x in g.subsets] == [15] * 12
    fold = s.without(3)
    assert len(fold) == 99 and not set(fold) & set(s.subsets[3])
    with pytest.raises(BadInput):
        make_split(ids[:10], 0.1, 12)


def test_training_sizes_and_groups():
    assert training_sizes(12) == [1, 2, 3, 6, 12]
    assert training_groups(12, 6) == [list(range(6)), list(range(6, 12))]
    assert len(training_groups(12, 1)) == 12 and training_groups(12, 12) == [list(range(12))]
    assert training_sizes(4) == [1, 2, 3, 4]


def test_task_seed_is_stable():
    assert task_seed(0, "md-cart", "fold", 3) == task_seed(0, "md-cart", "fold", 3)
    assert task_seed(0, "md-cart", "fold", 3) != task_seed(1, "md-cart", "fold", 3)


def test_read_ids_errors(tmp_path):
    p = tmp_path / "ids.txt"
    p.write_text("a\n# comment\n\nb, c\n")
    assert read_ids(p, known={"a", "b", "c"}) == ["a", "b", "c"]
    p.write_text("a\nzz\n")
    with pytest.raises(BadInput, match="zz") as e:
        read_ids(p, known={"a"})
    assert "line 2" in str(e.value)
    p.write_text("# nothing\n")
    with pytest.raises(BadInput, match="empty"):
        read_ids(p)


@pytest.fixture(scope="module")
def small_corpus(tmp_path_factory) -> Path:
    """20 utterances of vtl-speaker-a (TextGrid + features) copied into a temporary folder."""
    src = shared_path("corpus", "vtl-speaker-a")
    out = tmp_path_factory.mktemp("vtl20")
    for i in range(20):
        for ext in (".TextGrid", ".features.csv"):
            shutil.copy(src / f"A_s1_{i:04d}{ext}", out / f"A_s1_{i:04d}{ext}")
    return out


@pytest.fixture(scope="module")
def small_utts(small_corpus):
    from core.sources import load_utterances
    return load_utterances(small_corpus)


def test_pruning_equals_training_at_the_higher_threshold(small_utts):
    from core.experiments.pruning import ThresholdView, prune_model
    from core.experiments.runner import view_leaves
    from core.trees import TreeParams, train
    data = prepare(small_utts[:10])
    thresholds = (0.0, 0.002, 0.01, 0.05)
    tri = data.db.triphones() + [("sil", "O:", "sil"), ("p", "u:", "t")]
    for alg in ("md-cart", "km-cart", "ss-cart"):
        low = train(data.db, alg, TreeParams(2, 0.0))
        view = ThresholdView(low, thresholds)
        every = view.predict_all(tri)
        for k, thr in enumerate(thresholds):
            direct = train(data.db, alg, TreeParams(2, thr))
            pruned = prune_model(low, thr)
            np.testing.assert_array_equal(pruned.predict(tri), direct.predict(tri))
            np.testing.assert_array_equal(every[k], direct.predict(tri))
            leaves = [len(t.leaves) for t in direct.trees]
            assert [len(t.leaves) for t in pruned.trees] == leaves
            assert view_leaves(view, k) == pytest.approx(np.mean(leaves))
        assert len(direct.trees[0].leaves) < len(low.trees[0].leaves)


def test_results_do_not_depend_on_job_count(small_utts):
    data = prepare(small_utts)
    split = make_split(data.ids, 0.1, 3, seed=0)
    tasks = [Task(("t", alg, k), alg, Settings(3, 0.005), tuple(split.without(k)),
                  tuple(split.subsets[k]), task_seed(0, alg, k), (("fold", k),))
             for alg in ("md-cart", "ss-cart", "dtr", "static") for k in range(2)]
    one = run_tasks(data, tasks, jobs=1)
    two = run_tasks(data, list(reversed(tasks)), jobs=2)
    assert [r.task.key for r in one] == [r.task.key for r in two]
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.result.scores["rmse"], b.result.scores["rmse"])


def test_experiment_suite_writes_records_and_tables(small_utts, tmp_path):
    cfg = ExperimentConfig(test_fraction=0.1, n_subsets=3, seed=0, jobs=1,
                           occupancy_values=(2, 8), improvement_values=(0.0, 0.01),
                           sizes=(1, 3), max_folds=2, ensemble_occupancy=(2, 8),
                           ensemble_folds=1, widen=0,
                           family_params={"window": {"n_estimators": 3, "train_rate": 0.0},
                                          "trivi-forest": {"n_estimators": 3},
                                          "blend": {"n_estimators": 3}})
    outs = run_experiment("all", small_utts, tmp_path, cfg)
    kinds = [o.kind for o in outs]
    assert kinds == ["training-size", "sweep-occupancy", "sweep-improvement", "final"]
    for k in kinds:
        assert (tmp_path / f"{k}.csv").exists() and (tmp_path / f"{k}.json").exists()
    for k in kinds[:3]:
        assert (tmp_path / f"{k}.png").stat().st_size > 5000
    assert not list(tmp_path.glob(".*part"))                 # no temporary leftovers
    split = make_split([u.recording.id for u in small_utts], 0.1, 3, 0)
    text = (tmp_path / "final.csv").read_text()
    assert f"# test (2): {' '.join(split.test)}" in text and "# seed: 0" in text
    assert (tmp_path / "test_ids.txt").read_text().split() == split.test
    rec = json.loads((tmp_path / "sweep-occupancy.json").read_text())
    assert rec["split"]["test"] == split.test
    for alg in ("md-cart", "km-cart", "ss-cart", "dtr"):
        rows = [r for r in rec["rows"] if r["algorithm"] == alg]
        assert [r["min_occupancy"] for r in rows] == [2, 8]
        best = min(rows, key=lambda r: r["rmse"])
        assert rec["best"][alg]["min_occupancy"] == best["min_occupancy"]
        assert all(r["n_eval"] == len(split.subsets[0]) + len(split.subsets[1]) for r in rows)
    fin = json.loads((tmp_path / "final.json").read_text())
    rows = fin["rows"]
    thesis = [r for r in rows if r["protocol"] == "thesis"]
    assert {(r["algorithm"], r["setting"]) for r in thesis} == \
        {(a, s) for a in ("md-cart", "km-cart", "ss-cart", "window", "trivi-forest", "blend",
                          "dtr")
         for s in ("default", "tuned")} | {("static", "default")}
    assert {r["protocol"] for r in rows} == {"thesis", "rest-pose"}
    assert set(fin["protocols"]) == {"thesis", "rest-pose"}
    assert fin["normalisation_reference"] == f"{len(split.train)} training utterances"
    for alg in ("window", "trivi-forest", "blend"):   # the forests ran their own (small) sweep
        assert [r["min_occupancy"] for r in rec["rows"] if r["algorithm"] == alg] == [2, 8]
        assert all(r["n_eval"] == len(split.subsets[0]) for r in rec["rows"]
                   if r["algorithm"] == alg)
    imp = json.loads((tmp_path / "sweep-improvement.json").read_text())
    for r in thesis:
        if r["setting"] == "tuned" and r["algorithm"] in imp["best"]:
            assert r["min_improvement"] == imp["best"][r["algorithm"]]["min_improvement"]
        assert r["n_train"] == len(split.train) and r["n_eval"] == 2
        assert 0 < r["rmse"] and r["rmse_offset"] <= r["rmse"] + 1e-12
    curve = json.loads((tmp_path / "training-size.json").read_text())
    for r in thesis:                 # the curve's last point is the final table's default run
        if r["setting"] == "default":
            last = [c for c in curve["task_rows"] if c["algorithm"] == r["algorithm"] and
                    c["subsets"] == 3]
            assert last[0]["rmse"] == r["rmse"] and last[0]["seed"] == r["seed"]
    md = (tmp_path / "final.md").read_text()
    assert "| MD-CART (thesis) | default |" in md and "## protocol: rest-pose" in md
    assert "| DecisionTreeRegressor | default |" in md and "| static viseme | default |" in md
    # final alone reuses the sweeps recorded in the folder (same split and settings)
    again = run_experiment("final", small_utts, tmp_path, cfg)
    assert [o.kind for o in again] == ["final"]
    assert [r["rmse"] for r in again[0].rows] == [r["rmse"] for r in outs[-1].rows]


def test_eps_sweep_feeds_the_final_table(small_utts, tmp_path):
    cfg = ExperimentConfig(test_fraction=0.1, n_subsets=3, seed=0, occupancy_values=(3,),
                           improvement_values=(0.005,), max_folds=1, normalised=False,
                           algorithms=("ss-cart",), eps_values=(0.01, 1.0))
    outs = run_experiment("sweep-eps", small_utts, tmp_path, cfg)
    assert [o.kind for o in outs] == ["sweep-occupancy", "sweep-improvement", "sweep-eps"]
    rows = outs[-1].rows
    edge = outs[-1].meta["edges"]["ss-cart"]           # 1.0 was best: more were tried above
    assert edge["widened"][:2] == [2.0, 4.0] and len(edge["widened"]) <= 2 * cfg.widen
    assert [r["eps_rel"] for r in rows] == sorted([0.01, 1.0] + edge["widened"])
    assert rows[0]["rmse"] != rows[1]["rmse"]
    best = min(rows, key=lambda r: r["rmse"])["eps_rel"]
    assert outs[-1].best["ss-cart"]["eps_rel"] == best and best > 1.0
    fin = run_experiment("final", small_utts, tmp_path, cfg)
    assert [o.kind for o in fin] == ["final"]                  # every sweep reused
    tuned = [r for r in fin[0].rows if r["setting"] == "tuned"][0]
    assert tuned["eps_rel"] == best and tuned["min_occupancy"] == 3
    assert "eps_rel: grid widened with 2, 4" in (tmp_path / "final.md").read_text()


def test_a_task_repeated_under_another_key_runs_once(small_utts):
    from dataclasses import replace
    from core.experiments.runner import TaskCache, run_batch
    data = prepare(small_utts)
    split = make_split(data.ids, 0.1, 3, seed=0)
    a = Task(("a",), "md-cart", Settings(3, 0.005), tuple(split.without(0)),
             tuple(split.subsets[0]), 7, (("setting", "default"),))
    b = replace(a, key=("b",), tags=(("setting", "tuned"),))     # same run, another row
    c = replace(a, key=("c",), seed=8)                            # another seed: run again
    d = replace(a, key=("d",), algorithm="dtr")
    e = replace(d, key=("e",), settings=Settings(3, 0.02, 0.5))   # dtr reads occupancy only
    cache = TaskCache()
    res = run_tasks(data, [e, d, c, b, a], cache=cache)
    assert cache.hits == 2
    assert [r.task.key for r in res] == [("a",), ("b",), ("c",), ("d",), ("e",)]
    assert res[1].task.tags == b.tags and res[4].task.settings == e.settings
    alone = run_tasks(data, [a, d])
    for x, y in ((res[0], alone[0]), (res[1], alone[0]), (res[3], alone[1]),
                 (res[4], alone[1])):
        np.testing.assert_array_equal(x.result.scores["rmse"], y.result.scores["rmse"])
    # another data set (the rest-pose protocol's) is another run; a batch mixes both
    norm = prepare(small_utts, normalise=True, reference_ids=split.train)
    both, cache = run_batch([(data, a), (norm, b)], cache=cache)
    assert cache.hits == 3 and len(both) == 2
    assert not np.array_equal(both[0].result.scores["rmse"], both[1].result.scores["rmse"])


def test_widened_values_lie_beyond_the_edge_and_never_below_the_range():
    from core.experiments.suites import _widened, _widened_thresholds
    assert _widened([1, 2, 4, 8], 8) == [16, 32]
    assert _widened([1, 2, 4, 8], 4) == []                   # inside: nothing to widen
    assert _widened([1, 2, 4, 8], 1) == []                   # 1 is the smallest occupancy
    assert _widened([5, 8, 12], 5) == [1, 2]
    assert _widened_thresholds([0.0, 0.005, 0.02], 0.02) == [0.04, 0.08]
    assert _widened_thresholds([0.0, 0.005, 0.02], 0.0) == []  # 0 is the smallest threshold
    assert _widened_thresholds([0.05, 0.1], 0.05) == [0.0125, 0.025]


def _sweep_config(**kw) -> ExperimentConfig:
    base = dict(test_fraction=0.1, n_subsets=3, seed=0, jobs=1, improvement_values=(0.005,),
                max_folds=2, ensemble_folds=1, widen=2,
                family_params={"window": {"n_estimators": 3}})
    return ExperimentConfig(**{**base, **kw})


@pytest.mark.filterwarnings("ignore:.*single leaf")
def test_occupancy_one_is_reported_as_the_lower_bound_not_widened(small_utts):
    from core.experiments.suites import sweep_occupancy
    data = prepare(small_utts)
    split = make_split(data.ids, 0.1, 3, 0)
    cfg = _sweep_config(algorithms=("dtr", "window"), occupancy_values=(1, 400),
                        ensemble_occupancy=(1, 300))
    out = sweep_occupancy(data, split, cfg)
    for alg in ("dtr", "window"):
        assert out.best[alg]["min_occupancy"] == 1           # a leaf of 300+ underfits
        edge = out.meta["edges"][alg]
        assert edge["edge"] == "lowest" and edge["lower_bound"] and edge["widened"] == []
        assert "lower bound of its range" in edge["note"] and "not a grid edge" in edge["note"]
        assert out.best[alg]["edge"] == edge["note"]
    assert out.meta["occupancy_grids"] == {"dtr": [1, 400], "window": [1, 300]}


@pytest.mark.filterwarnings("ignore:.*single leaf")
def test_occupancy_grid_widens_at_its_edge_a_bounded_number_of_times(small_utts):
    from core.experiments.suites import sweep_occupancy
    data = prepare(small_utts)
    split = make_split(data.ids, 0.1, 3, 0)
    for widen in (1, 2):
        cfg = _sweep_config(algorithms=("dtr", "window"), occupancy_values=(300, 600),
                            ensemble_occupancy=(300, 600), widen=widen)
        out = sweep_occupancy(data, split, cfg)
        for alg in ("dtr", "window"):
            grid = out.meta["occupancy_grids"][alg]
            edge = out.meta["edges"][alg]
            assert len(edge["widened"]) == 2 * widen            # two values per widening
            assert grid == sorted({300, 600} | set(edge["widened"]))
            assert edge["widened"] == [75, 150, 18, 37][:2 * widen]   # a half, a quarter
            assert [r["min_occupancy"] for r in out.rows if r["algorithm"] == alg] == grid
            best = out.best[alg]["min_occupancy"]
            rmse = {r["min_occupancy"]: r["rmse"] for r in out.rows if r["algorithm"] == alg}
            assert rmse[best] == min(rmse.values()) and best < 300  # widening found better
            assert edge["note"].startswith("grid widened with ")
            assert ("widening limit" in edge["note"]) == (best == min(grid))
            # CV on training folds only: each fold scores its held-out training subset
            folds = 2 if alg == "dtr" else 1
            assert all(r["n_eval"] == sum(len(s) for s in split.subsets[:folds])
                       for r in out.rows if r["algorithm"] == alg)


@pytest.mark.filterwarnings("ignore:.*single leaf")
def test_threshold_grid_widens_and_the_final_table_says_so(small_utts, tmp_path):
    cfg = _sweep_config(algorithms=("md-cart", "dtr", "static"), occupancy_values=(1, 400),
                        improvement_values=(0.05, 0.1), sizes=(3,), normalised=False)
    outs = run_experiment("all", small_utts, tmp_path, cfg)
    imp = next(o for o in outs if o.kind == "sweep-improvement")
    edge = imp.meta["edges"]["md-cart"]
    assert edge["widened"][:2] == [0.0125, 0.025]            # below the lowest value tried
    tried = [r["min_improvement"] for r in imp.rows if r["algorithm"] == "md-cart"]
    assert tried == sorted({0.05, 0.1} | set(edge["widened"]))
    best = imp.best["md-cart"]["min_improvement"]
    assert best in edge["widened"]
    rmse = {r["min_improvement"]: r["rmse"] for r in imp.rows if r["algorithm"] == "md-cart"}
    assert rmse[best] == min(rmse.values())
    fin = next(o for o in outs if o.kind == "final")
    tuned = [r for r in fin.rows if r["algorithm"] == "md-cart" and r["setting"] == "tuned"]
    assert tuned[0]["min_improvement"] == best                 # the widened value is used
    md = (tmp_path / "final.md").read_text()
    assert "## tuned values at the edge of their grid" in md
    assert "threshold: grid widened with 0.0125, 0.025" in md
    assert "DecisionTreeRegressor: occupancy: best occupancy 1 is the lower bound" in md
