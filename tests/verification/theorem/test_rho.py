"""verification.theorem.rho: the joint Hessian bound and ρ against exact derivatives and remainders."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import interaction_matrix, named_graph
from lbgnn_sym.networks import make_network
from verification.theorem.gains import Rho
from verification.theorem.rho import (
    ProjectedRho,
    certified_inverse,
    compose_affine,
    input_gains,
    joint_hessian_bound,
    projection_lower_constants,
    theorem_rho,
)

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


# --------------------------------------------------------------------------- the projection-aware ρ
PROJECTION_MARGIN = 0.1
THETA_STAR_BAR = THETA_BAR / math.sqrt(1 + PROJECTION_MARGIN)  # the projection's inner ball
PROJECTION_RADIUS = THETA_BAR + THETA_STAR_BAR  # every ‖θ̃_j‖ ≤ θ̄ + θ̄*


def _loop_setting():
    """The two-agent setting of the V̇ test above: (nets, ℋ, λ̄_ℋ, theorem_rho keywords)."""
    n, N = 1, 2
    A = named_graph("path", N)
    H = interaction_matrix(A, np.array([1.0, 0.0]), n)
    lam_max = float(np.linalg.eigvalsh(H).max())
    net1 = make_network("gnn", A, 2 * n, n, (2,))
    net2 = make_network("gnn", A, 2 * n * N, n, (2,))
    kw = dict(lam_max=lam_max, alpha1=1.5, alpha2=0.8, q_bar=0.5, qd_bar=0.4, n_agents=N, closed_degree=2)
    return A, H, net1, net2, kw


def _projected(net1, net2, kw, **extra):
    h1, h2 = joint_hessian_bound(net1, THETA_BAR), joint_hessian_bound(net2, THETA_BAR)
    return theorem_rho(h1, h2, **kw, projection_radius=PROJECTION_RADIUS, **extra)


def test_projection_option_leaves_todays_rho_unchanged():
    """Without ``projection_radius`` ρ is the plain polynomial; with it, ρ_T keeps the same coefficients."""
    _, _, net1, net2, kw = _loop_setting()
    h1, h2 = joint_hessian_bound(net1, THETA_BAR), joint_hessian_bound(net2, THETA_BAR)
    today = theorem_rho(h1, h2, **kw)
    proj = theorem_rho(h1, h2, **kw, projection_radius=PROJECTION_RADIUS)
    assert type(today.rho) is Rho and today.projection_radius is None
    assert "projection_rho_coefficients" not in today.to_dict()
    assert isinstance(proj.rho, ProjectedRho) and proj.rho.coefficients == today.rho.coefficients
    assert proj.fan_in == (1, 1) and proj.to_dict()["projection_radius"] == PROJECTION_RADIUS
    with pytest.raises(ValueError, match="projection_radius"):
        theorem_rho(h1, h2, **kw, projection_radius=-1.0)
    with pytest.raises(ValueError, match="fan_in"):
        theorem_rho(h1, h2, **kw, projection_radius=1.0, fan_in=(0, 1))


def test_projected_rho_is_a_nondecreasing_min_that_binds_at_large_zeta():
    """ρ(0) = ρ_T(0) = 0 < ρ_P(0); ρ = ρ_T < ρ_P near 0 and ρ = ρ_P < ρ_T at large ‖ζ‖; ρ nondecreasing."""
    _, _, net1, net2, kw = _loop_setting()
    rho = _projected(net1, net2, kw).rho
    today, proj = rho.parts
    assert rho(0.0) == today(0.0) <= 1e-300 < proj(0.0)
    assert rho(0.05) == today(0.05) < proj(0.05)
    assert rho(10.0) == proj(10.0) < today(10.0) / 5
    grid = np.concatenate([[0.0], np.geomspace(1e-6, 1e4, 4000)])
    values = np.array([rho(s) for s in grid])
    assert np.all(np.diff(values) >= 0)
    assert np.all(values == np.minimum([today(s) for s in grid], [proj(s) for s in grid]))


def test_inverse_of_the_min_is_the_larger_inverse_and_is_certified_on_its_side():
    """c(y) = sup{ρ ≤ y} = max(ρ_T⁻¹(y), ρ_P⁻¹(y)); ``below`` ≤ c ≤ ``above`` with ρ(below) ≤ y < ρ(above)."""
    _, _, net1, net2, kw = _loop_setting()
    theorem = _projected(net1, net2, kw)
    rho = theorem.rho
    today, proj = rho.parts
    for y in (1e-3, 0.5 * proj(0.0), proj(0.0), 2 * proj(0.0), 10.0, 1e4):
        c = rho.bar_inverse(y)
        parts = [today.bar_inverse(y)] + ([proj.bar_inverse(y - proj(0.0))] if y >= proj(0.0) else [])
        assert c == max(parts)
        lo, hi = theorem.inverse(y), theorem.inverse(y, side="above")
        assert rho(lo) <= y < rho(hi) and lo <= c * (1 + 1e-12) and hi >= c * (1 - 1e-12)
        assert hi - lo <= 1e-13 * hi
    assert 2 * today.bar_inverse(1e3) < rho.bar_inverse(1e3)  # where ρ_P binds, the projection widens 𝒟
    flat = ProjectedRho((0.0, 1.0), projection=(2.0,))  # a constant ρ_P: ρ ≤ 2 everywhere
    assert flat.bar_inverse(1.0) == pytest.approx(1.0) and flat.bar_inverse(2.0) == math.inf
    assert certified_inverse(flat, 2.5) == math.inf and math.isnan(certified_inverse(flat, -1.0))


def test_fan_in_counts_the_weights_a_node_depends_on():
    """Two hidden GNN layers on a path: φ_1 depends on θ_0, θ_1, θ_2; one layer or the DNN: on its own θ only."""
    two = joint_hessian_bound(make_network("gnn", named_graph("path", 4), 2, 1, (2, 2)), 1.0)
    assert two.fan_in == 3
    assert joint_hessian_bound(make_network("gnn", named_graph("path", 4), 2, 1, (2,)), 1.0).fan_in == 1
    assert joint_hessian_bound(make_network("dnn", named_graph("path", 4), 2, 1, (2, 2)), 1.0).fan_in == 1
    assert joint_hessian_bound(make_network("gnn", named_graph("star", 5), 2, 1, (2, 2)), 1.0).fan_in == 5


def _projection_pair(net, rng, antipodal: bool):
    """θ̂ (‖θ̂_j‖ ≤ θ̄) and θ* (‖θ*_j‖ ≤ θ̄*); antipodal: both on their spheres with θ* ∥ −θ̂ (‖θ̃_j‖ = T)."""
    th_hat = _weights_in_set(net, rng, THETA_BAR)
    if antipodal:
        th_hat *= THETA_BAR / np.linalg.norm(th_hat, axis=0)
        return th_hat, -th_hat * (THETA_STAR_BAR / THETA_BAR)
    return th_hat, _weights_in_set(net, rng, THETA_STAR_BAR)


@pytest.mark.parametrize("arch, hidden", [("gnn", (2, 2)), ("gat", (2,)), ("dnn", (3,))])
def test_projection_bounds_the_ensemble_remainder_linearly(arch, hidden):
    """‖χ‖ ≤ ½ M(‖κ‖) c √D T ‖θ̃‖ for θ̂ in the projection ball and θ* in its inner ball (exact χ)."""
    net = make_network(arch, named_graph("path", 3), 2, 2, hidden)
    bound = joint_hessian_bound(net, THETA_BAR)
    factor = 0.5 * bound.dependency * math.sqrt(bound.fan_in) * PROJECTION_RADIUS
    rng = np.random.default_rng(5)
    worst = 0.0
    for k in range(40):
        kappa = _ball_point(rng, (net.d_in, net.n_nodes), float(rng.uniform(0.1, 6.0)))
        th_hat, th_star = _projection_pair(net, rng, antipodal=k % 2 == 0)
        chi = _remainder(net, kappa, th_hat, th_star)
        tilde = np.linalg.norm(th_star - th_hat)
        worst = max(worst, np.linalg.norm(chi) / (factor * bound(np.linalg.norm(kappa)) * tilde))
    assert 0 < worst <= 1.0


def _vdot_remainder_problem(A, H, net1, net2, alpha1, alpha2, q_bar, qd_bar):
    """CasADi expressions of the remainder terms r1ᵀℋχ1 + r2ᵀχ2 of V̇ over the state, and the constraints.

    Variables: q̃, ê, r1, r2 (n x N), q0, q̇0 (n), θ̂1, θ1*, θ̂2, θ2* (p_y x N). Returns
    (x, objective, ‖ζ‖², constraint vector g, its upper bounds, unpack(x) → dict of arrays).
    """
    n, N = 1, A.shape[0]
    parts = {
        "qt": (n, N), "eh": (n, N), "r1": (n, N), "r2": (n, N), "q0": (n, 1), "q0d": (n, 1),
        "t1h": (net1.n_params, N), "t1s": (net1.n_params, N), "t2h": (net2.n_params, N), "t2s": (net2.n_params, N),
    }  # fmt: skip
    sym = {k: ca.SX.sym(k, *shape) for k, shape in parts.items()}
    x = ca.vertcat(*(ca.vec(sym[k]) for k in parts))
    ones = ca.DM.ones(1, N)
    qt_dot, eh_dot = sym["r1"] - alpha1 * sym["qt"], sym["r2"] - alpha2 * sym["eh"]
    qhat0 = ca.vertcat(sym["q0"] @ ones - sym["qt"], sym["q0d"] @ ones - qt_dot)
    Q = ca.vertcat(sym["q0"] @ ones - sym["qt"] - sym["eh"], sym["q0d"] @ ones - qt_dot - eh_dot)
    zero = ca.SX.zeros(2 * n, 1)
    R = ca.horzcat(*(ca.vertcat(*(Q[:, m] if (m == i or A[i, m]) else zero for m in range(N))) for i in range(N)))

    def chi(net, kappa, th_hat, th_star):
        k_s, t_s, phi = net.symbols
        f = ca.Function("f", [k_s, t_s], [phi])
        jac = ca.Function("j", [k_s, t_s], [ca.jacobian(ca.vec(phi), ca.vec(t_s))])
        lin = ca.reshape(jac(kappa, th_hat) @ ca.vec(th_star - th_hat), net.d_out, N)
        return f(kappa, th_star) - f(kappa, th_hat) - lin

    chi1 = chi(net1, qhat0, sym["t1h"], sym["t1s"])
    chi2 = chi(net2, R, sym["t2h"], sym["t2s"])
    objective = ca.vec(sym["r1"]).T @ ca.DM(H) @ ca.vec(chi1) + ca.sum1(ca.sum2(sym["r2"] * chi2))
    zeta = ca.vertcat(*(ca.vec(v) for v in (sym["qt"], sym["eh"], sym["r1"], sym["r2"])))
    zeta = ca.vertcat(zeta, ca.vec(sym["t1s"] - sym["t1h"]), ca.vec(sym["t2s"] - sym["t2h"]))
    g = [ca.sumsqr(sym["q0"]), ca.sumsqr(sym["q0d"])]
    ubg = [q_bar**2, qd_bar**2]
    for key, radius in (("t1h", THETA_BAR), ("t1s", THETA_STAR_BAR), ("t2h", THETA_BAR), ("t2s", THETA_STAR_BAR)):
        g += [ca.sumsqr(sym[key][:, j]) for j in range(N)]
        ubg += [radius**2] * N
    sizes = [int(np.prod(shape)) for shape in parts.values()]
    cuts = np.cumsum([0] + sizes)

    def unpack(v):
        v = np.asarray(v, dtype=float).ravel()
        return {k: v[cuts[a] : cuts[a + 1]].reshape(shape, order="F") for a, (k, shape) in enumerate(parts.items())}

    return x, objective, ca.sumsqr(zeta), ca.vertcat(*g), ubg, unpack


def _attained_ratio(state, A, H, net1, net2, alpha1, alpha2, q_bar, qd_bar, rho):
    """(|r1ᵀℋχ1| + |r2ᵀχ2|)/(ρ(‖ζ‖)‖ζ‖²) at a feasible state (pulled into the balls first), with numpy's exact χ."""
    st = dict(state)
    st["q0"] = st["q0"] * min(1.0, q_bar / max(np.linalg.norm(st["q0"]), 1e-300))
    st["q0d"] = st["q0d"] * min(1.0, qd_bar / max(np.linalg.norm(st["q0d"]), 1e-300))
    for key, radius in (("t1h", THETA_BAR), ("t1s", THETA_STAR_BAR), ("t2h", THETA_BAR), ("t2s", THETA_STAR_BAR)):
        st[key] = st[key] * np.minimum(1.0, radius / np.maximum(np.linalg.norm(st[key], axis=0), 1e-300))
    qt, eh, r1, r2 = st["qt"], st["eh"], st["r1"], st["r2"]
    qt_dot, eh_dot = r1 - alpha1 * qt, r2 - alpha2 * eh
    Qhat0 = np.vstack([st["q0"] - qt, st["q0d"] - qt_dot])
    Q = np.vstack([st["q0"] - qt - eh, st["q0d"] - qt_dot - eh_dot])
    chi1 = _remainder(net1, Qhat0, st["t1h"], st["t1s"])
    chi2 = _remainder(net2, _controller_input(Q, A), st["t2h"], st["t2s"])
    lhs = abs(r1.reshape(-1, order="F") @ H @ chi1.reshape(-1, order="F")) + abs(np.sum(r2 * chi2))
    pieces = [qt, eh, r1, r2, st["t1s"] - st["t1h"], st["t2s"] - st["t2h"]]
    s = math.sqrt(sum(float(np.sum(p * p)) for p in pieces))
    return lhs / (rho(s) * s * s), s


