"""Tests of verification.remainder (Lemmas lagrange-remainder-gnn/gat)."""

import json
import math

import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.verdict import Verdict
from verification.remainder import (
    NormEvaluator,
    RemainderConfig,
    attention_family_point,
    check_degree,
    check_gradient_constant,
    check_remainder,
    fit_degree,
    g_constant,
    gradient_slope_bound,
    node_remainder,
    rescale_point,
)


def _point(net, seed, kappa_scale=1.0, theta_scale=0.5):
    rng = np.random.default_rng(seed)
    kappa = rng.standard_normal((net.d_in, net.n_nodes)) * kappa_scale
    theta = rng.standard_normal((net.n_params, net.n_nodes)) * theta_scale
    return kappa, theta


def test_remainder_equals_integral_form():
    net = make_network("gnn", named_graph("complete", 3), 2, 2, (3, 2))
    kappa, theta = _point(net, 1)
    tilde = np.random.default_rng(2).standard_normal(theta.shape) * 0.7
    out = node_remainder(net, kappa, theta, tilde, 0, nodes=[1])
    assert np.max(np.abs(out["T"])) > 1e-4  # a genuinely non-zero remainder
    np.testing.assert_allclose(out["T"], out["T_integral"], rtol=0, atol=1e-10)
    # an independent reference for T: plain forward evaluations and the exact Jacobian
    moved = theta.copy()
    moved[:, 1] += tilde[:, 1]
    ref = (
        net.forward(kappa, moved)[:, 0]
        - net.forward(kappa, theta)[:, 0]
        - net.jacobian(kappa, theta, 0, 1) @ tilde[:, 1]
    )
    np.testing.assert_allclose(out["T"], ref, atol=1e-12)


def test_remainder_of_linear_network_is_zero():
    net = make_network("gnn", named_graph("path", 3), 2, 1, ())  # φ_i = W^(0)ᵀ κ̄_i is linear in θ
    kappa, theta = _point(net, 3)
    out = node_remainder(net, kappa, theta, np.ones_like(theta), 1)
    assert np.max(np.abs(out["T"])) < 1e-13 and np.max(np.abs(out["T_integral"])) < 1e-13


def test_rescaling_keeps_outputs_and_scales_input_hessian_block():
    net = make_network("gat", named_graph("complete", 3), 2, 1, (2,))
    kappa, theta = _point(net, 4)
    k2, t2 = rescale_point(net, kappa, theta, 10.0)
    np.testing.assert_allclose(net.forward(k2, t2), net.forward(kappa, theta), rtol=1e-12)
    assert np.all(np.linalg.norm(t2, axis=0) <= np.linalg.norm(theta, axis=0) + 1e-15)
    b = net.blocks[0]
    rows = [
        b.start + c * b.shape[0] + r for c in range(b.shape[1]) for r in range(b.shape[0] - 1)
    ]  # non-bias rows of W^(0)
    h1 = net.hessian(kappa, theta, 0, 0)[0][np.ix_(rows, rows)]
    h2 = net.hessian(k2, t2, 0, 0)[0][np.ix_(rows, rows)]
    np.testing.assert_allclose(h2, 100.0 * h1, rtol=1e-9, atol=1e-12)


def test_attention_family_grows_like_fourth_power_for_one_layer_gat():
    net = make_network("gat", named_graph("complete", 3), 2, 1, (2,))
    ev = NormEvaluator(net, 0, 0)
    vals = []
    for r in (100.0, 1000.0):
        kappa, theta = attention_family_point(net, r, 5.0, "node")
        assert abs(np.linalg.norm(kappa) - r) < 1e-9 * r
        assert np.all(np.linalg.norm(theta, axis=0) <= 5.0 + 1e-12)
        vals.append(ev(kappa, theta))
    hess_slope = math.log10(vals[1][0] / vals[0][0])
    grad_slope = math.log10(vals[1][1] / vals[0][1])
    assert 3.99 < hess_slope < 4.01  # the lemma claims degree 2k = 2
    assert 1.99 < grad_slope < 2.01  # the proof claims ρ^(k) = degree 1


