"""The bounds of Lemma ``lem:lambda-bounds`` and their exact representation.

* :func:`paper_bound_min` — ``2 (1 + cos(2Nπ/(2N+1)))``, the lemma's λ_min;
* :func:`paper_bound_max` — ``N + 1``, the lemma's upper bound on λ_max;
* :class:`AlgebraicNumber` / :func:`algebraic` — a bound as an exact real
  algebraic number (minimal polynomial and rational isolating interval);
* :func:`float_margin` — the rigorous eigenvalue error margin
  ``δ(M) = 1e-9 · max(1, ‖M‖_∞)`` of the float decisions.

Why the margin is rigorous: ``numpy.linalg.eigvalsh`` is backward stable: the
computed eigenvalues are exact for ``M + E`` with ``‖E‖₂ ≤ p(n)·eps·‖M‖₂`` (p a
modest polynomial, ≤ n² for the LAPACK drivers), so by Weyl
``|λ̂ − λ| ≤ ‖E‖₂``. ``‖M‖₂ ≤ ‖M‖_∞`` for symmetric M, and for n ≤ 1000
n²·eps ≈ 2.2e-10 < 1e-9. A configuration whose λ̂ lies more than δ away from
the bound is decided by floating point.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np
import sympy as sp

from lbgnn_sym.validation import check_int

__all__ = [
    "X",
    "MARGIN_FACTOR",
    "paper_bound_min",
    "paper_bound_max",
    "float_margin",
    "AlgebraicNumber",
    "algebraic",
    "bound_value",
]

X = sp.Symbol("x")
MARGIN_FACTOR = 1e-9


def paper_bound_min(n_agents: int) -> sp.Expr:
    """The lemma's λ_min, ``2 (1 + cos(2Nπ/(2N+1)))`` (exact sympy expression)."""
    n = check_int(n_agents, "n_agents", minimum=1)
    return 2 + 2 * sp.cos(sp.Rational(2 * n, 2 * n + 1) * sp.pi)


def paper_bound_max(n_agents: int) -> sp.Expr:
    """The lemma's upper bound on λ_max, ``N + 1`` (exact)."""
    n = check_int(n_agents, "n_agents", minimum=1)
    return sp.Integer(n + 1)


def float_margin(matrix_inf_norm) -> np.ndarray | float:
    """Rigorous eigenvalue error margin ``1e-9 · max(1, ‖M‖_∞)`` (the docstring of this module says why).

    ``matrix_inf_norm`` is ‖M‖_∞ of one matrix or an array of them; the margin has its shape.
    """
    return MARGIN_FACTOR * np.maximum(1.0, matrix_inf_norm)


class AlgebraicNumber:
    """A real algebraic number (a bound), exact.

    ``expr`` is the sympy expression and ``value`` a float within an ulp.
    The minimal polynomial over Q (``poly``), a rational isolating interval
    ``[lo, hi]`` and the position ``index`` among the ``n_real`` real roots of
    ``poly`` (increasing order) are computed lazily, only when an exact
    decision needs them (``sympy.minimal_polynomial`` of the closed form is
    expensive for N in the hundreds).
    """

    def __init__(self, expr: sp.Expr):
        self.expr = expr
        approx = sp.N(expr, 60)
        if not approx.is_real:
            raise ValueError(f"bound: expected a real number, got {expr}")
        self._approx = approx
        self.value = float(approx)

    def __str__(self) -> str:
        return str(self.expr)

    def __repr__(self) -> str:
        return f"AlgebraicNumber({self.expr})"

    @functools.cached_property
    def _isolation(self) -> tuple:
        expr, approx = self.expr, self._approx
        if expr.is_Rational:
            return sp.Poly(X - expr, X, domain="QQ"), sp.Rational(expr), sp.Rational(expr), 0, 1
        try:
            poly = sp.Poly(sp.minimal_polynomial(expr, X), X, domain="QQ")
        except (NotImplementedError, sp.polys.polyerrors.PolynomialError) as exc:
            raise ValueError(f"bound: {expr} is not an algebraic number sympy can handle ({exc})") from exc
        intervals = poly.intervals()
        tiny = sp.Rational(1, 10**40)
        # refine until exactly one isolating interval contains the 60-digit value and no other comes within 1e-40
        for _ in range(200):
            hits = [k for k, ((a, b), _m) in enumerate(intervals) if a - tiny <= approx <= b + tiny]
            if len(hits) == 1:
                (a, b), _m = intervals[hits[0]]
                return poly, sp.Rational(a), sp.Rational(b), hits[0], len(intervals)
            intervals = [
                ((sp.Rational(a), sp.Rational(b)) if a == b else poly.refine_root(a, b, eps=(b - a) / 8), m)
                for (a, b), m in intervals
            ]
        raise ValueError(
            f"bound: could not isolate {expr} among the roots of its minimal polynomial"
        )  # pragma: no cover

    poly = property(lambda self: self._isolation[0])
    lo = property(lambda self: self._isolation[1])
    hi = property(lambda self: self._isolation[2])
    index = property(lambda self: self._isolation[3])
    n_real = property(lambda self: self._isolation[4])


def algebraic(value) -> AlgebraicNumber:
    """Exact representation of a bound: a sympy expression, an int, or a float (taken exactly).

    Raises ``ValueError`` for non-real or non-finite input.
    """
    if isinstance(value, AlgebraicNumber):
        return value
    if isinstance(value, bool):
        raise ValueError(f"bound: expected a number, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"bound: expected a finite number, got {value}")
        fr = Fraction(value)
        return AlgebraicNumber(sp.Rational(fr.numerator, fr.denominator))
    try:
        expr = sp.sympify(value)
    except (sp.SympifyError, TypeError) as exc:
        raise ValueError(f"bound: expected a number, got {value!r}") from exc
    if not expr.is_number or expr.has(sp.nan, sp.oo, -sp.oo, sp.zoo):
        raise ValueError(f"bound: expected a finite real number, got {value!r}")
    return AlgebraicNumber(expr)


def bound_value(bound_fn: Callable[[int], object], n: int) -> AlgebraicNumber:
    """A bound evaluated at ``n`` agents, as an exact algebraic number.

    Parameters
    ----------
    bound_fn : callable
        ``n -> bound`` (e.g. :func:`paper_bound_min`), returning a sympy
        expression or a finite number.
    n : int
        Number of agents N.

    Returns
    -------
    AlgebraicNumber
        ``algebraic(bound_fn(n))``.

    Raises
    ------
    ValueError
        If ``bound_fn(n)`` is not a finite real number.
    """
    return algebraic(bound_fn(n))
