"""verification.theorem.rho: the cross-node term G, its certified bound and its absorption into ρ (ρ_G = ε4 K)."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import interaction_matrix, named_graph
from lbgnn_sym.networks import make_network
from sims.model.control import network_terms
from verification.theorem.rho import (
    certified_inverse,
    cross_node_bound,
    joint_hessian_bound,
    theorem_rho,
)

THETA_BAR, THETA_STAR = 0.7, 0.6
KW: dict[str, Any] = dict(lam_max=2.0, alpha1=1.0, alpha2=1.0, q_bar=0.1, qd_bar=0.1)


def _ball_point(rng, shape, radius):
    x = rng.standard_normal(shape)
    return x * (radius * rng.uniform(0.3, 1.0) ** (1 / x.size) / np.linalg.norm(x))


def _per_node(net, rng, radius, sphere=False):
    """p x N with every ‖θ_j‖ ≤ radius (= radius on the sphere when ``sphere``)."""
    cols = [_ball_point(rng, net.n_params, radius) for _ in range(net.n_nodes)]
    if sphere:
        cols = [c * (radius / np.linalg.norm(c)) for c in cols]
    return np.column_stack(cols)


def _jacobian(net):
    """(κ, θ) ↦ ∇_θ vec Φ (d_out N x p N): block (i, j) is ∇_{θ_j}φ_i, exact (CasADi)."""
    kappa, theta, phi = net.symbols
    return ca.Function("J", [kappa, theta], [ca.jacobian(ca.vec(phi), ca.vec(theta))])


def _blocks(net, J, i):
    return [
        J[i * net.d_out : (i + 1) * net.d_out, j * net.n_params : (j + 1) * net.n_params] for j in range(net.n_nodes)
    ]


def _cross_node(net, J, th_star):
    """G (d_out x N): column i = Σ_{j≠i} ∇_{θ̂_j}φ̂_i (θ*_j − θ*_i)."""
    cols = []
    for i in range(net.n_nodes):
        blocks = _blocks(net, J, i)
        cols.append(sum(blocks[j] @ (th_star[:, j] - th_star[:, i]) for j in range(net.n_nodes) if j != i))
    return np.column_stack(cols)


def _gradient_sum(net, J):
    """max_i Σ_{j≠i} ‖∇_{θ_j}φ_i‖₂ at one point."""
    return max(
        sum(np.linalg.norm(b, 2) for j, b in enumerate(_blocks(net, J, i)) if j != i) for i in range(net.n_nodes)
    )


CASES = [("gnn", (3, 2), "path", 3), ("gat", (2, 2), "path", 3), ("gnn", (2, 2, 2), "star", 4)]


@pytest.mark.parametrize("arch, hidden, graph, n", CASES)
def test_bound_dominates_exact_gradient_sums_and_g_on_random_points(arch, hidden, graph, n):
    """Σ_{j≠i}‖∇_{θ_j}φ_i‖₂ ≤ Γ(‖κ‖_F) and ‖G_i‖ ≤ g(‖κ‖_F), θ̂ in the ball (also on its sphere), θ* in the inner one."""
    net = make_network(arch, named_graph(graph, n), 2, 2, hidden)
    bound = cross_node_bound(net, THETA_BAR, THETA_STAR)
    assert bound.status == "upper_bound" and not bound.vanishes
    jac = _jacobian(net)
    rng = np.random.default_rng(5)
    grad_ratio = g_ratio = 0.0
    for k in range(40):
        kappa = _ball_point(rng, (net.d_in, net.n_nodes), float(rng.uniform(0.05, 4.0)))
        r = float(np.linalg.norm(kappa))
        th_hat = _per_node(net, rng, THETA_BAR, sphere=k % 2 == 0)
        th_star = _per_node(net, rng, THETA_STAR, sphere=True)
        J = np.asarray(jac(kappa, th_hat))
        gamma = sum(c * r**e for e, c in enumerate(bound.gradient_sum))
        grad_ratio = max(grad_ratio, _gradient_sum(net, J) / gamma)
        G = _cross_node(net, J, th_star)
        g_ratio = max(g_ratio, np.linalg.norm(G, axis=0).max() / bound(r))
        assert np.linalg.norm(G) <= bound.ensemble(r, net.n_nodes)
    print(f"{arch}{hidden} {graph}{n}: gradient sum attained/certified {grad_ratio:.3g}, |G_i| {g_ratio:.3g}")
    assert 0 < grad_ratio <= 1.0 and 0 < g_ratio <= 1.0


def _attack_g(net, i, radius, rng, restarts):
    """max ‖G_i‖ over ‖κ‖_F ≤ radius, ‖θ̂_j‖ ≤ θ̄, ‖θ*_j‖ ≤ θ̄* by IPOPT from random starts (a lower estimate)."""
    kappa, theta, phi = net.symbols
    star = ca.SX.sym("star", net.n_params, net.n_nodes)
    G = sum(ca.jacobian(phi[:, i], theta[:, j]) @ (star[:, j] - star[:, i]) for j in range(net.n_nodes) if j != i)
    x = ca.vertcat(ca.vec(kappa), ca.vec(theta), ca.vec(star))
    cons = [ca.sumsqr(kappa)] + [ca.sumsqr(theta[:, j]) for j in range(net.n_nodes)]
    cons += [ca.sumsqr(star[:, j]) for j in range(net.n_nodes)]
    ub = [radius**2] + [THETA_BAR**2] * net.n_nodes + [THETA_STAR**2] * net.n_nodes
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 300, "ipopt.tol": 1e-9}
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": -ca.sumsqr(G), "g": ca.vertcat(*cons)}, opts)
    value = ca.Function("G", [kappa, theta, star], [ca.norm_2(G)])
    best = 0.0
    for _ in range(restarts):
        x0 = np.concatenate(
            [
                _ball_point(rng, net.d_in * net.n_nodes, radius),
                _per_node(net, rng, THETA_BAR).reshape(-1, order="F"),
                _per_node(net, rng, THETA_STAR).reshape(-1, order="F"),
            ]
        )
        xs = np.asarray(solver(x0=x0, lbg=0.0, ubg=ub)["x"]).ravel()
        best = max(best, float(value(*_into_sets(net, xs, radius))))  # evaluated at a feasible point
    return best


def _into_sets(net, xs, radius):
    """Split IPOPT's solution into (κ, θ̂, θ*) and scale each into its ball (IPOPT may overstep by ~1e-8)."""
    nk, nt = net.d_in * net.n_nodes, net.n_params * net.n_nodes
    kappa = xs[:nk].reshape(net.d_in, net.n_nodes, order="F")
    kappa = kappa * min(1.0, radius / np.linalg.norm(kappa))
    out = [kappa]
    for block, bound in ((xs[nk : nk + nt], THETA_BAR), (xs[nk + nt :], THETA_STAR)):
        th = block.reshape(net.n_params, net.n_nodes, order="F")
        out.append(th * np.minimum(1.0, bound / np.linalg.norm(th, axis=0)))
    return out


