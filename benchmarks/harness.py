"""Timing, memory and machine description for the benchmark suite.

Timings are medians of repeated calls after one warm-up call (the first call of
a CasADi Function allocates its work vectors; the first call of a jitted JAX
function traces and compiles it, which is reported separately as its build).
Inputs are converted once beforehand (casadi.DM, jax arrays) so the medians
measure evaluation, not numpy conversion. Other processes may share the cores:
medians, not minima or means, are reported, and ratios taken within one run
are the meaningful figures.
"""

from __future__ import annotations

import os
import platform
import resource
import statistics
import time
import tracemalloc
from contextlib import contextmanager
from numbers import Integral, Real

__all__ = [
    "median_time",
    "machine",
    "peak_rss_mib",
    "measure_build",
    "relative_error",
    "check_count",
    "check_positive",
    "as_vector",
    "TOLERANCE",
]

#: Largest :func:`relative_error` against the reference with which a formulation is still timed.
TOLERANCE = 1e-10


def relative_error(got, ref) -> float:
    """max|got − ref| / max(1, max|ref|) over all entries; NaN when either side has a non-finite entry.

    NaN never passes a ``<= TOLERANCE`` check (a comparison with NaN is false).
    """
    import numpy as np

    got, ref = np.asarray(got, dtype=float).reshape(-1), np.asarray(ref, dtype=float).reshape(-1)
    if not (np.all(np.isfinite(got)) and np.all(np.isfinite(ref))):
        return float("nan")
    return float(np.max(np.abs(got - ref)) / max(1.0, float(np.max(np.abs(ref)))))


def check_count(value, name: str, *, minimum: int = 0) -> int:
    """``value`` as an ``int`` ≥ ``minimum``; ``ValueError`` naming ``name`` for bools, non-integers, smaller values."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value}")
    return int(value)


def check_positive(value, name: str) -> float:
    """``value`` as a finite ``float`` > 0; ``ValueError`` naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name}: expected a real number, got {value!r}")
    value = float(value)
    if not (0.0 < value < float("inf")):
        raise ValueError(f"{name}: expected a finite positive number (> 0), got {value}")
    return value


def as_vector(value, name: str, size: int):
    """``value`` as a float64 vector of exactly ``size`` entries (no broadcasting); ``ValueError`` naming ``name``."""
    import numpy as np

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real numeric array, got {type(value).__name__}") from exc
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
    return arr


def median_time(call, *, budget_s: float = 0.5, min_calls: int = 5, max_calls: int = 2000) -> dict:
    """Median wall time of ``call()`` (s) over as many calls as fit in ``budget_s`` (at least ``min_calls``).

    Returns ``{"median_s", "calls", "evals_per_s", "iqr_s"}``.
    """
    call()  # warm-up
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < max_calls and (len(times) < min_calls or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    q = statistics.quantiles(times, n=4) if len(times) >= 4 else [med, med, med]
    return {
        "median_s": med,
        "calls": len(times),
        "evals_per_s": 1.0 / med if med > 0 else float("inf"),
        "iqr_s": q[2] - q[0],
    }


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far (MiB; Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextmanager
def measure_build(record: dict, key: str = "build"):
    """Time a block and record its wall time and the Python-heap peak (tracemalloc) in ``record``.

    ``record[key + "_s"]``, ``record[key + "_py_peak_mib"]`` and the process's
    peak RSS after the block ``record["peak_rss_mib"]`` (CasADi's C++ memory
    shows only in the RSS, which is a high-water mark over the whole run).
    """
    tracing = tracemalloc.is_tracing()
    if not tracing:
        tracemalloc.start()
    tracemalloc.reset_peak()
    t0 = time.perf_counter()
    try:
        yield record
    finally:
        record[f"{key}_s"] = time.perf_counter() - t0
        record[f"{key}_py_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        if not tracing:
            tracemalloc.stop()
        record["peak_rss_mib"] = peak_rss_mib()


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    """Platform, CPU model, core count and library versions."""
    import casadi
    import numpy

    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # casadi's stubs omit __version__
        "numpy": numpy.__version__,
    }
    try:  # the installed version, without the seconds an import of jax takes
        from importlib.metadata import version

        info["jax"] = version("jax")
    except Exception:
        info["jax"] = None
    return info
