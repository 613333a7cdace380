"""Deciding λ_min ≥ bound and λ_max ≤ bound for a stack of matrices, or for one configuration.

How ties are decided (both bounds of Lemma ``lem:lambda-bounds`` are attained,
so a plain float comparison is wrong at the extremes):

* *float-margin*: a configuration whose computed eigenvalue lies more than
  ``δ(M) = 1e-9 · max(1, ‖M‖_∞)`` away from the bound is decided by floating
  point (:func:`verification.eigen_bounds.bounds.float_margin`).
* *exact-sympy*: within δ we compute the integer characteristic polynomial of
  ``L_G + B`` and compare its roots with the bound, an algebraic number given
  by its minimal polynomial (``sympy.minimal_polynomial``; the closed form is
  a root of a Chebyshev-type polynomial) and a rational isolating interval:
  repeated exact division removes the bound's minimal polynomial, the
  remaining real roots are isolated in rational intervals and refined until
  they are disjoint from the bound's interval. No floating point is involved.
* *exact-descartes*: for a rational bound (N + 1, or a planted float bound) the
  integer characteristic polynomial (Faddeev–LeVerrier, exact integers) is
  shifted to the bound and Descartes' rule of signs, exact for real-rooted
  polynomials (every characteristic polynomial of a symmetric matrix), counts
  the roots above / at / below it (:func:`real_rooted_position`).
* *exact-inertia*: for a rational bound (N + 1) and N > 16, the sign pattern of
  ``(N+1) I − (L_G + B)`` is decided by exact rational symmetric elimination
  (:func:`rational_extreme_position`).
* *exact-yueh*: in the random search for large N, a near-tie at the path
  pinned at one end is decided by Yueh's theorem (the closed form *is* that
  configuration's λ_min; checked exactly for N ≤ 16 by the tests).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from lbgnn_sym.verdict import Check, Verdict
from verification.eigen_bounds.bounds import AlgebraicNumber, X, algebraic, float_margin
from verification.eigen_bounds.exact import (
    EXACT_MAX_N,
    _describe_root,
    _exact_extreme,
    charpoly_coefficients,
    rational_extreme_position,
    real_rooted_position,
    root_position,
)
from verification.eigen_bounds.graphs import _is_path_pinned_at_end

__all__ = ["StackDecision", "decide_bounds_on_stack"]

_CHUNK = 150_000  # matrices per eigvalsh call
_MAX_EXACT_TIES = 20_000


@dataclass(frozen=True)
class StackDecision:
    """Outcome of comparing λ_min/λ_max of a stack of matrices with two bounds.

    ``min_index``/``max_index`` index the stack (−1 when nothing finite).
    ``decided_by`` counts configurations per method and bound.
    """

    n_matrices: int
    min_value: float
    min_index: int
    max_value: float
    max_index: int
    check_min: Check
    check_max: Check
    tight_min: bool
    tight_max: bool
    decided_by: dict
    exact_cases: list


def decide_bounds_on_stack(
    matrices: np.ndarray,
    bound_min,
    bound_max,
    *,
    label: Callable[[int], dict] | None = None,
    name: str = "",
    exact_max_n: int = EXACT_MAX_N,
) -> StackDecision:
    """Decide ``λ_min(M) ≥ bound_min`` and ``λ_max(M) ≤ bound_max`` for every M of a stack.

    Parameters
    ----------
    matrices : ndarray, shape (K, N, N)
        Symmetric matrices (``L_G + B`` in this module). Non-finite entries make
        the affected configuration, and so the check, ``inconclusive``.
    bound_min, bound_max : AlgebraicNumber or sympy number or float
        The bounds (exact).
    label : callable, optional
        ``k -> dict`` describing configuration k (graph6, pinned) for the
        counterexamples and argmin/argmax.
    exact_max_n : int
        Largest N for exact (sympy) tie decisions; ties above are inconclusive.
    """
    mats = np.asarray(matrices, dtype=float)
    if mats.ndim != 3 or mats.shape[1] != mats.shape[2]:
        raise ValueError(f"matrices: expected shape (K, N, N), got {mats.shape}")
    K, n, _ = mats.shape
    cmin, cmax = algebraic(bound_min), algebraic(bound_max)
    label = label or (lambda k: {"index": int(k)})
    finite = np.all(np.isfinite(mats.reshape(K, -1)), axis=1)
    lmin = np.full(K, np.nan)
    lmax = np.full(K, np.nan)
    for start in range(0, K, _CHUNK):
        sl = slice(start, min(K, start + _CHUNK))
        ok = finite[sl]
        if np.any(ok):
            ev = np.linalg.eigvalsh(mats[sl][ok])
            lmin[sl][ok] = ev[:, 0]
            lmax[sl][ok] = ev[:, -1]
    norm_inf = np.where(finite, np.abs(np.nan_to_num(mats)).sum(axis=2).max(axis=1), np.inf)
    delta = float_margin(norm_inf)
    integer = finite & np.all((mats == np.round(mats)).reshape(K, -1), axis=1)
    results = {}
    exact_cases = []
    for which, c, vals in (("min", cmin, lmin), ("max", cmax, lmax)):
        sign = 1.0 if which == "min" else -1.0  # violation iff sign * (λ - c) < 0
        gap = sign * (vals - c.value)
        decided_float_ok = finite & (gap > delta)
        decided_float_bad = finite & (gap < -delta)
        ties = np.flatnonzero(finite & ~decided_float_ok & ~decided_float_bad)
        counts = {
            "float-margin": int(decided_float_ok.sum() + decided_float_bad.sum()),
            "exact-sympy": 0,
            "exact-descartes": 0,
            "undecided": 0,
            "non-finite": int((~finite).sum()),
        }
        exact_label = "exact-descartes" if c.expr.is_Rational else "exact-sympy"
        exact_bad, exact_equal, undecided = [], [], []
        cache: dict = {}
        if len(ties) > _MAX_EXACT_TIES or n > exact_max_n:
            undecided = [int(k) for k in ties]
        else:
            int_ties = np.array([k for k in ties if integer[k]], dtype=np.int64)
            undecided = [int(k) for k in ties if not integer[k]]
            polys = charpoly_coefficients(mats[int_ties]) if len(int_ties) else np.zeros((0, n + 1))
            for k, coeffs in zip(int_ties, polys):
                key = tuple(int(v) for v in coeffs)
                if key not in cache:
                    if c.expr.is_Rational:  # real-rooted (symmetric matrix) -> exact Descartes count
                        below, equal, above = real_rooted_position(key, c.expr)
                    else:
                        below, equal, above = root_position(sp.Poly([sp.Integer(v) for v in key], X, domain="QQ"), c)
                    if which == "min":
                        cache[key] = "below" if below else ("equal" if equal else "above")
                    else:
                        cache[key] = "above" if above else ("equal" if equal else "below")
                state = cache[key]
                counts[exact_label] += 1
                if state == ("below" if which == "min" else "above"):
                    exact_bad.append(int(k))
                elif state == "equal":
                    exact_equal.append(int(k))
        counts["undecided"] = len(undecided)
        bad = list(np.flatnonzero(decided_float_bad)) + exact_bad
        any_finite = bool(np.any(finite))
        if any_finite:
            idx = int(np.nanargmin(vals)) if which == "min" else int(np.nanargmax(vals))
            if exact_equal and not bad:  # report an exactly attaining configuration
                idx = exact_equal[0]
        else:
            idx = -1
        rel = ">=" if which == "min" else "<="
        cname = f"lambda_{which}(L_G+B) {rel} bound{name}"
        ev = {
            "configurations": K,
            f"extreme_lambda_{which}": float(vals[idx]) if idx >= 0 else float("nan"),
            "bound": str(c.expr),
            "bound_float": c.value,
            "decided_by": counts,
            "margin_rule": "1e-9*max(1,||M||_inf)",
        }
        if idx >= 0:
            ev["at"] = label(idx)
        if bad:
            worst = min(bad, key=lambda k: sign * (vals[k] - c.value))
            cex = {
                **label(worst),
                f"lambda_{which}_float": float(vals[worst]),
                "bound": str(c.expr),
                "bound_float": c.value,
                "n_violations": len(bad),
            }
            if integer[worst] and n <= exact_max_n:
                state, p = _exact_extreme(mats[worst], c, which)
                cex.update(
                    {
                        "charpoly": str(p.as_expr()),
                        f"lambda_{which}_exact": _describe_root(p, which),
                        "exact_relation": state,
                    }
                )
            check = Check(
                cname, Verdict.VIOLATED, ev, reason=f"{len(bad)} configuration(s) violate the bound", counterexample=cex
            )
        elif counts["non-finite"] or undecided or not any_finite:
            why = []
            if counts["non-finite"]:
                why.append(f"{counts['non-finite']} matrices with NaN/Inf entries")
            if undecided:
                why.append(
                    f"{len(undecided)} near-ties within the float margin not decided exactly (N={n} > {exact_max_n} or too many ties)"
                )
            if not any_finite:
                why.append("no finite matrix")
            check = Check(cname, Verdict.INCONCLUSIVE, ev, reason="; ".join(why))
        else:
            check = Check(
                cname,
                Verdict.HOLDS,
                ev,
                reason=f"all {K} configurations decided ({counts['float-margin']} by float margin, {counts[exact_label]} exactly, {exact_label})",
            )
        for k in exact_equal[:3] + exact_bad[:3]:
            exact_cases.append({"bound": which, **label(k), "relation": "equal" if k in exact_equal else "violates"})
        results[which] = (float(vals[idx]) if idx >= 0 else float("nan"), idx, check, bool(exact_equal), counts)
    return StackDecision(
        n_matrices=K,
        min_value=results["min"][0],
        min_index=results["min"][1],
        max_value=results["max"][0],
        max_index=results["max"][1],
        check_min=results["min"][2],
        check_max=results["max"][2],
        tight_min=results["min"][3],
        tight_max=results["max"][3],
        decided_by={"lambda_min": results["min"][4], "lambda_max": results["max"][4]},
        exact_cases=exact_cases,
    )


def _decide_single(
    A: np.ndarray, pins: np.ndarray, c: AlgebraicNumber, which: str, value: float, paper_min: bool
) -> tuple[str, str]:
    """Decide one configuration's λ_min (λ_max) vs c: returns (state, method)."""
    M = np.diag(A.sum(axis=1) + pins) - A
    delta = float(float_margin(np.abs(M).sum(axis=1).max()))
    sign = 1.0 if which == "min" else -1.0
    gap = sign * (value - c.value)
    if gap > delta:
        return ("above" if which == "min" else "below"), "float-margin"
    if gap < -delta:
        return ("below" if which == "min" else "above"), "float-margin"
    if A.shape[0] <= EXACT_MAX_N:
        state, _ = _exact_extreme(M.astype(np.int64), c, which)
        return state, "exact-sympy"
    if c.expr.is_Rational and A.shape[0] <= 400:
        return rational_extreme_position(M.astype(np.int64), c.expr, which), "exact-inertia"
    if which == "min" and paper_min and _is_path_pinned_at_end(A.astype(float), np.flatnonzero(pins).tolist()):
        return "equal", "exact-yueh"
    return "undecided", "none"