def _attacked_ratio(arch, hidden, radius, restarts):
    net = make_network(arch, named_graph("path", 3), 2, 2, hidden)
    bound = cross_node_bound(net, THETA_BAR, THETA_STAR)
    rng = np.random.default_rng(17)
    attained = max(_attack_g(net, i, radius, rng, restarts) for i in range(net.n_nodes))
    ratio = attained / bound(radius)
    print(
        f"{arch}{hidden} r={radius}: max |G_i| attained {attained:.4g}, "
        f"certified {bound(radius):.4g}, ratio {ratio:.3g}"
    )
    return ratio


ATTACKED = [("gnn", (3, 2)), ("gat", (2, 2)), ("gnn", (2, 2, 2))]


@pytest.mark.parametrize("arch, hidden", ATTACKED)
@pytest.mark.parametrize("radius", [0.2, 3.0])
def test_bound_dominates_g_under_attack(arch, hidden, radius):
    """IPOPT maximises ‖G_i‖ over inputs and both weight sets (path of 3, every node i): attained ≤ certified."""
    assert 0 < _attacked_ratio(arch, hidden, radius, restarts=4) <= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("arch, hidden", ATTACKED)
@pytest.mark.parametrize("radius", [0.05, 1.0, 10.0])
def test_bound_dominates_g_under_longer_attack(arch, hidden, radius):
    assert 0 < _attacked_ratio(arch, hidden, radius, restarts=20) <= 1.0


