"""The reference backend: the whole vector field as one SX graph, evaluated by CasADi's VM.

Network terms from :func:`sims.model.control.network_terms` (``casadi.jtimes``
on each network's SX graph: no dense Jacobian is formed); the projection on
the full ``p x N`` matrices. Needs no compiler; its build time grows faster
than the number of weights (every agent's terms are separate SX subgraphs).
"""

from __future__ import annotations

import casadi as ca

from sims.model import control

from .base import Backend

__all__ = ["MonolithicBackend"]


class MonolithicBackend(Backend):
    """One SX Function for the whole closed loop (``rhs="monolithic"``)."""

    name = "monolithic"
    symbolic = ca.SX

    def network_terms(self, net, kappa, theta, w):
        return control.network_terms(net, kappa, theta, w)
