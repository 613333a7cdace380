"""Graph sources and graph6 replay helpers shared by the methods of :mod:`verification.eigen_bounds`.

* :func:`connected_graphs` — every connected graph on n nodes (networkx's atlas
  for n ≤ 7, ``nauty-geng -c`` for n ≤ 9 when installed);
* :func:`graph6_of`, :func:`adjacency_from_graph6` — encode / decode one graph
  (the counterexamples name their graph by its graph6 string);
* :func:`interaction_matrix_base` — ``L_G + B`` of a named graph and pin list;
* stacks of Laplacians and the test for the path pinned at one end.

Shapes: adjacency ``N × N`` (stacks ``(G, N, N)``).
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable, Sequence

import networkx as nx
import numpy as np

from lbgnn_sym.graph import as_adjacency, is_connected, laplacian, named_graph
from lbgnn_sym.validation import check_int

__all__ = [
    "ATLAS_MAX_N",
    "GENG_MAX_N",
    "graph6_of",
    "adjacency_from_graph6",
    "replay_command",
    "geng_binary",
    "connected_graphs",
    "interaction_matrix_base",
    "decode_graph6_stack",
    "atlas_by_n",
    "laplacian_stack",
    "is_path_pinned_at_end",
]

ATLAS_MAX_N = 7  # networkx's graph atlas holds every graph on ≤ 7 nodes
GENG_MAX_N = 9  # 261 080 connected graphs on 9 nodes (11.7 million on 10: beyond the exhaustive search)


def graph6_of(A) -> str:
    """graph6 string of an adjacency matrix (node order as in ``A``)."""
    A = as_adjacency(A)
    g = nx.from_numpy_array(A)
    return nx.to_graph6_bytes(g, nodes=range(A.shape[0]), header=False).decode().strip()


def adjacency_from_graph6(text: str) -> np.ndarray:
    """Adjacency matrix (float ``N × N``) of a graph6 string, node order as encoded."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"graph6: expected a graph6 string, got {text!r}")
    try:
        g = nx.from_graph6_bytes(text.strip().encode())
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"graph6: cannot decode {text!r}: {exc}") from exc
    return nx.to_numpy_array(g, nodelist=range(g.number_of_nodes()), weight=None, dtype=float)


def replay_command(graph6: str, pinned, n_dim: int = 1) -> str:
    """The shell command that evaluates one configuration (graph6, pinned set) with ``lbgnn eig-bounds``.

    The graph6 string is shell-quoted (its alphabet ``?`` … ``~`` holds glob and quote characters),
    so the command runs verbatim; it prints λ_min and λ_max of L_G + B against the paper's bounds.
    """
    import shlex

    pins = ",".join(str(int(p)) for p in pinned)
    dim = f" --n-dim {int(n_dim)}" if int(n_dim) != 1 else ""
    return f"lbgnn eig-bounds --graph6 {shlex.quote(graph6)} --pinned {pins}{dim}"


def geng_binary() -> str | None:
    """Path of nauty's ``geng`` (Debian: ``nauty-geng``), or None when nauty is not installed."""
    for name in ("nauty-geng", "geng"):
        found = shutil.which(name)
        if found:
            return found
    return None


def decode_graph6_stack(lines: Sequence[bytes], n: int) -> np.ndarray:
    """Decode many graph6 strings of graphs on the same number of nodes at once.

    Parameters
    ----------
    lines : sequence of bytes
        graph6 strings without header or newline, all of the same length
        (as printed by ``nauty-geng``), one graph each.
    n : int
        Number of nodes of every graph (``n ≤ 62``, the one-byte graph6 size field).

    Returns
    -------
    numpy.ndarray
        Bool adjacency stack of shape ``(G, n, n)``, ``G = len(lines)``, node
        order as encoded; ``(0, n, n)`` when ``lines`` is empty.

    Raises
    ------
    ValueError
        If a string's size field is not ``n``.
    """
    if not lines:
        return np.zeros((0, n, n), dtype=bool)
    width = len(lines[0])
    raw = np.frombuffer(b"".join(lines), dtype=np.uint8).reshape(len(lines), width).astype(np.int16) - 63
    if np.any(raw[:, 0] != n):
        raise ValueError(f"graph6: expected graphs on {n} nodes")
    bits = ((raw[:, 1:, None] >> np.arange(5, -1, -1)) & 1).reshape(len(lines), -1).astype(bool)
    iu = [(i, j) for j in range(1, n) for i in range(j)]
    A = np.zeros((len(lines), n, n), dtype=bool)
    if iu:
        ii, jj = np.array(iu).T
        A[:, ii, jj] = bits[:, : len(iu)]
        A[:, jj, ii] = bits[:, : len(iu)]
    return A


