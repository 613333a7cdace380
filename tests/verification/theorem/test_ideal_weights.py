"""Ideal weights θ* and the approximation errors ε̄ (verification.theorem.ideal_weights)."""

import json
import math

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.activation import Activation
from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.verdict import Verdict
from verification.theorem import ideal_weights as iw

PATH2 = named_graph("path", 2)
PATH3 = named_graph("path", 3)


def planted(net, seed, norm):
    """Random weights with ‖θ_j‖ = norm for every node."""
    theta = np.random.default_rng(seed).standard_normal((net.n_params, net.n_nodes))
    return theta * (norm / np.linalg.norm(theta, axis=0))


def network_target(net, theta):
    return lambda kappa: net.forward(kappa, theta)


# --------------------------------------------------------------------------- planted targets
@pytest.mark.parametrize(
    ("arch", "graph", "hidden", "method", "seed"),
    [
        ("gnn", PATH3, (3, 3), "lm", 2),
        ("dnn", PATH2, (3,), "lm", 0),
        ("gat", PATH2, (3,), "lm", 0),
        ("gnn", PATH2, (3,), "ipopt", 0),
    ],
)
def test_a_planted_network_is_recovered_as_a_function(arch, graph, hidden, method, seed):
    net = make_network(arch, graph, 2, 1, hidden)
    theta_p = planted(net, seed, 3.0)  # ‖θp,j‖ = 3 < θ̄ = 10
    rng = np.random.default_rng(100 + seed)
    theta0 = theta_p + 0.05 * rng.standard_normal(theta_p.shape)  # a start in the basin (the fit is non-convex)
    res = iw.fit_ideal_weights(
        net, network_target(net, theta_p), radius=2.0, theta_bar=10.0, sigma=0.0,
        n_samples=60, n_heldout=40, tol=1e-14, method=method, theta0=theta0,
    )  # fmt: skip
    assert res.loss < 1e-20 and res.loss_reg == 0.0
    assert 0 <= res.eps_sampled < 1e-6
    assert 0 <= res.eps_heldout < 1e-6  # the function, not only the training points
    assert not any(res.constraint_active)
    assert res.theta.shape == (net.n_params, net.n_nodes)


@pytest.mark.parametrize("method", ["lm", "ipopt"])
def test_a_planted_linear_network_is_recovered_exactly_from_a_random_start(method):
    # hidden=() is the per-node linear map φ_i = W_iᵀ κ̄_i: the loss is a convex quadratic and θp is identifiable
    net = make_network("gnn", PATH3, 2, 2, ())
    theta_p = planted(net, 5, 1.5)
    res = iw.fit_ideal_weights(
        net, network_target(net, theta_p), radius=1.0, theta_bar=2.0, sigma=0.0,
        n_samples=30, n_heldout=10, n_starts=2, tol=1e-14, method=method, seed=2,
    )  # fmt: skip
    np.testing.assert_allclose(res.theta, theta_p, atol=1e-8)
    assert res.eps_heldout < 1e-8
    assert res.success


def test_the_limited_memory_ipopt_reaches_the_same_convex_minimum():
    net = make_network("dnn", PATH2, 2, 1, ())
    target = iw.per_node(lambda k: np.array([3.0 * k[0] - 2.0 * k[1] + 0.5]))
    common = dict(radius=1.0, theta_bar=10.0, sigma=0.01, n_samples=40, n_heldout=10, tol=1e-12)
    lbfgs = iw.fit_ideal_weights(net, target, method="ipopt-lbfgs", **common)
    lm = iw.fit_ideal_weights(net, target, method="lm", **common)
    assert lbfgs.method == "ipopt-lbfgs" and lbfgs.success
    np.testing.assert_allclose(lbfgs.theta, lm.theta, atol=1e-6)


