"""verification.theorem.rho: the joint Hessian bound and ρ against exact derivatives and remainders."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import interaction_matrix, named_graph
from lbgnn_sym.networks import make_network
from verification.theorem.rho import compose_affine, input_gains, joint_hessian_bound, theorem_rho

THETA_BAR = 0.7


def _ball_point(rng, shape, radius):
    x = rng.standard_normal(shape)
    return x * (radius * rng.uniform(0.3, 1.0) ** (1 / x.size) / np.linalg.norm(x))


def _weights_in_set(net, rng, theta_bar):
    """θ (p x N) with every node's ‖θ_j‖ ≤ θ̄ (so every block is too)."""
    return np.column_stack([_ball_point(rng, net.n_params, theta_bar) for _ in range(net.n_nodes)])


def _full_hessian_function(net, i):
    kappa, theta, phi = net.symbols
    th = ca.vec(theta)
    hs = [ca.hessian(phi[o, i], th)[0] for o in range(net.d_out)]
    return ca.Function("h", [kappa, theta], hs)


@pytest.mark.parametrize("arch, hidden", [("gnn", (3, 2)), ("gat", (2,)), ("dnn", (3,))])
def test_joint_bound_dominates_the_exact_hessian_of_every_node(arch, hidden):
    """max_o ‖∇²_θ φ_{i,o}‖₂ (a lower estimate of the bounded operator norm) never exceeds M(r)."""
    net = make_network(arch, named_graph("path", 3), 2, 2, hidden)
    bound = joint_hessian_bound(net, THETA_BAR)
    assert bound.status == "upper_bound"
    rng = np.random.default_rng(3)
    worst = 0.0
    for i in range(net.n_nodes):
        fn = _full_hessian_function(net, i)
        for _ in range(30):
            r = float(rng.uniform(0.1, 3.0))
            kappa = _ball_point(rng, (net.d_in, net.n_nodes), r)
            theta = _weights_in_set(net, rng, THETA_BAR)
            h = max(np.linalg.norm(np.asarray(H), 2) for H in fn(kappa, theta))
            ratio = h / bound(np.linalg.norm(kappa))
            worst = max(worst, ratio)
    assert 0 < worst <= 1.0


def test_dependency_counts_the_nodes_a_weight_reaches():
    """Two hidden GNN layers on a path: θ_j reaches φ_{j−1}, φ_j, φ_{j+1} (3 nodes); one layer: φ_j only."""
    net = make_network("gnn", named_graph("path", 6), 2, 1, (2, 2))
    two = joint_hessian_bound(net, 1.0)
    assert two.reach == 3 and two.dependency == pytest.approx(math.sqrt(3))
    one_layer = joint_hessian_bound(make_network("gnn", named_graph("path", 6), 2, 1, (2,)), 1.0)
    assert one_layer.reach == 1 and one_layer.dependency == 1.0
    star = joint_hessian_bound(make_network("gnn", named_graph("star", 5), 2, 1, (2, 2)), 1.0)
    assert star.reach == 5  # the centre's weights reach every node


def test_rho_is_complete_only_when_every_output_depends_on_its_own_weights():
    A = named_graph("path", 3)
    kw = dict(lam_max=2.0, alpha1=1.0, alpha2=1.0, q_bar=0.1, qd_bar=0.1, n_agents=3, closed_degree=3)
    one = joint_hessian_bound(make_network("gnn", A, 2, 1, (2,)), 1.0)
    two = joint_hessian_bound(make_network("gnn", A, 2, 1, (2, 2)), 1.0)
    assert theorem_rho(one, one, **kw).complete
    assert not theorem_rho(two, one, **kw).complete
    assert "G not covered" in theorem_rho(one, two, **kw).to_dict()["kind"]


def test_compose_affine_matches_direct_evaluation():
    c = [2.0, 0.5, 3.0, 0.25]
    out = compose_affine(c, 1.5, 0.75)
    for s in (0.0, 0.3, 2.0, 10.0):
        direct = sum(cj * (1.5 + 0.75 * s) ** j for j, cj in enumerate(c))
        assert np.polyval(out[::-1], s) == pytest.approx(direct, rel=1e-13)
        assert np.polyval(out[::-1], s) >= direct


