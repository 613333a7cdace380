"""Certified upper bounds of the remainder Hessians (verification.remainder_bounds)."""

import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.activation import Activation
from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from verification.remainder_bounds import (
    ActivationBounds,
    BracketConfig,
    analytic_bounds,
    analytic_polynomial,
    compute_bracket,
    interval_bounds,
)
from verification.remainder_bounds.algebra import evaluate
from verification.remainder_bounds.analytic import QUANTITIES
from verification.remainder_bounds.interval import IntervalSettings, SoftmaxGAT


# --------------------------------------------------------------------------- dense sampling + local ascent
class _Norms:
    """All four norms at many points at once (the exact SX Hessian and Jacobian, mapped)."""

    def __init__(self, net, i, z):
        kappa, theta, phi = net.symbols
        H = ca.vertcat(*[ca.densify(ca.hessian(phi[o, i], theta[:, z])[0]) for o in range(net.d_out)])
        J = ca.densify(ca.jacobian(phi[:, i], theta[:, z]))
        self.fn = ca.Function("hj", [ca.vec(kappa), ca.vec(theta)], [ca.vec(H), ca.vec(J)])
        self.net, self.p = net, net.n_params

    def __call__(self, K, T):  # K: (n, d_in N), T: (n, p N) column-major
        n = K.shape[0]
        H, J = self.fn.map(n)(K.T, T.T)
        H = np.asarray(H).T.reshape(n, self.p, self.net.d_out, self.p)  # [point, col, o p + row]
        H = H.transpose(0, 2, 3, 1)
        J = np.asarray(J).T.reshape(n, self.p, self.net.d_out).transpose(0, 2, 1)
        spec_h = np.max(np.linalg.norm(H, 2, axis=(2, 3)), axis=1)
        return {
            "hessian_fro": np.linalg.norm(H.reshape(n, -1), axis=1),
            "hessian_spec": spec_h,
            "gradient_fro": np.linalg.norm(J.reshape(n, -1), axis=1),
            "gradient_spec": np.linalg.norm(J, 2, axis=(1, 2)),
        }


