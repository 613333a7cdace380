"""The local-kernel closed-loop right-hand side, timed by :mod:`benchmarks.rhs`.

The formulation (small SX glue + per-agent local network kernels mapped in
one MX Function) moved to :mod:`sims.fast_rhs`, where the simulator uses it
for ``SimConfig(rhs="local")`` / ``rhs="local-compiled"``; this module
re-exports :func:`local_rhs_function` under its benchmark name.
"""

from __future__ import annotations

from sims.fast_rhs import local_rhs_function

__all__ = ["local_rhs_function"]