def test_lm_and_ipopt_agree_on_a_strictly_convex_problem_with_binding_constraints():
    net = make_network("dnn", PATH2, 2, 1, ())
    target = iw.per_node(lambda k: np.array([30.0 * k[0] - 20.0 * k[1] + 5.0]))
    common = dict(radius=1.0, theta_bar=2.0, sigma=0.1, n_samples=40, n_heldout=10, tol=1e-12)
    lm = iw.fit_ideal_weights(net, target, method="lm", **common)
    ip = iw.fit_ideal_weights(net, target, method="ipopt", **common)
    assert all(lm.constraint_active) and all(ip.constraint_active)
    np.testing.assert_allclose(lm.theta, ip.theta, atol=1e-6)
    assert lm.loss == pytest.approx(ip.loss, rel=1e-9)
    assert all(m > 0 for m in lm.multipliers) and all(m > 0 for m in ip.multipliers)


# --------------------------------------------------------------------------- binding constraints
def test_a_target_too_large_for_theta_bar_activates_the_constraint():
    net = make_network("dnn", PATH2, 2, 1, (3,))
    target = iw.per_node(lambda k: np.array([100.0 * (k[0] + k[1])]))
    config = iw.IdealWeightsConfig(radius=1.0, theta_bar=1.0, sigma=0.0, n_samples=50, n_heldout=30, max_iter=100)
    res = iw.fit_ideal_weights(net, target, config)
    assert any(res.constraint_active)
    assert max(res.node_norms) <= 1.0 * (1 + 1e-8)
    assert np.all(np.linalg.norm(res.theta, axis=0) <= 1.0)  # the projection keeps θ* inside 𝕗 exactly
    # ‖F − Φ‖ ≥ ‖F‖ − ‖Φ‖ and ‖Φ‖ ≤ √N θ̄ √(d^(k-1) + 1) = √2 · 1 · 2 on every sample
    train, _ = iw.make_losses(net, target, config)
    largest_f = float(np.max(np.linalg.norm(train.values.reshape(train.n_samples, -1), axis=1)))
    assert res.phi_bound == pytest.approx(2 * math.sqrt(2), rel=1e-15)
    assert res.eps_sampled >= largest_f - 2 * math.sqrt(2) > 100
    # the KKT condition on an active node: the gradient of L̂ is anti-parallel to θ_j
    _, grad = train.gauss_newton(res.theta)
    for j in np.flatnonzero(res.constraint_active):
        g, t = grad.reshape(res.theta.shape, order="F")[:, j], res.theta[:, j]
        assert g @ t / (np.linalg.norm(g) * np.linalg.norm(t)) < -0.999


# --------------------------------------------------------------------------- the certified bound
def test_eps_upper_is_the_hand_formula_rounded_up():
    net = make_network("gnn", PATH3, 2, 1, (3, 3))
    target = iw.per_node(lambda k: np.array([np.sin(k[0])]))  # |f| ≤ 1 per node, so ‖F‖ ≤ √3 ≤ 5
    res = iw.fit_ideal_weights(
        net, target, radius=1.5, theta_bar=2.0, target_bound=5.0, n_samples=20, n_heldout=20, max_iter=20
    )
    exact = 5.0 + math.sqrt(3) * 2.0 * math.sqrt(3 + 1)  # target_bound + √N θ̄ √(d^(k-1) + 1)
    assert exact <= res.eps_upper <= exact * (1 + 1e-14)
    assert res.eps_upper > 5.0 + 4 * math.sqrt(3)  # strictly above the round-to-nearest value
    assert res.eps_upper >= res.eps_heldout >= 0 and res.eps_upper >= res.eps_sampled >= 0
    assert "target_bound" in res.eps_upper_reason


def test_the_output_bound_of_a_linear_network_uses_the_input_radius():
    net = make_network("dnn", PATH3, 2, 1, ())
    bound, _ = iw.output_bound(net, 2.0, 3.0)
    exact = math.sqrt(3) * 2.0 * math.sqrt(3.0**2 + 1)
    assert exact <= bound <= exact * (1 + 1e-14)
    # attained: φ_i = W_iᵀ κ̄_i with W_i = θ̄ κ̄_i/‖κ̄_i‖ and ‖κ_i‖ = r on every node
    kappa = np.tile([[3.0], [0.0]], (1, 3))
    kbar = np.vstack([kappa, np.ones((1, 3))])
    theta = 2.0 * kbar / np.linalg.norm(kbar, axis=0)
    assert np.linalg.norm(net.forward(kappa, theta)) == pytest.approx(exact, rel=1e-14)


