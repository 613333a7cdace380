"""Input validation shared by every public entry point.

All checks raise :class:`ValueError` with a message that names the argument
and states what was expected, so that bad input never turns into a silent
broadcast or a NaN further down.
"""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Integral, Real

import numpy as np

__all__ = [
    "as_float_array",
    "check_index",
    "check_positive",
    "check_nonnegative",
    "check_int",
]


def as_float_array(
    value,
    name: str,
    shape: Sequence[int | None] | None = None,
    *,
    finite: bool = True,
) -> np.ndarray:
    """Return ``value`` as a float64 array after checking shape and finiteness.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Argument name used in error messages.
    shape : sequence of int or None, optional
        Expected shape; ``None`` entries accept any length along that axis.
        No broadcasting is done: a ``(3,)`` array is not accepted for ``(3, 1)``.
    finite : bool
        Reject NaN and infinite entries.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real numeric array, got {type(value).__name__}") from exc
    if shape is not None:
        shape = tuple(shape)
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=True))
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValueError(f"{name}: expected finite values, got {bad} NaN/Inf entries")
    return arr


def check_int(value, name: str, *, minimum: int | None = None) -> int:
    """Return ``value`` as an ``int``; reject bools, floats and values below ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value}")
    return value


def check_index(value, name: str, size: int) -> int:
    """Return ``value`` as an index in ``range(size)``."""
    value = check_int(value, name)
    if not 0 <= value < size:
        raise ValueError(f"{name}: expected a node index in 0..{size - 1}, got {value}")
    return value


def _check_real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{name}: expected a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value}")
    return value


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float > 0."""
    value = _check_real(value, name)
    if value <= 0:
        raise ValueError(f"{name}: expected a positive number (> 0), got {value}")
    return value


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a float >= 0."""
    value = _check_real(value, name)
    if value < 0:
        raise ValueError(f"{name}: expected a non-negative number (>= 0), got {value}")
    return value