def test_g_constant_hand_values():
    # g^(0) = N^{1/2} d0 σ̄' ; g^(1) = θ̄ N^2 d0^{1/2} d0^{1/2} d1^{1/2}
    assert g_constant(0, 5.0, 6, (24, 24)) == pytest.approx(math.sqrt(6) * 24)
    assert g_constant(1, 5.0, 6, (24, 24)) == pytest.approx(5 * 36 * math.sqrt(24) ** 3)
    assert g_constant(2, 2.0, 3, (4, 5, 6)) == pytest.approx(4 * 3**3.5 * 2 * math.sqrt(4 * 5 * 6) * math.sqrt(5))
    assert gradient_slope_bound(5.0, 6, (24, 24)) == pytest.approx(5 * 5 * 36 * math.sqrt(24) ** 3)
    with pytest.raises(ValueError, match="ell"):
        g_constant(2, 5.0, 6, (24, 24))


def test_degree_checks_real_values_and_planted_violation():
    r = np.geomspace(0.1, 100, 7)
    held = check_degree("quadratic", r, 3 + 2 * r**2, 2, 0.25)
    assert held.verdict is Verdict.INCONCLUSIVE and held.evidence["tight"]
    assert fit_degree(r, 3 + 2 * r**2)["slope_lsq"] == pytest.approx(2.0, abs=0.01)
    slow = check_degree("linear vs 4", r, 1 + r, 4, 0.25)
    assert slow.verdict is Verdict.INCONCLUSIVE and not slow.evidence["tight"]
    bad = check_degree("cubic vs 2", r, r**3, 2, 0.25, argmax=[{"r": float(x)} for x in r])
    assert bad.verdict is Verdict.VIOLATED
    assert bad.counterexample["kappa_norms"] == pytest.approx(r[-2:].tolist())
    assert bad.counterexample["argmax"][-1]["r"] == pytest.approx(100.0)


def test_gradient_constant_planted_too_small_constant():
    r = np.geomspace(0.1, 100, 7)
    v = 4.0 * r + 1.0
    assert check_gradient_constant(r, v, 5.0).verdict is Verdict.INCONCLUSIVE
    bad = check_gradient_constant(r, v, 3.0)
    assert bad.verdict is Verdict.VIOLATED
    assert bad.counterexample["sampled_slope"] == pytest.approx(4.0)


def test_nan_is_inconclusive():
    r = np.geomspace(0.1, 100, 5)
    v = r**2
    v[2] = np.nan
    assert check_degree("nan", r, v, 2, 0.25).verdict is Verdict.INCONCLUSIVE
    v[2] = 1.0
    v[-1] = np.nan
    assert check_gradient_constant(r, v, 5.0).verdict is Verdict.INCONCLUSIVE


def test_config_validation():
    with pytest.raises(ValueError, match="arch"):
        RemainderConfig(arch="dnn")
    with pytest.raises(ValueError, match="kappa_max"):
        RemainderConfig(kappa_min=10.0, kappa_max=1.0)
    with pytest.raises(ValueError, match="ball"):
        RemainderConfig(ball="box")
    with pytest.raises(ValueError, match="node_i"):
        RemainderConfig(n_nodes=3, node_i=3)


def test_quick_run_gnn_one_layer():
    cfg = RemainderConfig(arch="gnn", n_nodes=3, d_in=2, hidden=(3,), kappa_max=100.0, seed=1)
    res = check_remainder(cfg, quick=True)
    names = [c.name for c in res.checks]
    assert names[0] == "remainder-identity" and res.checks[0].verdict is Verdict.HOLDS
    decomposition = res.checks[names.index("taylor-approx-decomposition")]
    assert decomposition.verdict is Verdict.HOLDS  # k = 1: N̄_i^0 = {i}, no mixed blocks
    degree = res.checks[2 + 1]
    assert (
        degree.verdict is Verdict.INCONCLUSIVE and degree.evidence["observed_degree"] < 2.25
    )  # no faster growth sampled; GNN: degree 2 (quadratic), the rescaling continuation reaches it
    assert 1.5 < degree.evidence["slope_lsq"] < 2.25
    data = res.to_dict()
    json.dumps(data, allow_nan=False)
    assert all("sup_lower_estimate" in lv["hessian"] for lv in data["levels"])
    assert "verdict" in res.summary()


def test_decomposition_of_eq_taylor_approx_misses_mixed_blocks():
    cfg = RemainderConfig(
        arch="gnn", graph="path", n_nodes=3, hidden=(2, 2), n_levels=3, n_samples=1, n_starts=0, n_identity_draws=1
    )
    res = check_remainder(cfg, quick=True, use_ipopt=False)
    chk = next(c for c in res.checks if c.name == "taylor-approx-decomposition")
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["gap"] > 1e-6


