"""The paper's f and h (Section VI) against values written out by hand."""

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from lbgnn_sym.paper.dynamics import interaction, interaction_symbolic, level_neighbours, target_drift
from lbgnn_sym.paper.setting import initial_positions
from sims.model.config import SimConfig


def test_target_drift_hand_values():
    Q0 = np.array([-3.0, 2.0, 10.0, -1.0, 0.5, -2.0])
    x, y, z, xd, yd, zd = Q0
    want = [
        np.cos(xd) - np.sin(yd) + np.cos(2 * zd),
        xd - yd + zd + y / np.sqrt(1 + abs(y)),
        np.sin(yd) - xd * zd,
    ]
    assert np.allclose(target_drift(Q0), want, rtol=0, atol=1e-15)
    # batch form and the sign of y inside |y|
    Q = np.stack([Q0, Q0 * np.array([1, -1, 1, 1, 1, 1])])
    out = target_drift(Q)
    assert out.shape == (2, 3)
    assert np.isclose(out[1, 1], xd - yd + zd - y / np.sqrt(1 + abs(y)))
    with pytest.raises(ValueError, match="Q0"):
        target_drift(np.zeros(5))


def test_interaction_hand_values_both_modes():
    A = named_graph("path", 3)
    q = np.array([[0.0, 0.1, 0.0], [1.0, 0.3, 2.0], [0.0, -0.2, 1.0]])
    qd = np.array([[0.5, 0.0, 1.0], [-0.3, 0.2, -1.5], [0.1, 0.0, 0.7]])

    def ref(i, j, reg):
        dy = q[i, 1] - q[j, 1]
        hx = 1 / (20000 * dy**2 + (1 if reg else 0))
        hy = (qd[i, 2] - qd[j, 2]) * np.cos(qd[i, 0])
        d = qd[i, 0] - qd[j, 0]
        hz = np.cos(qd[i, 2] * qd[j, 2]) * d / np.sqrt(1 + abs(d))
        return np.array([hx, hy, hz])

    for mode, reg in (("regularized", True), ("paper", False)):
        h = interaction(q, qd, A, mode)
        assert np.allclose(h[0], ref(0, 1, reg), rtol=1e-14)
        assert np.allclose(h[1], ref(1, 0, reg) + ref(1, 2, reg), rtol=1e-14)
        assert np.allclose(h[2], ref(2, 1, reg), rtol=1e-14)
    # literal term is singular for level neighbours, the regularized one is bounded by 1
    q_level = q.copy()
    q_level[1, 1] = q_level[0, 1]
    assert np.isinf(interaction(q_level, qd, A, "paper")[0, 0])
    assert interaction(q_level, qd, A, "regularized")[0, 0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="interaction"):
        interaction(q, qd, A, "literal")


def test_symbolic_interaction_matches_numpy():
    A = named_graph("ring", 4)
    rng = np.random.default_rng(3)
    q, qd = rng.standard_normal((4, 3)), rng.standard_normal((4, 3))
    Q, Qd = ca.SX.sym("q", 3, 4), ca.SX.sym("qd", 3, 4)
    for mode in ("regularized", "paper"):
        fn = ca.Function("h", [Q, Qd], [ca.horzcat(*interaction_symbolic(Q, Qd, A, mode))])
        got = np.asarray(fn(q.T, qd.T)).T
        assert np.allclose(got, interaction(q, qd, A, mode), rtol=1e-13, atol=0)


def test_default_hexagon_keeps_every_pair_at_distinct_y():
    c = SimConfig()
    q = initial_positions(c.n_agents, c.radius, c.hexagon_phase_deg)
    assert np.allclose(np.linalg.norm(q, axis=1), 10.0) and np.all(q[:, 2] == 0)
    gaps = np.abs(q[:, None, 1] - q[None, :, 1])[np.triu_indices(6, 1)]
    assert gaps.min() > 1.0  # no two agents (neighbours or not) start level
    # the check can fail: phase 0 puts agents 1 and 2 level
    q0 = initial_positions(6, 10.0, 0.0)
    d, pair = level_neighbours(q0, named_graph("path", 6))
    assert d < 1e-12 and pair in ((1, 2), (4, 5))


def test_interaction_norm_bound_covers_random_states_with_the_speed_bound():
    """‖h(R_i)‖ ≤ degree·sqrt(1 + 4v² + 4v²/(1+2v)) whenever every ‖q̇_m‖ ≤ v; the printed h has no bound."""
    from lbgnn_sym.graph import named_graph
    from lbgnn_sym.paper.dynamics import interaction, interaction_norm_bound

    A = named_graph("star", 5)
    rng = np.random.default_rng(2)
    v = 1.7
    worst = 0.0
    for _ in range(300):
        q = rng.standard_normal((5, 3))
        qd = rng.standard_normal((5, 3))
        qd *= v * rng.uniform(0.5, 1, (5, 1)) / np.linalg.norm(qd, axis=1, keepdims=True)
        h = np.linalg.norm(interaction(q, qd, A), axis=1)
        bounds = np.array([interaction_norm_bound(v, int(d)) for d in A.sum(axis=1)])
        worst = max(worst, float(np.max(h / bounds)))
    assert 0.1 < worst <= 1.0
    assert interaction_norm_bound(v, 2, mode="paper") == float("inf")
