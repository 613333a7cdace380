"""Table III metrics on synthetic trajectories with closed-form mean squares (sims.analysis.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import synthetic

from sims.analysis.metrics import compute_metrics, mean_square, root_mean_square, window_mask


def paper_f(Q):
    """The paper's f written out independently (sec:simulation)."""
    x, y, z, xd, yd, zd = Q
    return np.array(
        [
            math.cos(xd) - math.sin(yd) + math.cos(2 * zd),
            xd - yd + zd + y / math.sqrt(1 + abs(y)),
            math.sin(yd) - xd * zd,
        ]
    )


def test_mean_square_and_root_closed_form():
    # agent i has constant error of norm (i + 1): caption = mean (i+1)^2, root = mean (i+1)
    K, N = 7, 6
    s = np.zeros((K, N, 3))
    for i in range(N):
        s[:, i, 1] = i + 1
    assert mean_square(s) == pytest.approx(np.mean([(i + 1) ** 2 for i in range(N)]))  # 91/6
    assert root_mean_square(s) == pytest.approx(3.5)
    # a full period of a sine sampled uniformly (endpoint excluded): mean square A^2/2, RMS A/sqrt2
    t = np.arange(100) / 100
    s = np.zeros((100, 1, 3))
    s[:, 0, 0] = 2.0 * np.sin(2 * np.pi * t)
    assert mean_square(s) == pytest.approx(2.0)
    assert root_mean_square(s) == pytest.approx(math.sqrt(2.0))
    s[3, 0, 0] = np.nan
    assert math.isnan(mean_square(s)) and math.isnan(root_mean_square(s))
    assert math.isnan(mean_square(np.zeros((0, 6, 3))))


def test_window_mask_partitions_the_paper_horizon():
    t = np.linspace(0, 60, 121)
    a, b = window_mask(t, 0, 10), window_mask(t, 10, 60)
    assert not np.any(a & b) and np.all(a | b)
    assert a.sum() == 20 and b.sum() == 101  # t = 10 belongs to the second window, t = 60 included
    with pytest.raises(ValueError, match="window"):
        window_mask(t, 10, 10)


def test_compute_metrics_known_values():
    # e_i = q0 - q_i = (1, 2, 2) for every agent -> |e|^2 = 9; edot = (0, 0, 3) -> 9 ... u = 2 -> 12 (3 comps)
    q0 = np.tile([1.0, 2.0, 2.0], (121, 1))
    q0d = np.tile([0.0, 0.0, 3.0], (121, 1))
    u = np.full((121, 6, 3), 2.0)
    # phi1 chosen so that phi1 - f(Q0) is 1 in x before 10 s and 0 after
    Q0 = np.concatenate([q0, q0d], axis=1)
    f0 = paper_f(Q0[0])
    t = np.linspace(0, 60, 121)
    phi1 = np.tile(f0, (121, 6, 1)) + (t < 10)[:, None, None] * np.array([1.0, 0, 0])
    res = synthetic(q0=q0, q0d=q0d, u=u, phi1=phi1)
    m = compute_metrics(res)
    assert m.caption["e"] == pytest.approx(9.0) and m.root["e"] == pytest.approx(3.0)
    assert m.caption["edot"] == pytest.approx(9.0)
    assert m.caption["u"] == pytest.approx(12.0) and m.root["u"] == pytest.approx(math.sqrt(12.0))
    assert m.caption["phi1_0_10"] == pytest.approx(1.0)
    assert m.caption["phi1_10_60"] == pytest.approx(0.0, abs=1e-12)
    assert m.complete and not m.notes
    # Φ̂2 = 0 and the agents are all at the origin: h_x = Σ_j 1/(20000·0 + 1) = deg(i), the other components 0
    deg = res.adjacency.sum(axis=1)
    assert m.caption["phi2_10_60"] == pytest.approx(np.mean(deg**2))
    assert m.root["phi2_0_10"] == pytest.approx(np.mean(deg))
    d = m.to_dict()
    assert d["caption"]["e"] == pytest.approx(9.0) and "no square root" in d["definition"]["caption"]


def test_phi1_uses_true_state_and_extra_uses_estimate():
    K = 121
    q0d = np.tile([0.5, -0.2, 0.3], (K, 1))
    qhat0d = np.tile([0.0, 0.0, 0.0], (K, 6, 1))
    res = synthetic(q0d=q0d, qhat0d=qhat0d)  # phi1 = 0
    m = compute_metrics(res)
    f_true = paper_f([0, 0, 0, 0.5, -0.2, 0.3])
    f_est = paper_f([0, 0, 0, 0, 0, 0])
    assert m.caption["phi1_10_60"] == pytest.approx(float(f_true @ f_true))
    assert m.extra["phi1_at_estimate_10_60"] == pytest.approx(float(f_est @ f_est))


def test_short_horizon_windows_truncated_and_empty_are_nan():
    res = synthetic(t_final=5.0, dt=0.5)
    m = compute_metrics(res)
    assert m.windows["0_10"]["truncated"] and not m.windows["0_10"]["empty"]
    assert m.windows["10_60"]["empty"]
    assert math.isnan(m.caption["phi1_10_60"]) and math.isnan(m.caption["phi2_10_60"])
    assert not m.complete
    assert any("empty" in n for n in m.notes) and any("truncated" in n for n in m.notes)
    assert m.to_dict()["caption"]["phi1_10_60"] == "nan"


def test_non_finite_state_gives_nan_not_a_number():
    q = np.zeros((121, 6, 3))
    q[50, 2, 0] = np.nan
    m = compute_metrics(synthetic(q=q))
    assert math.isnan(m.caption["e"]) and not m.complete
    assert any("non-finite" in n for n in m.notes)


def test_literal_interaction_with_level_agents_is_not_finite():
    m = compute_metrics(synthetic(t_final=2.0, interaction="paper"))  # all agents level: 1/0
    assert math.isnan(m.caption["phi2_0_10"])


def test_short_run_lower_bound_of_the_60s_metric():
    # e = (1, 2, 2) on [0, 5] s with dt 0.5: 11 of the 121 samples of a 60-s run, |e|^2 = 9
    res = synthetic(t_final=5.0, dt=0.5, q0=np.tile([1.0, 2.0, 2.0], (11, 1)))
    m = compute_metrics(res)
    assert m.extra["e_lower_bound_60s"] == pytest.approx(9.0 * 11 / 121)
    assert m.extra["e_lower_bound_60s_root"] == pytest.approx(3.0 * math.sqrt(11 / 121))
    assert "e_lower_bound_60s" not in compute_metrics(synthetic()).extra