def _project(net, T, theta_bar, ball):
    """Radially shrink every node's weights (or every block) into the ball; T is (n, p N), vec(θ) column-major."""
    N, p = net.n_nodes, net.n_params
    T = T.reshape(-1, N, p)
    groups = [slice(0, p)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for g in groups:
        nrm = np.linalg.norm(T[:, :, g], axis=2, keepdims=True)
        T[:, :, g] *= np.minimum(1.0, theta_bar / np.maximum(nrm, 1e-300))
    return T.reshape(-1, N * p)


def _project_kappa(K, r, box):
    if box is not None:
        return np.clip(K, -box.ravel(order="F"), box.ravel(order="F"))
    nrm = np.linalg.norm(K, axis=1, keepdims=True)
    return K * np.minimum(1.0, r / np.maximum(nrm, 1e-300))


def _draw(net, rng, n, r, theta_bar, ball, box=None):
    """Feasible points: κ on the sphere (or in the box), θ in the ball with log-uniform block scales."""
    N, p, dk = net.n_nodes, net.n_params, net.d_in * net.n_nodes
    if box is None:
        K = rng.standard_normal((n, dk))
        K *= (rng.random((n, 1)) < 0.3) * (rng.random((n, dk)) < 0.5) + (rng.random((n, 1)) >= 0.3)
        K = K * (r / np.maximum(np.linalg.norm(K, axis=1, keepdims=True), 1e-300))
    else:
        K = (
            rng.choice([-1.0, 1.0], (n, dk))
            * box.ravel(order="F")
            * np.where(rng.random((n, dk)) < 0.7, 1.0, rng.random((n, dk)))
        )
    T = rng.standard_normal((n, N, p))
    for b in net.blocks:
        scale = 10.0 ** rng.uniform(-2.5, 0, (n, N, 1))
        if b.kind == "W" and b.layer == 0:
            scale = np.where(rng.random((n, 1, 1)) < 0.5, scale / max(1.0, r), scale)
        T[:, :, b.start : b.stop] *= scale
    groups = [slice(0, p)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for g in groups:
        nrm = np.linalg.norm(T[:, :, g], axis=2, keepdims=True)
        rad = np.where(rng.random((n, N, 1)) < 0.5, 1.0, rng.random((n, N, 1))) * theta_bar
        T[:, :, g] *= rad / np.maximum(nrm, 1e-300)
    return K, T.reshape(n, N * p)  # (n, N, p) in C order is vec(θ) column-major, θ of shape p x N


def _sampled_max(net, i, z, r, theta_bar, ball, seed, n=3000, box=None, ascent=30):
    """Largest values over dense random draws plus a local ascent from the best ones."""
    norms = _Norms(net, i, z)
    rng = np.random.default_rng(seed)
    K, T = _draw(net, rng, n, r, theta_bar, ball, box)
    vals = norms(K, T)
    best = {q: float(np.max(v)) for q, v in vals.items()}
    for q in ("hessian_fro", "gradient_fro"):
        top = np.argsort(-vals[q])[:8]
        k, t, cur = K[top], T[top], vals[q][top]
        step = 0.1
        for _ in range(ascent):
            kk = _project_kappa(k + step * r * rng.standard_normal(k.shape) / math.sqrt(k.shape[1]), r, box)
            tt = _project(
                net, t + step * theta_bar * rng.standard_normal(t.shape) / math.sqrt(t.shape[1]), theta_bar, ball
            )
            v = norms(kk, tt)
            better = v[q] > cur
            k[better], t[better], cur[better] = kk[better], tt[better], v[q][better]
            for qq in QUANTITIES:
                best[qq] = max(best[qq], float(np.max(v[qq])))
            step = step * 0.9
    return best


def _random_network(rng, arch):
    N = int(rng.integers(1, 4))
    graph = named_graph(str(rng.choice(["path", "complete", "star"])), N) if N > 1 else np.zeros((1, 1))
    hidden = tuple(int(w) for w in rng.integers(1, 3, int(rng.integers(1, 3))))
    return make_network(arch, graph, int(rng.integers(1, 3)), int(rng.integers(1, 3)), hidden)


@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_analytic_bound_exceeds_sampling_and_local_ascent_on_20_random_networks(arch):
    rng = np.random.default_rng({"gnn": 11, "gat": 12, "dnn": 13}[arch])
    for case in range(20):
        net = _random_network(rng, arch)
        i = int(rng.integers(net.n_nodes))
        z = int(rng.choice(net.weight_neighbourhood(i)))
        theta_bar, r = float(rng.uniform(0.5, 4)), float(10 ** rng.uniform(-1, 1.3))
        ball = str(rng.choice(["node", "layer"]))
        bound = analytic_bounds(net, i, z, theta_bar, ball, [r], tol=0.05, max_cells=512)
        assert bound.status == "upper_bound"
        seen = _sampled_max(net, i, z, r, theta_bar, ball, seed=case, n=1500, ascent=15)
        for q in QUANTITIES:
            bound_q = bound.value(q)
            assert seen[q] <= bound_q[0] * (1 + 1e-9), (case, net, i, z, theta_bar, r, ball, q, seen[q], bound_q)


def test_box_variant_exceeds_sampling():
    rng = np.random.default_rng(5)
    for arch in ("gnn", "gat"):
        net = make_network(arch, named_graph("path", 3), 2, 1, (2,))
        box = rng.uniform(0.1, 5, (2, 3))
        bound = analytic_bounds(net, 1, 1, 2.0, "node", kappa_box=box, tol=0.05, max_cells=512)
        seen = _sampled_max(net, 1, 1, float(np.linalg.norm(box)), 2.0, "node", seed=3, n=2000, box=box, ascent=10)
        for q in QUANTITIES:
            assert seen[q] <= bound.value(q)[0] * (1 + 1e-9)


def _one_neuron_sup(theta_bar, r):
    """Closed form for φ = w1 tanh(w0 κ + b0) + b1, |κ| ≤ r, per-block ball (see the test)."""
    A = r * r + 1
    y = np.linspace(0, 1, 2_000_001)[:-1]  # y = tanh(x); σ' = 1 − y², σ'' = −2y(1 − y²)
    s1, s2 = 1 - y * y, 2 * y * (1 - y * y)
    fro = np.sqrt(np.max(theta_bar**2 * s2**2 * A**2 + 2 * s1**2 * A))
    a, b = theta_bar * s2 * A, s1 * np.sqrt(A)
    spec = np.max((a + np.sqrt(a * a + 4 * b * b)) / 2)
    grad = math.sqrt(theta_bar**2 * A + 1)  # y = 0: ‖[w1 σ' κ̄; σ; 1]‖ with σ' = 1, σ = 0
    return {"hessian_fro": fro, "hessian_spec": spec, "gradient_fro": grad}


@pytest.mark.parametrize("theta_bar,r,slack", [(5.0, 10.0, 0.01), (50.0, 1.0, 0.01), (2.0, 3.0, 0.03)])
def test_one_neuron_one_layer_against_the_closed_form(theta_bar, r, slack):
    # ‖∇²φ‖_F² = w1² σ''(x)² ‖κ̄‖⁴ + 2 σ'(x)² ‖κ̄‖²; sup at |w1| = θ̄, |κ| = r, x free (|x| ≤ θ̄‖κ̄‖ is reachable).
    # The bound takes max|σ''| and max|σ'| at once (they are attained at different x): within 1 % when the
    # σ'' term dominates (θ̄‖κ̄‖² large), 2.2 % at θ̄ = 2, r = 3 where both terms count.
    net = make_network("gnn", np.zeros((1, 1)), 1, 1, (1,))
    bound = analytic_bounds(net, 0, 0, theta_bar, "layer", [r])
    exact = _one_neuron_sup(theta_bar, r)
    for q, v in exact.items():
        assert v <= bound.value(q)[0] <= v * (1 + slack), (q, v, bound.value(q)[0])


def test_interval_bound_is_sound_on_tiny_networks():
    net = make_network("gnn", np.zeros((1, 1)), 1, 1, (1,))
    exact = _one_neuron_sup(2.0, 3.0)
    res = interval_bounds(net, 0, 0, 2.0, "layer", [3.0], settings=IntervalSettings(max_boxes=3000))
    assert res.status == "upper_bound"
    for q, v in exact.items():
        assert res.value(q)[0] >= v
    rng = np.random.default_rng(4)
    for arch in ("gnn", "gat", "dnn"):
        small = make_network(arch, named_graph("path", 2), 1, 1, (2,))
        res = interval_bounds(small, 0, 0, 1.0, "node", [1.0], settings=IntervalSettings(max_boxes=400))
        if res.status != "upper_bound":
            assert res.status == "inconclusive" and np.all(np.isnan(res.hessian_fro))
            continue
        seen = _sampled_max(small, 0, 0, 1.0, 1.0, "node", seed=int(rng.integers(100)), n=2000, ascent=10)
        for q in QUANTITIES:
            assert seen[q] <= res.value(q)[0] * (1 + 1e-9)


def test_softmax_gat_is_the_same_function():
    net = make_network("gat", named_graph("path", 3), 2, 1, (2, 2))
    alt = SoftmaxGAT(net.adjacency, 2, 1, (2, 2))
    rng = np.random.default_rng(0)
    kappa, theta = rng.standard_normal((2, 3)) * 3, net.init_theta(0, 1.0, shared=False)
    assert np.allclose(net.forward(kappa, theta), alt.forward(kappa, theta), rtol=1e-12, atol=1e-13)
    assert np.allclose(net.hessian(kappa, theta, 1, 0), alt.hessian(kappa, theta, 1, 0), rtol=1e-9, atol=1e-11)


def test_polynomial_rho_bounds_the_numeric_bound_for_all_r_and_has_the_lemma_degree():
    for arch, hidden, degree in (("gnn", (2, 2), 2), ("gat", (2,), 4), ("gat", (2, 2), 4), ("dnn", (2,), 2)):
        net = make_network(arch, named_graph("complete", 3), 2, 1, hidden)
        poly = analytic_polynomial(net, 0, 0, 3.0, "node")
        assert poly.status == "upper_bound" and poly.degree == degree
        radii = np.geomspace(1e-3, 1e3, 13)
        num = analytic_bounds(net, 0, 0, 3.0, "layer", radii).hessian_fro  # the layer ball contains the node ball
        node = analytic_bounds(net, 0, 0, 3.0, "node", radii, tol=0.05, max_cells=256).split_lower["hessian_fro"]
        rho = evaluate(list(poly.coefficients), radii)
        assert np.all(rho >= node)
        assert np.all(num > 0)


def test_nan_or_overflow_is_inconclusive_never_a_number():
    net = make_network("gat", named_graph("path", 2), 1, 1, (2,))
    bound = analytic_bounds(net, 0, 0, 1e150, "layer", [1e150])
    assert bound.status == "inconclusive" and np.all(np.isnan(bound.hessian_fro))
    res = compute_bracket(
        BracketConfig(
            arch="gat",
            n_nodes=2,
            graph="path",
            d_in=1,
            hidden=(2,),
            theta_bar=1e150,
            ball="layer",
            radii=(1e150,),
            n_samples=2,
            n_starts=0,
            max_boxes=10,
        )
    )
    assert res.checks[0].verdict == "inconclusive"
    assert res.verdict == "inconclusive"
    odd = make_network(
        "gnn", named_graph("path", 2), 1, 1, (2,), activation=Activation(lambda x: x / ca.sqrt(1 + x**2), "isru")
    )
    bound = analytic_bounds(odd, 0, 0, 1.0, "node", [1.0])
    assert bound.status == "inconclusive" and "isru" in bound.reason
    given = ActivationBounds("isru", 1.0, 1.0, 1.0, 0.0)  # |σ''| = 3|x|/(1+x²)^{5/2} ≤ 0.86
    assert analytic_bounds(odd, 0, 0, 1.0, "node", [1.0], activation=given).status == "upper_bound"


def test_bracket_holds_and_reports_the_polynomial():
    res = compute_bracket(BracketConfig(radii=(1.0, 10.0), n_samples=6, n_starts=1, ipopt_max_iter=30, interval=False))
    assert res.verdict == "holds"
    data = res.to_dict()
    assert data["polynomial"]["degree"] == 2 and len(data["polynomial"]["coefficients"]) == 3
    for row in data["rows"]:
        assert row["lower"]["hessian_fro"] <= row["upper"]["hessian_fro"]
        assert row["upper_method"]["hessian_fro"] in ("analytic", "interval", "ρ(r)")
    json.dumps(data)


def test_bad_configuration_names_the_argument():
    for kwargs, name in (
        ({"arch": "mlp"}, "arch"),
        ({"radii": (10.0, 1.0)}, "radii"),
        ({"ball": "x"}, "ball"),
        ({"theta_bar": -1.0}, "theta_bar"),
        ({"node_i": 7}, "node_i"),
    ):
        with pytest.raises(ValueError, match=name):
            BracketConfig(**kwargs)


def test_cli_upper_json_and_exit_status():
    cmd = [
        sys.executable,
        "-m",
        "lbgnn_sym.cli",
        "remainder",
        "--upper",
        "--quick",
        "--levels",
        "2",
        "--kappa-min",
        "1",
        "--kappa-max",
        "10",
        "--no-interval",
        "--json",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["verdict"] == "holds" and len(data["rows"]) == 2
    bad = subprocess.run(cmd[:-1] + ["--max-boxes", "0"], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "max-boxes" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_certified_bounds_exceed_ipopt_maximisation_on_20_random_networks(arch):
    """The bracket's own attained values (sampling, continuation, IPOPT) never exceed the certified bounds."""
    rng = np.random.default_rng({"gnn": 21, "gat": 22, "dnn": 23}[arch])
    for case in range(20):
        n = int(rng.integers(1, 4))
        graph = str(rng.choice(["path", "complete", "star"])) if n > 1 else "path"
        hidden = tuple(int(w) for w in rng.integers(1, 3, int(rng.integers(1, 3))))
        config = BracketConfig(
            arch=arch,
            graph=graph,
            n_nodes=n,
            d_in=int(rng.integers(1, 3)),
            d_out=int(rng.integers(1, 3)),
            hidden=hidden,
            theta_bar=float(rng.uniform(0.5, 4)),
            ball=str(rng.choice(["node", "layer"])),
            radii=(0.3, 3.0, 20.0),
            node_i=int(rng.integers(n)),
            n_samples=200,
            n_starts=3,
            max_boxes=300,
            seed=case,
        )
        res = compute_bracket(config)
        assert res.checks[0].verdict == "holds", (case, config, res.checks[0].reason)


def test_aligned_points_are_feasible_and_nearly_attain_the_bound():
    from verification.remainder import NormEvaluator
    from verification.remainder_bounds.bracket import aligned_points

    for arch in ("gnn", "dnn"):
        net = make_network(arch, named_graph("path", 3), 2, 1, (4, 4))
        ev = NormEvaluator(net, 1, 1)
        for ball in ("node", "layer"):
            bound = analytic_bounds(net, 1, 1, 5.0, ball, [10.0]).hessian_fro[0]
            points = aligned_points(net, 1, 10.0, 5.0, ball)
            assert points
            for kappa, theta in points:
                assert np.linalg.norm(kappa) <= 10.0 * (1 + 1e-12)
                groups = [slice(0, net.n_params)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
                assert all(np.linalg.norm(theta[g, 1]) <= 5.0 * (1 + 1e-12) for g in groups)
            best = max(ev(kappa, theta)[0] for kappa, theta in points)
            assert bound / 30 <= best <= bound


def test_a_custom_activation_named_tanh_gets_no_tanh_bounds():
    """3·tanh named "tanh" exceeds tanh's derivative bounds: it must be inconclusive, never certified."""
    import casadi as ca

    from lbgnn_sym.activation import Activation
    from lbgnn_sym.networks import DNN
    from verification.remainder_bounds.analytic import analytic_bounds

    net = DNN(np.zeros((1, 1)), 1, 1, (1,), Activation(lambda x: 3 * ca.tanh(x), "tanh"))
    kappa = np.array([[1.0]])
    theta = np.zeros((net.n_params, 1))
    theta[3, 0] = 2.0  # W^(1) = [2, 0]ᵀ, W^(0) = 0, ‖θ‖ = 2: ‖∇²φ‖_F = sqrt(2 (3√2)²) = 6 exactly
    attained = float(np.linalg.norm(net.hessian(kappa, theta, 0, 0)))
    assert attained == pytest.approx(6.0)
    bound = analytic_bounds(net, 0, 0, 2.0, "node", [1.0])
    assert bound.status == "inconclusive"
    assert Activation(lambda x: 3 * ca.tanh(x)).name == "custom"


# --------------------------------------------------------------------------- the shared setting and the typed results
@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"arch": "mlp"}, "arch"),
        ({"n_nodes": 0}, "n_nodes"),
        ({"d_in": 0}, "d_in"),
        ({"d_out": 1.5}, "d_out"),
        ({"hidden": ()}, "hidden"),
        ({"hidden": (3, 0)}, "hidden"),
        ({"hidden": 3}, "hidden"),
        ({"theta_bar": 0.0}, "theta_bar"),
        ({"theta_bar": 1e200}, "theta_bar"),
        ({"ball": "box"}, "ball"),
        ({"node_i": 3}, "node_i"),
        ({"node_z": -1}, "node_z"),
    ],
)
def test_both_configurations_validate_the_network_setting_alike(kwargs, name):
    from verification.remainder import RemainderConfig
    from verification.remainder_bounds import NetworkSetting

    for cls in (NetworkSetting, RemainderConfig, BracketConfig):
        with pytest.raises(ValueError, match=f"^{name}: "):
            cls(**kwargs)


def test_the_setting_is_shared_and_only_the_lemma_check_refuses_the_dnn():
    from verification.remainder import RemainderConfig
    from verification.remainder_bounds import NetworkSetting

    assert issubclass(RemainderConfig, NetworkSetting) and issubclass(BracketConfig, NetworkSetting)
    assert BracketConfig(arch="DNN").arch == "dnn"
    with pytest.raises(ValueError, match="^arch: .*'gnn', 'gat'"):
        RemainderConfig(arch="dnn")
    setting = NetworkSetting(arch="gat", graph="path", n_nodes=4, hidden=[2, 2], node_i=1)
    assert setting.hidden == (2, 2) and setting.z == 1 and setting.depth == 2
    assert setting.network().members[1] == (0, 1, 2)


def test_ball_is_validated_where_it_enters():
    from verification.remainder import project_to_ball

    net = make_network("gnn", named_graph("path", 2), 1, 1, (2,))
    for call in (
        lambda: analytic_bounds(net, 0, 0, 1.0, "box", [1.0]),
        lambda: analytic_polynomial(net, 0, 0, 1.0, "box"),
        lambda: interval_bounds(net, 0, 0, 1.0, "box", [1.0]),
        lambda: project_to_ball(net, np.ones((net.n_params, 2)), 1.0, "box"),
    ):
        with pytest.raises(ValueError, match="^ball: "):
            call()


def test_project_to_ball_shrinks_into_either_set():
    from verification.remainder import project_to_ball

    net = make_network("gat", named_graph("path", 2), 1, 1, (2,))
    theta = np.full((net.n_params, 2), 3.0)
    theta[:, 1] = 0.0
    node = project_to_ball(net, theta, 2.0, "node")
    assert np.linalg.norm(node[:, 0]) == pytest.approx(2.0) and np.all(node[:, 1] == 0)
    layer = project_to_ball(net, theta, 2.0, "layer")
    assert all(np.linalg.norm(layer[b.start : b.stop, 0]) == pytest.approx(2.0) for b in net.blocks)
    inside = 0.01 * theta
    assert np.array_equal(project_to_ball(net, inside, 2.0, "node"), inside)


def test_bound_results_are_typed_and_their_records_keep_the_json_keys():
    from verification.remainder_bounds import RhoPolynomial, UpperBounds

    net = make_network("gnn", named_graph("path", 2), 1, 1, (2,))
    node = analytic_bounds(net, 0, 0, 1.0, "node", [1.0, 2.0], tol=0.1, max_cells=64)
    assert isinstance(node, UpperBounds) and node.certified and node.value("hessian_fro").shape == (2,)
    assert node.cover is not None and node.cover.shape[1] == len(net.blocks)
    assert list(node.to_dict()) == [
        "method",
        "status",
        "reason",
        "hessian_fro",
        "hessian_fro_split_lower",
        "hessian_spec",
        "gradient_fro",
        "gradient_spec",
    ]
    layer = analytic_bounds(net, 0, 0, 1.0, "layer", [1.0]).to_dict()
    assert all(f"{q}_split_lower" in layer for q in QUANTITIES)
    box = interval_bounds(net, 0, 0, 1.0, "layer", [1.0], settings=IntervalSettings(max_boxes=20)).to_dict()
    assert box["method"] == "interval" and len(box["n_boxes"]) == len(box["n_live"]) == 1
    poly = analytic_polynomial(net, 0, 0, 1.0, "node", corners=node.cover)
    assert isinstance(poly, RhoPolynomial) and poly.status == "upper_bound"
    assert poly(2.0) == pytest.approx(evaluate(list(poly.coefficients), 2.0))
    assert list(poly.to_dict()) == ["status", "reason", "coefficients", "degree"]
    with pytest.raises(ValueError, match="^quantity: "):
        node.value("hessian")
    with pytest.raises(ValueError, match="^status: "):
        RhoPolynomial("maybe", "")
