"""Outward-rounded interval evaluation of a CasADi SX Function, vectorised over many boxes.

:class:`IntervalFunction` reads the instruction list of an SX ``casadi.Function``
(``instruction_id``, ``instruction_input``, ``instruction_output``,
``instruction_constant``) once and replays it on intervals ``[lo, hi]``: every
work register holds two numpy arrays of shape ``(B,)``, one entry per box, so a
batch of B boxes costs one pass over the instructions.

Rounding (what makes an enclosure an enclosure in floating point):

* ``+``, ``−``, ``×``, ``÷``, ``x²``: the round-to-nearest result is within half
  an ulp of the exact one, so one :func:`numpy.nextafter` step outward (lower end
  towards −∞, upper end towards +∞) encloses it;
* ``tanh``, ``exp``, ``log``, ``sqrt``, ``atan``, ``sinh``, ``asinh``, ``erf``
  (monotone): the end points are evaluated and moved outward by
  :data:`TRANSCENDENTAL_ULPS` ulps (numpy documents at most 4 ulp for its SIMD
  versions; the margin covers a libm that is worse), then clipped to the
  function's range (``tanh`` to [−1, 1], ``exp`` to [0, ∞));
* ``x·x`` on one register is a square (non-negative), not a product of two
  independent intervals;
* comparisons give {0}, {1} or [0, 1]; ``if_else_zero`` the hull of 0 and its value.

An instruction the evaluator does not know raises :class:`IntervalError` (the
caller turns it into ``inconclusive``); a NaN (0·∞, ∞ − ∞, a division by an
interval containing 0) is propagated as NaN, never replaced by a number, and
:func:`is_enclosure` reports it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeAlias, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "IntervalError",
    "IntervalFunction",
    "TRANSCENDENTAL_ULPS",
    "down",
    "up",
    "is_enclosure",
    "abs_upper",
    "sum_upper",
    "frobenius_upper",
    "perron_upper",
]

#: outward widening (in ulps, relative) of the end points of a transcendental function
TRANSCENDENTAL_ULPS = 16

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).smallest_subnormal

#: An interval per entry: the arrays of lower and upper ends, of one shape.
Interval: TypeAlias = tuple[np.ndarray, np.ndarray]


class IntervalError(ValueError):
    """The Function holds an instruction that :class:`IntervalFunction` cannot enclose."""


@overload
def down(x: float) -> np.float64: ...
@overload
def down(x: np.ndarray) -> np.ndarray: ...
def down(x: float | np.ndarray) -> np.float64 | np.ndarray:
    """One ulp towards −∞ (elementwise)."""
    return np.nextafter(x, -np.inf)


@overload
def up(x: float) -> np.float64: ...
@overload
def up(x: np.ndarray) -> np.ndarray: ...
def up(x: float | np.ndarray) -> np.float64 | np.ndarray:
    """One ulp towards +∞ (elementwise)."""
    return np.nextafter(x, np.inf)


def _widen(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """Move both ends outward by TRANSCENDENTAL_ULPS ulps (relative) plus the smallest subnormal."""
    k = TRANSCENDENTAL_ULPS * _EPS
    return lo - np.abs(lo) * k - _TINY, hi + np.abs(hi) * k + _TINY


def _mul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        p = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    nan = np.any(np.isnan(p), axis=0)
    lo, hi = down(np.min(p, axis=0)), up(np.max(p, axis=0))
    lo[nan], hi[nan] = np.nan, np.nan
    return lo, hi


def _sq(lo: np.ndarray, hi: np.ndarray) -> Interval:
    with np.errstate(over="ignore"):
        a, b = lo * lo, hi * hi
    low = np.where((lo <= 0) & (hi >= 0), 0.0, down(np.minimum(a, b)))
    return np.maximum(low, 0.0), up(np.maximum(a, b))


def _inv(lo: np.ndarray, hi: np.ndarray) -> Interval:
    """1/[lo, hi]; NaN where the interval contains 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = 1.0 / hi, 1.0 / lo
    bad = (lo <= 0) & (hi >= 0)
    rlo, rhi = down(a), up(b)
    rlo[bad], rhi[bad] = np.nan, np.nan
    return rlo, rhi


