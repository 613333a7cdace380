"""The paper's closed-form Jacobians (Tables I/II) against exact AD.

The exact reference is CasADi AD (``net.all_jacobians``), which the core tests
check against finite differences. The closed form never calls AD.
Run with ``-s`` to see the per-block maximum relative errors.
"""

import numpy as np
import pytest
from helpers import random_connected_graph

from lbgnn_sym import make_network
from lbgnn_sym.closed_form import (
    VARIANTS,
    forward_trace,
    iota_term,
    jacobian_terms,
    paper_jacobian,
    paper_jacobian_blocks,
    xi_term,
)
from lbgnn_sym.graph import named_graph

HIDDEN = {1: (3,), 2: (3, 4), 3: (3, 4, 3)}


def _setup(arch, k, seed, n=5, d_in=3, d_out=2, std=0.5):
    A = random_connected_graph(n, seed)
    net = make_network(arch, A, d_in, d_out, HIDDEN[k])
    rng = np.random.default_rng(100 + seed)
    kappa = rng.standard_normal((d_in, n))
    theta = std * rng.standard_normal((net.n_params, n))
    return net, kappa, theta


def _block_errors(net, kappa, theta, variant):
    """{block name: max over (i, j) of the relative Frobenius error}, zero blocks checked exactly."""
    exact = net.all_jacobians(kappa, theta)
    worst = {b.name: 0.0 for b in net.blocks}
    worst["nonzero_off_diagonal"] = 0  # how many (i, j ≠ i) pairs had a non-zero exact block
    for i in range(net.n_nodes):
        for j in range(net.n_nodes):
            blocks = paper_jacobian_blocks(net, kappa, theta, i, j, variant)
            worst["nonzero_off_diagonal"] += int(i != j and np.any(exact[i, j] != 0.0))
            for b in net.blocks:
                E, P = exact[i, j][:, b.start : b.stop], blocks[b.name]
                assert P.shape == E.shape
                norm = np.linalg.norm(E)
                if norm == 0.0:
                    # structurally zero block (j ∉ N̄_i^{k-1}, or W^(k) with j ≠ i)
                    err = 0.0 if np.all(P == 0.0) else np.inf
                else:
                    err = np.linalg.norm(P - E) / norm
                worst[b.name] = max(worst[b.name], float(err))
    return worst


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_corrected_closed_form_equals_exact_for_all_i_j(arch, k):
    net, kappa, theta = _setup(arch, k, seed=k)
    worst = _block_errors(net, kappa, theta, "corrected")
    off_diagonal = worst.pop("nonzero_off_diagonal")
    print(
        f"\n{arch} k={k} corrected, max rel. error per block over all (i, j): "
        + ", ".join(f"{n} {e:.1e}" for n, e in worst.items())
        + f"; {off_diagonal} non-zero j≠i pairs"
    )
    assert all(np.isfinite(e) for e in worst.values())
    assert max(worst.values()) < 1e-10
    # j ≠ i is really exercised where the graph allows it (N̄_i^{k-1} ≠ {i} needs k ≥ 2)
    assert (off_diagonal > 0) == (arch != "dnn" and k >= 2)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_printed_gat_iota_is_wrong_in_every_hidden_W_block(k):
    """Table II's ι (unweighted Ā_m φᵀ) used in the GAT base case: the W^(ℓ<k) blocks are off by O(1)."""
    net, kappa, theta = _setup("gat", k, seed=k)
    corrected, printed, appendix = (_block_errors(net, kappa, theta, v) for v in ("corrected", "printed", "appendix"))
    for errors in (corrected, printed, appendix):
        errors.pop("nonzero_off_diagonal")
    print(f"\ngat k={k} printed: " + ", ".join(f"{n} {e:.2g}" for n, e in printed.items()))
    print(f"gat k={k} appendix: " + ", ".join(f"{n} {e:.2g}" for n, e in appendix.items()))
    for b in net.blocks:
        if b.kind == "W" and b.layer < k:
            assert printed[b.name] > 0.5, b.name  # measured 1.8 … 2.9 on these seeds
            assert corrected[b.name] < 1e-10
        else:  # W^(k) and the a-blocks do not use ι
            assert printed[b.name] < 1e-10, b.name
        if b.kind == "a":  # eq. deep-att-deriv (neighbour's W in ϱ^(j)) is wrong too
            assert appendix[b.name] > 0.5, b.name  # measured 1.1 … 3.3
        else:
            assert appendix[b.name] == pytest.approx(printed[b.name], rel=1e-12, abs=1e-14)