def _attack(radius, starts, rng, setting, rho, max_iter=150):
    """Largest attained ratio at ‖ζ‖ = radius: random feasible starts, then IPOPT on r1ᵀℋχ1 + r2ᵀχ2 (both signs)."""
    A, H, net1, net2, kw = setting
    args = (A, H, net1, net2, kw["alpha1"], kw["alpha2"], kw["q_bar"], kw["qd_bar"])
    x, obj, zeta_sq, g, ubg, unpack = _vdot_remainder_problem(*args)
    worst = 0.0
    for sign in (1.0, -1.0):
        nlp = {"x": x, "f": -sign * obj, "g": ca.vertcat(g, zeta_sq)}
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": max_iter}
        solver = ca.nlpsol("attack", "ipopt", nlp, opts)
        for _ in range(starts):
            x0 = rng.standard_normal(x.shape[0]) * 0.3
            st = unpack(x0)
            for key, net in (("t1", net1), ("t2", net2)):
                st[key + "h"], st[key + "s"] = _projection_pair(net, rng, antipodal=bool(rng.integers(2)))
            x0 = np.concatenate([st[k].ravel(order="F") for k in st])
            sol = solver(x0=x0, lbg=[0.0] * len(ubg) + [radius**2], ubg=ubg + [radius**2])
            ratio, _ = _attained_ratio(unpack(sol["x"]), *args, rho)
            worst = max(worst, ratio)
    return worst


