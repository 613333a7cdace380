"""Proof of the λ_min bound of Lemma ``lem:lambda-bounds`` for given N over all trees with one pin.

By the monotonicity lemmas (E) and (P) of :mod:`verification.eigen_bounds`, the
minimum of λ_min(L_G + B) over connected graphs and nonempty pin sets equals
the minimum over trees with one pinned node, which :func:`tree_bounds`
enumerates (``networkx.nonisomorphic_trees``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import networkx as nx
import numpy as np
import sympy as sp

from lbgnn_sym._validation import check_int
from lbgnn_sym.verdict import Check
from verification.eigen_bounds.bounds import _bound_value, paper_bound_min
from verification.eigen_bounds.decide import decide_bounds_on_stack
from verification.eigen_bounds.graphs import (
    _is_path_pinned_at_end,
    _laplacian_stack,
    adjacency_from_graph6,
    graph6_of,
)

__all__ = ["tree_bounds"]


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
    for n in n_values:
        n = check_int(n, "n", minimum=1)
        t0 = time.perf_counter()
        if n == 1:
            adj = np.zeros((1, 1, 1), dtype=bool)
        else:
            trees = list(nx.nonisomorphic_trees(n))
            adj = np.array(
                [nx.to_numpy_array(t, nodelist=range(n), weight=None, dtype=bool) for t in trees], dtype=bool
            )
        g6 = [graph6_of(a.astype(float)) for a in adj]
        laps = _laplacian_stack(adj)
        mats = (laps[:, None] + np.eye(n)[None, :, :, None] * np.eye(n)[None, :, None, :]).reshape(-1, n, n)

        def label(k, n=n, g6=g6):
            gi, si = divmod(int(k), n)
            return {"graph6": g6[gi], "pinned": [si]}

        # only the λ_min side is used here; the λ_max side gets a bound far above any tree (≤ 2n) and is ignored
        d = decide_bounds_on_stack(
            mats, _bound_value(bound_min, n), sp.Integer(10 * n + 10), label=label, name=f" over trees (N={n})"
        )
        at = d.check_min.evidence.get("at", {})
        is_path_end = False
        if at:
            A = adjacency_from_graph6(at["graph6"])
            is_path_end = _is_path_pinned_at_end(A, at["pinned"])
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
