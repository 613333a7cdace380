"""Checks of the individual steps of the Appendix proof of Lemma ``lem:lambda-bounds``.

:func:`lemma_proof_steps` reports, step by step, whether the argument
establishes what it claims; the bounds themselves are checked by
:func:`verification.eigen_bounds.exhaustive_bounds` and
:func:`verification.eigen_bounds.tree_bounds`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lbgnn_sym.graph import laplacian, named_graph
from lbgnn_sym.validation import check_int
from lbgnn_sym.verdict import Check, Verdict, combine, compare, jsonable
from verification.eigen_bounds.bounds import paper_bound_min
from verification.eigen_bounds.exact import describe_root, integer_charpoly
from verification.eigen_bounds.graphs import (
    atlas_by_n,
    connected_graphs,
    interaction_matrix_base,
    laplacian_stack,
    replay_command,
)

__all__ = ["ProofStepsResult", "lemma_proof_steps"]


@dataclass(frozen=True)
class ProofStepsResult:
    """Findings on the individual steps of the proof; ``verdict`` is about the *steps*, not the bounds."""

    checks: list
    verdict: Verdict

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict,
                "steps": [c.to_dict() for c in self.checks],
                "note": (
                    "a violated step means the argument does not establish what it claims; "
                    "the bounds themselves are checked by exhaustive_bounds/tree_bounds"
                ),
            }
        )

    def summary(self) -> str:
        lines = [f"Proof of Lemma lambda-bounds, step by step: {self.verdict.value} (steps, not the bounds)"]
        for c in self.checks:
            lines.append(f"- {c.name}: {c.verdict.value} — {c.reason}")
        return "\n".join(lines)


def _path_F(n: int, k: int) -> np.ndarray:
    """F(k) = L(P_N) + e_k e_kᵀ (0-based k), the proof's notation."""
    return interaction_matrix_base("path", n, [k])


def _lmin(M) -> float:
    return float(np.linalg.eigvalsh(np.asarray(M, dtype=float))[0])


def lemma_proof_steps(n_values: Sequence[int] = tuple(range(2, 11))) -> ProofStepsResult:
    """Check each step of the Appendix proof numerically (and exactly where cheap).

    Steps (in the proof's order):

    1. *statement*: "λ_min(H) = 2(1+cos(2Nπ/(2N+1)))" as an equality for every
       admissible (G, B) — false; it is a lower bound.
    2. *algebraic connectivity*: from a(P_N) ≤ a(G) the proof concludes that the
       path minimises λ_min(L_G + B). a(·) is about L_G alone; a pair of
       graphs with a(G1) < a(G2) but min_B λ_min(L_G1+B) > min_B λ_min(L_G2+B)
       shows the inference is invalid (the conclusion is true, by lemmas E+P
       and the grounded-tree result, see :func:`tree_bounds`).
    3. *first-order perturbation* with ε = b_i = 1: the expansion predicts
       Δλ = |R|/N (the proof even writes ε and |R|ε, dropping the 1/N) and is
       used at ε = 1, which is not small.
    4. *Weyl* as stated, λ_min(A) + λ_max(B) ≤ λ_min(A+B): false (the true
       inequality is λ_min(A)+λ_min(B) ≤ λ_min(A+B) ≤ λ_min(A)+λ_max(B)).
    5. its consequence λ_min(F(1)) + 1 ≤ λ_min(F(k)) on the path: false.
    6. the corrected claim λ_min(F(1)) ≤ λ_min(F(k)): true.
    7. Yueh's formula: the eigenvalue set is right, but "k-th largest" is the
       k-th smallest.
    8. λ_max part: B = I maximises (lemma P), λ_max(L) ≤ N — conclusion true,
       but "K_N has the largest λ_max" needs lemma E and is not unique (the
       star also reaches N); not tight for N = 1.
    """
    ns = [check_int(n, "n", minimum=2) for n in n_values]
    rows5 = _shifted_path_rows(ns)
    checks = [
        _step_statement(),
        _step_algebraic_connectivity(),
        _step_first_order(ns),
        _step_weyl(),
        _step_shifted_weyl(rows5, ns),
        _step_corrected(rows5, ns),
        _step_yueh(ns),
        _step_lambda_max(),
    ]
    return ProofStepsResult(checks, combine(checks))


