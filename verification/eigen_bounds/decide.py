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
  the roots above / at / below it
  (:func:`~verification.eigen_bounds.exact.real_rooted_position`).
* *exact-inertia*: for a rational bound (N + 1) and N > 16, the sign pattern of
  ``(N+1) I − (L_G + B)`` is decided by exact rational symmetric elimination
  (:func:`~verification.eigen_bounds.exact.rational_extreme_position`).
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
    charpoly_coefficients,
    describe_root,
    exact_extreme,
    extreme_state,
    rational_extreme_position,
    real_rooted_position,
    root_position,
)
from verification.eigen_bounds.graphs import is_path_pinned_at_end, replay_command

__all__ = ["StackDecision", "decide_bounds_on_stack", "decide_single"]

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
        Symmetric matrices (``L_G + B`` in this package). Non-finite entries
        make the affected configuration, and so the check, ``inconclusive``.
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
    K = mats.shape[0]
    cmin, cmax = algebraic(bound_min), algebraic(bound_max)
    label = label or (lambda k: {"index": int(k)})
    finite = np.all(np.isfinite(mats.reshape(K, -1)), axis=1)
    lmin, lmax = _stack_extremes(mats, finite)
    norm_inf = np.where(finite, np.abs(np.nan_to_num(mats)).sum(axis=2).max(axis=1), np.inf)
    stack = _Stack(
        mats=mats,
        finite=finite,
        integer=finite & np.all((mats == np.round(mats)).reshape(K, -1), axis=1),
        delta=np.asarray(float_margin(norm_inf)),
        label=label,
        name=name,
        exact_max_n=exact_max_n,
    )
    lo = _decide_side(stack, "min", cmin, lmin)
    hi = _decide_side(stack, "max", cmax, lmax)
    return StackDecision(
        n_matrices=K,
        min_value=lo.value,
        min_index=lo.index,
        max_value=hi.value,
        max_index=hi.index,
        check_min=lo.check,
        check_max=hi.check,
        tight_min=lo.tight,
        tight_max=hi.tight,
        decided_by={"lambda_min": lo.counts, "lambda_max": hi.counts},
        exact_cases=lo.exact_cases + hi.exact_cases,
    )


@dataclass(frozen=True)
class _Stack:
    """A validated stack (K, N, N) with what both sides of the decision share."""

    mats: np.ndarray
    finite: np.ndarray  # bool (K,): every entry finite
    integer: np.ndarray  # bool (K,): finite with integer entries (exact decisions possible)
    delta: np.ndarray  # (K,) float margin of each matrix
    label: Callable[[int], dict]
    name: str
    exact_max_n: int


@dataclass(frozen=True)
class _Side:
    """Decision of one bound (λ_min or λ_max) over the stack."""

    value: float
    index: int
    check: Check
    tight: bool
    counts: dict
    exact_cases: list


