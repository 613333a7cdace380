"""Exact (rational-arithmetic) position of eigenvalues relative to a bound.

Used where a float comparison is within the margin of the bound
(:func:`verification.eigen_bounds.bounds.float_margin`):

* :func:`integer_charpoly`, :func:`charpoly_coefficients` — exact integer
  characteristic polynomials (sympy; Faddeev–LeVerrier for a stack);
* :func:`root_position` — roots below / at / above an algebraic number by
  exact division by its minimal polynomial and rational root isolation;
* :func:`real_rooted_position` — the same for a rational number by Descartes'
  rule of signs (exact for real-rooted polynomials);
* :func:`rational_extreme_position` — λ_min or λ_max vs a rational number by
  exact symmetric elimination (inertia), for large N.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import sympy as sp

from verification.eigen_bounds.bounds import AlgebraicNumber, X

__all__ = [
    "EXACT_MAX_N",
    "integer_charpoly",
    "charpoly_coefficients",
    "root_position",
    "real_rooted_position",
    "rational_extreme_position",
    "extreme_state",
    "exact_extreme",
    "describe_root",
]

EXACT_MAX_N = 16  # exact characteristic polynomials up to this size


def integer_charpoly(M) -> sp.Poly:
    """Exact characteristic polynomial ``det(x I − M)`` of an integer matrix (sympy ``Poly`` in x over Q)."""
    arr = np.asarray(M)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"M: expected a square matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
        raise ValueError("M: expected an integer matrix for the exact characteristic polynomial")
    mat = sp.Matrix(arr.astype(np.int64).tolist())
    return sp.Poly(mat.charpoly(X).as_expr(), X, domain="QQ")


def charpoly_coefficients(stack) -> np.ndarray:
    """Integer characteristic-polynomial coefficients of a stack of integer matrices (Faddeev–LeVerrier).

    ``stack`` has shape (K, n, n); returns (K, n + 1) coefficients, highest
    degree first (leading 1). Exact: int64 for n ≤ 10 (|coefficients| ≤
    2ⁿ(n+1)ⁿ·n ≪ 2⁶³ for the matrices L_G + B of this module, whose entries
    are bounded by n), Python integers beyond. The divisions by k are exact.
    """
    arr = np.asarray(stack)
    K, n, _ = arr.shape
    dtype = np.int64 if n <= 10 else object
    A = np.round(arr).astype(np.int64).astype(dtype)
    eye = np.eye(n, dtype=np.int64).astype(dtype)
    coeffs = np.zeros((K, n + 1), dtype=dtype)
    coeffs[:, 0] = 1
    Mk = np.zeros((K, n, n), dtype=dtype)
    for k in range(1, n + 1):
        Mk = A @ Mk + coeffs[:, k - 1][:, None, None] * eye
        tr = np.trace(A @ Mk, axis1=1, axis2=2)
        if dtype is object:
            coeffs[:, k] = [-(int(t) // k) for t in tr]
        else:
            coeffs[:, k] = -(tr // k)
    return coeffs


def _refine(poly: sp.Poly, a, b):
    if a == b:
        return a, b
    a2, b2 = poly.refine_root(a, b, eps=(b - a) / 4)
    return sp.Rational(a2), sp.Rational(b2)


def root_position(p: sp.Poly, c: AlgebraicNumber) -> tuple[int, int, int]:
    """Exact numbers of real roots of ``p`` (with multiplicity) below, equal to and above ``c``.

    Rational arithmetic only: the minimal polynomial of ``c`` is divided out
    as often as it divides ``p``; the remaining real roots are isolated in
    rational intervals refined until disjoint from ``c``'s interval.
    """
    p = sp.Poly(p, X, domain="QQ")
    m = c.poly
    k, q = 0, p
    while q.degree() >= m.degree():
        quo, rem = sp.div(q, m)
        if not rem.is_zero:
            break
        q, k = quo, k + 1
    below = k * c.index
    above = k * (c.n_real - 1 - c.index)
    equal = k
    lo, hi = c.lo, c.hi
    for factor, mult in q.sqf_list()[1] if q.degree() > 0 else []:
        factor = sp.Poly(factor, X, domain="QQ")  # square-free, so refine_root is well defined
        for (a, b), _one in factor.intervals():
            a, b = sp.Rational(a), sp.Rational(b)
            for _ in range(400):
                if b < lo:
                    below += mult
                    break
                if a > hi:
                    above += mult
                    break
                a, b = _refine(factor, a, b)
                lo, hi = _refine(m, lo, hi)
            else:  # pragma: no cover - distinct algebraic numbers always separate
                raise ArithmeticError("root isolation did not separate distinct roots")
    return below, equal, above


def real_rooted_position(coeffs: Sequence[int], c) -> tuple[int, int, int]:
    """(below, equal, above) root counts of a *real-rooted* integer polynomial vs a rational c.

    Exact and fast: shift ``y = x − c`` with rational arithmetic; for a
    polynomial whose roots are all real (true for every characteristic
    polynomial of a real symmetric matrix), Descartes' rule of signs is exact,
    so the number of roots above c is the number of sign changes of the
    shifted coefficients, the number below is that of ``q(−y)``, and the
    multiplicity of c is the number of trailing zero coefficients.
    ``coeffs`` is highest degree first.
    """
    c = Fraction(int(sp.Rational(c).p), int(sp.Rational(c).q))
    q = [Fraction(int(a)) for a in coeffs]
    n = len(q) - 1
    for i in range(n):  # Taylor shift by c (synthetic division, Horner)
        for j in range(1, n + 1 - i):
            q[j] += c * q[j - 1]
    equal = 0
    while q and q[-1] == 0:
        q.pop()
        equal += 1

    def changes(seq):
        s = [v for v in seq if v != 0]
        return sum(1 for a, b in itertools.pairwise(s) if (a > 0) != (b > 0))

    deg = len(q) - 1
    above = changes(q)
    below = changes([v * (-1) ** (deg - i) for i, v in enumerate(q)])
    return below, equal, above


def rational_extreme_position(M_int, c, which: str) -> str:
    """Exact position of λ_min (``which='min'``) or λ_max of an integer symmetric matrix vs a rational c.

    Returns ``'below'``, ``'equal'`` or ``'above'``. Uses exact rational
    symmetric Gaussian elimination (inertia): ``S = M − cI`` (min) or
    ``cI − M`` (max) is PSD iff every diagonal pivot is ≥ 0, a zero pivot
    having a zero row (Schur complements of PSD matrices are PSD); the bound is
    attained iff S is PSD and singular. O(n³) fraction operations, used for
    large N where characteristic polynomials are too expensive.
    """
    arr = np.asarray(M_int)
    n = arr.shape[0]
    r = sp.Rational(c)
    sgn = 1 if which == "min" else -1
    # scale by the denominator q: S = q·sgn·(M − cI) is an integer matrix with the same inertia
    S = (
        np.round(arr).astype(np.int64).astype(object) * int(r.q) - np.eye(n, dtype=np.int64).astype(object) * int(r.p)
    ) * sgn
    prev = 1
    singular = False
    while S.shape[0]:
        d = np.array([S[i, i] for i in range(S.shape[0])], dtype=object)
        if any(v < 0 for v in d):
            return "below" if which == "min" else "above"
        pos = [i for i, v in enumerate(d) if v > 0]
        if not pos:
            if any(v != 0 for v in S.ravel()):
                return "below" if which == "min" else "above"
            singular = True
            break
        p = pos[0]
        keep = [i for i in range(S.shape[0]) if i != p]
        piv, col = S[p, p], S[keep, p]
        # Bareiss fraction-free Schur complement: exact integer division by the previous pivot
        S = (piv * S[np.ix_(keep, keep)] - np.outer(col, col)) // prev
        prev = piv
    return "equal" if singular else ("above" if which == "min" else "below")


def exact_extreme(M_int: np.ndarray, c: AlgebraicNumber, which: str) -> tuple[str, sp.Poly]:
    """Position of λ_min or λ_max of an integer matrix relative to an algebraic number, decided exactly.

    Parameters
    ----------
    M_int : numpy.ndarray
        Symmetric integer matrix of shape ``(n, n)`` (n ≤ EXACT_MAX_N).
    c : AlgebraicNumber
        The bound compared with.
    which : {"min", "max"}
        Compare λ_min (``"min"``) or λ_max (``"max"``).

    Returns
    -------
    tuple of (str, sympy.Poly)
        ``'below'``, ``'equal'`` or ``'above'`` for the extreme eigenvalue
        relative to c, and the integer characteristic polynomial used.
    """
    p = integer_charpoly(M_int)
    return extreme_state(which, *root_position(p, c)), p


def extreme_state(which: str, below: int, equal: int, above: int) -> str:
    """'below' | 'equal' | 'above' of λ_min (``which='min'``) or λ_max from root counts (below, equal, above) of c."""
    if which == "min":
        return "below" if below else ("equal" if equal else "above")
    return "above" if above else ("equal" if equal else "below")


def describe_root(p: sp.Poly, which: str) -> str:
    """The smallest (``which="min"``) or largest real root of ``p`` as sympy's exact text.

    Parameters
    ----------
    p : sympy.Poly
        A real-rooted polynomial in :data:`X` (a characteristic polynomial).
    which : {"min", "max"}
        Which extreme root.

    Returns
    -------
    str
        The root as sympy prints it (a rational or a ``CRootOf`` expression).
    """
    roots = sp.Poly(p, X).real_roots()
    r = roots[0] if which == "min" else roots[-1]
    return str(r)
