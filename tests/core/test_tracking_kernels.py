"""The tracker's own small numerical kernels match the library versions they replace, and a
`track` run does not import the heavy packages they replaced (SciPy, Matplotlib, numpy.ma)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import linear_sum_assignment as scipy_lsa

from core.tracking.engine import natural_cubic
from core.tracking.identify import linear_sum_assignment, median

REPO = Path(__file__).resolve().parents[2]


def test_natural_cubic_is_scipys_natural_spline():
    rng = np.random.default_rng(0)
    for _ in range(300):
        k = int(rng.integers(2, 7))
        x = np.sort(rng.choice(60, k, replace=False))
        y = rng.normal(size=(k, 2)) * 40
        at = np.arange(x[0], x[-1] + 1)
        want = CubicSpline(x, y, bc_type="natural")(at)
        assert np.abs(natural_cubic(x, y, at) - want).max() < 1e-9


def test_small_assignment_is_optimal_and_keeps_the_real_pairs():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        r, c = int(rng.integers(0, 8)), int(rng.integers(0, 16))
        a = rng.random((r, c))
        a[rng.random((r, c)) < rng.random()] = 1e6          # the tracker's "not in the gate"
        r1, c1 = scipy_lsa(a)
        r2, c2 = linear_sum_assignment(a)
        assert list(r2) == sorted(r2) and len(set(c2.tolist())) == len(c2) == len(r1)
        assert abs(a[r1, c1].sum() - a[r2, c2].sum()) <= 1e-9 * max(1.0, a[r1, c1].sum())
        real = {(i, j) for i, j in zip(r1.tolist(), c1.tolist()) if a[i, j] < 1e6}
        assert real == {(i, j) for i, j in zip(r2.tolist(), c2.tolist()) if a[i, j] < 1e6}


def test_median_is_numpys():
    rng = np.random.default_rng(2)
    for _ in range(500):
        a = rng.normal(size=(int(rng.integers(1, 5)), int(rng.integers(1, 10))))
        if rng.random() < 0.3:
            a[rng.random(a.shape) < 0.2] = np.nan
        assert np.array_equal(median(a, axis=1), np.median(a, axis=1), equal_nan=True)
        m1, m2 = median(a[0]), np.median(a[0])
        assert (np.isnan(m1) and np.isnan(m2)) or m1 == m2


def test_a_track_run_does_not_import_scipy_or_matplotlib(vtl_dir, tmp_path):
    code = ("import json, sys; from app.cli import run; "
            f"rc = run(['track', {str(vtl_dir / 'A_s1_0058.mp4')!r}, '-o', "
            f"{str(tmp_path / 'out.csv')!r}, '--quiet']); "
            "print(json.dumps([rc, sorted(m for m in sys.modules if m.split('.')[0] in "
            "('scipy', 'matplotlib') or m == 'numpy.ma')]))")
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=str(REPO), timeout=120)
    rc, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    assert rc == 0 and heavy == []
