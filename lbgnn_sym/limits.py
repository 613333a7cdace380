"""Bounds on the size of a command's work, checked from its arguments before anything is allocated.

Every command estimates, from its arguments alone, the memory and the time its work
needs, and refuses (``ValueError`` naming the argument and stating the estimate, which
``lbgnn`` reports as bad input, exit 2) what cannot fit:

* memory: an estimate above :data:`MEMORY_FRACTION` of the memory available to a new
  allocation (:func:`lbgnn_sym.validation.available_memory`: ``MemAvailable`` of
  ``/proc/meminfo``, else ``os.sysconf``) is refused by
  :func:`lbgnn_sym.validation.check_memory`; the rest is left to the interpreter, the
  other processes and the estimate's error;
* time: an estimate above :func:`time_bound` seconds (:data:`TIME_BOUND_S`, or the
  environment variable ``LBGNN_TIME_BOUND_S``) is refused by :func:`check_time`; the
  per-unit costs are measured on the reference machine and kept next to each check;
* counts that no estimate can reach without overflowing (a horizon of 1e308 s, 10^20
  graphs) are refused first, by the hard caps below;
* output paths (:func:`check_output_path`): no deeper than :data:`MAX_PATH_PARTS`
  folders and no longer than the operating system allows, checked before any folder is
  created.
"""

from __future__ import annotations

import math
import os

from .validation import MEMORY_FRACTION, check_int  # the memory share lives with check_memory

__all__ = [
    "MEMORY_FRACTION",
    "TIME_BOUND_S",
    "MAX_OUTPUT_SAMPLES",
    "MAX_COUNT",
    "MAX_PATH_PARTS",
    "MAX_PATH_BYTES",
    "MAX_NAME_BYTES",
    "time_bound",
    "check_time",
    "check_count",
    "check_output_path",
    "format_seconds",
]

#: Longest estimated run time (s) a command accepts unless ``LBGNN_TIME_BOUND_S`` says otherwise.
TIME_BOUND_S = 6 * 3600.0
#: Most output samples (t_final / dt_out + 1) of one run: 10^4 s on the paper's 0.01 s grid.
MAX_OUTPUT_SAMPLES = 1_000_000
#: Largest count (cases, samples, agents, …) accepted anywhere: below 2^53, so it converts to a float exactly.
MAX_COUNT = 2**53
#: Most folders in an output path (below the interpreter's recursion limit, which path creation uses).
MAX_PATH_PARTS = 256
#: Longest output path in bytes (Linux ``PATH_MAX``).
MAX_PATH_BYTES = 4096
#: Longest folder or file name in bytes (``NAME_MAX``).
MAX_NAME_BYTES = 255


def time_bound() -> float:
    """The longest estimated run time (s) accepted: ``$LBGNN_TIME_BOUND_S`` when it is a positive number, else
    :data:`TIME_BOUND_S`."""
    text = os.environ.get("LBGNN_TIME_BOUND_S", "")
    try:
        value = float(text)
    except ValueError:
        return TIME_BOUND_S
    return value if math.isfinite(value) and value > 0 else TIME_BOUND_S


def format_seconds(seconds: float) -> str:
    """``42 s``, ``3.5 h`` or ``1.2e+09 years``-style duration."""
    if not math.isfinite(seconds):
        return "forever"
    for unit, size in (("years", 365.25 * 86400), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            value = seconds / size
            return f"{value:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_time(seconds: float, name: str, what: str, *, hint: str = "") -> None:
    """Refuse (``ValueError`` naming ``name``) work whose estimated run time ``seconds`` exceeds :func:`time_bound`."""
    bound = time_bound()
    if seconds <= bound:
        return
    msg = (
        f"{name}: {what} would take an estimated {format_seconds(seconds)}, more than the bound of "
        f"{format_seconds(bound)} (LBGNN_TIME_BOUND_S)"
    )
    raise ValueError(msg + (f"; {hint}" if hint else ""))


def check_count(value: object, name: str, *, minimum: int = 1, maximum: int = MAX_COUNT) -> int:
    """``value`` as an int in ``minimum`` … ``maximum`` (at most :data:`MAX_COUNT`); ValueError naming ``name``."""
    return check_int(value, name, minimum=minimum, maximum=maximum)


def check_output_path(path: object, name: str = "out") -> str:
    """``path`` as a string after checking it can name a folder: non-empty, no NUL, bounded length and depth.

    Nothing is created. ``ValueError`` naming ``name`` when the path is empty, holds a NUL
    character or a character the file system cannot encode, is longer than
    :data:`MAX_PATH_BYTES` bytes, has a part longer than :data:`MAX_NAME_BYTES` bytes or more
    than :data:`MAX_PATH_PARTS` parts.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"{name}: expected a folder path, got {path!r}")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{name}: expected a folder path, got {text!r}")
    if "\x00" in text:
        raise ValueError(f"{name}: a path cannot contain a NUL character, got {text[:80]!r}")
    try:
        raw = os.fsencode(text)
    except UnicodeError as exc:
        raise ValueError(f"{name}: the path {text[:80]!r} cannot be encoded for the file system") from exc
    if len(raw) > MAX_PATH_BYTES:
        raise ValueError(f"{name}: the path is {len(raw)} bytes long, more than {MAX_PATH_BYTES}")
    parts = [p for p in raw.split(b"/") if p]
    if len(parts) > MAX_PATH_PARTS:
        raise ValueError(f"{name}: the path has {len(parts)} folders, more than {MAX_PATH_PARTS}")
    long = next((p for p in parts if len(p) > MAX_NAME_BYTES), None)
    if long is not None:
        raise ValueError(f"{name}: a part of the path is {len(long)} bytes long, more than {MAX_NAME_BYTES}")
    return text
