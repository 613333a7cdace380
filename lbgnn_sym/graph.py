"""Graph quantities of the paper, in one place.

Every function takes an adjacency matrix ``A`` (``N x N``, symmetric, 0/1,
zero diagonal, as in Section II-B of the paper) or anything
:func:`as_adjacency` accepts (a :class:`networkx.Graph`, nested lists).

Paper symbol -> function

============================  =========================================
``A``                         :func:`as_adjacency`
``Ā = A + I``                 :func:`adjacency_self`
``N_i``                       :func:`neighbors`
``N̄_i^k`` (with i)            :func:`closed_neighbors`
``L_G = D - A``               :func:`laplacian`
``B = diag(b)``               :func:`pinning`
``H = (L_G + B) ⊗ I_n``       :func:`interaction_matrix` (eq:graph-interaction-matrix)
``𝒥 = L_G ⊗ I_p``             :func:`weight_interaction_matrix`
============================  =========================================

Named topologies used in the paper's simulation study are built by
:func:`named_graph`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeAlias

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike

from .validation import check_index, check_int, check_memory

__all__ = [
    "as_adjacency",
    "adjacency_self",
    "neighbors",
    "closed_neighbors",
    "hop_mask",
    "is_connected",
    "laplacian",
    "pinning",
    "interaction_matrix",
    "weight_interaction_matrix",
    "named_graph",
    "graph_from_spec",
    "parse_node_list",
    "NAMED_GRAPHS",
]

NAMED_GRAPHS = ("path", "ring", "star", "complete", "tree")

#: What :func:`as_adjacency` accepts: a networkx graph or an ``N x N`` 0/1 array (nested lists too).
GraphLike: TypeAlias = nx.Graph | ArrayLike


def as_adjacency(graph: GraphLike, *, require_connected: bool = False, name: str = "graph") -> np.ndarray:
    """Validate ``graph`` and return its adjacency matrix as an ``N x N`` float array.

    Parameters
    ----------
    graph : networkx.Graph or array_like
        An undirected simple graph. Nodes of a networkx graph are ordered by
        ``sorted(graph.nodes)`` when sortable, else by insertion order.
    require_connected : bool
        Raise if the graph is not connected (the paper assumes it is).
    name : str
        Argument name for error messages.

    Raises
    ------
    ValueError
        Directed graphs, self loops, asymmetric or non-0/1 matrices, empty
        graphs, and (when asked) disconnected graphs.
    """
    if isinstance(graph, nx.Graph):
        if graph.is_directed():
            raise ValueError(f"{name}: expected an undirected graph, got a directed networkx graph")
        if graph.is_multigraph():
            raise ValueError(f"{name}: expected a simple graph, got a multigraph")
        try:
            nodes = sorted(graph.nodes)
        except TypeError:
            nodes = list(graph.nodes)
        if nx.number_of_selfloops(graph):
            raise ValueError(f"{name}: self loops are not allowed (the paper adds them itself via Ā = A + I)")
        A = nx.to_numpy_array(graph, nodelist=nodes, weight=None, dtype=float)
    else:
        try:
            A = np.asarray(graph, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected a networkx.Graph or an N x N 0/1 array") from exc
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"{name}: expected a square N x N adjacency matrix, got shape {A.shape}")
        if not np.all(np.isfinite(A)):
            raise ValueError(f"{name}: adjacency contains NaN or Inf")
        if not np.all((A == 0) | (A == 1)):
            raise ValueError(f"{name}: expected a 0/1 adjacency matrix")
        if np.any(np.diag(A) != 0):
            bad = np.flatnonzero(np.diag(A)).tolist()
            raise ValueError(
                f"{name}: self loops are not allowed (diagonal nonzero at nodes {bad}); "
                "the paper adds them itself via Ā = A + I"
            )
        if not np.array_equal(A, A.T):
            i, j = np.argwhere(A != A.T)[0]
            raise ValueError(f"{name}: expected a symmetric adjacency (undirected graph), A[{i},{j}] != A[{j},{i}]")
        A = A.copy()
    if A.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one node")
    if require_connected and not is_connected(A):
        raise ValueError(f"{name}: expected a connected graph (the paper assumes G is connected)")
    return A


def adjacency_self(graph: GraphLike) -> np.ndarray:
    """Ā = A + I, the adjacency with self loops (Section III-A)."""
    A = as_adjacency(graph)
    return A + np.eye(A.shape[0])


def hop_mask(graph: GraphLike, k: int) -> np.ndarray:
    """Boolean ``N x N`` matrix, entry ``(i, m)`` true iff ``m ∈ N̄_i^k`` (hop distance ≤ k)."""
    A = as_adjacency(graph)
    k = check_int(k, "k", minimum=0)
    n = A.shape[0]
    reach = np.eye(n, dtype=bool)
    step = (A + np.eye(n)) > 0
    for _ in range(k):
        reach = (reach.astype(int) @ step.astype(int)) > 0
    return reach


def neighbors(graph: GraphLike, i: int) -> list[int]:
    """N_i, the neighbours of node ``i`` (without ``i``), sorted."""
    A = as_adjacency(graph)
    i = check_index(i, "i", A.shape[0])
    return np.flatnonzero(A[i]).tolist()


def closed_neighbors(graph: GraphLike, i: int, k: int = 1) -> list[int]:
    """N̄_i^k = {i} ∪ N_i^k, the nodes within ``k`` hops of ``i`` (``k = 0`` gives ``[i]``)."""
    A = as_adjacency(graph)
    i = check_index(i, "i", A.shape[0])
    return np.flatnonzero(hop_mask(A, k)[i]).tolist()


def is_connected(graph: GraphLike) -> bool:
    """True iff the undirected graph is connected.

    Breadth-first search from node 0 on the dense adjacency (each node's row is
    read once, O(N²)); the connectivity check of :func:`as_adjacency` must not cost
    more than the matrix it validates.
    """
    A = as_adjacency(graph) > 0
    seen = np.zeros(A.shape[0], dtype=bool)
    seen[0] = True
    frontier = seen.copy()
    while frontier.any():
        new = A[frontier].any(axis=0) & ~seen
        seen |= new
        frontier = new
    return bool(seen.all())


def laplacian(graph: GraphLike) -> np.ndarray:
    """L_G = D - A with D = diag(A 1) (Section II-B)."""
    A = as_adjacency(graph)
    return np.diag(A.sum(axis=1)) - A


def pinning(b: Iterable[float], n_agents: int | None = None) -> np.ndarray:
    """B = diag(b_1, ..., b_N) from a 0/1 vector ``b`` (Assumption ``binary``).

    ``b`` may also be an iterable of pinned node indices when ``n_agents`` is given.
    """
    if n_agents is not None:
        n_agents = check_int(n_agents, "n_agents", minimum=1)
        idx = list(b)
        vec = np.zeros(n_agents)
        for p in idx:
            vec[check_index(p, "pinned", n_agents)] = 1.0
        return np.diag(vec)
    vec = np.asarray(b, dtype=float)
    if vec.ndim != 1 or not np.all((vec == 0) | (vec == 1)):
        raise ValueError(f"b: expected a 1-D 0/1 vector of pinning indicators, got {vec!r}")
    return np.diag(vec)


def _pin_vector(b: ArrayLike, n: int) -> np.ndarray:
    vec = np.asarray(b, dtype=float)
    if vec.shape != (n,) or not np.all((vec == 0) | (vec == 1)):
        raise ValueError(f"b: expected a 0/1 vector of length {n}, got {np.asarray(b)!r}")
    return vec


def interaction_matrix(graph: GraphLike, b: ArrayLike, n_dim: int = 1) -> np.ndarray:
    """H = (L_G + B) ⊗ I_n, eq. ``graph-interaction-matrix``.

    Parameters
    ----------
    graph : graph or adjacency
    b : array_like, shape (N,)
        0/1 pinning indicators b_i.
    n_dim : int
        Spatial dimension n (``n_dim = 1`` gives ``L_G + B``).

    Returns
    -------
    ndarray, shape (N n, N n)
    """
    A = as_adjacency(graph)
    n_dim = check_int(n_dim, "n_dim", minimum=1)
    vec = _pin_vector(b, A.shape[0])
    return np.kron(laplacian(A) + np.diag(vec), np.eye(n_dim))


def weight_interaction_matrix(graph: GraphLike, n_params: int) -> np.ndarray:
    """𝒥 = L_G ⊗ I_p, the weight interaction matrix of the proof of Theorem 1."""
    A = as_adjacency(graph)
    n_params = check_int(n_params, "n_params", minimum=1)
    return np.kron(laplacian(A), np.eye(n_params))


def named_graph(name: str, n_agents: int) -> np.ndarray:
    """Adjacency of one of the paper's topologies (Fig. ``graph-topology``).

    ``path``: 0-1-...-(N-1); ``ring``: the path closed by (N-1, 0), N ≥ 3;
    ``star``: centre 0 joined to every other node; ``complete``: K_N;
    ``tree``: the paper's "acyclic" topology, node m > 0 joined to node
    ``(m - 1) // 2`` (a complete binary tree in heap order: edges (0,1),
    (0,2), (1,3), (1,4), (2,5), ...); from N = 5 on it is neither a path nor
    a star. The paper does not print its acyclic graph; this choice is
    documented in docs/conventions.md.
    """
    if not isinstance(name, str) or name not in NAMED_GRAPHS:
        raise ValueError(f"topology: expected one of {', '.join(NAMED_GRAPHS)}, got {name!r}")
    n = check_int(n_agents, "n_agents", minimum=1)
    check_memory(8.0 * n * n, "n_agents", f"the {n} x {n} adjacency matrix")
    A = np.zeros((n, n))

    def link(edges: Iterable[tuple[int, int]]) -> None:
        for a, c in edges:
            A[a, c] = A[c, a] = 1.0

    if name == "path":
        link((m, m + 1) for m in range(n - 1))
    elif name == "ring":
        if n < 3:
            raise ValueError(f"n_agents: a ring needs at least 3 nodes, got {n}")
        link((m, (m + 1) % n) for m in range(n))
    elif name == "star":
        link((0, m) for m in range(1, n))
    elif name == "complete":
        link((a, c) for a in range(n) for c in range(a + 1, n))
    elif name == "tree":
        link(((m - 1) // 2, m) for m in range(1, n))
    return A


def graph_from_spec(spec: str, n_agents: int | None = None) -> np.ndarray:
    """Adjacency from a command-line graph spec.

    ``spec`` is a name from :data:`NAMED_GRAPHS` (then ``n_agents`` is needed)
    or the path of an edge-list file (``u v`` per line, integer nodes
    0…N-1, ``#`` comments), read with :func:`networkx.read_edgelist`.
    """
    import os

    if not isinstance(spec, str) or not spec:
        raise ValueError(f"graph: expected a topology name or an edge-list file, got {spec!r}")
    if spec in NAMED_GRAPHS:
        if n_agents is None:
            raise ValueError(f"N: the named graph {spec!r} needs the number of agents")
        return named_graph(spec, n_agents)
    if not os.path.isfile(spec):
        raise ValueError(f"graph: {spec!r} is neither one of {', '.join(NAMED_GRAPHS)} nor a readable edge-list file")
    _check_edge_lines(spec)
    try:
        g = nx.read_edgelist(spec, nodetype=int, data=False)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"graph: cannot read edge list {spec!r}: {exc}") from exc
    n = (max(g.nodes) + 1) if g.number_of_nodes() else 0
    if min(g.nodes, default=0) < 0:
        raise ValueError(f"graph: edge list {spec!r} has negative node labels")
    name = "graph"
    if n_agents is not None:
        n_agents = check_int(n_agents, "n_agents", minimum=1)
        if n_agents > n:
            n, name = n_agents, "n_agents"
    # the dense adjacency with the copies the networks make of it (lbgnn_sym.commands.network_memory)
    # and networkx's per-node dicts, checked before either is built
    check_memory(
        6 * 8.0 * n * n + 500.0 * n,
        name,
        f"the {n} x {n} adjacency of edge list {spec!r} (nodes 0 … {n - 1}) and its copies",
        hint="number the nodes 0 … N-1 without gaps",
    )
    g.add_nodes_from(range(n))
    return as_adjacency(g, name="graph")


def _check_edge_lines(spec: str) -> None:
    """Every line of an edge list is ``u v`` (after a ``#`` comment is removed) or blank.

    networkx would silently drop a third column ("0 1 2" is the edge 0-1), so a line with
    more or fewer than two entries is bad input naming its line number.
    """
    try:
        with open(spec, encoding="utf-8") as fh:
            for number, line in enumerate(fh, start=1):
                fields = line.split("#", 1)[0].split()
                if fields and len(fields) != 2:
                    raise ValueError(
                        f"graph: line {number} of edge list {spec!r} has {len(fields)} entries, "
                        f"expected two node labels 'u v': {line.strip()!r}"
                    )
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"graph: cannot read edge list {spec!r}: {exc}") from exc


def parse_node_list(text: str, n_agents: int, name: str = "pinned") -> list[int]:
    """Parse ``"0,2,4"`` into a sorted list of distinct node indices in 0…N-1."""
    if text is None or str(text).strip() == "":
        raise ValueError(f"{name}: expected a comma-separated list of node indices, got an empty value")
    out: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        try:
            idx = int(part)
        except ValueError as exc:
            raise ValueError(f"{name}: {part!r} is not an integer node index") from exc
        out.add(check_index(idx, name, n_agents))
    return sorted(out)