def _step_statement() -> Check:
    """1. The equality as stated, against K_6 with B = I and the paper's own path with pins {0, 2, 4}."""
    n = 6
    c = float(paper_bound_min(n))
    kn = laplacian(named_graph("complete", n)) + np.eye(n)
    own = interaction_matrix_base("path", n, [0, 2, 4])
    return Check(
        "statement: λ_min(H) equals 2(1+cos(2Nπ/(2N+1))) for every connected G and B ≠ 0",
        Verdict.VIOLATED,
        {
            "N": n,
            "closed_form": c,
            "lambda_min_K6_B_I": _lmin(kn),
            "lambda_min_paper_setting_path_pins_0_2_4": _lmin(own),
        },
        reason=(
            "only a lower bound: attained by the path pinned at one end; e.g. K_6 with B = I has λ_min = 1, "
            f"the paper's own path with pins {{0,2,4}} has λ_min ≈ {_lmin(own):.4f} ≠ {c:.4f}"
        ),
        counterexample={
            "graph": "complete",
            "N": n,
            "pinned": list(range(n)),
            "lambda_min": _lmin(kn),
            "claimed": c,
            "replay": f"lbgnn eig-bounds --graph complete --N {n} --pinned {','.join(map(str, range(n)))}",
        },
    )


def _connectivity_pair() -> dict | None:
    """Two graphs on ≤ 6 nodes with a(G1) < a(G2) but min_i λ_min(L_G1 + e_ie_iᵀ) > that of G2 (None if none)."""
    atlas = atlas_by_n()
    for m in range(3, 7):
        adj, g6, _ = connected_graphs(m, atlas)
        laps = laplacian_stack(adj)
        a = np.linalg.eigvalsh(laps)[:, 1]
        per_pin = np.linalg.eigvalsh(laps[:, None] + np.eye(m)[None, :, :, None] * np.eye(m)[None, :, None, :])[..., 0]
        grounded, pin = per_pin.min(axis=1), per_pin.argmin(axis=1)
        for i in np.argsort(a):
            better = np.flatnonzero((a > a[i] + 1e-9) & (grounded < grounded[i] - 1e-9))
            if len(better):
                j = int(better[np.argmax(grounded[i] - grounded[better])])
                return {
                    "N": m,
                    "G1": g6[i],
                    "a(G1)": float(a[i]),
                    "min_grounded_G1": float(grounded[i]),
                    "replay_G1": replay_command(g6[i], [int(pin[i])]),
                    "G2": g6[j],
                    "a(G2)": float(a[j]),
                    "min_grounded_G2": float(grounded[j]),
                    "replay_G2": replay_command(g6[j], [int(pin[j])]),
                }
    return None


def _step_algebraic_connectivity() -> Check:
    """2. a(P_N) ≤ a(G) does not imply that the path minimises the grounded λ_min."""
    found = _connectivity_pair()
    if found is None:  # pragma: no cover - exists for N = 4
        return Check(
            "step: a(P_N) ≤ a(G) ⇒ path minimises λ_min(L_G + B)",
            Verdict.INCONCLUSIVE,
            {},
            reason="no pair found for N ≤ 6",
        )
    return Check(
        "step: a(P_N) ≤ a(G) ⇒ λ_min(L_G + B) is minimised by the path",
        Verdict.VIOLATED,
        found,
        reason=(
            f"non sequitur: N={found['N']}: a(G1)={found['a(G1)']:.4f} < a(G2)={found['a(G2)']:.4f} "
            f"but min_i λ_min(L+e_ie_iᵀ) is {found['min_grounded_G1']:.4f} > {found['min_grounded_G2']:.4f}; "
            "the conclusion is still true (edge monotonicity + grounded trees, see tree_bounds)"
        ),
        counterexample=found,
    )


