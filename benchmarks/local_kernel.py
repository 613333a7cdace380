"""Per-agent local network kernels for the closed loop (k = 2): now library code in :mod:`sims.backends.kernels`.

This module keeps the benchmark's names: :func:`ego_members`,
:func:`local_network_terms` and :func:`local_terms_function` are re-exported
from :mod:`sims.backends.kernels` (see its docstring for the formulation), and
:func:`reference_terms_function` is the monolithic SX reference the benchmark
times them against.
"""

from __future__ import annotations

import casadi as ca

from sims.backends.kernels import ego_members, local_network_terms, local_terms_function

__all__ = ["ego_members", "local_network_terms", "local_terms_function", "reference_terms_function"]


def reference_terms_function(net) -> ca.Function:
    """The monolithic SX ``sims.model.control.network_terms`` as a Function (the reference)."""
    from sims.model.control import network_terms

    kappa = ca.SX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.SX.sym("theta", net.n_params, net.n_nodes)
    w = ca.SX.sym("w", net.d_out, net.n_nodes)
    out = network_terms(net, kappa, theta, w)
    return ca.Function(
        f"{net.arch}_terms_sx", [kappa, theta, w], list(out), ["kappa", "theta", "w"], ["phi", "corr", "grad"]
    )
