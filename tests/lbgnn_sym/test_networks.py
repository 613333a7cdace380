"""Networks: parameter counts, exact derivatives vs finite differences, equivariance, locality, bad input."""

import casadi as ca
import networkx as nx
import numpy as np
import pytest
from helpers import random_connected_graph

from lbgnn_sym import DNN, GAT, GNN, Activation, make_network
from lbgnn_sym.graph import closed_neighbors, named_graph

ARCHS = [GNN, GAT, DNN]


def _inputs(net, seed, kappa_scale=1.0, theta_std=0.4):
    rng = np.random.default_rng(seed)
    kappa = rng.standard_normal((net.d_in, net.n_nodes)) * kappa_scale
    theta = rng.standard_normal((net.n_params, net.n_nodes)) * theta_std
    return kappa, theta


def _p_gnn(widths):
    # p_GNN = Σ_{j=0}^{k} d^(j) (d^(j-1) + 1), widths = (d_in, d^(0), ..., d^(k))
    return sum(widths[j + 1] * (widths[j] + 1) for j in range(len(widths) - 1))


@pytest.mark.parametrize("hidden", [(), (5,), (24, 24), (3, 4, 5)])
@pytest.mark.parametrize("d_in", [6, 36])
def test_parameter_counts_match_paper(hidden, d_in):
    A = named_graph("path", 4)
    widths = (d_in, *hidden, 3)
    p_gnn = _p_gnn(widths)
    p_att = sum(2 * h for h in hidden)
    assert GNN(A, d_in, 3, hidden).n_params == p_gnn
    assert DNN(A, d_in, 3, hidden).n_params == p_gnn
    gat = GAT(A, d_in, 3, hidden)
    assert (gat.n_layer_params, gat.n_attention_params, gat.n_params) == (p_gnn, p_att, p_gnn + p_att)


def test_paper_sizes():
    A = named_graph("path", 6)
    assert GNN(A, 6, 3).n_params == 843
    assert GNN(A, 36, 3).n_params == 1563
    assert GAT(A, 6, 3).n_params == 939
    assert DNN(A, 6, 3, (24,) * 6).n_params == 3243


def test_weight_layout_is_column_major_and_roundtrips():
    net = GAT(named_graph("path", 3), 2, 2, (3,))
    theta_i = np.arange(net.n_params, dtype=float)
    parts = net.unpack(theta_i)
    W0 = parts["W"][0]
    assert W0.shape == (3, 3)
    # column-major: the first column of W^(0) is θ_i[0:3]
    assert np.array_equal(W0[:, 0], [0, 1, 2])
    assert np.array_equal(parts["a"][0], theta_i[-6:])
    assert np.array_equal(net.pack(parts["W"], parts["a"]), theta_i)


def test_forward_matches_independent_numpy_reference():
    """A from-scratch numpy GAT/GNN/DNN written from the paper's equations."""
    A = random_connected_graph(5, seed=3)
    Abar = A + np.eye(5)
    for cls in ARCHS:
        net = cls(A, 3, 2, (4, 3))
        kappa, theta = _inputs(net, 7)
        prev = np.vstack([kappa, np.ones((1, 5))])
        for layer in range(net.depth):
            cur = np.zeros((net.hidden[layer] + 1, 5))
            for i in range(5):
                p = net.unpack(theta[:, i])
                W = p["W"][layer]
                if cls is DNN:
                    z = prev[:, i]
                elif cls is GNN:
                    z = prev[:, Abar[i] > 0].sum(axis=1)
                else:
                    a = p["a"][layer]
                    d = W.shape[1]
                    members = np.flatnonzero(Abar[i])
                    c = np.array([a[:d] @ (W.T @ prev[:, i]) + a[d:] @ (W.T @ prev[:, m]) for m in members])
                    beta = np.exp(c - c.max()) / np.exp(c - c.max()).sum()
                    z = prev[:, members] @ beta
                cur[:, i] = np.append(np.tanh(W.T @ z), 1.0)
            prev = cur
        ref = np.stack([net.unpack(theta[:, i])["W"][-1].T @ prev[:, i] for i in range(5)], axis=1)
        assert np.allclose(net.forward(kappa, theta), ref, rtol=1e-12, atol=1e-12), cls.__name__


