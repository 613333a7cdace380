"""The closed-loop right-hand side against an independent numpy evaluation of the paper's equations.

The reference below re-implements f, h, R_i, the observer (eq. observer), the
controller (eq. controller), the update laws (eqs. aleph-1-i, aleph-2-i) and
the projection directly in numpy, with the Jacobian terms from dense blocks
∇_{θ_j}φ_i (``Network.all_jacobians``) instead of the JVP/VJP products of
the code under test.
"""

import numpy as np
import pytest

from sims.backends import make_backend
from sims.model.closed_loop import ClosedLoop
from sims.model.config import Gains, SimConfig


def _f(Q0):
    x, y, z, xd, yd, zd = Q0
    return np.array(
        [np.cos(xd) - np.sin(yd) + np.cos(2 * zd), xd - yd + zd + y / np.sqrt(1 + abs(y)), np.sin(yd) - xd * zd]
    )


def _h(q, qd, A, i, mode):
    out = np.zeros(3)
    for j in np.flatnonzero(A[i]):
        dy = q[i, 1] - q[j, 1]
        out[0] += 1 / (20000 * dy**2 + (1.0 if mode == "regularized" else 0.0))
        out[1] += (qd[i, 2] - qd[j, 2]) * np.cos(qd[i, 0])
        d = qd[i, 0] - qd[j, 0]
        out[2] += np.cos(qd[i, 2] * qd[j, 2]) * d / np.sqrt(1 + abs(d))
    return out


def _proj(theta, y, bar, eps):
    ns = theta @ theta
    f = ((1 + eps) * ns - bar**2) / (eps * bar**2)
    grad = 2 * (1 + eps) * theta / (eps * bar**2)
    if f > 0 and y @ grad > 0:
        return y - np.outer(grad, grad) @ y / (grad @ grad) * f, True
    return y, False


def reference_rhs(loop: ClosedLoop, x):
    c, g = loop.config, loop.config.gains
    A, b, N = loop.adjacency, loop.b, c.n_agents
    s = loop.layout.split(x)
    q, qd, qh, qhd, q0, q0d = s["q"], s["qd"], s["qhat0"], s["qhat0d"], s["q0"], s["q0d"]
    th1, th2 = s["theta1"], s["theta2"]  # (N, p)
    nbrs = [np.flatnonzero(A[i]) for i in range(N)]
    abar = A + np.eye(N)
    # network inputs
    k1in = np.concatenate([qh, qhd], axis=1).T  # 6 x N
    R = np.zeros((6 * N, N))
    for i in range(N):
        for m in range(N):
            if abar[i, m]:
                R[6 * m : 6 * m + 6, i] = np.concatenate([q[m], qd[m]])
    phi1 = loop.net1.forward(k1in, th1.T).T
    phi2 = loop.net2.forward(R, th2.T).T
    J1 = loop.net1.all_jacobians(k1in, th1.T)  # (N, N, 3, p1)
    J2 = loop.net2.all_jacobians(R, th2.T)
    # errors
    s1 = np.zeros((N, 3))
    for i in range(N):
        for j in nbrs[i]:
            s1[i] += (qhd[j] - qhd[i]) + g.alpha1 * (qh[j] - qh[i])
        s1[i] += b[i] * (q0d - qhd[i]) + g.alpha1 * b[i] * (q0 - qh[i])
    r2 = (qhd - qd) + g.alpha2 * (qh - q)
    qhdd, u, qdd = np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3))
    th1d, th2d = np.zeros_like(th1), np.zeros_like(th2)
    act = np.zeros((N, 2), dtype=bool)
    for i in range(N):
        corr1 = sum(J1[i, j] @ (th1[i] - th1[j]) for j in range(N) if j != i)
        corr2 = sum(J2[i, j] @ (th2[i] - th2[j]) for j in range(N) if j != i)
        qhdd[i] = phi1[i] + corr1 + g.k1 * s1[i]
        u[i] = qhdd[i] - phi2[i] - corr2 + g.k2 * r2[i]
        qdd[i] = _h(q, qd, A, i, c.interaction) + u[i]
        lap1 = sum(th1[i] - th1[j] for j in nbrs[i])
        lap2 = sum(th2[i] - th2[j] for j in nbrs[i])
        al1 = g.gamma1 * (-g.k3 * (lap1 + th1[i]) + sum(J1[i, j].T @ s1[i] for j in range(N)))
        al2 = g.gamma2 * (-g.k4 * (lap2 + th2[i]) - sum(J2[i, j].T @ r2[i] for j in range(N)))
        th1d[i], act[i, 0] = _proj(th1[i], al1, c.theta_bar, c.projection_margin)
        th2d[i], act[i, 1] = _proj(th2[i], al2, c.theta_bar, c.projection_margin)
    xdot = loop.layout.pack(qd, qdd, qhd, qhdd, q0d, _f(np.concatenate([q0, q0d])), th1d, th2d)
    return xdot, {"u": u, "phi1": phi1, "phi2": phi2, "projection_active": act}


def _random_state(loop, rng, theta_scale):
    L = loop.layout
    N = L.n_agents
    x = rng.standard_normal(L.size) * 2.0
    th = {"theta1": (N, L.p1), "theta2": (N, L.p2)}
    for name, shape in th.items():
        t = rng.standard_normal(shape)
        t *= theta_scale / np.linalg.norm(t, axis=1, keepdims=True)
        x[getattr(L, name)] = t.reshape(-1)
    return x


