"""sims.backends.batched: the batched matrix right-hand side against the monolithic SX one.

The reference is ``make_backend("monolithic", loop).rhs_function`` (one SX Function from
``sims.model.control.network_terms`` with whole-graph ``jtimes``), written independently of
the batched layers, the GNN's and the GAT's hand-written sweeps under test.
Agreement is required to 1e-12 relative per call, on random states that exercise every block.
"""

from __future__ import annotations

import functools
import shutil

import casadi as ca
import numpy as np
import pytest
from helpers import SMALL_LOOP, random_states

from lbgnn_sym.networks import make_network
from sims.backends import make_backend
from sims.backends.batched import BatchedBackend, batched_terms_function
from sims.model import control
from sims.model.closed_loop import SIGNAL_NAMES, ClosedLoop
from sims.model.config import SimConfig
from sims.solve.adapter import VectorField
from sims.solve.integrate import simulate
from sims.solve.methods import method_for


@functools.cache
def _backend(loop, name):
    return make_backend(name, loop)


def _max_rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


def _assert_agrees(loop, fast, seed):
    ref = _backend(loop, "monolithic").rhs_function
    wb = slice(loop.layout.theta1.start, None)
    for x in random_states(loop, seed=seed):
        a = np.asarray(fast(x), dtype=float).ravel()
        b = np.asarray(ref(x), dtype=float).ravel()
        assert np.all(np.isfinite(b)) and np.max(np.abs(b[wb])) > 1e-4  # the weight block is exercised
        assert _max_rel(a, b) < 1e-12


@pytest.mark.parametrize("phi1, phi2", [("gnn", "gnn"), ("gat", "gnn"), ("dnn", "dnn")])
def test_batched_rhs_equals_the_monolithic_rhs_on_the_papers_path(phi1, phi2):
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology="path"))
    assert loop.config.n_agents == 6
    _assert_agrees(loop, _backend(loop, "batched").rhs_function, seed=5)


@pytest.mark.parametrize(
    "phi1, phi2, topology",
    [("gnn", "gnn", "ring"), ("gat", "gnn", "ring"), ("dnn", "dnn", "ring"), ("gnn", "gat", "star")],
)
def test_batched_rhs_equals_the_monolithic_rhs_on_small_graphs(phi1, phi2, topology):
    """Rings (no padding) and a star (members padded to the centre's six)."""
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology=topology, **SMALL_LOOP))
    backend = _backend(loop, "batched")
    _assert_agrees(loop, backend.rhs_function, seed=7)
    _assert_agrees(loop, backend.ode_function, seed=8)


@pytest.mark.parametrize("phi1, phi2", [("gnn", "gnn"), ("gnn", "gat"), ("dnn", "dnn")])
def test_batched_rhs_keeps_the_structural_zeros_of_the_masked_inputs(phi1, phi2):
    """Ring N = 12: Φ2's layer-0 inputs are at most half nonzero, so their symbols keep the structural zeros."""
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology="ring", n_agents=12, hidden_gnn=(3, 2), hidden_dnn=(3,)))
    _assert_agrees(loop, _backend(loop, "batched").rhs_function, seed=9)


def test_the_default_runs_the_batched_formulation_on_short_runs():
    assert SimConfig().rhs == "auto" and "rhs" not in SimConfig().to_dict()
    assert isinstance(make_backend(SimConfig().rhs, ClosedLoop(SimConfig(t_final=1.0, **SMALL_LOOP))), BatchedBackend)


def _assert_terms_agree(net, seed, nonzero=("phi", "correction", "gradient")):
    """φ, the correction and the update-law product of the batched terms against the reference, each to 1e-12."""
    rng = np.random.default_rng(seed)
    kappa = rng.normal(size=(net.d_in, net.n_nodes))
    theta = 0.3 * rng.normal(size=(net.n_params, net.n_nodes))
    w = rng.normal(size=(net.d_out, net.n_nodes))
    k, t, v = ca.SX.sym("k", *kappa.shape), ca.SX.sym("t", *theta.shape), ca.SX.sym("w", *w.shape)
    ref = ca.Function("ref", [k, t, v], list(control.network_terms(net, k, t, v)))(kappa, theta, w)
    got = batched_terms_function(net)(kappa, theta, w)
    for name, a, b in zip(("phi", "correction", "gradient"), got, ref, strict=True):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert _max_rel(a, b) < 1e-12, name
        if name in nonzero:
            assert np.max(np.abs(b)) > 1e-6, name


@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_batched_network_terms_equal_the_reference_terms(arch):
    """φ, the correction and the update-law product each (not only their sum in the RHS)."""
    loop = ClosedLoop(SimConfig(phi1=arch, phi2="gnn", topology="path", **SMALL_LOOP))
    _assert_terms_agree(
        loop.net1, seed=3, nonzero=("phi", "gradient") if arch == "dnn" else ("phi", "correction", "gradient")
    )


def algebraic_sigmoid(x):
    """A bounded activation other than tanh, x / √(1 + x²)."""
    return x / ca.sqrt(1 + x**2)