@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_eps_upper_bounds_the_sampled_errors_for_every_architecture(arch):
    net = make_network(arch, PATH3, 2, 2, (3,))
    target = iw.per_node(lambda k: np.array([np.tanh(3 * k[0]), 2 * np.cos(k[1])]))  # ‖f‖ ≤ √5
    res = iw.fit_ideal_weights(
        net, target, radius=2.0, theta_bar=3.0, target_bound=math.sqrt(15), n_samples=30, n_heldout=30, max_iter=15
    )
    assert res.eps_upper >= res.eps_heldout >= 0
    assert res.eps_upper >= res.eps_sampled >= 0


def test_eps_upper_is_none_with_a_reason_when_it_cannot_be_certified():
    target = iw.per_node(lambda k: np.array([k[0]]))
    net = make_network("dnn", PATH2, 1, 1, (2,))
    res = iw.fit_ideal_weights(net, target, radius=1.0, theta_bar=1.0, n_samples=5, n_heldout=5, max_iter=3)
    assert res.eps_upper is None and "target_bound" in res.eps_upper_reason
    assert res.phi_bound == pytest.approx(math.sqrt(2) * math.sqrt(3), rel=1e-15)
    isru = Activation(lambda x: x / ca.sqrt(1 + x**2), "isru")
    other = make_network("dnn", PATH2, 1, 1, (2,), activation=isru)
    res = iw.fit_ideal_weights(
        other, target, radius=1.0, theta_bar=1.0, target_bound=2.0, n_samples=5, n_heldout=5, max_iter=3
    )
    assert res.eps_upper is None and res.phi_bound is None and "tanh" in res.eps_upper_reason


def test_a_target_bound_below_a_sampled_value_is_rejected():
    net = make_network("dnn", PATH2, 1, 1, (2,))
    with pytest.raises(ValueError, match=r"^target_bound: "):
        iw.fit_ideal_weights(net, iw.per_node(lambda k: np.array([10.0])), radius=1.0, theta_bar=1.0, target_bound=1.0)


def test_the_result_is_strict_json_with_labelled_estimates():
    net = make_network("gnn", PATH2, 1, 1, (2,))
    res = iw.fit_ideal_weights(
        net, iw.per_node(lambda k: np.array([k[0]])), radius=1.0, theta_bar=1.0, n_samples=8, n_heldout=8, max_iter=5
    )
    out = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert out["eps_sampled"]["kind"] == out["eps_heldout"]["kind"] == "sampled_max (lower estimate)"
    assert out["eps_upper"]["kind"] == "certified upper bound" and out["eps_upper"]["value"] is None
    assert out["eps_heldout"]["value"] == res.eps_heldout
    assert np.array(out["theta"]).shape == (net.n_params, 2)
    assert out["config"]["radius"] == 1.0 and out["method"] == "lm"


# --------------------------------------------------------------------------- sampling
def test_the_default_samples_are_uniform_in_the_node_balls_and_seeded():
    net = make_network("dnn", PATH3, 3, 1, ())
    config = iw.IdealWeightsConfig(radius=2.0, theta_bar=1.0, n_samples=3000, n_heldout=5, seed=7)
    target = iw.per_node(lambda k: k[:1])
    train, held = iw.make_losses(net, target, config)
    norms = np.linalg.norm(train.kappa, axis=1)  # (S, N)
    assert np.all(norms <= 2.0)
    u = (norms / 2.0) ** 3  # uniform in a 3-ball: (‖x‖/r)^3 ~ U(0, 1)
    assert np.mean(u) == pytest.approx(0.5, abs=0.02) and np.mean(u < 0.25) == pytest.approx(0.25, abs=0.02)
    np.testing.assert_array_equal(train.values[:, 0, :], train.kappa[:, 0, :])
    again, _ = iw.make_losses(net, target, config)
    np.testing.assert_array_equal(again.kappa, train.kappa)
    other, _ = iw.make_losses(net, target, iw.IdealWeightsConfig(radius=2.0, theta_bar=1.0, n_samples=3000, seed=8))
    assert not np.array_equal(other.kappa, train.kappa)
    assert held.n_samples == 5 and not np.array_equal(held.kappa, train.kappa[:5])