def test_input_gains_are_the_largest_singular_values():
    s1, s2 = input_gains(2.0, 3.0)
    assert s1 == pytest.approx(np.linalg.svd([[1, 0], [-2, 1]], compute_uv=False)[0], rel=1e-14)
    assert s2 == pytest.approx(np.linalg.svd([[1, 1, 0, 0], [2, 3, -1, -1]], compute_uv=False)[0], rel=1e-14)


def _remainder(net, kappa, th_hat, th_star):
    """χ = Φ(θ*) − Φ(θ̂) − ∇_θΦ(θ̂)·θ̃ (d_out x N), from CasADi's exact Jacobian."""
    kappa_s, theta_s, phi = net.symbols
    jac = ca.Function("j", [kappa_s, theta_s], [ca.jacobian(ca.vec(phi), ca.vec(theta_s))])
    tilde = (th_star - th_hat).reshape(-1, order="F")
    lin = np.asarray(jac(kappa, th_hat)) @ tilde
    return net.forward(kappa, th_star) - net.forward(kappa, th_hat) - lin.reshape(net.d_out, net.n_nodes, order="F")


def _controller_input(Q, adjacency):
    """R (2nN x N): column i stacks Q_m for m in the closed neighbourhood of i, zeros elsewhere."""
    n2, N = Q.shape
    R = np.zeros((n2 * N, N))
    for i in range(N):
        for m in range(N):
            if m == i or adjacency[i, m]:
                R[n2 * m : n2 * (m + 1), i] = Q[:, m]
    return R


def test_rho_bounds_the_remainder_terms_of_v_dot_on_random_states():
    """|r1ᵀℋχ1| + |r2ᵀχ2| ≤ ρ(‖ζ‖)‖ζ‖² for states built the way the closed loop builds its inputs."""
    n, N, alpha1, alpha2 = 1, 2, 1.5, 0.8
    A = named_graph("path", N)
    b = np.array([1.0, 0.0])
    H = interaction_matrix(A, b, n)
    lam_max = float(np.linalg.eigvalsh(H).max())
    net1 = make_network("gnn", A, 2 * n, n, (2,))
    net2 = make_network("gnn", A, 2 * n * N, n, (2,))
    rho = theorem_rho(
        joint_hessian_bound(net1, THETA_BAR),
        joint_hessian_bound(net2, THETA_BAR),
        lam_max=lam_max,
        alpha1=alpha1,
        alpha2=alpha2,
        q_bar=0.5,
        qd_bar=0.4,
        n_agents=N,
        closed_degree=2,
    ).rho
    rng = np.random.default_rng(11)
    ratios = []
    for _ in range(60):
        q0, q0d = _ball_point(rng, n, 0.5), _ball_point(rng, n, 0.4)
        qt, eh, r1, r2 = (rng.standard_normal((n, N)) * rng.uniform(0.1, 2.0) for _ in range(4))
        th1h, th1s = _weights_in_set(net1, rng, THETA_BAR), _weights_in_set(net1, rng, THETA_BAR)
        th2h, th2s = _weights_in_set(net2, rng, THETA_BAR), _weights_in_set(net2, rng, THETA_BAR)
        qt_dot, eh_dot = r1 - alpha1 * qt, r2 - alpha2 * eh
        Qhat0 = np.vstack([q0[:, None] - qt, q0d[:, None] - qt_dot])  # Φ1's inputs
        Q = np.vstack([q0[:, None] - qt - eh, q0d[:, None] - qt_dot - eh_dot])  # the agents' states
        chi1 = _remainder(net1, Qhat0, th1h, th1s)
        chi2 = _remainder(net2, _controller_input(Q, A), th2h, th2s)
        lhs = abs(r1.reshape(-1, order="F") @ H @ chi1.reshape(-1, order="F")) + abs(np.sum(r2 * chi2))
        parts = [qt, eh, r1, r2, th1s - th1h, th2s - th2h]
        s = math.sqrt(sum(float(np.sum(p * p)) for p in parts))
        ratios.append(lhs / (rho(s) * s * s))
    assert 0 < max(ratios) <= 1.0


def test_inconclusive_activation_is_reported_not_bounded():
    net = make_network("gnn", named_graph("path", 2), 2, 1, (2,), activation=ca.sin)
    bound = joint_hessian_bound(net, 1.0)
    assert bound.status == "inconclusive" and "activation" in bound.reason
    with pytest.raises(ValueError, match="h1"):
        theorem_rho(bound, bound, lam_max=1, alpha1=1, alpha2=1, q_bar=0, qd_bar=0, n_agents=2, closed_degree=2)
