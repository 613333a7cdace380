"""Two arithmetics for the layer-by-layer norm bounds: numbers, and polynomials in ‖κ‖.

The recursion of :mod:`~verification.remainder_bounds.analytic` combines non-negative
bounds only with +, ×, √(Σ x²) (Euclidean "hypot" of a list), max, and min with a
constant. It is written once against an *algebra*:

* :class:`Numeric` — the bounds are numpy arrays (one entry per split cell of the
  weight radii and per input radius r); every operation is the plain float one.
* :class:`Poly` — the bounds are polynomials in r = ‖κ‖ with non-negative
  coefficients, stored along the last axis (``[..., j]`` is the coefficient of r^j).
  For r ≥ 0 each operation is replaced by one whose result is at least as large
  (eq. ``poly-rules`` of ``docs/remainder-bounds.md``):
  √(Σ_i p_i(r)²) ≤ Σ_j r^j √(Σ_i p_ij²) (Minkowski), max_i p_i(r) ≤ Σ_j r^j max_i p_ij,
  min(p(r), c) ≤ c, ρ(Σ_j r^j M_j) ≤ Σ_j r^j ρ(M_j) for non-negative symmetric M_j.
  The result is an explicit polynomial ρ(r) ≥ the numeric bound for every r ≥ 0.

Floating point: all operands are non-negative and no operation subtracts, so the
relative error of a result is at most (1 + u)^L − 1 for a chain of L roundings,
u = 2^-53; :attr:`Numeric.ops` counts the operations (a bound on L) and
:meth:`Numeric.safety` returns the factor 1 + 2 L u that the final bound is
multiplied by.
"""

from __future__ import annotations

import numpy as np

from lbgnn_sym.intervals import perron_upper

__all__ = ["Numeric", "Poly", "POLY_TERMS"]

#: coefficients kept by :class:`Poly` (degree ≤ POLY_TERMS − 1); a product of higher degree raises
POLY_TERMS = 17

_U = np.finfo(float).eps / 2


class Numeric:
    """Plain float arithmetic on numpy arrays (broadcasting)."""

    poly = False

    def __init__(self) -> None:
        self.ops = 0

    def const(self, value) -> np.ndarray:
        """A bound that does not depend on r."""
        return np.asarray(value, dtype=float)

    def add(self, a, b):
        self.ops += 1
        return a + b

    def mul(self, a, b):
        self.ops += 1
        return a * b

    def scale(self, a, c):
        """c·a for a non-negative constant c (a float or an array over the leading shape)."""
        self.ops += 1
        return a * np.asarray(c, dtype=float)

    def hyp(self, parts, axis: int = 0):
        """√(Σ x²) along ``axis`` (a stacked array) or of a list of arrays."""
        x = np.stack(np.broadcast_arrays(*parts)) if isinstance(parts, (list, tuple)) else parts
        self.ops += 2 + x.shape[axis]
        return np.sqrt(np.sum(x * x, axis=axis))

    def max(self, parts, axis: int = 0):
        x = np.stack(np.broadcast_arrays(*parts)) if isinstance(parts, (list, tuple)) else parts
        return np.max(x, axis=axis)

    def cap(self, a, c):
        """min(a, c) with c a constant bound."""
        return np.minimum(a, c)

    def min_of(self, first, *others):
        """The smallest of several bounds of one quantity."""
        out = first
        for o in others:
            out = np.minimum(out, o)
        return out

    def block_norm(self, h):
        """Spectral-norm bound of a symmetric non-negative block matrix ``h`` (nb, nb, ...)."""
        m = np.moveaxis(np.maximum(h, np.swapaxes(h, 0, 1)), (0, 1), (-2, -1))
        self.ops += 4 + h.shape[0]
        return perron_upper(m)

    def zeros(self, shape) -> np.ndarray:
        return np.zeros(shape)

    def safety(self) -> float:
        """The factor 1 + 2 L u (L = counted operations) that makes the computed bound an upper bound."""
        return 1.0 + 2.0 * (self.ops + 16) * _U


class Poly(Numeric):
    """Polynomials in r with non-negative coefficients along the last axis (length POLY_TERMS)."""

    poly = True

    def const(self, value) -> np.ndarray:
        v = np.asarray(value, dtype=float)
        out = np.zeros(v.shape + (POLY_TERMS,))
        out[..., 0] = v
        return out

    def monomial(self, degree: int, coefficient: float = 1.0) -> np.ndarray:
        out = np.zeros(POLY_TERMS)
        out[degree] = coefficient
        return out

    def mul(self, a, b):
        self.ops += POLY_TERMS
        da, db = _degree(a), _degree(b)
        if da + db >= POLY_TERMS:
            raise ValueError(f"polynomial bound of degree {da + db} exceeds POLY_TERMS - 1 = {POLY_TERMS - 1}")
        shape = np.broadcast_shapes(a.shape, b.shape)
        out = np.zeros(shape)
        for j in range(da + 1):
            out[..., j : j + db + 1] += a[..., j : j + 1] * b[..., : db + 1]
        return out

    def scale(self, a, c):
        self.ops += 1
        return a * np.asarray(c, dtype=float)[..., None]

    def cap(self, a, c):
        c = np.asarray(c, dtype=float)
        out = np.zeros(np.broadcast_shapes(a.shape[:-1], c.shape) + (POLY_TERMS,))
        out[..., 0] = c
        return out

    def min_of(self, first, *others):
        """A polynomial ≥ the smallest of several: the mean of ``others`` (each is ≥ the minimum; a
        coefficientwise minimum would not be a bound), or ``first`` alone."""
        if not others:
            return first
        self.ops += 1 + len(others)
        return sum(others[1:], start=others[0]) / len(others)

    def block_norm(self, h):
        m = np.moveaxis(np.maximum(h, np.swapaxes(h, 0, 1)), (0, 1, -1), (-2, -1, 0))  # (K, ..., nb, nb)
        self.ops += 4 + h.shape[0]
        # the Perron root of a zero matrix is exactly 0 (perron_upper would round it up to a subnormal)
        nonzero = np.any(m != 0, axis=(-2, -1))
        return np.moveaxis(np.where(nonzero, perron_upper(m), 0.0), 0, -1)

    def zeros(self, shape) -> np.ndarray:
        return np.zeros(tuple(shape) + (POLY_TERMS,))


def _degree(p: np.ndarray) -> int:
    nz = np.flatnonzero(np.any(p.reshape(-1, p.shape[-1]) != 0, axis=0))
    return int(nz[-1]) if nz.size else 0


def evaluate(coefficients, r) -> np.ndarray:
    """Σ_j c_j r^j for r ≥ 0 (coefficients along the last axis)."""
    c = np.asarray(coefficients, dtype=float)
    r = np.asarray(r, dtype=float)
    return np.sum(c[..., None, :] * r[..., None] ** np.arange(c.shape[-1]), axis=-1)