def _stack_extremes(mats: np.ndarray, finite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """λ_min and λ_max (K,) of every finite matrix of the stack (NaN elsewhere), ``_CHUNK`` matrices per call."""
    K = mats.shape[0]
    lmin = np.full(K, np.nan)
    lmax = np.full(K, np.nan)
    for start in range(0, K, _CHUNK):
        sl = slice(start, min(K, start + _CHUNK))
        ok = finite[sl]
        if np.any(ok):
            ev = np.linalg.eigvalsh(mats[sl][ok])
            lmin[sl][ok] = ev[:, 0]
            lmax[sl][ok] = ev[:, -1]
    return lmin, lmax


def _violating(which: str) -> str:
    """The relation to the bound that violates it: λ_min below, λ_max above."""
    return "below" if which == "min" else "above"


def _charpoly_state(coeffs: tuple[int, ...], c: AlgebraicNumber, which: str) -> str:
    """'below' | 'equal' | 'above' of the extreme root of an integer characteristic polynomial relative to c."""
    if c.expr.is_Rational:  # real-rooted (symmetric matrix) -> exact Descartes count
        below, equal, above = real_rooted_position(coeffs, c.expr)
    else:
        below, equal, above = root_position(sp.Poly([sp.Integer(v) for v in coeffs], X, domain="QQ"), c)
    return extreme_state(which, below, equal, above)


def _decide_ties(
    stack: _Stack, ties: np.ndarray, c: AlgebraicNumber, which: str
) -> tuple[list[int], list[int], list[int], int]:
    """Exact decisions of the near-ties: (violating, attaining, undecided, number decided exactly).

    Configurations with the same characteristic polynomial share one decision.
    """
    n = stack.mats.shape[1]
    if len(ties) > _MAX_EXACT_TIES or n > stack.exact_max_n:
        return [], [], [int(k) for k in ties], 0
    int_ties = np.array([k for k in ties if stack.integer[k]], dtype=np.int64)
    undecided = [int(k) for k in ties if not stack.integer[k]]
    polys = charpoly_coefficients(stack.mats[int_ties]) if len(int_ties) else np.zeros((0, n + 1))
    exact_bad, exact_equal = [], []
    cache: dict[tuple[int, ...], str] = {}
    for k, coeffs in zip(int_ties, polys, strict=True):
        key = tuple(int(v) for v in coeffs)
        if key not in cache:
            cache[key] = _charpoly_state(key, c, which)
        state = cache[key]
        if state == _violating(which):
            exact_bad.append(int(k))
        elif state == "equal":
            exact_equal.append(int(k))
    return exact_bad, exact_equal, undecided, len(int_ties)


def _decide_side(stack: _Stack, which: str, c: AlgebraicNumber, vals: np.ndarray) -> _Side:
    """λ_min ≥ c (``which='min'``) or λ_max ≤ c over the stack: float margin first, then the ties exactly."""
    finite, K = stack.finite, stack.mats.shape[0]
    sign = 1.0 if which == "min" else -1.0  # violation iff sign * (λ - c) < 0
    gap = sign * (vals - c.value)
    decided_float_ok = finite & (gap > stack.delta)
    decided_float_bad = finite & (gap < -stack.delta)
    ties = np.flatnonzero(finite & ~decided_float_ok & ~decided_float_bad)
    exact_label = "exact-descartes" if c.expr.is_Rational else "exact-sympy"
    exact_bad, exact_equal, undecided, n_exact = _decide_ties(stack, ties, c, which)
    counts = {
        "float-margin": int(decided_float_ok.sum() + decided_float_bad.sum()),
        "exact-sympy": 0,
        "exact-descartes": 0,
        "undecided": len(undecided),
        "non-finite": int((~finite).sum()),
    }
    counts[exact_label] += n_exact
    bad = list(np.flatnonzero(decided_float_bad)) + exact_bad
    any_finite = bool(np.any(finite))
    if any_finite:
        idx = int(np.nanargmin(vals)) if which == "min" else int(np.nanargmax(vals))
        if exact_equal and not bad:  # report an exactly attaining configuration
            idx = exact_equal[0]
    else:
        idx = -1
    rel = ">=" if which == "min" else "<="
    cname = f"lambda_{which}(L_G+B) {rel} bound{stack.name}"
    ev = {
        "configurations": K,
        f"extreme_lambda_{which}": float(vals[idx]) if idx >= 0 else float("nan"),
        "bound": str(c.expr),
        "bound_float": c.value,
        "decided_by": counts,
        "margin_rule": "1e-9*max(1,||M||_inf)",
    }
    if idx >= 0:
        ev["at"] = stack.label(idx)
    if bad:
        cex = _stack_counterexample(stack, bad, c, which, vals)
        check = Check(
            cname, Verdict.VIOLATED, ev, reason=f"{len(bad)} configuration(s) violate the bound", counterexample=cex
        )
    else:
        check = _unviolated_check(cname, ev, counts, undecided, any_finite, stack, exact_label)
    exact_cases = [
        {"bound": which, **stack.label(k), "relation": "equal" if k in exact_equal else "violates"}
        for k in exact_equal[:3] + exact_bad[:3]
    ]
    value = float(vals[idx]) if idx >= 0 else float("nan")
    return _Side(value, idx, check, bool(exact_equal), counts, exact_cases)


def _stack_counterexample(stack: _Stack, bad: list, c: AlgebraicNumber, which: str, vals: np.ndarray) -> dict:
    """The worst violating configuration, with its exact characteristic polynomial and extreme root when integer."""
    sign = 1.0 if which == "min" else -1.0
    worst = min(bad, key=lambda k: sign * (vals[k] - c.value))
    label = stack.label(worst)
    cex = {
        **label,
        **({"replay": replay_command(label["graph6"], label["pinned"])} if "graph6" in label else {}),
        f"lambda_{which}_float": float(vals[worst]),
        "bound": str(c.expr),
        "bound_float": c.value,
        "n_violations": len(bad),
    }
    if stack.integer[worst] and stack.mats.shape[1] <= stack.exact_max_n:
        state, p = exact_extreme(stack.mats[worst], c, which)
        cex.update(
            {
                "charpoly": str(p.as_expr()),
                f"lambda_{which}_exact": describe_root(p, which),
                "exact_relation": state,
            }
        )
    return cex


def _unviolated_check(
    cname: str, ev: dict, counts: dict, undecided: list[int], any_finite: bool, stack: _Stack, exact_label: str
) -> Check:
    """``inconclusive`` when something was not decided (non-finite matrices, undecided ties), else ``holds``."""
    if counts["non-finite"] or undecided or not any_finite:
        why = []
        if counts["non-finite"]:
            why.append(f"{counts['non-finite']} matrices with NaN/Inf entries")
        if undecided:
            n = stack.mats.shape[1]
            why.append(
                f"{len(undecided)} near-ties within the float margin not decided exactly "
                f"(N={n} > {stack.exact_max_n} or too many ties)"
            )
        if not any_finite:
            why.append("no finite matrix")
        return Check(cname, Verdict.INCONCLUSIVE, ev, reason="; ".join(why))
    return Check(
        cname,
        Verdict.HOLDS,
        ev,
        reason=(
            f"all {stack.mats.shape[0]} configurations decided ({counts['float-margin']} by float margin, "
            f"{counts[exact_label]} exactly, {exact_label})"
        ),
    )


def decide_single(
    A: np.ndarray, pins: np.ndarray, c: AlgebraicNumber, which: str, value: float, paper_min: bool
) -> tuple[str, str]:
    """Decide where one configuration's λ_min or λ_max of ``L_G + B`` lies relative to a bound.

    Parameters
    ----------
    A : numpy.ndarray
        Bool adjacency of shape ``(N, N)``.
    pins : numpy.ndarray
        0/1 pin vector of shape ``(N,)`` (the diagonal of B).
    c : AlgebraicNumber
        The bound.
    which : {"min", "max"}
        Decide λ_min (``"min"``) or λ_max (``"max"``).
    value : float
        The float eigenvalue being decided.
    paper_min : bool
        c is the lemma's own λ_min bound, so Yueh's theorem decides the path
        pinned at one end.

    Returns
    -------
    tuple of (str, str)
        ``(state, method)``: state is ``'below'``, ``'equal'``, ``'above'`` or
        ``'undecided'``; method the rule that decided it (``float-margin``,
        ``exact-sympy``, ``exact-inertia``, ``exact-yueh`` or ``none``).
    """
    M = np.diag(A.sum(axis=1) + pins) - A
    delta = float(float_margin(np.abs(M).sum(axis=1).max()))
    sign = 1.0 if which == "min" else -1.0
    gap = sign * (value - c.value)
    if gap > delta:
        return ("above" if which == "min" else "below"), "float-margin"
    if gap < -delta:
        return ("below" if which == "min" else "above"), "float-margin"
    if A.shape[0] <= EXACT_MAX_N:
        state, _ = exact_extreme(M.astype(np.int64), c, which)
        return state, "exact-sympy"
    if c.expr.is_Rational and A.shape[0] <= 400:
        return rational_extreme_position(M.astype(np.int64), c.expr, which), "exact-inertia"
    if which == "min" and paper_min and is_path_pinned_at_end(A.astype(float), np.flatnonzero(pins).tolist()):
        return "equal", "exact-yueh"
    return "undecided", "none"
