"""One configuration ``L_G + B``: its exact spectrum next to the bounds, the Kronecker step and 𝒥 = L_G ⊗ I_p.

* :func:`spectrum_report` — eigenvalues (float and, for N ≤ 16, exact) of
  ``L_G + B`` for one graph and pin set, decided against both bounds of
  Lemma ``lem:lambda-bounds``; H = (L_G + B) ⊗ I_n of eq.
  ``graph-interaction-matrix`` has the same eigenvalues, each n times;
* :func:`kronecker_check` — that spectral statement for ``M ⊗ I_n``;
* :func:`weight_interaction_check` — λ_min(𝒥) = 0 for 𝒥 = L_G ⊗ I_p (proof of
  Theorem 1).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
import sympy as sp

from lbgnn_sym.graph import as_adjacency, laplacian, weight_interaction_matrix
from lbgnn_sym.validation import check_int, check_memory
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable
from verification.eigen_bounds.bounds import (
    AlgebraicNumber,
    X,
    bound_value,
    float_margin,
    paper_bound_max,
    paper_bound_min,
)
from verification.eigen_bounds.decide import decide_single
from verification.eigen_bounds.exact import EXACT_MAX_N, integer_charpoly
from verification.eigen_bounds.graphs import graph6_of, replay_command

__all__ = ["kronecker_check", "weight_interaction_check", "SpectrumReport", "spectrum_report", "configuration_memory"]


def kronecker_check(
    M, n_dim: int, *, name: str = "Kronecker step: spec((L_G+B)⊗I_n) = spec(L_G+B) repeated n times"
) -> Check:
    """Check that ``M ⊗ I_n`` has the spectrum of ``M`` with each eigenvalue repeated n times.

    Exact part: the perfect-shuffle permutation P with ``P (M ⊗ I_n) Pᵀ = I_n ⊗ M``
    (block diagonal with n copies of M) is verified entrywise; numeric part:
    sorted eigenvalues of both sides agree within the float margin.
    """
    M = np.asarray(M, dtype=float)
    n_dim = check_int(n_dim, "n_dim", minimum=1)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"M: expected a square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        return Check(name, Verdict.INCONCLUSIVE, {"n_dim": n_dim}, reason="matrix has NaN/Inf entries")
    N = M.shape[0]
    H = np.kron(M, np.eye(n_dim))
    # index (i, a) of M⊗I (row i*n + a) goes to (a, i) of I⊗M (row a*N + i): P e_c = e_perm[c], and
    # (P H Pᵀ)[perm[r], perm[c]] = H[r, c], formed by indexing (exact, without the two dense products)
    perm = np.array([a * N + i for i in range(N) for a in range(n_dim)])
    shuffled = np.empty_like(H)
    shuffled[np.ix_(perm, perm)] = H
    exact_ok = bool(np.array_equal(shuffled, np.kron(np.eye(n_dim), M)))
    evH = np.linalg.eigvalsh(H)
    evM = np.sort(np.repeat(np.linalg.eigvalsh(M), n_dim))
    diff = float(np.max(np.abs(evH - evM)))
    margin = float(float_margin(np.abs(H).sum(axis=1).max()))
    ev = {
        "N": N,
        "n_dim": n_dim,
        "permutation_similarity_exact": exact_ok,
        "max_abs_eig_diff": diff,
        "margin": margin,
        "lambda_min_H": float(evH[0]),
        "lambda_min_LB": float(evM[0]),
        "lambda_max_H": float(evH[-1]),
        "lambda_max_LB": float(evM[-1]),
    }
    if exact_ok and diff <= margin:
        return Check(name, Verdict.HOLDS, ev, reason=f"P(M⊗I_n)Pᵀ = I_n⊗M exactly; eigenvalues agree to {diff:.1e}")
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason="spectra differ",
        counterexample={"M": M.tolist(), "n_dim": n_dim, "max_abs_eig_diff": diff},
    )


def weight_interaction_check(A, n_params: int) -> Check:
    """λ_min(𝒥) = 0 for 𝒥 = L_G ⊗ I_p (proof of Theorem 1).

    Exact part: 𝒥 (1_N ⊗ e_k) = 0 for every k (integer arithmetic), and
    ``L_G = Σ_edges (e_i − e_j)(e_i − e_j)ᵀ`` (so 𝒥 ⪰ 0): λ_min(𝒥) = 0 exactly.
    Numeric part: eigvalsh finds p·(number of components) eigenvalues within
    the margin of 0 and none below −margin. So 𝒥 is only positive
    semi-definite, never definite.
    """
    A = as_adjacency(A, name="graph")
    n_params = check_int(n_params, "n_params", minimum=1)
    N = A.shape[0]
    J = weight_interaction_matrix(A, n_params).astype(np.int64)
    kernel_ok = all(
        not np.any(J @ np.kron(np.ones(N, dtype=np.int64), np.eye(n_params, dtype=np.int64)[k]))
        for k in range(n_params)
    )
    # Σ_edges (e_i − e_j)(e_i − e_j)ᵀ, accumulated entry by entry (exact integers, O(E + N²))
    Lsum = np.zeros((N, N), dtype=np.int64)
    ii, jj = np.nonzero(np.triu(A))
    np.add.at(Lsum, (ii, ii), 1)
    np.add.at(Lsum, (jj, jj), 1)
    np.add.at(Lsum, (ii, jj), -1)
    np.add.at(Lsum, (jj, ii), -1)
    psd_ok = bool(np.array_equal(Lsum, laplacian(A).astype(np.int64)))
    ev = np.linalg.eigvalsh(J.astype(float))
    margin = float(float_margin(np.abs(J).sum(axis=1).max()))
    comps = nx.number_connected_components(nx.from_numpy_array(A))
    zeros = int(np.sum(np.abs(ev) <= margin))
    evidence = {
        "N": N,
        "p": n_params,
        "lambda_min_float": float(ev[0]),
        "zero_eigenvalues": zeros,
        "expected_zero_eigenvalues": n_params * comps,
        "kernel_1⊗e_k_exact": kernel_ok,
        "edge_sum_decomposition_exact": psd_ok,
        "margin": margin,
    }
    name = "lambda_min(J) = 0 for J = L_G ⊗ I_p"
    if kernel_ok and psd_ok and ev[0] >= -margin and zeros == n_params * comps:
        return Check(
            name,
            Verdict.HOLDS,
            evidence,
            reason=f"exact: 𝒥(1⊗e_k)=0 and 𝒥 ⪰ 0; {zeros} zero eigenvalues (p × components)",
        )
    return Check(
        name,
        Verdict.VIOLATED,
        evidence,
        reason="λ_min(𝒥) ≠ 0 or wrong multiplicity",
        counterexample={
            "graph6": graph6_of(A),
            "p": n_params,
            "lambda_min_float": float(ev[0]),
            "replay_python": f"weight_interaction_check(adjacency_from_graph6({graph6_of(A)!r}), {n_params})",
        },
    )


@dataclass(frozen=True)
class SpectrumReport:
    """Spectrum of one configuration ``L_G + B`` (and H) next to the lemma's bounds."""

    n: int
    n_dim: int
    graph6: str
    pinned: list
    eigenvalues: list
    eigenvalues_exact: list
    charpoly: str
    lambda_min: float
    lambda_max: float
    bound_min: float
    bound_min_exact: str
    bound_max: float
    relation_min: str
    relation_max: str
    verdict: Verdict
    checks: list
    notes: list

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "checks"}
        d["checks"] = [c.to_dict() for c in self.checks]
        return jsonable(d)

    def summary(self) -> str:
        lines = [
            f"L_G + B for graph6 {self.graph6} (N={self.n}), pinned {self.pinned}; "
            f"H = (L_G+B)⊗I_{self.n_dim}: {self.verdict.value}"
        ]
        lines.append(
            "eigenvalues of L_G + B (each repeated n times in H): " + ", ".join(f"{v:.10g}" for v in self.eigenvalues)
        )
        if self.charpoly:
            lines.append(f"characteristic polynomial: {self.charpoly}")
        lines.append(
            f"λ_min = {self.lambda_min:.12g}  vs lemma 2(1+cos(2Nπ/(2N+1))) = {self.bound_min:.12g}: "
            f"λ_min is {self.relation_min} the bound"
        )
        lines.append(
            f"λ_max = {self.lambda_max:.12g}  vs N + 1 = {self.bound_max:g}: λ_max is {self.relation_max} the bound"
        )
        for c in self.checks:
            lines.append(f"check {c.name}: {c.verdict.value} — {c.reason}")
        for n in self.notes:
            lines.append("note: " + n)
        return "\n".join(lines)


