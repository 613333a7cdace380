"""Algorithm 1 (distributed message passing) against the centralised forward pass."""

import numpy as np
import pytest
from helpers import random_connected_graph

from lbgnn_sym import make_network
from lbgnn_sym.graph import closed_neighbors, named_graph
from lbgnn_sym.message_passing import MissingMessage, run_algorithm1

HIDDEN = {0: (), 1: (3,), 2: (3, 4), 3: (3, 4, 3)}


def _setup(arch, k, seed, n=6, graph=None):
    A = random_connected_graph(n, seed) if graph is None else graph
    net = make_network(arch, A, 3, 2, HIDDEN[k])
    rng = np.random.default_rng(seed)
    return net, rng.standard_normal((3, n)), 0.5 * rng.standard_normal((net.n_params, n))


@pytest.mark.parametrize("k", [0, 1, 2, 3])
@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_minimal_schedule_reproduces_forward_with_k_rounds(arch, k):
    net, kappa, theta = _setup(arch, k, seed=10 + k)
    res = run_algorithm1(net, kappa, theta)
    np.testing.assert_allclose(res.phi, net.forward(kappa, theta), rtol=0, atol=1e-12)
    want = k if arch != "dnn" else 0  # one round per message-passing layer
    assert res.rounds == want
    assert res.rounds_used == want  # every round is read by a later layer
    n_edges = int(net.adjacency.sum()) // 2
    assert res.messages == 2 * n_edges * want


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("arch", ["gnn", "gat", "dnn"])
def test_printed_schedule_reproduces_forward_with_two_idle_rounds(arch, k):
    net, kappa, theta = _setup(arch, k, seed=20 + k)
    res = run_algorithm1(net, kappa, theta, schedule="printed")
    np.testing.assert_allclose(res.phi, net.forward(kappa, theta), rtol=0, atol=1e-12)
    assert res.rounds == k + 2  # initial κ̄ exchange + one after each layer ℓ = 0 … k
    assert res.exchange_after == (-1, *range(k + 1))
    assert res.rounds_used == (k if arch != "dnn" else 0)


@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_printed_algorithm_without_initial_exchange_cannot_run_layer_0(arch):
    net, kappa, theta = _setup(arch, 2, seed=3)
    with pytest.raises(MissingMessage) as info:
        run_algorithm1(net, kappa, theta, schedule="printed", initial_exchange=False)
    assert info.value.dictionary == "O" and info.value.key[1] == -1


def test_dnn_runs_without_any_exchange():
    net, kappa, theta = _setup("dnn", 2, seed=4)
    res = run_algorithm1(net, kappa, theta, schedule="printed", initial_exchange=False)
    np.testing.assert_allclose(res.phi, net.forward(kappa, theta), rtol=0, atol=1e-12)


@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_fewer_than_k_rounds_cannot_reproduce_phi(arch):
    net, kappa, theta = _setup(arch, 3, seed=0, graph=named_graph("path", 6))
    with pytest.raises(MissingMessage):
        run_algorithm1(net, kappa, theta, max_rounds=2)
    res = run_algorithm1(net, kappa, theta, max_rounds=3)
    assert res.rounds == 3


@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_exchanging_only_outputs_suffices(arch):
    net, kappa, theta = _setup(arch, 2, seed=5)
    full = run_algorithm1(net, kappa, theta)
    only_o = run_algorithm1(net, kappa, theta, dictionaries=("O",))
    assert np.array_equal(only_o.phi, full.phi)
    assert only_o.entries_sent["A"] == 0 and only_o.entries_sent["W"] == 0
    assert all(size == 1 for size in only_o.dictionary_sizes["A"])


def test_agents_know_exactly_the_inputs_their_output_depends_on():
    """After the k rounds of the minimal schedule, agent i holds κ̄_m exactly for m ∈ N̄_i^k."""
    net, kappa, theta = _setup("gnn", 2, seed=0, graph=named_graph("path", 6))
    res = run_algorithm1(net, kappa, theta)
    for ag in res.agents:
        known = sorted(m for (m, layer) in ag.D_O if layer == -1)
        assert known == closed_neighbors(net.adjacency, ag.node, 2)
        assert known == net.input_neighbourhood(ag.node)


@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_paper_sizes(arch):
    net = make_network(arch, named_graph("ring", 6), 6, 3, (24, 24))
    theta = net.init_theta(1, std=0.3, shared=False)
    kappa = np.random.default_rng(1).standard_normal((6, 6))
    res = run_algorithm1(net, kappa, theta)
    np.testing.assert_allclose(res.phi, net.forward(kappa, theta), rtol=0, atol=1e-12)
    assert res.rounds == 2 and res.messages == 24


def test_bad_inputs():
    net, kappa, theta = _setup("gnn", 1, seed=1)
    with pytest.raises(ValueError, match="schedule"):
        run_algorithm1(net, kappa, theta, schedule="eager")
    with pytest.raises(ValueError, match="dictionaries"):
        run_algorithm1(net, kappa, theta, dictionaries=("O", "X"))
    with pytest.raises(ValueError, match="dictionaries"):
        run_algorithm1(net, kappa, theta, dictionaries=("O", "O"))
    with pytest.raises(ValueError, match="kappa"):
        run_algorithm1(net, kappa.T, theta)
    with pytest.raises(ValueError, match="max_rounds"):
        run_algorithm1(net, kappa, theta, max_rounds=-1)
    with pytest.raises(ValueError, match="initial_exchange"):
        run_algorithm1(net, kappa, theta, initial_exchange=1)
