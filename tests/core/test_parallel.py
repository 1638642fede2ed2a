"""core.parallel: results in task order for any job count, and the same on a Dask cluster."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.parallel import check_jobs, check_scheduler, run_tasks


def _square(x: int) -> int:
    return x * x


def _add(shared: int, x: int) -> int:
    return shared + x


def test_results_in_task_order_any_job_count():
    tasks = list(range(13))
    seen = []
    from core.jobs import Job
    job = Job(progress=lambda d, t, m: seen.append((d, t)))
    assert run_tasks(_square, tasks, jobs=1, job=job) == [x * x for x in tasks]
    assert seen[-1] == (13, 13)
    assert run_tasks(_square, tasks, jobs=2) == [x * x for x in tasks]
    assert run_tasks(_add, tasks, jobs=2, shared=100) == [100 + x for x in tasks]


def test_bad_jobs_and_scheduler_addresses():
    for bad in (0, -1, 10 ** 6, 1.5, True):
        with pytest.raises(BadInput, match="job count"):
            check_jobs(bad)
    for bad in ("", "nohost", "host:port", "tcp://"):
        with pytest.raises(BadInput, match="scheduler"):
            check_scheduler(bad)
    assert check_scheduler("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert check_scheduler(None) is None


def test_unreachable_scheduler_is_bad_input(monkeypatch):
    pytest.importorskip("distributed")
    import core.parallel
    monkeypatch.setattr(core.parallel, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(BadInput, match="cannot reach"):
        run_tasks(_square, [1, 2], scheduler="tcp://127.0.0.1:9")


def test_experiment_on_a_local_cluster_equals_a_local_run(tmp_path):
    """A small suite (every stage, both protocols in one first batch) on a Dask LocalCluster
    gives byte-identical scores to the local run."""
    distributed = pytest.importorskip("distributed")
    from tests.core.synth_corpus import write_synthetic_utterance
    from core.experiments import ExperimentConfig, run_experiment
    from core.sources import load_utterances
    corpus = tmp_path / "c"
    corpus.mkdir()
    for k in range(6):
        write_synthetic_utterance(corpus, f"S_{k:04d}", seed=k)
    utts = load_utterances(corpus)
    cfg = dict(test_fraction=0.2, n_subsets=3, seed=0, algorithms=("md-cart", "dtr"),
               occupancy_values=(2, 4), improvement_values=(0.005,), max_folds=1, widen=0,
               sizes=(3,), normalised=True)
    local = run_experiment("all", utts, tmp_path / "a", ExperimentConfig(**cfg))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_experiment("all", utts, tmp_path / "b",
                                ExperimentConfig(**cfg, scheduler=client))
    assert [o.kind for o in local] == [o.kind for o in remote]
    assert {r["protocol"] for r in remote[-1].rows} == {"thesis", "rest-pose"}
    for lo, re in zip(local, remote):
        assert len(lo.task_rows or lo.rows) == len(re.task_rows or re.rows) > 0
        for a, b in zip(lo.task_rows or lo.rows, re.task_rows or re.rows):
            a, b = dict(a), dict(b)
            a.pop("train_s"), b.pop("train_s")
            assert repr(a) == repr(b)                # the same floats, bit for bit
    strip = [ln for ln in (tmp_path / "a" / "training-size.csv").read_text().splitlines()]
    other = [ln for ln in (tmp_path / "b" / "training-size.csv").read_text().splitlines()]
    assert len(strip) == len(other)
    cols = strip[[i for i, ln in enumerate(strip) if not ln.startswith("#")][0]].split(",")
    k = cols.index("train_s")
    for x, y in zip(strip, other):
        if x.startswith("#"):
            assert x == y
        else:
            xs, ys = x.split(","), y.split(",")
            assert xs[:k] + xs[k + 1:] == ys[:k] + ys[k + 1:]
    assert np.isfinite([r["rmse"] for r in remote[0].rows]).all()