def test_masked_inputs_for_phi2_follow_the_closed_neighbourhoods():
    mask = iw.closed_neighbourhood_mask(PATH3, 2)  # R_i ∈ R^{2·3}, blocks of 2 rows
    assert mask.shape == (6, 3)
    np.testing.assert_array_equal(mask[:, 0], [1, 1, 1, 1, 0, 0])
    np.testing.assert_array_equal(mask[:, 1], [1, 1, 1, 1, 1, 1])
    sampler = iw.ball_sampler(4.0, mask)
    draw = sampler(np.random.default_rng(0), 200)
    assert draw.shape == (200, 6, 3)
    assert np.all(draw[:, ~mask] == 0) and np.all(np.linalg.norm(draw, axis=1) <= 4.0)
    net = make_network("dnn", PATH3, 6, 1, (2,))
    res = iw.fit_ideal_weights(
        net, iw.per_node(lambda r: np.array([np.sum(r)])), radius=4.0, theta_bar=2.0,
        sampler=sampler, n_samples=20, n_heldout=10, max_iter=5,
    )  # fmt: skip
    assert res.n_samples == 20 and res.n_heldout == 10


def test_explicit_sample_arrays_are_used_as_given():
    net = make_network("dnn", PATH2, 1, 1, ())
    samples = np.linspace(-1, 1, 22).reshape(11, 1, 2)
    heldout = np.full((3, 1, 2), 0.5)
    target = iw.per_node(lambda k: 2 * k + 1)
    res = iw.fit_ideal_weights(
        net, target, radius=1.0, theta_bar=5.0, sigma=0.0, samples=samples, heldout=heldout, tol=1e-14
    )
    assert res.n_samples == 11 and res.n_heldout == 3
    np.testing.assert_allclose(res.theta, [[2.0, 2.0], [1.0, 1.0]], atol=1e-9)  # W = [slope; bias]


# --------------------------------------------------------------------------- Assumption ass:convex-loss
def _saddle_case():
    """A DNN with two identical tanh units at θ = 0, target f(κ) = κ, σ = 0 (the loss has a saddle there)."""
    net = make_network("dnn", PATH2, 1, 1, (2,))
    config = iw.IdealWeightsConfig(radius=1.0, theta_bar=1.0, sigma=0.0, n_samples=60, n_heldout=60, seed=1)
    return net, iw.per_node(lambda k: k.copy()), config


def test_the_convexity_check_finds_the_saddle_of_a_symmetric_network():
    net, target, config = _saddle_case()
    theta = np.zeros((net.n_params, 2))
    chk = iw.convex_loss_check(net, target, theta, config)
    assert chk.verdict is Verdict.VIOLATED
    # by hand: per unit, the (w^(1), a, b) block is [[0, −2E[κ²], −2E[κ]], …] with eigenvalues ±2√(E[κ²]² + E[κ]²)
    train, _ = iw.make_losses(net, target, config)
    k = train.kappa[:, 0, :]  # (S, N)
    expected = -2 * np.max(np.sqrt(np.mean(k**2, axis=0) ** 2 + np.mean(k, axis=0) ** 2))
    cex = chk.counterexample
    assert cex["eigenvalue"] == pytest.approx(expected, rel=1e-10)
    assert cex["eigenvector_norm"] == pytest.approx(1.0, rel=1e-12)
    assert cex["second_difference"] == pytest.approx(expected, rel=1e-4)  # AD-free confirmation
    assert cex["heldout_curvature_mean"] + 4 * chk.evidence["heldout_curvature_se"] < 0
    assert chk.evidence["sigma_local"]["value"] == pytest.approx(-expected / 2, rel=1e-10)
    assert chk.evidence["sigma_local"]["kind"].startswith("local")
    json.dumps(chk.to_dict(), allow_nan=False)