def test_one_layer_gat_degree_claim_is_violated_with_replayable_points():
    cfg = RemainderConfig(arch="gat", hidden=(2,), n_samples=2, n_starts=0, n_identity_draws=1)
    res = check_remainder(cfg, quick=True, use_ipopt=False)
    chk = next(c for c in res.checks if c.name.startswith("lagrange-remainder-gat: degree"))
    assert chk.verdict is Verdict.VIOLATED
    assert chk.evidence["probe_slope"] == pytest.approx(4.0, abs=0.01)
    last = chk.counterexample["argmax"][-1]
    net = cfg.network()
    value = NormEvaluator(net, 0, 0)(last["kappa"], last["theta"])[0]
    assert value == pytest.approx(chk.counterexample["values"][-1])
    assert res.lemma_verdict is Verdict.VIOLATED


def test_scales_and_sizes_are_bounded_before_the_work():
    with pytest.raises(ValueError, match="theta_bar: expected at most 1e\\+150"):
        RemainderConfig(theta_bar=1e300)
    with pytest.raises(ValueError, match="kappa_max: expected at most 1e\\+150"):
        RemainderConfig(kappa_max=1e200)
    with pytest.raises(ValueError, match="hidden: the remainder check .* needs an estimated"):
        RemainderConfig(hidden=(100_000,))
    with pytest.raises(ValueError, match="N: the remainder check .* needs an estimated"):
        RemainderConfig(graph="path", n_nodes=10**7)


def test_unresolved_quadrature_is_inconclusive_not_a_counterexample():
    # θ̄ = 1e150: tanh saturates, d²φ/ds² is a spike between the quadrature nodes; the identity is exact,
    # so the draws that miss it are inconclusive (they were 'violated' with a scaled error of 0.46)
    cfg = RemainderConfig(n_nodes=1, theta_bar=1e150, n_identity_draws=2, n_samples=1, n_starts=0, n_levels=3)
    res = check_remainder(cfg, quick=True, use_ipopt=False)
    by_name = {c.name: c for c in res.checks}
    for name in ("remainder-identity", "remainder-bound-pointwise"):
        assert by_name[name].verdict is Verdict.INCONCLUSIVE, name
    assert "not resolved" in by_name["remainder-identity"].reason
    # θ̄ = 100: the default quadrature fails on some draws, the refined one resolves them and the identity holds
    res = check_remainder(RemainderConfig(theta_bar=100.0, n_samples=1, n_starts=0, n_levels=3), quick=True)
    identity = res.checks[0]
    assert identity.verdict is Verdict.HOLDS and "refined quadrature" in identity.reason
    assert node_remainder(cfg.network(), *_point(cfg.network(), 0), np.zeros((cfg.network().n_params, 1)), 0)[
        "resolution"
    ] == pytest.approx(0.0, abs=1e-15)


def test_a_violated_degree_replays_verbatim(capsys):
    """The GAT k = 1 counterexample's printed command reruns the same case and gives the same values."""
    import json
    import shlex

    from lbgnn_sym.cli import main

    res = check_remainder(RemainderConfig(arch="gat", hidden=(3,)), quick=True)
    (degree,) = [c for c in res.checks if c.name.startswith("lagrange-remainder-gat: degree")]
    assert degree.verdict is Verdict.VIOLATED
    replay = degree.counterexample["replay"]
    assert replay == "lbgnn remainder --arch gat --hidden 3 --quick"
    assert main([*shlex.split(replay)[1:], "--json"]) == 1
    again = json.loads(capsys.readouterr().out)
    (rerun,) = [c for c in again["checks"] if c["name"] == degree.name]
    assert rerun["verdict"] == "violated"
    assert rerun["evidence"]["sup_lower_estimate"] == pytest.approx(degree.evidence["sup_lower_estimate"], rel=1e-9)


def test_replay_command_names_every_non_default_field_or_none():
    from dataclasses import replace

    from verification.remainder import replay_command

    assert replay_command(RemainderConfig(), quick=False) == "lbgnn remainder"
    cfg = RemainderConfig(arch="gat", n_nodes=4, theta_bar=2.5, node_z=1, seed=3)
    assert replay_command(cfg, quick=True) == "lbgnn remainder --arch gat --N 4 --theta-bar 2.5 --z 1 --seed 3 --quick"
    assert replay_command(replace(cfg, ipopt_max_iter=10), quick=False) is None  # no option sets it