def _closed_loop_residual(net, kappa, th_hat, th_star):
    """φ(θ*) − [φ̂ + correction] − (Σ_j ∇_{θ̂_j}φ̂_i) θ̃_i per column, with the observer's correction of the codebase."""
    k_s = ca.SX.sym("k", net.d_in, net.n_nodes)
    t_s = ca.SX.sym("t", net.n_params, net.n_nodes)
    w_s = ca.SX.sym("w", net.d_out, net.n_nodes)
    phi, corr, _ = network_terms(net, k_s, t_s, w_s)
    f = ca.Function("f", [k_s, t_s, w_s], [phi, corr])
    phi_hat, correction = (np.asarray(v) for v in f(kappa, th_hat, np.zeros((net.d_out, net.n_nodes))))
    J = np.asarray(_jacobian(net)(kappa, th_hat))
    tilde = th_star - th_hat
    own = np.column_stack([sum(_blocks(net, J, i)) @ tilde[:, i] for i in range(net.n_nodes)])
    return net.forward(kappa, th_star) - phi_hat - correction - own, J


def _remainder(net, J, kappa, th_hat, th_star):
    """χ_T = Φ(θ*) − Φ(θ̂) − ∇_θΦ(θ̂)·θ̃ (the Lagrange remainder today's ρ bounds)."""
    lin = J @ (th_star - th_hat).reshape(-1, order="F")
    return net.forward(kappa, th_star) - net.forward(kappa, th_hat) - lin.reshape(net.d_out, -1, order="F")


def test_planted_g_is_the_closed_loop_residual_beyond_the_remainder_nonzero_at_depth_two():
    """Depth-2 GNN on a path of 3, distinct θ*_j: ṙ1's residual = χ_T + G with G ≠ 0 (the observer's own correction)."""
    net = make_network("gnn", named_graph("path", 3), 2, 2, (3, 2))
    rng = np.random.default_rng(2)
    kappa = _ball_point(rng, (net.d_in, net.n_nodes), 1.5)
    th_hat, th_star = _per_node(net, rng, THETA_BAR), _per_node(net, rng, THETA_STAR, sphere=True)
    residual, J = _closed_loop_residual(net, kappa, th_hat, th_star)
    G = _cross_node(net, J, th_star)
    np.testing.assert_allclose(residual - _remainder(net, J, kappa, th_hat, th_star), G, atol=1e-12)
    assert np.linalg.norm(G) > 1e-3
    same = np.repeat(th_star[:, :1], net.n_nodes, axis=1)  # agreeing ideal weights: G = 0
    assert np.linalg.norm(_cross_node(net, J, same)) == 0.0