def test_the_local_sigma_makes_the_sampled_hessian_positive_definite_there():
    net, target, config = _saddle_case()
    theta = np.zeros((net.n_params, 2))
    sigma_local = iw.convex_loss_check(net, target, theta, config).evidence["sigma_local"]["value"]
    chk = iw.convex_loss_check(net, target, theta, config, sigma=1.01 * sigma_local)
    assert chk.verdict is Verdict.INCONCLUSIVE
    assert chk.evidence["lambda_min"] == pytest.approx(2 * 0.01 * sigma_local, rel=1e-6)


def test_lanczos_agrees_with_the_dense_hessian():
    net, target, config = _saddle_case()
    theta = planted(net, 0, 0.8)
    dense = iw.convex_loss_check(net, target, theta, config, sigma=0.3)
    lanczos = iw.convex_loss_check(net, target, theta, config, sigma=0.3, curvature=iw.CurvatureConfig(0, 40))
    assert "Lanczos" in lanczos.evidence["method"] and "dense" in dense.evidence["method"]
    assert lanczos.evidence["lambda_min"] == pytest.approx(dense.evidence["lambda_min"], rel=1e-8, abs=1e-10)
    assert lanczos.evidence["lambda_max"] == pytest.approx(dense.evidence["lambda_max"], rel=1e-8)
    assert lanczos.verdict == dense.verdict


def test_a_well_regularised_fit_has_positive_curvature_and_is_only_inconclusive():
    net = make_network("gnn", PATH2, 1, 1, (2,))
    target = iw.per_node(lambda k: np.array([np.tanh(2 * k[0])]))
    config = iw.IdealWeightsConfig(radius=1.0, theta_bar=2.0, sigma=10.0, n_samples=40, n_heldout=40)
    fit = iw.fit_ideal_weights(net, target, config)
    chk = iw.convex_loss_check(net, target, fit.theta, config)
    assert chk.verdict is Verdict.INCONCLUSIVE
    assert chk.reason.startswith(iw.CONVEXITY_REASON)
    assert chk.evidence["lambda_min"] > 0
    # λ_min(∇²L̂) = λ_min(∇²fit) + 2σ, and the local threshold lies below the σ used
    local = chk.evidence["sigma_local"]
    assert chk.evidence["lambda_min"] == pytest.approx(local["lambda_min_fit"] + 2 * 10.0, rel=1e-12)
    assert local["value"] < 10.0


# --------------------------------------------------------------------------- hidden-unit symmetry
@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
@pytest.mark.parametrize(("layer", "u", "v"), [(0, 0, 2), (1, 1, 3)])
def test_swapping_two_hidden_units_leaves_the_network_and_the_norms_unchanged(arch, layer, u, v):
    net = make_network(arch, PATH3, 2, 2, (3, 4))
    theta = np.random.default_rng(0).standard_normal((net.n_params, 3))
    kappa = np.random.default_rng(1).standard_normal((2, 3))
    swapped = iw.swap_units(net, theta, layer, u, v)
    assert np.linalg.norm(swapped - theta) > 0.1
    np.testing.assert_allclose(net.forward(kappa, swapped), net.forward(kappa, theta), rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(swapped, axis=0), np.linalg.norm(theta, axis=0), rtol=1e-15)
    np.testing.assert_array_equal(iw.swap_units(net, swapped, layer, u, v), theta)  # an involution


def test_a_fitted_network_and_its_unit_swap_refute_convexity_along_their_segment():
    net = make_network("dnn", PATH2, 2, 1, (4,))
    target = iw.per_node(lambda k: np.array([np.sin(2 * k[0]) * k[1]]))
    config = iw.IdealWeightsConfig(radius=2.0, theta_bar=5.0, sigma=1e-3, n_samples=100, n_heldout=100)
    fit = iw.fit_ideal_weights(net, target, config)
    chk = iw.symmetry_convexity_check(net, target, fit.theta, config)
    assert chk.verdict is Verdict.VIOLATED
    ev, cex = chk.evidence, chk.counterexample
    train, held = iw.make_losses(net, target, config)
    swapped = np.array(cex["swapped"])
    mid = 0.5 * (fit.theta + swapped)
    assert train.value(swapped) == pytest.approx(fit.loss, rel=1e-12)  # L̂(Pθ) = L̂(θ)
    assert ev["jensen_gap"] == pytest.approx(train.value(mid) - fit.loss, rel=1e-9, abs=1e-12)
    assert ev["jensen_gap"] > 1.0 and ev["heldout_gap_mean"] - 4 * ev["heldout_gap_se"] > 0
    assert held.value(mid) - held.value(fit.theta) == pytest.approx(ev["heldout_gap_mean"], rel=1e-9)
    assert np.all(np.linalg.norm(mid, axis=0) <= 5.0)  # the midpoint lies in 𝕗
    assert "Jensen's inequality fails" in chk.reason and "only degenerately" in chk.reason
    json.dumps(chk.to_dict(), allow_nan=False)