def _step_first_order(ns: list[int]) -> Check:
    """3. The first-order perturbation Δλ = |R|/N used at ε = 1, against the actual λ_min(F(1))."""
    rows: list[dict[str, Any]] = []
    for m in ns:
        actual = _lmin(_path_F(m, 0))
        rows.append(
            {
                "N": m,
                "R": [0],
                "first_order_prediction_1_over_N": 1.0 / m,
                "paper_written_prediction_eps": 1.0,
                "actual": actual,
                "relative_error_first_order": abs(1.0 / m - actual) / actual,
            }
        )
    worst = max(rows, key=lambda r: r["relative_error_first_order"])
    return Check(
        "step: first-order perturbation Δλ(B(R)) = |R|ε + O(ε²) used at ε = b_i = 1",
        Verdict.VIOLATED,
        {"rows": rows},
        reason=(
            f"ε = 1 is not small: for N={worst['N']} the first-order value 1/N = "
            f"{worst['first_order_prediction_1_over_N']:.4f} vs actual {worst['actual']:.4f} "
            f"(error {worst['relative_error_first_order']:.0%}); the proof also drops the 1/N of xᵀBx/xᵀx with x = 1. "
            "The conclusion λ_min(F(i)) ≤ λ_min(L+B(R)) holds by lemma P."
        ),
        counterexample=worst,
    )


def _step_weyl() -> Check:
    """4. Weyl's inequality as stated (a 2 × 2 counterexample); the correct one on 200 random symmetric 5 × 5 pairs."""
    A0, B0 = np.zeros((2, 2)), np.diag([1.0, -1.0])
    lhs, rhs = _lmin(A0) + float(np.linalg.eigvalsh(B0)[-1]), _lmin(A0 + B0)
    rng = np.random.default_rng(0)
    ok_true = True
    for _ in range(200):
        P = rng.standard_normal((5, 5))
        P = P + P.T
        Q = rng.standard_normal((5, 5))
        Q = Q + Q.T
        ep, eq, es = np.linalg.eigvalsh(P), np.linalg.eigvalsh(Q), np.linalg.eigvalsh(P + Q)
        ok_true &= bool(ep[0] + eq[0] <= es[0] + 1e-9 and es[0] <= ep[0] + eq[-1] + 1e-9)
    return Check(
        "step: Weyl 'λ_min(A) + λ_max(B) ≤ λ_min(A+B)'",
        Verdict.VIOLATED,
        {
            "A": A0.tolist(),
            "B": B0.tolist(),
            "lhs": lhs,
            "rhs": rhs,
            "correct_weyl_verified_on_200_random_5x5": ok_true,
        },
        reason=(
            f"false: A = 0, B = diag(1,−1) give {lhs:g} ≤ {rhs:g}; the correct inequality is "
            "λ_min(A)+λ_min(B) ≤ λ_min(A+B) ≤ λ_min(A)+λ_max(B) (the stated one is reversed)"
        ),
        counterexample={"A": A0.tolist(), "B": B0.tolist(), "lhs": lhs, "rhs": rhs},
    )


def _shifted_path_rows(ns: list[int]) -> list[dict]:
    """λ_min(F(1)) + 1 and λ_min(F(k)) on the path for 1 < k < N (k 1-based), for each N of ``ns``."""
    rows = []
    for m in ns:
        f1 = _lmin(_path_F(m, 0))
        for k in range(1, m - 1):
            rows.append(
                {"N": m, "k(1-based)": k + 1, "lambda_min_F1_plus_1": f1 + 1, "lambda_min_Fk": _lmin(_path_F(m, k))}
            )
    return rows


def _step_shifted_weyl(rows5: list[dict], ns: list[int]) -> Check:
    """5. λ_min(F(1)) + 1 ≤ λ_min(F(k)) on the path, with the exact characteristic polynomials of a counterexample."""
    bad5 = [r for r in rows5 if r["lambda_min_F1_plus_1"] > r["lambda_min_Fk"]]
    if not bad5:  # pragma: no cover
        return Check(
            "step: λ_min(F(1)) + 1 ≤ λ_min(F(k))", Verdict.HOLDS, {"cases": len(rows5)}, reason="held in every case"
        )
    ex = next(r for r in bad5 if r["N"] == min(r2["N"] for r2 in bad5))
    p1, pk = integer_charpoly(_path_F(ex["N"], 0)), integer_charpoly(_path_F(ex["N"], ex["k(1-based)"] - 1))
    ex = {
        **ex,
        "charpoly_F1": str(p1.as_expr()),
        "charpoly_Fk": str(pk.as_expr()),
        "lambda_min_F1_exact": describe_root(p1, "min"),
        "lambda_min_Fk_exact": describe_root(pk, "min"),
    }
    return Check(
        "step: λ_min(F(1)) + 1 ≤ λ_min(F(k)), 1 < k < N, on the path",
        Verdict.VIOLATED,
        {"cases": len(rows5), "violations": len(bad5)},
        reason=(
            f"false in {len(bad5)}/{len(rows5)} cases (N = {ns[0]}…{ns[-1]}); e.g. N={ex['N']}, "
            f"k={ex['k(1-based)']}: {ex['lambda_min_F1_plus_1']:.4f} > {ex['lambda_min_Fk']:.4f}"
        ),
        counterexample=ex,
    )


