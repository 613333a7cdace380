"""The local-kernel backend: small SX stages and per-agent network kernels inside one MX graph.

The closed loop's stages (:attr:`sims.model.closed_loop.ClosedLoop.error_stage`,
:attr:`~sims.model.closed_loop.ClosedLoop.output_stage`) are called as SX
Functions on the MX state; the network terms come from the mapped kernels of
:mod:`sims.backends.kernels`, the projection from one mapped SX kernel
(:func:`~sims.backends.kernels.projection_kernel_terms`). Same equations and
state layout as the monolithic backend; agreement to rounding.
"""

from __future__ import annotations

import casadi as ca

from .base import Backend
from .kernels import check_supported, local_network_terms, projection_kernel_terms

__all__ = ["LocalBackend"]


class LocalBackend(Backend):
    """Per-agent local kernels ``map``-ped over the agents, evaluated by CasADi's VM (``rhs="local"``).

    Covers DNN of any depth and GNN/GAT with two hidden layers
    (:func:`~sims.backends.kernels.check_supported`, ``ValueError`` otherwise).
    """

    name = "local"
    symbolic = ca.MX
    parallelization = "serial"

    def _function_name(self, what: str) -> str:
        return f"lbgnn_{what}_local_{self.parallelization}"

    def check_supported(self) -> None:
        check_supported(self.model.net1, self.name)
        check_supported(self.model.net2, self.name)

    def network_terms(self, net, kappa, theta, w):
        return local_network_terms(net, kappa, theta, w, self.parallelization)

    def project(self, theta, aleph, theta_bar: float, margin: float):
        return projection_kernel_terms(theta, aleph, theta_bar, margin)