def _flip_unit(net, theta, layer, u):
    """Unit u of hidden layer ``layer`` with the signs of its in-, out- and attention weights flipped at every node."""
    out = theta.copy()
    for b in net.blocks:
        if b.kind == "W" and b.layer in (layer, layer + 1):
            W = theta[b.start : b.stop].reshape(*b.shape, net.n_nodes, order="F").copy()
            if b.layer == layer:
                W[:, u] *= -1
            else:
                W[u, :] *= -1
            out[b.start : b.stop] = W.reshape(b.size, net.n_nodes, order="F")
        elif b.kind == "a" and b.layer == layer:
            for off in (0, net.hidden[layer]):
                out[b.start + off + u] *= -1
    return out


@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
@pytest.mark.parametrize(("layer", "u"), [(0, 1), (1, 3)])
def test_flipping_one_units_signs_leaves_the_network_and_the_norms_unchanged(arch, layer, u):
    """The module docstring's second symmetry (tanh is odd): a unique minimiser must have every hidden unit zero."""
    net = make_network(arch, PATH3, 2, 2, (3, 4))
    theta = np.random.default_rng(0).standard_normal((net.n_params, 3))
    kappa = np.random.default_rng(1).standard_normal((2, 3))
    flipped = _flip_unit(net, theta, layer, u)
    assert np.linalg.norm(flipped - theta) > 0.1
    np.testing.assert_allclose(net.forward(kappa, flipped), net.forward(kappa, theta), rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(flipped, axis=0), np.linalg.norm(theta, axis=0), rtol=1e-15)


def test_weights_that_no_swap_changes_are_only_inconclusive():
    net = make_network("gnn", PATH2, 1, 1, (3,))
    W0 = np.tile([[0.5], [0.1]], (1, 3))  # three equal units
    theta = np.column_stack([net.pack([W0, np.array([[0.2], [0.2], [0.2], [0.0]])])] * 2)
    chk = iw.symmetry_convexity_check(net, GOOD, theta, radius=1.0, theta_bar=2.0, n_samples=10, n_heldout=10)
    assert chk.verdict is Verdict.INCONCLUSIVE and "no swap" in chk.reason
    linear = make_network("gnn", PATH2, 1, 1, ())
    chk = iw.symmetry_convexity_check(linear, GOOD, np.zeros((2, 2)), radius=1.0, theta_bar=2.0)
    assert chk.verdict is Verdict.INCONCLUSIVE
    with pytest.raises(ValueError, match=r"^layer: the network has no hidden layer"):
        iw.swap_units(linear, np.zeros((2, 2)), 0, 0, 1)
    with pytest.raises(ValueError, match=r"^v: "):
        iw.swap_units(net, theta, 0, 0, 3)


# --------------------------------------------------------------------------- bad input
TINY = make_network("dnn", PATH2, 1, 1, (2,))
GOOD = iw.per_node(lambda k: k.copy())


