"""Synthesis (METHOD §5): stretching, the overlapping blend, output grids."""
from __future__ import annotations


import numpy as np
import pytest

from core.errors import BadInput
from core.model import Interval
from core.synthesis import blend_weights, segments, synthesise


class CentrePredictor:
    """Fake predictor: a fixed 10-point ramp per centre phone, offset by channel."""

    channels = ("a", "b")

    def __init__(self):
        self.calls = []

    def traj(self, centre: str) -> np.ndarray:
        base = {"p": 0.0, "a": 10.0, "t": 20.0, "sil": 5.0, "i": -4.0}[centre]
        ramp = base + np.linspace(0.0, 1.0, 10)
        return np.stack([ramp, 100.0 - 2.0 * ramp])

    def predict(self, triphones):
        self.calls.append(list(triphones))
        return np.stack([self.traj(c) for _, c, _ in triphones])


def phones():
    return [Interval(0.0, 0.2, "sil"), Interval(0.2, 0.3, "p"), Interval(0.3, 0.55, "a"),
            Interval(0.55, 0.6, "t"), Interval(0.6, 0.9, "sil")]


@pytest.mark.parametrize("beta", [0.05, 0.2, 0.5])
def test_blend_weights_sum_to_one_and_meet_at_half(beta):
    u = np.linspace(0, 1, 1001)
    r, c, l = blend_weights(u, beta)
    np.testing.assert_allclose(r + c + l, 1.0)
    assert (r >= 0).all() and (l >= 0).all() and (c >= 0.0).all()
    assert (r[0], c[0], l[0]) == (0.5, 0.5, 0.0)          # entering phone k: k-1 and k at 0.5
    assert (r[-1], c[-1], l[-1]) == (0.0, 0.5, 0.5)       # leaving: k and k+1 at 0.5
    # r reaches 0 at u = β
    assert r[u >= beta + 1e-12].max(initial=0) == 0.0 and r[u < beta - 1e-3].min() > 0
    # edges: the missing neighbour's weight goes to the centre
    r, c, l = blend_weights(u, beta, first=True, last=True)
    np.testing.assert_allclose(c, 1.0)


def test_output_is_continuous_at_phone_boundaries_and_blends_half_half():
    pr = CentrePredictor()
    ph = phones()
    segs = segments(pr, ph)
    eps = 1e-9
    for k in range(len(ph) - 1):
        tb = ph[k].end
        out = synthesise(pr, ph, times=np.array([tb - eps, tb, tb + eps])).values
        np.testing.assert_allclose(out[0], out[2], atol=1e-6)
        # at the boundary: 0.5·viseme k + 0.5·viseme k+1, each stretched over its own segment
        vk = [np.interp(tb, segs[k].times, segs[k].values[c]) for c in range(2)]
        vk1 = [np.interp(tb, segs[k + 1].times, segs[k + 1].values[c]) for c in range(2)]
        np.testing.assert_allclose(out[1], 0.5 * np.array(vk) + 0.5 * np.array(vk1), atol=1e-9)
    # no jumps anywhere on a fine grid
    fine = synthesise(pr, ph, rate=20000.0).values
    assert np.abs(np.diff(fine, axis=0)).max() < 0.05


def test_stretching_keeps_endpoints_and_a_single_phone_is_its_viseme():
    pr = CentrePredictor()
    for s in segments(pr, phones()):
        want = pr.traj(s.triphone[1])
        assert s.times[0] == s.start and s.times[-1] == s.end
        np.testing.assert_array_equal(s.values[:, 0], want[:, 0])
        np.testing.assert_array_equal(s.values[:, -1], want[:, -1])
    one = [Interval(1.0, 1.45, "a")]
    out = synthesise(pr, one, times=np.linspace(1.0, 1.45, 19))
    want = pr.traj("a")
    np.testing.assert_allclose(out.values[0], want[:, 0])
    np.testing.assert_allclose(out.values[-1], want[:, -1])
    # in between: linear interpolation of the 10 points (here an exact ramp)
    np.testing.assert_allclose(out.values[:, 0], np.linspace(10.0, 11.0, 19))


def test_edges_do_not_sag():
    pr = CentrePredictor()
    ph = phones()
    out = synthesise(pr, ph, times=np.array([0.0, 0.9]))
    np.testing.assert_allclose(out.values[0], pr.traj("sil")[:, 0])     # all weight on viseme 0
    np.testing.assert_allclose(out.values[1], pr.traj("sil")[:, -1])


def test_rate_grid_and_channels():
    pr = CentrePredictor()
    out = synthesise(pr, phones(), rate=25.0)
    assert out.channels == ("a", "b")
    np.testing.assert_allclose(out.times, np.arange(23) * 0.04)          # 0 … 0.88 s
    assert out.values.shape == (23, 2)
    assert len(pr.calls) == 1 and [c for _, c, _ in pr.calls[0]] == ["sil", "p", "a", "t", "sil"]
    assert pr.calls[0][0] == ("sil", "sil", "p") and pr.calls[0][-1] == ("t", "sil", "sil")


def test_bad_input():
    pr = CentrePredictor()
    for beta in (0.0, 0.6, -1.0, float("nan")):
        with pytest.raises(BadInput):
            synthesise(pr, phones(), beta=beta)
    with pytest.raises(BadInput):
        synthesise(pr, [])
    with pytest.raises(BadInput):
        synthesise(pr, phones(), rate=0.0)
    with pytest.raises(BadInput):
        synthesise(pr, [Interval(0.5, 0.4, "a")])