def _div(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Interval:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = np.stack([alo / blo, alo / bhi, ahi / blo, ahi / bhi])
    bad = ((blo <= 0) & (bhi >= 0)) | np.any(np.isnan(q), axis=0)
    lo, hi = down(np.min(q, axis=0)), up(np.max(q, axis=0))
    lo[bad], hi[bad] = np.nan, np.nan
    return lo, hi


def _monotone(
    fn: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    clip: tuple[float, float] = (-np.inf, np.inf),
) -> Interval:
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        flo, fhi = _widen(fn(lo), fn(hi))
    return np.clip(flo, *clip), np.clip(fhi, *clip)


def _nan_of(*ends: np.ndarray) -> np.ndarray:
    """0 where every end is a number, NaN where one is NaN (added to a result that would hide it)."""
    return np.where(np.any(np.isnan(np.stack(ends)), axis=0), np.nan, 0.0)


def _compare(strict: bool, alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Interval:
    """Interval of the indicator a < b (strict) or a ≤ b; NaN operands give NaN."""
    true = ahi < blo if strict else ahi <= blo
    false = alo >= bhi if strict else alo > bhi
    nan = _nan_of(alo, ahi, blo, bhi)
    lo = np.where(false, 0.0, np.where(true, 1.0, 0.0)) + nan
    return lo, np.where(true, 1.0, np.where(false, 0.0, 1.0)) + nan


_MONOTONE = {
    ca.OP_TANH: (np.tanh, (-1.0, 1.0)),
    ca.OP_EXP: (np.exp, (0.0, np.inf)),
    ca.OP_SQRT: (np.sqrt, (0.0, np.inf)),
    ca.OP_LOG: (np.log, (-np.inf, np.inf)),
    ca.OP_ATAN: (np.arctan, (-np.pi / 2 - 1e-15, np.pi / 2 + 1e-15)),
    ca.OP_SINH: (np.sinh, (-np.inf, np.inf)),
    ca.OP_ASINH: (np.arcsinh, (-np.inf, np.inf)),
}


class IntervalFunction:
    """Interval extension of an SX ``casadi.Function`` with outward rounding.

    Parameters
    ----------
    fn : casadi.Function
        An SX Function (``fn.is_a("SXFunction")``); MX Functions are expanded first.

    Notes
    -----
    Inputs are given by their nonzeros (column-major, as ``casadi.DM.nonzeros``):
    for input k an array pair ``(lo, hi)`` of shape ``(nnz_k, B)``; outputs come
    back the same way, ``(nnz_out, B)`` per output, with structural zeros left out.
    """

    def __init__(self, fn: ca.Function) -> None:
        if not isinstance(fn, ca.Function):
            raise ValueError(f"fn: expected a casadi.Function, got {type(fn).__name__}")
        if not fn.is_a("SXFunction"):
            fn = fn.expand()
        self.fn = fn
        n = fn.n_instructions()
        self.ops = [fn.instruction_id(k) for k in range(n)]
        self.args = [list(fn.instruction_input(k)) for k in range(n)]
        self.res = [list(fn.instruction_output(k)) for k in range(n)]
        self.consts = [fn.instruction_constant(k) if self.ops[k] == ca.OP_CONST else 0.0 for k in range(n)]
        self.n_work = fn.sz_w()
        self.n_instructions = n
        known = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN, *_BINARY, *_UNARY, *_MONOTONE}
        unknown = sorted({op for op in self.ops if op not in known})
        if unknown:
            names = {getattr(ca, a): a for a in dir(ca) if a.startswith("OP_")}
            raise IntervalError(f"fn: no interval rule for {', '.join(names.get(o, str(o)) for o in unknown)}")

    def __call__(self, lo: Sequence[np.ndarray], hi: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Enclosures of every output over the boxes ``[lo[k], hi[k]]`` of the inputs.

        Parameters
        ----------
        lo, hi : sequence of arrays ``(nnz_k, B)``
            Lower and upper ends of each input's nonzeros, for B boxes; finite, ``lo ≤ hi``.

        Returns
        -------
        list of (lo, hi)
            Per output, arrays ``(nnz_out, B)``; NaN where no enclosure could be formed.
        """
        lo_in, hi_in, batch = self._check_inputs(lo, hi)
        w_lo: list[np.ndarray] = [np.zeros(batch)] * self.n_work
        w_hi: list[np.ndarray] = [np.zeros(batch)] * self.n_work
        out = [
            (np.zeros((self.fn.nnz_out(k), batch)), np.zeros((self.fn.nnz_out(k), batch)))
            for k in range(self.fn.n_out())
        ]
        for op, args, res, const in zip(self.ops, self.args, self.res, self.consts, strict=True):
            if op == ca.OP_INPUT:
                w_lo[res[0]], w_hi[res[0]] = lo_in[args[0]][args[1]], hi_in[args[0]][args[1]]
            elif op == ca.OP_OUTPUT:
                out[res[0]][0][res[1]], out[res[0]][1][res[1]] = w_lo[args[0]], w_hi[args[0]]
            elif op == ca.OP_CONST:
                w_lo[res[0]] = w_hi[res[0]] = np.full(batch, const)
            else:
                w_lo[res[0]], w_hi[res[0]] = self._apply(op, args, w_lo, w_hi)
        return out

    def _check_inputs(
        self, lo: Sequence[ArrayLike], hi: Sequence[ArrayLike]
    ) -> tuple[list[np.ndarray], list[np.ndarray], int]:
        fn = self.fn
        if len(lo) != fn.n_in() or len(hi) != fn.n_in():
            raise ValueError(f"lo, hi: expected {fn.n_in()} inputs each")
        lo_in = [np.asarray(x, dtype=float) for x in lo]
        hi_in = [np.asarray(x, dtype=float) for x in hi]
        batch = lo_in[0].shape[1] if lo_in and lo_in[0].ndim == 2 else 1
        for k, (a, b) in enumerate(zip(lo_in, hi_in, strict=True)):
            if a.shape != (fn.nnz_in(k), batch) or b.shape != a.shape:
                raise ValueError(f"lo[{k}], hi[{k}]: expected shape ({fn.nnz_in(k)}, {batch})")
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(a <= b)):
                raise ValueError(f"lo[{k}], hi[{k}]: expected finite ends with lo <= hi")
        return lo_in, hi_in, batch

    def _apply(self, op: int, args: list[int], w_lo: list[np.ndarray], w_hi: list[np.ndarray]) -> Interval:
        if op in _MONOTONE:
            f, clip = _MONOTONE[op]
            return _monotone(f, w_lo[args[0]], w_hi[args[0]], clip)
        if op in _UNARY:
            return _UNARY[op](w_lo[args[0]], w_hi[args[0]])
        a, b = args
        if op == ca.OP_MUL and a == b:
            return _sq(w_lo[a], w_hi[a])
        return _BINARY[op](w_lo[a], w_hi[a], w_lo[b], w_hi[b])


def _add(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        return down(alo + blo), up(ahi + bhi)


def _sub(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> Interval:
    with np.errstate(invalid="ignore", over="ignore"):
        return down(alo - bhi), up(ahi - blo)


def _fabs(lo: np.ndarray, hi: np.ndarray) -> Interval:
    low = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi))) + _nan_of(lo, hi)
    return low, np.maximum(np.abs(lo), np.abs(hi))


def _twice(lo: np.ndarray, hi: np.ndarray) -> Interval:
    with np.errstate(over="ignore"):
        return 2.0 * lo, 2.0 * hi  # exact (or ±inf)


def _if_else_zero(clo: np.ndarray, chi: np.ndarray, xlo: np.ndarray, xhi: np.ndarray) -> Interval:
    zero = (clo == 0) & (chi == 0)
    surely = (clo > 0) | (chi < 0)
    nan = _nan_of(clo, chi, xlo, xhi)
    lo = np.where(zero, 0.0, np.where(surely, xlo, np.minimum(xlo, 0.0))) + nan
    hi = np.where(zero, 0.0, np.where(surely, xhi, np.maximum(xhi, 0.0))) + nan
    return lo, hi


def _logical_not(lo: np.ndarray, hi: np.ndarray) -> Interval:
    is_zero = (lo == 0) & (hi == 0)
    nonzero = (lo > 0) | (hi < 0)
    nan = _nan_of(lo, hi)
    return np.where(is_zero, 1.0, 0.0) + nan, np.where(nonzero, 0.0, 1.0) + nan


_UNARY: dict[int, Callable[[np.ndarray, np.ndarray], Interval]] = {
    ca.OP_NEG: lambda lo, hi: (-hi, -lo),
    ca.OP_SQ: _sq,
    ca.OP_TWICE: _twice,
    ca.OP_INV: _inv,
    ca.OP_FABS: _fabs,
    ca.OP_NOT: _logical_not,
    ca.OP_ASSIGN: lambda lo, hi: (lo, hi),
}

_BINARY: dict[int, Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], Interval]] = {
    ca.OP_ADD: _add,
    ca.OP_SUB: _sub,
    ca.OP_MUL: _mul,
    ca.OP_DIV: _div,
    ca.OP_FMAX: lambda alo, ahi, blo, bhi: (np.maximum(alo, blo), np.maximum(ahi, bhi)),
    ca.OP_FMIN: lambda alo, ahi, blo, bhi: (np.minimum(alo, blo), np.minimum(ahi, bhi)),
    ca.OP_LE: lambda alo, ahi, blo, bhi: _compare(False, alo, ahi, blo, bhi),
    ca.OP_LT: lambda alo, ahi, blo, bhi: _compare(True, alo, ahi, blo, bhi),
    ca.OP_IF_ELSE_ZERO: _if_else_zero,
}


# --------------------------------------------------------------------------- rounded reductions
def is_enclosure(lo: np.ndarray, hi: np.ndarray) -> bool:
    """True when every end is a number (no NaN) and ``lo ≤ hi``: the intervals are usable."""
    return bool(np.all(~np.isnan(lo)) and np.all(~np.isnan(hi)) and np.all(lo <= hi))


def abs_upper(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """max(|lo|, |hi|): an upper bound of |x| for x in [lo, hi] (exact; NaN stays NaN)."""
    return np.fmax(np.abs(lo), np.abs(hi)) + np.where(np.isnan(lo) | np.isnan(hi), np.nan, 0.0)


def sum_upper(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """An upper bound of the exact sum of non-negative ``x`` along ``axis``.

    Floating-point summation of n non-negative terms has relative error at most
    (n−1)u/(1−(n−1)u) with u = 2^-53 (recursive or pairwise); the computed sum is
    multiplied by 1 + 2 n u and moved one ulp up.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[axis] if x.ndim else 1
    with np.errstate(over="ignore", invalid="ignore"):
        return up(np.sum(x, axis=axis) * (1.0 + 2.0 * (n + 1) * _EPS))


def frobenius_upper(lo: np.ndarray, hi: np.ndarray, axis: int = 0) -> np.ndarray:
    """Upper bound of sqrt(Σ x²) over x in the boxes ``[lo, hi]`` (reduction along ``axis``)."""
    a = abs_upper(lo, hi)
    with np.errstate(over="ignore", invalid="ignore"):
        sq = up(a * a)
        return up(np.sqrt(sum_upper(sq, axis=axis)) * (1.0 + 2.0 * _EPS))


def perron_upper(M: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Upper bound of the spectral radius of non-negative square matrices ``M`` (``(..., n, n)``).

    Collatz–Wielandt: for any positive x, ρ(M) ≤ max_i (Mx)_i / x_i. x comes from a
    power iteration (any positive x gives a bound; the iteration only makes it
    tight), and (Mx)_i is bounded above with the rounded-sum rule of :func:`sum_upper`.
    For symmetric non-negative M the spectral radius is the spectral norm.
    NaN in M gives NaN.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[-1]
    x = np.ones(M.shape[:-1])
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for _ in range(iterations):
            y = np.einsum("...ij,...j->...i", M, x) + 1e-300
            x = y / np.max(y, axis=-1, keepdims=True)
            x = np.maximum(x, 1e-12)
        prod = up(M * x[..., None, :])
        mx = sum_upper(prod, axis=-1)
        ratio = up(mx / x)
        out = up(np.max(ratio, axis=-1) * (1.0 + 2.0 * _EPS))
    bad = np.any(np.isnan(M), axis=(-1, -2)) | (n == 0)
    return np.where(bad, np.nan, out)