@pytest.mark.parametrize(
    ("settings", "name"),
    [
        (dict(radius=0.0), "radius"),
        (dict(radius=-1.0), "radius"),
        (dict(radius=float("nan")), "radius"),
        (dict(theta_bar=0.0), "theta_bar"),
        (dict(theta_bar=float("inf")), "theta_bar"),
        (dict(n_samples=0), "n_samples"),
        (dict(n_heldout=0), "n_heldout"),
        (dict(n_samples=2.5), "n_samples"),
        (dict(sigma=-1.0), "sigma"),
        (dict(sigma=float("nan")), "sigma"),
        (dict(method="newton"), "method"),
        (dict(seed=-1), "seed"),
        (dict(target_bound=float("nan")), "target_bound"),
        (dict(colour="red"), "colour"),
    ],
)
def test_bad_settings_raise_value_errors_naming_the_argument(settings, name):
    base = dict(radius=1.0, theta_bar=1.0, n_samples=4, n_heldout=4)
    with pytest.raises(ValueError, match=rf"^{name}: "):
        iw.fit_ideal_weights(TINY, GOOD, **{**base, **settings})


def test_a_bad_start_is_named():
    with pytest.raises(ValueError, match=r"^theta0: expected shape"):
        iw.fit_ideal_weights(TINY, GOOD, radius=1.0, theta_bar=1.0, n_samples=3, n_heldout=3, theta0=np.zeros(3))


def test_missing_radius_is_named():
    with pytest.raises(ValueError, match=r"^radius: "):
        iw.fit_ideal_weights(TINY, GOOD, theta_bar=1.0)


@pytest.mark.parametrize(
    ("target", "message"),
    [
        (lambda k: np.zeros(2), r"^target: expected shape \(1, 2\)"),
        (lambda k: np.zeros((2, 2)), r"^target: expected shape \(1, 2\)"),
        (lambda k: np.full((1, 2), np.nan), r"^target: expected finite"),
        ("not callable", r"^target: expected a callable"),
    ],
)
def test_a_bad_target_is_named(target, message):
    with pytest.raises(ValueError, match=message):
        iw.fit_ideal_weights(TINY, target, radius=1.0, theta_bar=1.0, n_samples=3, n_heldout=3)


def test_bad_samples_and_samplers_are_named():
    kw = dict(radius=1.0, theta_bar=1.0)
    with pytest.raises(ValueError, match=r"^samples: expected shape"):
        iw.fit_ideal_weights(TINY, GOOD, samples=np.zeros((4, 2, 2)), heldout=np.zeros((4, 1, 2)), **kw)
    with pytest.raises(ValueError, match=r"^samples: sample 1 has node column 0 of norm 2"):
        iw.fit_ideal_weights(TINY, GOOD, samples=np.array([[[0.0, 0.0]], [[2.0, 0.0]]]), **kw)
    with pytest.raises(ValueError, match=r"^heldout: expected finite"):
        iw.fit_ideal_weights(TINY, GOOD, samples=np.zeros((2, 1, 2)), heldout=np.full((2, 1, 2), np.nan), **kw)
    with pytest.raises(ValueError, match=r"^sampler: "):
        iw.fit_ideal_weights(
            TINY, GOOD, sampler=iw.ball_sampler(1.0, np.ones((1, 2), bool)), samples=np.zeros((2, 1, 2)), **kw
        )
    with pytest.raises(ValueError, match=r"^sampler: sample 0 has node column"):
        iw.fit_ideal_weights(TINY, GOOD, sampler=lambda rng, n: np.full((n, 1, 2), 3.0), **kw)
    with pytest.raises(ValueError, match=r"^net: "):
        iw.fit_ideal_weights("gnn", GOOD, **kw)
    with pytest.raises(ValueError, match=r"^mask: "):
        iw.ball_sampler(1.0, np.ones((2, 2)))


def test_the_convexity_check_rejects_weights_outside_the_search_space():
    theta = np.zeros((TINY.n_params, 2))
    theta[0, 1] = 2.0
    with pytest.raises(ValueError, match=r"^theta: node 1"):
        iw.convex_loss_check(TINY, GOOD, theta, radius=1.0, theta_bar=1.0)
    with pytest.raises(ValueError, match=r"^theta: expected shape"):
        iw.convex_loss_check(TINY, GOOD, np.zeros(3), radius=1.0, theta_bar=1.0)
    with pytest.raises(ValueError, match=r"^lanczos_steps: "):
        iw.CurvatureConfig(lanczos_steps=1)
