"""Shared fixtures: small seeded graphs and networks."""

import networkx as nx
import numpy as np
import pytest

from lbgnn_sym.graph import as_adjacency, named_graph


def random_connected_graph(n: int, seed: int) -> np.ndarray:
    """A connected graph on n nodes from a seeded networkx generator."""
    rng = np.random.default_rng(seed)
    for _attempt in range(100):
        g = nx.gnp_random_graph(n, float(rng.uniform(0.3, 0.7)), seed=int(rng.integers(1 << 30)))
        if nx.is_connected(g):
            return as_adjacency(g)
    return named_graph("path", n)


@pytest.fixture
def path6():
    return named_graph("path", 6)