def atlas_by_n() -> dict:
    """Connected graphs of networkx's atlas grouped by number of nodes.

    Returns
    -------
    dict
        ``{n: [networkx.Graph, …]}`` for n = 1 … ATLAS_MAX_N, each list in atlas
        order; built in one pass over the atlas, so callers that need several
        sizes build it once and pass it to :func:`connected_graphs`.
    """
    out: dict = {}
    for g in nx.graph_atlas_g():
        if g.number_of_nodes() and nx.is_connected(g):
            out.setdefault(g.number_of_nodes(), []).append(g)
    return out


def connected_graphs(n: int, atlas: dict | None = None) -> tuple[np.ndarray, list[str], str]:
    """Every connected graph on ``n`` nodes up to isomorphism.

    Returns ``(adjacency stack bool (G, n, n), graph6 strings, source)`` with
    source ``"networkx-atlas"`` (n ≤ 7) or ``"nauty-geng"``. Raises
    ``ValueError`` when n > 7 and nauty is not installed, or n > GENG_MAX_N.
    """
    n = check_int(n, "n", minimum=1)
    if n <= ATLAS_MAX_N:
        mats, g6 = [], []
        for g in (atlas if atlas is not None else atlas_by_n()).get(n, []):
            mats.append(nx.to_numpy_array(g, nodelist=range(n), weight=None, dtype=bool))
            g6.append(nx.to_graph6_bytes(g, nodes=range(n), header=False).decode().strip())
        return np.array(mats, dtype=bool).reshape(-1, n, n), g6, "networkx-atlas"
    if n > GENG_MAX_N:
        raise ValueError(
            f"n_max: exhaustive graph enumeration is limited to N ≤ {GENG_MAX_N}; "
            "use the tree-reduced or random search beyond"
        )
    geng = geng_binary()
    if geng is None:
        raise ValueError(
            f"n_max: N = {n} > {ATLAS_MAX_N} needs nauty's geng (Debian package 'nauty', binary 'nauty-geng'), "
            "which is not installed"
        )
    out = subprocess.run([geng, "-c", "-q", str(n)], capture_output=True, check=True).stdout
    lines = out.split()
    return decode_graph6_stack(lines, n), [s.decode() for s in lines], "nauty-geng"


def laplacian_stack(adj: np.ndarray) -> np.ndarray:
    """Laplacians ``L = D − A`` of a stack of adjacency matrices.

    Parameters
    ----------
    adj : numpy.ndarray
        Adjacency stack of shape ``(G, n, n)`` (bool or numeric, symmetric).

    Returns
    -------
    numpy.ndarray
        Float64 stack of shape ``(G, n, n)``: ``diag(A 1) − A`` for each matrix.
    """
    A = adj.astype(np.float64)
    return np.einsum("gij,ij->gij", np.broadcast_to(A.sum(axis=2)[:, :, None], A.shape), np.eye(A.shape[1])) - A


def interaction_matrix_base(name: str, n: int, pinned: Iterable[int]) -> np.ndarray:
    """``L_G + B`` for a named graph and a pin list (helper for checks)."""
    A = named_graph(name, n)
    b = np.zeros(n)
    b[list(pinned)] = 1.0
    return laplacian(A) + np.diag(b)


def is_path_pinned_at_end(A: np.ndarray, pinned: Sequence[int]) -> bool:
    """Whether a configuration is the path pinned at one end (Yueh's extremal case).

    Parameters
    ----------
    A : numpy.ndarray
        Adjacency matrix of shape ``(n, n)``.
    pinned : sequence of int
        Indices of the pinned nodes.

    Returns
    -------
    bool
        True when ``A`` is a path on n nodes and ``pinned`` holds exactly one
        node, of degree 1 (for n = 1, the single pinned node).
    """
    n = A.shape[0]
    deg = A.sum(axis=1)
    if len(pinned) != 1:
        return False
    if n == 1:
        return True
    return bool(A.sum() == 2 * (n - 1) and deg.max() <= 2 and is_connected(A) and deg[pinned[0]] == 1)
