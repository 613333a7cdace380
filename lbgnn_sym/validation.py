"""Input validation shared by every public entry point.

All checks raise :class:`ValueError` with a message that names the argument
and states what was expected, so that bad input never turns into a silent
broadcast or a NaN further down.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "as_float_array",
    "check_index",
    "check_positive",
    "check_nonnegative",
    "check_finite",
    "check_int",
    "MEMORY_FRACTION",
    "available_memory",
    "check_memory",
    "format_bytes",
]


def as_float_array(
    value: ArrayLike,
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


def check_int(value: object, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as an ``int``; reject bools, floats and values outside ``minimum`` … ``maximum``."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name}: expected an integer <= {maximum}, got {value}")
    return value


def check_index(value: object, name: str, size: int) -> int:
    """Return ``value`` as an index in ``range(size)``."""
    value = check_int(value, name)
    if not 0 <= value < size:
        raise ValueError(f"{name}: expected a node index in 0..{size - 1}, got {value}")
    return value


def _check_real(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{name}: expected a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value}")
    return value


def _check_maximum(value: float, name: str, maximum: float | None, why: str) -> float:
    if maximum is not None and value > maximum:
        raise ValueError(f"{name}: expected at most {maximum:g}{why}, got {value:g}")
    return value


def check_finite(value: object, name: str) -> float:
    """Return ``value`` as a finite float (NaN and ±Inf rejected)."""
    return _check_real(value, name)


def check_positive(value: object, name: str, *, maximum: float | None = None, why: str = "") -> float:
    """Return ``value`` as a finite float > 0 (and ≤ ``maximum``; ``why`` is added to that message)."""
    value = _check_real(value, name)
    if value <= 0:
        raise ValueError(f"{name}: expected a positive number (> 0), got {value}")
    return _check_maximum(value, name, maximum, why)


def check_nonnegative(value: object, name: str, *, maximum: float | None = None, why: str = "") -> float:
    """Return ``value`` as a finite float >= 0 (and ≤ ``maximum``; ``why`` is added to that message)."""
    value = _check_real(value, name)
    if value < 0:
        raise ValueError(f"{name}: expected a non-negative number (>= 0), got {value}")
    return _check_maximum(value, name, maximum, why)


# ----------------------------------------------------------------- memory
def available_memory() -> int | None:
    """Bytes of memory available to a new allocation, or None when the system does not say.

    ``MemAvailable`` of ``/proc/meminfo`` (Linux: free memory plus what the kernel
    can reclaim from caches without swapping), else ``os.sysconf`` (available
    physical pages × page size).
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    parts = line.split()
                    scale = 1024 if len(parts) > 2 and parts[2].lower() == "kb" else 1
                    return int(parts[1]) * scale
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None
    return int(pages) * int(size) if pages > 0 and size > 0 else None


def format_bytes(n: float) -> str:
    """``1.5 GiB``-style size (binary prefixes); ``n`` may exceed any real memory (``8.0e+14 B`` … ``EiB``)."""
    try:
        n = float(n)
    except OverflowError:
        n = math.inf
    if not math.isfinite(n):
        return "more than 1e308 B"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024:
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} EiB"


#: Share of the available memory one command may plan to use (re-exported by :mod:`lbgnn_sym.limits`).
MEMORY_FRACTION = 0.5


def check_memory(nbytes: float, name: str, what: str, *, hint: str = "") -> None:
    """Refuse (``ValueError`` naming ``name``) work whose estimated memory ``nbytes`` exceeds the usable share.

    Usable: :data:`MEMORY_FRACTION` of what is available. ``what`` says
    what needs the memory (e.g. ``"the 100000 x 100000 adjacency"``); ``hint`` how to make
    it smaller. Nothing is refused when the available memory is unknown. Estimates are
    upper estimates of the peak, made before anything is allocated.
    """
    avail = available_memory()
    if avail is None or nbytes <= MEMORY_FRACTION * avail:
        return
    msg = (
        f"{name}: {what} needs an estimated {format_bytes(nbytes)} of memory, more than the "
        f"{format_bytes(MEMORY_FRACTION * avail)} usable ({MEMORY_FRACTION:.0%} of the {format_bytes(avail)} "
        "available, MemAvailable)"
    )
    raise ValueError(msg + (f"; {hint}" if hint else ""))