def test_planted_g_vanishes_for_one_hidden_layer_on_two_nodes():
    """Depth 1, N = 2: ∇_{θ_j}φ_i = 0 for j ≠ i, so G = 0 exactly, the bound vanishes and ρ is unchanged."""
    net = make_network("gnn", named_graph("path", 2), 2, 2, (3,))
    rng = np.random.default_rng(4)
    kappa = _ball_point(rng, (net.d_in, net.n_nodes), 1.5)
    th_hat, th_star = _per_node(net, rng, THETA_BAR), _per_node(net, rng, THETA_STAR, sphere=True)
    residual, J = _closed_loop_residual(net, kappa, th_hat, th_star)
    assert np.all(_cross_node(net, J, th_star) == 0.0)
    np.testing.assert_allclose(residual, _remainder(net, J, kappa, th_hat, th_star), atol=1e-13)
    g = cross_node_bound(net, THETA_BAR, THETA_STAR)
    assert g.vanishes
    h = joint_hessian_bound(net, THETA_BAR)
    kw: dict[str, Any] = KW | dict(n_agents=2, closed_degree=2)
    extras: list[dict[str, Any]] = [{}, {"projection_radius": THETA_BAR + THETA_STAR}]
    for extra in extras:
        plain = theorem_rho(h, h, **kw, **extra)
        with_g = theorem_rho(h, h, **kw, **extra, cross_node=(g, g), epsilon4=3.0)
        assert with_g.rho == plain.rho and with_g.complete and plain.complete


def test_dnn_bound_vanishes():
    assert cross_node_bound(make_network("dnn", named_graph("path", 3), 2, 2, (3, 2)), THETA_BAR, THETA_STAR).vanishes


def _deep_pair(n=3):
    A = named_graph("path", n)
    net = make_network("gnn", A, 2, 2, (2, 2))
    return A, net, joint_hessian_bound(net, THETA_BAR), cross_node_bound(net, THETA_BAR, THETA_STAR)


def test_rho_with_g_is_complete_positive_at_zero_and_linear_in_eps4():
    _, net, h, g = _deep_pair()
    kw: dict[str, Any] = KW | dict(n_agents=3, closed_degree=3)
    plain = theorem_rho(h, h, **kw)
    assert not plain.complete
    with pytest.raises(ValueError, match="epsilon4"):
        theorem_rho(h, h, **kw, cross_node=(g, g))
    one = theorem_rho(h, h, **kw, cross_node=(g, g), epsilon4=1.0)
    two = theorem_rho(h, h, **kw, cross_node=(g, g), epsilon4=2.0)
    assert one.complete and one.covers_cross_node and one.to_dict()["covers_cross_node"]
    assert "covers_cross_node" not in plain.to_dict() and plain.to_dict()["kind"].endswith("(G not covered)")
    k0 = one.cross_node_coefficients[0]
    # K(0) = ½ max(λ̄ g1(√N Q̄)², g2(√d̄ √N Q̄)²) > 0
    assert k0 >= 0.5 * KW["lam_max"] * g(one.input_offset1) ** 2 * (1 - 1e-12) and k0 > 0
    assert one.rho(0.0) >= k0 and two.rho(0.0) >= 2 * k0
    for s in (0.0, 0.3, 2.0, 10.0):
        assert plain.rho(s) < one.rho(s) < two.rho(s)
        assert two.rho(s) - plain.rho(s) == pytest.approx(2 * (one.rho(s) - plain.rho(s)), rel=1e-9)
    proj = theorem_rho(h, h, **kw, cross_node=(g, g), epsilon4=1.0, projection_radius=THETA_BAR + THETA_STAR)
    for s in (0.0, 1.0, 50.0):
        assert proj.rho(s) <= one.rho(s) and proj.rho(s) >= k0
    # the domain radius with ρ(0) > 0: sup{s : ρ(s) ≤ v}, and ρ̄⁻¹(v − ρ(0)) agrees with it
    v = 3 * one.rho(0.0)
    c = one.inverse(v)
    assert one.rho(c) <= v < one.rho(c * 1.001)
    assert one.rho.bar_inverse(v - one.rho(0.0)) == pytest.approx(c, rel=1e-9)
    assert math.isnan(certified_inverse(one.rho, 0.5 * one.rho(0.0)))  # ρ(0) > value: 𝒟 empty
    assert one.upsilon_floor(3, KW["lam_max"], 0.1) == pytest.approx(3 * 3.0 * k0 / 0.2, rel=1e-12)