@pytest.mark.parametrize(
    "phi1, phi2, topology, interaction",
    [("gat", "gnn", "path", "regularized"), ("gnn", "dnn", "ring", "paper"), ("dnn", "gat", "star", "regularized")],
)
def test_rhs_matches_independent_reference(phi1, phi2, topology, interaction):
    cfg = SimConfig(
        topology=topology,
        n_agents=4,
        phi1=phi1,
        phi2=phi2,
        hidden_gnn=(3, 3),
        hidden_dnn=(3, 2, 2),
        interaction=interaction,
        theta_bar=2.0,
        gains=Gains(alpha1=0.7, k1=2.5, k3=0.2, k4=0.3, gamma1=0.6, gamma2=1.3),
    )
    loop = ClosedLoop(cfg)
    backend = make_backend(cfg.rhs, loop)
    rng = np.random.default_rng(11)
    # weights inside (‖θ‖ = 1), in the boundary layer (1.95) and on the sphere (2.0)
    for scale in (1.0, 1.95, 2.0):
        x = _random_state(loop, rng, scale)
        want, sig_ref = reference_rhs(loop, x)
        got = backend.rhs(x)
        assert np.allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        sig = backend.signals(x)
        for key in ("u", "phi1", "phi2"):
            assert np.allclose(sig[key], sig_ref[key], rtol=1e-10, atol=1e-12)
        assert np.array_equal(sig["projection_active"], sig_ref["projection_active"])
    # the on-sphere case switches some projections on, the inside case none
    assert sig_ref["projection_active"].any()


def test_layout_round_trip_and_sizes():
    loop = ClosedLoop(SimConfig())
    L = loop.layout
    assert (L.p1, L.p2) == (939, 1563)  # GAT d_in 6 and GNN d_in 36, hidden (24, 24)
    assert L.size == 12 * 6 + 6 + 6 * (939 + 1563)
    x0 = loop.initial_state()
    s = L.split(x0)
    assert np.allclose(s["qhat0"], s["q"]) and not s["qd"].any() and not s["qhat0d"].any()
    assert s["q0"].tolist() == [-3.0, 2.0, 10.0] and s["q0d"].tolist() == [-1.0, 0.0, -2.0]
    assert np.array_equal(s["theta1"], np.repeat(s["theta1"][:1], 6, axis=0))  # one shared draw
    assert np.std(s["theta1"]) == pytest.approx(0.3, rel=0.15)  # GAT σ = 0.3
    assert np.std(s["theta2"]) == pytest.approx(0.03, rel=0.15)  # GNN σ = 0.03
    assert np.array_equal(L.pack(*(s[k] for k in ("q", "qd", "qhat0", "qhat0d", "q0", "q0d", "theta1", "theta2"))), x0)
    with pytest.raises(ValueError, match="x"):
        L.split(np.zeros(7))


def test_masked_inputs_are_structural_zeros():
    loop = ClosedLoop(SimConfig(n_agents=4, hidden_gnn=(3, 3)))
    import casadi as ca

    q, qd = ca.SX.sym("q", 3, 4), ca.SX.sym("qd", 3, 4)
    R = loop.controller_input(q, qd)
    # path 0-1-2-3: agent 0 sees agents 0, 1 -> 12 nonzeros; agent 1 sees 0, 1, 2 -> 18
    assert [R[:, i].nnz() for i in range(4)] == [12, 18, 18, 12]


@pytest.mark.parametrize("rhs", ["monolithic", "local"])
def test_signals_of_a_batch_equal_the_signals_of_each_state(rhs):
    """The mapped, buffered batch call must put state k's signals in row k (a transposed layout would still run)."""
    loop = ClosedLoop(SimConfig(n_agents=4, hidden_gnn=(3, 2), rhs=rhs, theta_bar=2.0))
    backend = make_backend(rhs, loop)
    rng = np.random.default_rng(0)
    X = loop.initial_state() + 0.3 * rng.standard_normal((5, loop.layout.size))
    batch = backend.signals(X)
    for k in range(5):
        one = backend.signals(X[k])
        for name in ("u", "phi1", "phi2", "qhat0dd", "h"):
            np.testing.assert_allclose(batch[name][k], one[name], rtol=1e-13, atol=1e-13)
        np.testing.assert_array_equal(batch["projection_active"][k], one["projection_active"])


def test_with_config_shares_the_graph_and_networks_and_rebuilds_the_gain_stages():
    """A loop derived for other gains reuses net1, net2 and the layout; its stages carry the new gains."""
    from lbgnn_sym.paper.setting import Gains
    from sims.backends import make_backend

    base = SimConfig(topology="path", n_agents=2, phi1="gnn", phi2="gnn", hidden_gnn=(2,), rhs="monolithic")
    loop = ClosedLoop(base)
    make_backend("monolithic", loop).rhs(loop.initial_state())  # builds the base stages
    other = base.with_(gains=Gains(k1=2 * base.gains.k1, alpha1=2 * base.gains.alpha1), rtol=1e-9)
    derived = loop.with_config(other)
    assert derived.config is other and derived.net1 is loop.net1 and derived.net2 is loop.net2
    assert derived.layout is loop.layout and "error_stage" not in derived.__dict__
    x0 = derived.initial_state()
    expected = make_backend("monolithic", ClosedLoop(other)).rhs(x0)
    np.testing.assert_array_equal(make_backend("monolithic", derived).rhs(x0), expected)
    assert not np.array_equal(make_backend("monolithic", loop).rhs(x0), expected)  # the gains matter
    for bad in (base.with_(n_agents=3), base.with_(phi2="dnn"), base.with_(pinned=(1,))):
        with pytest.raises(ValueError, match="config"):
            loop.with_config(bad)