_REL = {
    "above": "above",
    "below": "below",
    "equal": "exactly equal to",
    "undecided": "within the float margin of (undecided)",
}


def spectrum_report(
    A,
    pinned: Sequence[int],
    n_dim: int = 1,
    *,
    n_params: int = 3,
    bound_min: Callable[[int], object] = paper_bound_min,
    bound_max: Callable[[int], object] = paper_bound_max,
) -> SpectrumReport:
    """Exact spectrum of ``L_G + B`` for one graph and pin set, with the bound checks.

    Parameters
    ----------
    A : graph or adjacency (N × N), connected (the lemma's hypothesis)
    pinned : sequence of int
        Nonempty list of pinned nodes (b_i = 1).
    n_dim : int
        Spatial dimension n of H = (L_G + B) ⊗ I_n.
    n_params : int
        p for the 𝒥 = L_G ⊗ I_p check.
    """
    A = as_adjacency(A, name="graph")
    n = A.shape[0]
    n_dim = check_int(n_dim, "n_dim", minimum=1)
    n_params = check_int(n_params, "n_params", minimum=1)
    check_memory(
        configuration_memory(n, n_dim, n_params),
        "n_dim" if n_dim > n_params else "graph",
        f"one configuration with N = {n}, n_dim = {n_dim} (H = (L_G+B)⊗I_n: {n * n_dim}² floats; "
        f"𝒥 = L_G⊗I_p with p = {n_params}: {n * n_params}² entries)",
        hint="use a smaller N or n_dim",
    )
    A = as_adjacency(A, require_connected=True, name="graph")
    pins = _pin_list(pinned, n)
    b = np.zeros(n)
    b[pins] = 1.0
    M = laplacian(A) + np.diag(b)
    ev = np.linalg.eigvalsh(M)
    cmin, cmax = bound_value(bound_min, n), bound_value(bound_max, n)
    paper_min = bound_min is paper_bound_min
    smin, mmin = decide_single(A.astype(bool), b, cmin, "min", float(ev[0]), paper_min)
    smax, mmax = decide_single(A.astype(bool), b, cmax, "max", float(ev[-1]), False)
    charpoly, exact = _exact_spectrum(M) if n <= EXACT_MAX_N else ("", [])
    g6 = graph6_of(A)
    witness = {"graph6": g6, "pinned": pins, "charpoly": charpoly}
    checks = [
        _relation_check(n, "min", smin, mmin, float(ev[0]), cmin, witness),
        _relation_check(n, "max", smax, mmax, float(ev[-1]), cmax, witness),
        kronecker_check(M, n_dim),
        weight_interaction_check(A, n_params),
    ]
    notes = []
    if smin != "equal":
        notes.append(
            "the lemma states λ_min(H) = 2(1+cos(2Nπ/(2N+1))); for this configuration it is not equal — "
            "the formula is only a lower bound"
        )
    return SpectrumReport(
        n,
        n_dim,
        g6,
        pins,
        ev.tolist(),
        exact,
        charpoly,
        float(ev[0]),
        float(ev[-1]),
        cmin.value,
        str(cmin.expr),
        cmax.value,
        _REL[smin],
        _REL[smax],
        combine(checks),
        checks,
        notes,
    )


