import networkx as nx
import numpy as np
import pytest

from lbgnn_sym import graph as G


def test_path_laplacian_and_interaction_matrix():
    A = G.named_graph("path", 4)
    L = G.laplacian(A)
    assert np.array_equal(L, [[1, -1, 0, 0], [-1, 2, -1, 0], [0, -1, 2, -1], [0, 0, -1, 1]])
    H = G.interaction_matrix(A, [1, 0, 0, 0], n_dim=3)
    assert H.shape == (12, 12)
    # Kronecker structure: spectrum of H is that of L + B, each repeated n times
    ev_small = np.linalg.eigvalsh(L + np.diag([1, 0, 0, 0]))
    ev = np.linalg.eigvalsh(H)
    assert np.allclose(np.sort(np.repeat(ev_small, 3)), ev)
    # Yueh: path pinned at one end has λ_min = 2 (1 + cos(2Nπ/(2N+1)))
    assert np.isclose(ev_small[0], 2 * (1 + np.cos(2 * 4 * np.pi / 9)))


def test_weight_interaction_matrix_has_zero_eigenvalue():
    A = G.named_graph("ring", 5)
    J = G.weight_interaction_matrix(A, 3)
    assert J.shape == (15, 15)
    assert np.isclose(np.linalg.eigvalsh(J)[0], 0.0, atol=1e-12)


def test_neighbourhoods():
    A = G.named_graph("path", 6)
    assert G.neighbors(A, 0) == [1]
    assert G.closed_neighbors(A, 2, 0) == [2]
    assert G.closed_neighbors(A, 2, 1) == [1, 2, 3]
    assert G.closed_neighbors(A, 2, 2) == [0, 1, 2, 3, 4]
    assert G.is_connected(A)
    assert not G.is_connected(np.zeros((3, 3)))


def test_named_graphs_edges():
    assert G.named_graph("ring", 6).sum() == 12
    assert G.named_graph("star", 6)[0].sum() == 5
    assert G.named_graph("complete", 6).sum() == 30
    T = G.named_graph("tree", 6)
    assert T.sum() == 10 and nx.is_tree(nx.from_numpy_array(T))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(3), "self loops"),
        (np.array([[0, 1, 0], [0, 0, 1], [0, 1, 0]]), "symmetric"),
        (np.array([[0, 2], [2, 0]]), "0/1"),
        (np.ones((2, 3)), "square"),
        (np.array([[0, np.nan], [np.nan, 0]]), "NaN"),
        (nx.DiGraph([(0, 1)]), "undirected"),
    ],
)
def test_bad_adjacency(bad, match):
    with pytest.raises(ValueError, match=match):
        G.as_adjacency(bad)


def test_disconnected_rejected_when_required():
    with pytest.raises(ValueError, match="connected"):
        G.as_adjacency(np.zeros((3, 3)), require_connected=True)


def test_bad_indices_and_specs():
    A = G.named_graph("path", 3)
    with pytest.raises(ValueError, match="node index"):
        G.neighbors(A, 3)
    with pytest.raises(ValueError, match="topology"):
        G.named_graph("hypercube", 4)
    with pytest.raises(ValueError, match="pinned"):
        G.parse_node_list("0,7", 6)
    assert G.parse_node_list("4, 0,2", 6) == [0, 2, 4]