def test_rho_with_g_bounds_the_closed_loop_terms_of_v_dot_on_random_states():
    """|r1ᵀℋ(χ1 + G1)| + |r2ᵀ(χ2 + G2)| ≤ ρ(‖ζ‖)‖ζ‖² + N(1 + λ̄_ℋ)/(2ε4) (eqs. ``chi-lagrange-1``/``-2``)."""
    n, N, alpha1, alpha2, q_bar, qd_bar = 1, 3, 1.2, 0.9, 0.5, 0.4
    A = named_graph("path", N)
    H = interaction_matrix(A, np.array([1.0, 0.0, 0.0]), n)
    lam_max = float(np.linalg.eigvalsh(H).max())
    net1 = make_network("gnn", A, 2 * n, n, (2, 2))
    net2 = make_network("gnn", A, 2 * n * N, n, (2, 2))
    cross = (cross_node_bound(net1, THETA_BAR, THETA_STAR), cross_node_bound(net2, THETA_BAR, THETA_STAR))
    h1, h2 = joint_hessian_bound(net1, THETA_BAR), joint_hessian_bound(net2, THETA_BAR)
    kw: dict[str, Any] = dict(
        lam_max=lam_max, alpha1=alpha1, alpha2=alpha2, q_bar=q_bar, qd_bar=qd_bar, n_agents=N, closed_degree=3
    )
    jac1, jac2 = _jacobian(net1), _jacobian(net2)
    rng = np.random.default_rng(8)
    worst: dict[float, float] = {}
    for eps4 in (0.05, 1.0, 20.0):
        rho = theorem_rho(h1, h2, **kw, cross_node=cross, epsilon4=eps4).rho
        ups = N * (1 + lam_max) / (2 * eps4)
        for _ in range(25):
            q0, q0d = _ball_point(rng, n, q_bar), _ball_point(rng, n, qd_bar)
            qt, eh, r1, r2 = (rng.standard_normal((n, N)) * rng.uniform(0.05, 2.0) for _ in range(4))
            th1h, th1s = _per_node(net1, rng, THETA_BAR), _per_node(net1, rng, THETA_STAR, sphere=True)
            th2h, th2s = _per_node(net2, rng, THETA_BAR), _per_node(net2, rng, THETA_STAR, sphere=True)
            qt_dot, eh_dot = r1 - alpha1 * qt, r2 - alpha2 * eh
            kappa1 = np.vstack([q0[:, None] - qt, q0d[:, None] - qt_dot])
            Q = np.vstack([q0[:, None] - qt - eh, q0d[:, None] - qt_dot - eh_dot])
            kappa2 = _controller_input(Q, A)
            J1, J2 = np.asarray(jac1(kappa1, th1h)), np.asarray(jac2(kappa2, th2h))
            e1 = _remainder(net1, J1, kappa1, th1h, th1s) + _cross_node(net1, J1, th1s)
            e2 = _remainder(net2, J2, kappa2, th2h, th2s) + _cross_node(net2, J2, th2s)
            lhs = abs(r1.reshape(-1, order="F") @ H @ e1.reshape(-1, order="F")) + abs(np.sum(r2 * e2))
            parts = [qt, eh, r1, r2, th1s - th1h, th2s - th2h]
            s = math.sqrt(sum(float(np.sum(p * p)) for p in parts))
            worst[eps4] = max(worst.get(eps4, 0.0), lhs / (rho(s) * s * s + ups))
    print("attained/certified of the V-dot terms with G, per eps4:", {k: f"{v:.3g}" for k, v in worst.items()})
    assert all(0 < v <= 1.0 for v in worst.values())


def _controller_input(Q, adjacency):
    """R (2nN x N): column i stacks Q_m for m in the closed neighbourhood of i, zeros elsewhere."""
    n2, N = Q.shape
    R = np.zeros((n2 * N, N))
    for i in range(N):
        for m in range(N):
            if m == i or adjacency[i, m]:
                R[n2 * m : n2 * (m + 1), i] = Q[:, m]
    return R