def configuration_memory(n: int, n_dim: int = 1, n_params: int = 3) -> float:
    """Estimated peak bytes of :func:`spectrum_report` for ``n`` nodes.

    The Kronecker check holds H = (L_G+B)⊗I_n, its shuffle, I_n⊗(L_G+B) and eigvalsh's copy
    and workspace (about 5 dense (nN)² float arrays); the 𝒥 check holds 𝒥 = L_G⊗I_p in
    int64 and float and eigvalsh's copy (about 4 (pN)² arrays).
    """
    return 8.0 * (5 * (n * n_dim) ** 2 + 4 * (n * n_params) ** 2 + 6 * n * n)


def _pin_list(pinned: Sequence[int], n: int) -> list[int]:
    """Sorted distinct pinned nodes, nonempty (Assumption binary: B ≠ 0) and within 0..n−1."""
    pins = sorted({int(p) for p in pinned})
    if not pins:
        raise ValueError("pinned: expected at least one pinned node (Assumption binary: B ≠ 0)")
    if pins[0] < 0 or pins[-1] >= n:
        raise ValueError(f"pinned: expected node indices in 0..{n - 1}, got {pins}")
    return pins


def _exact_spectrum(M: np.ndarray) -> tuple[str, list[str]]:
    """Factored integer characteristic polynomial of ``M`` and its real roots (exact sympy strings, increasing)."""
    p = integer_charpoly(M)
    return str(sp.factor(p.as_expr())), [str(r) for r in sp.Poly(p, X).real_roots()]


def _relation_check(
    n: int, which: str, state: str, method: str, val: float, c: AlgebraicNumber, witness: dict
) -> Check:
    """The check of one bound for one configuration from its decided relation (``state``) to the bound."""
    nm = f"lambda_{which}(L_G+B) {'>=' if which == 'min' else '<='} bound (N={n})"
    evd = {"value": val, "bound": str(c.expr), "bound_float": c.value, "relation": state, "decided_by": method}
    if state == ("below" if which == "min" else "above"):
        return Check(
            nm,
            Verdict.VIOLATED,
            evd,
            reason=f"λ_{which} is {state} the bound",
            counterexample={
                "graph6": witness["graph6"],
                "pinned": witness["pinned"],
                "replay": replay_command(witness["graph6"], witness["pinned"]),
                f"lambda_{which}": val,
                "charpoly": witness["charpoly"],
            },
        )
    if state == "undecided":
        return Check(
            nm, Verdict.INCONCLUSIVE, evd, reason="within the float margin and too large for an exact decision"
        )
    return Check(nm, Verdict.HOLDS, evd, reason=f"λ_{which} {_REL[state]} the bound ({method})")