@pytest.mark.parametrize(
    "edges, n_nodes, activation",
    [
        ([(0, m) for m in range(1, 6)], 6, None),  # star: the centre has 6 members, every leaf 2 (padded to 6)
        ([(0, 1), (1, 2), (1, 3), (3, 4)], 6, algebraic_sigmoid),  # degrees 1 to 3, node 5 isolated
        ([], 3, None),  # no edges: the correction is exactly 0
    ],
)
@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_batched_message_passing_terms_on_neighbourhoods_of_unequal_size(edges, n_nodes, activation, arch):
    """Both hand-written sweeps: per-agent sums over N̄_i of different sizes, any σ, hidden widths 5 ≠ 4.

    For the GAT also its pair lists (real neighbour pairs only).
    """
    adjacency = np.zeros((n_nodes, n_nodes))
    for i, j in edges:
        adjacency[i, j] = adjacency[j, i] = 1.0
    net = make_network(arch, adjacency, d_in=4, d_out=3, hidden=(5, 4), activation=activation)
    _assert_terms_agree(net, seed=13, nonzero=("phi", "gradient") if not edges else ("phi", "correction", "gradient"))


def test_batched_signals_match_the_monolithic_ones_with_the_projection_on():
    cfg = SimConfig(phi1="gat", phi2="gnn", theta_bar=2.0, **SMALL_LOOP)  # random weights sit outside the ball
    loop = ClosedLoop(cfg)
    X = np.stack(random_states(loop, seed=21, count=4))
    got, ref = _backend(loop, "batched").signals(X), _backend(loop, "monolithic").signals(X)
    for k in ("u", "phi1", "phi2", "qhat0dd", "h"):
        assert _max_rel(got[k], ref[k]) < 1e-12, k
    np.testing.assert_array_equal(got["projection_active"], ref["projection_active"])
    assert got["projection_active"].any() and not got["projection_active"].all()
    assert _backend(loop, "batched").signals_function.name_out() == list(SIGNAL_NAMES)


def test_integrators_call_the_vm_from_c_without_a_jacobian_pattern():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL_LOOP))
    backend = _backend(loop, "batched")
    assert backend.callable_from_c and backend.ode_function.sparsity_jac(0, 0).nnz() == 0
    assert VectorField(backend, method_for("cvodes-adams")).from_c is True
    assert VectorField(backend, method_for("cvodes-bdf-gmres")).from_c is False  # needs JVPs: the callback
    assert backend.jvp_source is backend.rhs_function


def test_short_runs_match_the_monolithic_run():
    base = SimConfig(phi1="gat", phi2="gnn", t_final=0.3, dt_out=0.05, chunk_time=0.3, rhs="monolithic", **SMALL_LOOP)
    mono = simulate(base, progress=False)
    fast = simulate(base.with_(rhs="batched"), progress=False)
    assert mono.completed and fast.completed and fast.stats["rhs_called_from"] == "C"
    for name in ("q", "qd", "qhat0", "qhat0d", "theta1", "theta2", "u"):
        a, b = getattr(fast, name), getattr(mono, name)
        assert np.max(np.abs(a - b)) <= 1e-8 * max(1.0, np.max(np.abs(b))), name
    gmres = base.with_(t_final=0.1, chunk_time=0.1, method="cvodes-bdf-gmres", phi1="gnn", n_agents=3)
    ref, got = simulate(gmres, progress=False), simulate(gmres.with_(rhs="batched"), progress=False)
    assert got.completed and np.max(np.abs(got.theta2 - ref.theta2)) < 1e-8


def test_depth_other_than_two_is_refused_for_message_passing():
    loop = ClosedLoop(SimConfig(hidden_gnn=(3, 3, 3), n_agents=3))
    with pytest.raises(ValueError, match="covers GNN/GAT with two hidden layers"):
        _ = make_backend("batched", loop).rhs_function


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_compiled_variant_agrees_and_hits_the_cache(tmp_path):
    cfg = SimConfig(phi1="gat", phi2="gnn", rhs="batched-compiled", n_agents=3, hidden_gnn=(3, 2))
    cold_loop = ClosedLoop(cfg)
    cold = make_backend("batched-compiled", cold_loop, cache_dir=tmp_path).ode_function
    assert cold.compile_info.cached is False and cold.compile_info.compile_time_s > 0
    warm = make_backend("batched-compiled", ClosedLoop(cfg), cache_dir=tmp_path).ode_function
    assert warm.compile_info.cached is True
    _assert_agrees(cold_loop, warm, seed=11)


@pytest.mark.parametrize("phi1, phi2", [("gnn", "gnn"), ("gat", "gnn")])
def test_batched_rhs_equals_the_monolithic_rhs_with_the_projection_active(phi1, phi2):
    """θ̄ = 1.5 below the random weights' norms: the projection (eq. proj) acts, and both formulations agree."""
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology="ring", theta_bar=1.5, **SMALL_LOOP))
    free = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology="ring", **SMALL_LOOP))
    _assert_agrees(loop, _backend(loop, "batched").rhs_function, seed=9)
    wb = slice(loop.layout.theta1.start, None)
    x = random_states(loop, seed=9)[0]
    projected = np.asarray(_backend(loop, "batched").rhs_function(x), dtype=float).ravel()[wb]
    unprojected = np.asarray(_backend(free, "batched").rhs_function(x), dtype=float).ravel()[wb]
    assert np.max(np.abs(projected - unprojected)) > 1e-3 * np.max(np.abs(unprojected))  # the projection acted