def test_printed_gat_iota_overcounts_by_the_closed_degree_under_uniform_attention():
    """Planted case: a = 0 gives β = 1/|N̄_m|; with k = 1, ∂φ_i/∂vec(W_i^(0)) = W^(1)ᵀ π ι, so
    the printed ι (Σ φ instead of Σ β φ) multiplies the block by exactly |N̄_i| = 3 on a ring."""
    net = make_network("gat", named_graph("ring", 5), 3, 2, (4,))
    rng = np.random.default_rng(7)
    kappa = rng.standard_normal((3, 5))
    theta = 0.5 * rng.standard_normal((net.n_params, 5))
    a_block = next(b for b in net.blocks if b.kind == "a")
    theta[a_block.start : a_block.stop] = 0.0
    exact = net.jacobian(kappa, theta, 2, 2)[:, : net.blocks[0].stop]
    printed = paper_jacobian_blocks(net, kappa, theta, 2, 2, "printed")["W^(0)"]
    corrected = paper_jacobian_blocks(net, kappa, theta, 2, 2, "corrected")["W^(0)"]
    np.testing.assert_allclose(corrected, exact, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(printed, 3.0 * exact, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("arch", ["gnn", "dnn"])
def test_variants_coincide_without_attention(arch):
    net, kappa, theta = _setup(arch, 2, seed=5)
    ref = paper_jacobian(net, kappa, theta, 0, 1, "corrected")
    for variant in VARIANTS:
        assert np.array_equal(paper_jacobian(net, kappa, theta, 0, 1, variant), ref)


@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_paper_sizes_ring6_hidden_24_24(arch):
    """N = 6, d_in = 6, d_out = 3, hidden (24, 24), the simulation's init (std 0.03, shared)."""
    net = make_network(arch, named_graph("ring", 6), 6, 3, (24, 24))
    theta = net.init_theta(0, std=0.03)
    kappa = np.random.default_rng(0).standard_normal((6, 6))
    exact = net.all_jacobians(kappa, theta)
    for j in range(6):
        P = net.paper_jacobian(kappa, theta, 0, j, variant="corrected")  # the Network method
        E = exact[0, j]
        if np.linalg.norm(E) == 0.0:
            assert j not in net.weight_neighbourhood(0) and np.all(P == 0.0)
        else:
            assert np.linalg.norm(P - E) / np.linalg.norm(E) < 1e-10
    if arch == "gat":  # the printed ι is off by the degree (2) even at near-uniform attention
        blocks = paper_jacobian_blocks(net, kappa, theta, 0, 1, "printed")
        b0 = net.blocks[0]
        rel = np.linalg.norm(blocks["W^(0)"] - exact[0, 1][:, b0.start : b0.stop]) / np.linalg.norm(
            exact[0, 1][:, b0.start : b0.stop]
        )
        print(f"\npaper sizes, GAT printed W^(0) block of ∇_θ1 φ_0: rel. error {rel:.4f}")
        assert 1.9 < rel < 2.1  # measured 2.007


def test_xi_is_the_column_major_vec_derivative():
    """Reading 9: ∂(Wᵀφ)/∂vec(W) = I ⊗ φᵀ for the column-major vec of the contract, not row-major."""
    net = make_network("gnn", named_graph("path", 3), 2, 2, (3,))
    rng = np.random.default_rng(3)
    kappa, theta = rng.standard_normal((2, 3)), rng.standard_normal((net.n_params, 3))
    trace = forward_trace(net, kappa, theta)
    xi = xi_term(trace, 0, 1)  # 3 x 9, W^(0) of node 1 is 3 x 3
    W = trace.W[1][0]
    phi = trace.phi[0][:, 1]
    h = 1e-6
    fd_col, fd_row = np.zeros_like(xi), np.zeros_like(xi)
    for q in range(W.size):
        for fd, order in ((fd_col, "F"), (fd_row, "C")):
            dW = np.zeros(W.size)
            dW[q] = h
            dW = dW.reshape(W.shape, order=order)
            fd[:, q] = ((W + dW).T @ phi - (W - dW).T @ phi) / (2 * h)
    np.testing.assert_allclose(xi, fd_col, atol=1e-9)
    assert np.max(np.abs(xi - fd_row)) > 0.1


def test_table_ii_term_dimensions_gat():
    net, kappa, theta = _setup("gat", 3, seed=2)
    N, d = net.n_nodes, net.widths  # d[ℓ+1] = d^(ℓ)
    j = 1
    q_W = d[j + 1] * (d[j] + 1)
    T = jacobian_terms(net, kappa, theta, 0, 0, "W^(1)")
    assert T["jacobian"].shape == (net.d_out, q_W)
    for (layer, _m), val in T["Lambda"].items():
        assert val.shape == (d[layer + 1] + 1, q_W)
    for key in ("varkappa", "Upsilon"):
        assert all(v.shape == (q_W,) for v in T[key].values())
        assert len(T[key]) == (net.depth - j) * N * N
    for (layer, _m), val in T["pi"].items():
        assert val.shape == (d[layer + 1] + 1, d[layer + 1])
    for (layer, _m), val in T["iota"].items():
        assert val.shape == (d[layer + 1], d[layer + 1] * (d[layer] + 1))
    for (layer, _m), val in T["tau"].items():
        assert val.shape == (d[layer] + 1, N * (d[layer] + 1))
    for (layer, _m), val in T["Delta"].items():
        assert val.shape == (d[layer + 1] + 1, N * (d[layer] + 1))
        assert layer > j
    Ta = jacobian_terms(net, kappa, theta, 0, 0, "a^(1)")
    assert all(v.shape == (d[layer + 1] + 1, 2 * d[j + 1]) for (layer, m), v in Ta["varsigma"].items())
    assert all(v.shape == (2 * d[j + 1],) for v in Ta["varrho"].values())
    assert all(v.shape == (2 * d[j + 1],) for v in Ta["vartheta"].values())
    # the base case only moves the weight node's own output (δ_{s,m})
    assert all(np.all(v == 0) for (layer, m), v in T["Lambda"].items() if layer == j and m != 0)


def test_gnn_terms_are_the_printed_kronecker_products():
    net, kappa, theta = _setup("gnn", 2, seed=4)
    T = jacobian_terms(net, kappa, theta, 1, 1, "W^(0)")
    trace = T["trace"]
    Abar = net.adjacency_self
    for (layer, m), iota in T["iota"].items():
        expect = np.kron(np.eye(net.widths[layer + 1]), (Abar[m] @ trace.phi[layer].T)[None, :])
        assert np.array_equal(iota, expect)
    # varphi base = δ π ι; final block = W_i^(k)ᵀ varphi_i^(k-1)
    assert np.array_equal(T["varphi"][(0, 1)], T["pi"][(0, 1)] @ T["iota"][(0, 1)])
    assert np.allclose(T["jacobian"], trace.W[1][2].T @ T["varphi"][(1, 1)])


def test_forward_trace_matches_casadi_forward_and_softmax_is_normalised():
    net, kappa, theta = _setup("gat", 3, seed=6)
    trace = forward_trace(net, kappa, theta)
    np.testing.assert_allclose(trace.output, net.forward(kappa, theta), rtol=0, atol=1e-12)
    Abar = net.adjacency_self
    for layer in range(net.depth):
        np.testing.assert_allclose((trace.beta[layer] * Abar).sum(axis=1), 1.0, atol=1e-14)
        # the shift is exact: γ̃ e^{s} = exp(c) on N̄_m
        unshifted = trace.gamma[layer] * np.exp(trace.attention_shift[layer])[:, None]
        np.testing.assert_allclose(unshifted[Abar > 0], np.exp(trace.logits[layer][Abar > 0]), rtol=1e-13)
        iota_c = iota_term(trace, layer, 0, "corrected")
        assert np.allclose(iota_c[0, : trace.z[layer].shape[0]], trace.z[layer][:, 0])


def test_bad_inputs_raise_value_errors():
    net, kappa, theta = _setup("gat", 1, seed=1)
    with pytest.raises(ValueError, match="variant"):
        paper_jacobian(net, kappa, theta, 0, 0, "as-printed")
    with pytest.raises(ValueError, match="block"):
        jacobian_terms(net, kappa, theta, 0, 0, "W^(7)")
    with pytest.raises(ValueError, match="kappa"):
        paper_jacobian(net, kappa[:, :-1], theta, 0, 0)
    with pytest.raises(ValueError, match="theta"):
        paper_jacobian(net, kappa, theta * np.nan, 0, 0)
    with pytest.raises(ValueError, match="j"):
        paper_jacobian(net, kappa, theta, 0, net.n_nodes)
    with pytest.raises(ValueError, match="i"):
        net.paper_jacobian(kappa, theta, -1, 0)


def test_network_paper_jacobian_defaults_to_table_ii_as_printed():
    """``net.paper_jacobian`` is Table II as printed unless ``variant="corrected"`` is asked for:
    for the GAT the printed form misses AD in a hidden-layer W block, the corrected one agrees;
    for the GNN both agree."""
    for arch in ("gat", "gnn"):
        net, kappa, theta = _setup(arch, 2, seed=3)
        exact = net.jacobian(kappa, theta, 0, 0)
        default = net.paper_jacobian(kappa, theta, 0, 0)
        printed = net.paper_jacobian(kappa, theta, 0, 0, variant="printed")
        corrected = net.paper_jacobian(kappa, theta, 0, 0, variant="corrected")
        assert np.array_equal(default, printed)
        np.testing.assert_allclose(corrected, exact, rtol=1e-12, atol=1e-12 * np.linalg.norm(exact))
        hidden_w = [b for b in net.blocks if b.kind == "W" and b.layer < net.depth]
        errors = [
            np.linalg.norm(printed[:, b.start : b.stop] - exact[:, b.start : b.stop])
            / np.linalg.norm(exact[:, b.start : b.stop])
            for b in hidden_w
        ]
        if arch == "gat":
            assert max(errors) > 1e-2
        else:
            assert max(errors) < 1e-12


def test_network_paper_jacobian_rejects_an_unknown_variant():
    net, kappa, theta = _setup("gat", 1, seed=1)
    for bad in ("as-printed", None, 3):
        with pytest.raises(ValueError, match="variant"):
            net.paper_jacobian(kappa, theta, 0, 0, variant=bad)