def _central_fd(fun, x, eps):
    cols = []
    for q in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[q] += eps
        xm[q] -= eps
        cols.append((fun(xp) - fun(xm)) / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("cls", ARCHS)
@pytest.mark.parametrize("hidden", [(3,), (3, 2), (2, 3, 2)])
def test_jacobian_matches_finite_differences(cls, hidden):
    for seed in range(2):
        A = random_connected_graph(4, seed=seed + 10 * len(hidden))
        net = cls(A, 2, 2, hidden)
        kappa, theta = _inputs(net, seed)
        for i, j in [(0, 0), (1, 2), (3, 1)]:
            exact = net.jacobian(kappa, theta, i, j)

            def phi_i(th_j, net=net, kappa=kappa, theta=theta, i=i, j=j):
                th = theta.copy()
                th[:, j] = th_j
                return net.forward(kappa, th)[:, i]

            fd = _central_fd(phi_i, theta[:, j].copy(), 1e-6)
            scale = max(np.abs(exact).max(), 1e-3)
            assert np.abs(fd - exact).max() / scale < 1e-6, (cls.__name__, hidden, i, j)


@pytest.mark.parametrize("cls", ARCHS)
@pytest.mark.parametrize("hidden", [(3,), (2, 2), (2, 2, 2)])
def test_hessian_matches_finite_differences_of_jacobian(cls, hidden):
    A = random_connected_graph(4, seed=5)
    net = cls(A, 2, 2, hidden)
    kappa, theta = _inputs(net, 1)
    i, j = 1, 1
    H = net.hessian(kappa, theta, i, j)
    assert H.shape == (2, net.n_params, net.n_params)
    assert np.allclose(H, H.transpose(0, 2, 1), atol=1e-12)

    def jac_i(th_j):
        th = theta.copy()
        th[:, j] = th_j
        return net.jacobian(kappa, th, i, j)

    fd = _central_fd(jac_i, theta[:, j].copy(), 1e-5)  # (d_out, p, p)
    scale = max(np.abs(H).max(), 1e-3)
    assert np.abs(fd - H).max() / scale < 1e-6


@pytest.mark.parametrize("cls", ARCHS)
def test_jvp_vjp_and_summed_products_match_dense_blocks(cls):
    A = random_connected_graph(5, seed=2)
    net = cls(A, 3, 2, (3, 3))
    kappa, theta = _inputs(net, 4)
    rng = np.random.default_rng(0)
    v = rng.standard_normal(theta.shape)
    w = rng.standard_normal((2, 5))
    J = net.all_jacobians(kappa, theta)  # (N, N, d_out, p)
    jvp = np.stack([sum(J[i, j] @ v[:, j] for j in range(5)) for i in range(5)], axis=1)
    vjp = np.stack([sum(J[i, j].T @ w[:, i] for i in range(5)) for j in range(5)], axis=1)
    sjvp = np.stack([J[i].sum(axis=0) @ v[:, i] for i in range(5)], axis=1)
    svjp = np.stack([J[i].sum(axis=0).T @ w[:, i] for i in range(5)], axis=1)
    assert np.allclose(net.jvp(kappa, theta, v), jvp, atol=1e-12)
    assert np.allclose(net.vjp(kappa, theta, w), vjp, atol=1e-12)
    assert np.allclose(net.summed_jvp(kappa, theta, v), sjvp, atol=1e-12)
    assert np.allclose(net.summed_vjp(kappa, theta, w), svjp, atol=1e-12)
    assert np.allclose(net.summed_jacobian(kappa, theta, 2), J[2].sum(axis=0), atol=1e-12)
    assert np.allclose(J[1, 3], net.jacobian(kappa, theta, 1, 3))


@pytest.mark.parametrize("cls", ARCHS)
def test_permutation_equivariance(cls):
    A = random_connected_graph(6, seed=8)
    net = cls(A, 2, 3, (4, 4))
    kappa, theta = _inputs(net, 3)
    perm = np.random.default_rng(1).permutation(6)
    P = np.eye(6)[perm]  # node perm[r] of the old graph becomes node r
    A_perm = P @ A @ P.T
    net_perm = cls(A_perm, 2, 3, (4, 4))
    phi = net.forward(kappa, theta)
    phi_perm = net_perm.forward(kappa[:, perm], theta[:, perm])
    assert np.allclose(phi_perm, phi[:, perm], atol=1e-12)


@pytest.mark.parametrize("cls", ARCHS)
@pytest.mark.parametrize("hidden", [(3,), (3, 3), (2, 2, 2)])
def test_locality_of_exact_jacobians(cls, hidden):
    """φ_i depends on κ of N̄_i^k and on θ of N̄_i^{k-1} only (structural sparsity of the AD graph)."""
    A = named_graph("path", 7)
    net = cls(A, 2, 2, hidden)
    k = net.depth
    kappa_sx, theta_sx, phi = net.symbols
    dk = ca.jacobian(ca.vec(phi), ca.vec(kappa_sx)).sparsity()
    dt = ca.jacobian(ca.vec(phi), ca.vec(theta_sx)).sparsity()
    pattern_k = np.array(ca.DM(dk, 1))
    pattern_t = np.array(ca.DM(dt, 1))
    for i in range(7):
        rows = slice(i * 2, (i + 1) * 2)
        kappa_nodes = {m for m in range(7) if pattern_k[rows, m * 2 : (m + 1) * 2].any()}
        theta_nodes = {j for j in range(7) if pattern_t[rows, j * net.n_params : (j + 1) * net.n_params].any()}
        hops_in = k if cls is not DNN else 0
        hops_w = max(k - 1, 0) if cls is not DNN else 0
        assert kappa_nodes == set(closed_neighbors(A, i, hops_in)), (i, kappa_nodes)
        assert theta_nodes == set(closed_neighbors(A, i, hops_w)), (i, theta_nodes)
        assert theta_nodes == set(net.weight_neighbourhood(i))
        assert kappa_nodes == set(net.input_neighbourhood(i))


def test_softmax_is_stable_for_large_scores():
    net = GAT(named_graph("complete", 3), 1, 1, (2,))
    kappa = np.array([[1e3, -1e3, 5e2]])
    theta = np.full((net.n_params, 3), 3.0)
    phi = net.forward(kappa, theta)
    assert np.all(np.isfinite(phi))
    J = net.jacobian(kappa, theta, 0, 0)
    assert np.all(np.isfinite(J))


def test_custom_activation_is_used_and_differentiated():
    soft = Activation(lambda x: x / ca.sqrt(1 + x**2), "softsign")
    soft.check_bounded()
    net = GNN(named_graph("ring", 3), 2, 1, (3,), activation=soft)
    kappa, theta = _inputs(net, 0)
    ref = GNN(named_graph("ring", 3), 2, 1, (3,))
    assert not np.allclose(net.forward(kappa, theta), ref.forward(kappa, theta))
    x = np.linspace(-3, 3, 7)
    assert np.allclose(soft.numpy(x, 1), (1 + x**2) ** -1.5)


def test_a_lambda_or_underscore_named_activation_builds_a_network():
    def _private(x):
        return x / ca.sqrt(1 + x**2)

    kappa = np.array([[0.3, -0.2, 0.5]])
    for fn in (lambda x: x / ca.sqrt(1 + x**2), _private):
        net = make_network("gat", named_graph("path", 3), 1, 1, (2, 2), activation=fn)
        assert net.activation.name == "custom"
        assert np.all(np.isfinite(net.forward(kappa, np.full((net.n_params, 3), 0.1))))
    with pytest.raises(ValueError, match="activation: name must be an identifier not starting with '_', got 'my act'"):
        Activation(ca.tanh, "my act")


def test_unbounded_activation_rejected_by_check():
    with pytest.raises(ValueError, match="bounded"):
        Activation(lambda x: x, "identity").check_bounded()


def test_init_theta_shared_and_seeded():
    net = GAT(named_graph("path", 4), 6, 3)
    t1 = net.init_theta(seed=3, std=0.03, attention_std=0.3)
    t2 = net.init_theta(seed=3, std=0.03, attention_std=0.3)
    assert np.array_equal(t1, t2)
    assert np.all(t1 == t1[:, :1])  # every agent starts from the same draw
    W_part = t1[: net.n_layer_params, 0]
    a_part = t1[net.n_layer_params :, 0]
    assert 0.02 < W_part.std() < 0.04 and 0.2 < a_part.std() < 0.4


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"kappa": np.zeros((5, 3))}, "kappa: expected shape"),
        ({"kappa": np.zeros(6)}, "kappa: expected shape"),
        ({"theta": np.zeros((3, 3))}, "theta: expected shape"),
        ({"kappa": np.full((2, 3), np.nan)}, "kappa: expected finite"),
        ({"theta": "abc"}, "theta"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    net = GNN(named_graph("path", 3), 2, 1, (2,))
    args = {"kappa": np.zeros((2, 3)), "theta": np.zeros((net.n_params, 3))}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        net.forward(args["kappa"], args["theta"])


def test_bad_constructor_and_indices():
    A = named_graph("path", 3)
    with pytest.raises(ValueError, match="self loops"):
        GNN(np.eye(3), 2, 1)
    with pytest.raises(ValueError, match="symmetric"):
        GNN(np.triu(np.ones((3, 3)), 1), 2, 1)
    with pytest.raises(ValueError, match="d_in"):
        GNN(A, 0, 1)
    with pytest.raises(ValueError, match="hidden"):
        GNN(A, 2, 1, (3, -1))
    with pytest.raises(ValueError, match="arch"):
        make_network("transformer", A, 2, 1)
    net = GNN(A, 2, 1, (2,))
    kappa, theta = np.zeros((2, 3)), np.zeros((net.n_params, 3))
    with pytest.raises(ValueError, match="i: expected a node index"):
        net.jacobian(kappa, theta, 3, 0)
    with pytest.raises(ValueError, match="j: expected a node index"):
        net.jacobian(kappa, theta, 0, -1)
    with pytest.raises(ValueError, match="integer"):
        net.jacobian(kappa, theta, 1.5, 0)


def test_networkx_graph_input():
    g = nx.cycle_graph(4)
    net = GNN(g, 2, 1, (2,))
    assert np.array_equal(net.adjacency, nx.to_numpy_array(g))


def test_paper_sizes_all_jacobians_fast():
    import time

    A = named_graph("path", 6)
    for cls, d_in in [(GAT, 6), (GNN, 36)]:
        net = cls(A, d_in, 3)
        kappa, theta = _inputs(net, 0, theta_std=0.1)
        net.all_jacobians(kappa, theta)  # build once
        start = time.perf_counter()
        phi = net.forward(kappa, theta)
        J = net.all_jacobians(kappa, theta)
        elapsed = time.perf_counter() - start
        assert phi.shape == (3, 6) and J.shape == (6, 6, 3, net.n_params)
        assert elapsed < 0.5, elapsed


@pytest.mark.parametrize("cls", ARCHS)
def test_members_of_a_path_are_the_closed_one_hop_neighbourhoods_in_ascending_order(cls):
    net = cls(named_graph("path", 5), 2, 1, (3, 3))  # depth k = 2
    assert net.members == ((0, 1), (0, 1, 2), (1, 2, 3), (2, 3, 4), (3, 4))
    assert all(i in net.members[i] for i in range(5))
    if net.uses_message_passing:  # at depth k = 2 the weights of N̄_i^1 = N̄_i reach φ_i
        assert [tuple(net.weight_neighbourhood(i)) for i in range(5)] == list(net.members)
    deeper = cls(named_graph("path", 5), 2, 1, (3, 3, 3))  # k = 3: the members do not depend on k
    assert deeper.members == net.members
    if deeper.uses_message_passing:
        assert deeper.weight_neighbourhood(2) == [0, 1, 2, 3, 4]
        assert deeper.weight_neighbourhood(0) == [0, 1, 2]


def test_node_index_validates_and_names_the_argument():
    net = GNN(named_graph("path", 4), 1, 1, (2,))
    assert net.node_index(3) == 3 and net.node_index(np.int64(0)) == 0
    with pytest.raises(ValueError, match="^i: .*4"):
        net.node_index(4)
    with pytest.raises(ValueError, match="^j: "):
        net.node_index(-1, "j")
    with pytest.raises(ValueError, match="^node: "):
        net.node_index(1.5, "node")


def test_cached_builds_once_per_key():
    net = GNN(named_graph("path", 3), 1, 1, (2,))
    calls = []

    def build():
        calls.append(1)
        return object()

    first = net.cached(("test", 1), build)
    assert net.cached(("test", 1), build) is first and len(calls) == 1
    assert net.cached(("test", 2), build) is not first and len(calls) == 2
    phi = net.function()
    assert net.cached("phi", build) is phi and len(calls) == 2  # the network's own Functions share the memo