@pytest.mark.parametrize("radius", [0.3, 2.0, 10.0])
def test_projection_aware_rho_bounds_the_remainder_terms_of_v_dot_under_attack(radius):
    """IPOPT maximises the remainder terms of V̇ at ‖ζ‖ = radius over 𝒟's states, θ̂ in the ball, θ* in the inner ball.

    The three radii are below, near and above where ρ_P takes over from ρ_T (at 10, ρ = ρ_P).
    """
    setting = _loop_setting()
    rho = _projected(*setting[2:4], setting[4]).rho
    worst = _attack(radius, 3, np.random.default_rng(17), setting, rho)
    assert 0 < worst <= 1.0


@pytest.mark.parametrize("m", [1e-3, 0.5, 3.0, 40.0])
def test_projection_lower_constants_are_below_rho_p(m):
    """ρ_P(s) ≥ P1·m·s and ≥ P2·m²·s² at α1 = α2 = m (what the necessary condition's high tail may use)."""
    _, _, net1, net2, kw = _loop_setting()
    h1, h2 = joint_hessian_bound(net1, THETA_BAR), joint_hessian_bound(net2, THETA_BAR)
    kw = kw | dict(alpha1=m, alpha2=m)
    rho = theorem_rho(h1, h2, **kw, projection_radius=PROJECTION_RADIUS).rho
    p1, p2 = projection_lower_constants(
        h1, h2, lam_max=kw["lam_max"], closed_degree=2, projection_radius=PROJECTION_RADIUS, fan_in=(1, 1)
    )
    assert p1 > 0 and p2 > 0
    for s in np.geomspace(1e-4, 1e4, 50):
        proj = rho.projection_part(s)
        assert proj >= p1 * m * s and proj >= p2 * m * m * s * s
