"""Proof of the λ_min bound of Lemma ``lem:lambda-bounds`` for given N over all trees with one pin.

By the monotonicity lemmas (E) and (P) of :mod:`verification.eigen_bounds`, the
minimum of λ_min(L_G + B) over connected graphs and nonempty pin sets equals
the minimum over trees with one pinned node, which :func:`tree_bounds`
enumerates (``networkx.nonisomorphic_trees``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable

import networkx as nx
import numpy as np
import sympy as sp

from lbgnn_sym.progress import Progress
from lbgnn_sym.validation import check_int, check_memory
from lbgnn_sym.verdict import Check
from verification.eigen_bounds.bounds import bound_value, paper_bound_min
from verification.eigen_bounds.decide import decide_bounds_on_stack
from verification.eigen_bounds.graphs import (
    adjacency_from_graph6,
    graph6_of,
    is_path_pinned_at_end,
    laplacian_stack,
)

__all__ = ["tree_bounds", "tree_count", "tree_enumeration_estimate", "check_tree_sizes"]

#: OEIS A000055, the number of unlabelled trees on n nodes, n = 0 … 30
A000055 = (
    1, 1, 1, 1, 2, 3, 6, 11, 23, 47, 106, 235, 551, 1301, 3159, 7741, 19320, 48629, 123867, 317955,
    823065, 2144505, 5623756, 14828074, 39299897, 104636890, 279793450, 751065460, 2023443032,
    5469566585, 14830871802,
)  # fmt: skip
#: Otter's asymptotics t(n) ~ C α^n n^(-5/2) (OEIS A051491, A086308), within 4 % of A000055 at n = 30
_OTTER_C, _OTTER_ALPHA = 0.5349496061, 2.9557652856519949747

#: seconds per tree at N ≈ 16 (networkx enumeration, graph6, one eigendecomposition per pin; measured)
_SECONDS_PER_TREE = 1e-3


def tree_count(n: int) -> float:
    """Number of unlabelled trees on ``n`` nodes: exact (A000055) for n ≤ 30, Otter's asymptotics beyond.

    A float (``inf`` when it exceeds the double range): it is used to size the enumeration before starting it.
    """
    n = check_int(n, "n", minimum=1)
    if n < len(A000055):
        return float(A000055[n])
    log_t = math.log(_OTTER_C) + n * math.log(_OTTER_ALPHA) - 2.5 * math.log(n)
    return math.exp(log_t) if log_t < 709 else math.inf


def tree_enumeration_estimate(n: int) -> dict:
    """Trees, configurations (one pin each), peak bytes and seconds of :func:`tree_bounds` for one N.

    Peak memory: the stack of N x N matrices L_T + e_i e_iᵀ over trees × pins, about four copies of
    it while their eigenvalues are decided, plus per tree the adjacency, the Laplacian and networkx's
    graph (about 2 kB + 300 B per node). Calibrated on N = 12 … 16 (peak RSS within x1.2).
    """
    trees = tree_count(n)
    configs = trees * n
    peak = 4 * 8.0 * configs * n * n + trees * (9.0 * n * n + 2000 + 300 * n)
    return {"n": n, "trees": trees, "configurations": configs, "bytes": peak, "seconds": trees * _SECONDS_PER_TREE}


def check_tree_sizes(n_values: Iterable[int], name: str = "n_values") -> list[int]:
    """Validate the N of :func:`tree_bounds` before any tree is enumerated (``ValueError`` naming ``name``)."""
    try:
        ns = [check_int(n, name, minimum=1) for n in n_values]
    except TypeError as exc:
        raise ValueError(f"{name}: expected a sequence of integers >= 1, got {n_values!r}") from exc
    for n in ns:
        est = tree_enumeration_estimate(n)
        log_t = math.log10(_OTTER_C) + n * math.log10(_OTTER_ALPHA) - 2.5 * math.log10(n)
        many = f"{est['trees']:.3g}" if math.isfinite(est["trees"]) else f"10^{log_t:.4g}"
        check_memory(
            est["bytes"],
            name,
            f"the trees on N = {n} nodes (about {many} by OEIS A000055, each with N pins"
            + (f", roughly {est['seconds']:.2g} s" if math.isfinite(est["seconds"]) else "")
            + ")",
            hint="the tree proof is feasible up to N ≈ 18 on 32 GiB; use --search beyond",
        )
    return ns


def tree_bounds(
    n_values: Iterable[int],
    *,
    bound_min: Callable[[int], object] = paper_bound_min,
) -> list[Check]:
    """λ_min bound over every tree on N nodes with one pinned node (``networkx.nonisomorphic_trees``).

    By lemmas (E) and (P) of :mod:`verification.eigen_bounds` the minimum of λ_min over all
    connected graphs and nonempty pin sets equals this minimum, so a ``holds``
    here is a proof of the lower bound for that N (given exact tie decisions).
    Each check's evidence also says whether the minimiser is the path pinned at
    an end (the known grounded-Laplacian result).
    """
    out = []
    for n in check_tree_sizes(n_values):
        t0 = time.perf_counter()
        adj, g6 = _enumerate_trees(n)
        laps = laplacian_stack(adj)
        mats = (laps[:, None] + np.eye(n)[None, :, :, None] * np.eye(n)[None, :, None, :]).reshape(-1, n, n)

        def label(k, n=n, g6=g6):
            gi, si = divmod(int(k), n)
            return {"graph6": g6[gi], "pinned": [si]}

        # only the λ_min side is used here; the λ_max side gets a bound far above any tree (≤ 2n) and is ignored
        d = decide_bounds_on_stack(
            mats, bound_value(bound_min, n), sp.Integer(10 * n + 10), label=label, name=f" over trees (N={n})"
        )
        at = d.check_min.evidence.get("at", {})
        is_path_end = False
        if at:
            A = adjacency_from_graph6(at["graph6"])
            is_path_end = is_path_pinned_at_end(A, at["pinned"])
        ev = {
            **d.check_min.evidence,
            "n": n,
            "trees": int(adj.shape[0]),
            "configurations": int(mats.shape[0]),
            "minimiser_is_path_pinned_at_end": is_path_end,
            "tight": d.tight_min,
            "seconds": time.perf_counter() - t0,
            "proof": "lemmas (E)+(P): min over connected graphs and pin sets = min over trees with one pin",
        }
        c = d.check_min
        out.append(
            Check(
                f"lambda_min >= bound over trees with one pin (N={n})",
                c.verdict,
                ev,
                reason=c.reason,
                counterexample=c.counterexample,
            )
        )
    return out


def _enumerate_trees(n: int) -> tuple[np.ndarray, list[str]]:
    """Adjacency stack (T, n, n) and graph6 strings of every tree on ``n`` nodes, with progress on stderr."""
    if n == 1:
        return np.zeros((1, 1, 1), dtype=bool), [graph6_of(np.zeros((1, 1)))]
    total = tree_count(n)
    adj = np.zeros((int(total), n, n), dtype=bool)
    g6 = []
    with Progress(total, f"trees on N={n}", unit=" trees", announce=True) as bar:
        for t, tree in enumerate(nx.nonisomorphic_trees(n)):
            adj[t] = nx.to_numpy_array(tree, nodelist=range(n), weight=None, dtype=bool)
            g6.append(nx.to_graph6_bytes(tree, nodes=range(n), header=False).decode().strip())
            bar.update(t + 1)
    if len(g6) != adj.shape[0]:  # pragma: no cover - A000055 and networkx disagree
        raise RuntimeError(f"trees on N={n}: networkx gave {len(g6)}, OEIS A000055 says {adj.shape[0]}")
    return adj, g6