def _step_corrected(rows5: list[dict], ns: list[int]) -> Check:
    """6. The corrected claim λ_min(F(1)) ≤ λ_min(F(k)) on the path (smallest gap > 0)."""
    gaps = [r["lambda_min_Fk"] - (r["lambda_min_F1_plus_1"] - 1) for r in rows5]
    mg = min(gaps) if gaps else float("nan")
    return compare(
        "step (corrected): λ_min(F(1)) ≤ λ_min(F(k)) on the path",
        mg,
        ">",
        0.0,
        margin=1e-9,
        evidence={"cases": len(rows5), "smallest_gap": mg, "N": [ns[0], ns[-1]]},
    )


def _step_yueh(ns: list[int]) -> Check:
    """7. Yueh's closed form for the eigenvalues of L(P_N) + B(1): the set is right, the ordering word is not."""
    rows7, ordering_bad = [], None
    for m in [1] + ns:
        evs = np.linalg.eigvalsh(_path_F(m, 0))
        formula = np.array([2 + 2 * math.cos(2 * (m + 1 - k) * math.pi / (2 * m + 1)) for k in range(1, m + 1)])
        rows7.append(
            {
                "N": m,
                "max_abs_diff_ascending": float(np.max(np.abs(np.sort(formula) - evs))),
                "formula_k1": float(formula[0]),
                "largest": float(evs[-1]),
            }
        )
        if ordering_bad is None and m >= 2 and abs(formula[0] - evs[-1]) > 1e-9:
            ordering_bad = {
                "N": m,
                "formula_k1_called_largest": float(formula[0]),
                "actual_largest": float(evs[-1]),
                "actual_smallest": float(evs[0]),
            }
    set_ok = all(r["max_abs_diff_ascending"] < 1e-9 for r in rows7)
    return Check(
        "step: Yueh: λ_k = 2+2cos(2(N+1−k)π/(2N+1)) is the k-th largest eigenvalue of L(P_N)+B(1)",
        Verdict.VIOLATED if ordering_bad else Verdict.HOLDS,
        {"rows": rows7, "eigenvalue_set_matches": set_ok},
        reason=_yueh_reason(ordering_bad, set_ok, ns[-1]) if ordering_bad else "formula matches",
        counterexample=ordering_bad,
    )


def _yueh_reason(ordering_bad: dict, set_ok: bool, n_max: int) -> str:
    return (
        "wording: the formula lists the eigenvalues in increasing order — k = 1 is the smallest, not the largest "
        f"(N={ordering_bad['N']}: formula k=1 gives {ordering_bad['formula_k1_called_largest']:.4f}, "
        f"the largest is {ordering_bad['actual_largest']:.4f}); "
        f"the eigenvalue set itself is right ({'verified' if set_ok else 'NOT verified'} for N ≤ {n_max}) "
        "and so is the final λ_min"
    )


def _step_lambda_max() -> Check:
    """8. The λ_max part: true, with an implicit step (lemma E) and a non-unique maximiser (the star)."""
    star = laplacian(named_graph("star", 6))
    return Check(
        "step: λ_max part (B = I maximises; K_N has the largest λ_max(L); λ_max(L(K_N)+I) ≤ N+1)",
        Verdict.HOLDS,
        {
            "lambda_max_L_star6": float(np.linalg.eigvalsh(star)[-1]),
            "lambda_max_L_K6": float(np.linalg.eigvalsh(laplacian(named_graph("complete", 6)))[-1]),
            "N1_lambda_max": 1.0,
            "N1_bound": 2.0,
        },
        reason=(
            "conclusion true: B = I maximises by lemma P; λ_max(L_G) ≤ N for every graph since "
            "L_G ⪯ L_{K_N} = NI − 11ᵀ (lemma E) — a step the proof leaves implicit; "
            "K_N is not the unique maximiser (the star on 6 nodes also has λ_max(L) = 6), "
            "the proof writes '≤' where '=' holds, and for N = 1 the bound 2 is not attained (λ_max = 1)"
        ),
    )
