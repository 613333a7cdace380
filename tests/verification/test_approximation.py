"""verification.approximation: the leaf's symmetry and the floor under ε̄1, against direct evaluations."""

from __future__ import annotations

import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.paper.dynamics import target_drift
from lbgnn_sym.verdict import Verdict
from verification.approximation import LeafFloorConfig, check_leaf_floor, leaf_floor


@pytest.mark.parametrize("arch", ["gnn", "gat"])
def test_the_floor_is_met_by_every_random_network_at_the_pair(arch):
    """At κ (κ_0 = a, κ_1 = b) and its swap, some node-0 error is ≥ the floor, whatever the weights."""
    config = LeafFloorConfig(arch=arch, hidden=(5, 4), pairs=500)
    check = check_leaf_floor(config)
    assert check.verdict is Verdict.VIOLATED
    ce = check.counterexample
    a, b = np.array(ce["a"]), np.array(ce["b"])
    assert max(np.linalg.norm(a), np.linalg.norm(b)) <= ce["radius"]
    assert ce["floor"] == pytest.approx(0.5 * np.linalg.norm(target_drift(a) - target_drift(b)), rel=1e-12)
    net = make_network(arch, named_graph("path", 6), 6, 3, (5, 4))
    rng = np.random.default_rng(5)
    for seed in range(5):
        theta = net.init_theta(seed, 2.0, attention_std=2.0, shared=False)
        kappa = rng.standard_normal((6, 6))
        kappa[:, 0], kappa[:, 1] = a, b
        swapped = kappa.copy()
        swapped[:, [0, 1]] = kappa[:, [1, 0]]
        e1 = np.linalg.norm(target_drift(a) - net.forward(kappa, theta)[:, 0])
        e2 = np.linalg.norm(target_drift(b) - net.forward(swapped, theta)[:, 0])
        assert max(e1, e2) >= ce["floor"]


def test_three_layers_break_the_symmetry_and_the_check_says_so():
    check = check_leaf_floor(LeafFloorConfig(arch="gnn", hidden=(3, 3, 3), pairs=10))
    assert check.verdict is Verdict.INCONCLUSIVE and "not symmetric" in check.reason


def test_interior_nodes_are_not_leaves_and_the_dnn_has_no_floor():
    with pytest.raises(ValueError, match="leaf"):
        LeafFloorConfig(leaf=2)
    with pytest.raises(ValueError, match="arch"):
        LeafFloorConfig(arch="dnn")


def test_the_floor_grows_with_the_ball():
    small = leaf_floor(LeafFloorConfig(radius=1.0, pairs=500))["floor"]
    large = leaf_floor(LeafFloorConfig(radius=10.0, pairs=500))["floor"]
    assert 0 < small < large
