"""Prototype of a fast closed-loop right-hand side: small SX glue + per-agent local network kernels in MX.

Same equations and state layout as ``sims.closed_loop.ClosedLoop.expressions``
(observer, controller, update laws with projection; labels ``observer``,
``controller``, ``update-law-1``/``aleph-1-i``, ``update-law-2``/``aleph-2-i``,
``proj``), rearranged as

    pre(small state)  -> Q̂0 (Φ1's input), s1, R (Φ2's masked input), r2        SX Function
    terms_y(κ, θ_y, w) -> φ̂_y, correction_y, gradient_y  (y = 1, 2)            mapped local kernels
    post(small state, φ̂, corrections) -> q̇, q̈, q̂̇0, q̂̈0, q̇0, q̈0               SX Function
    ℵ_y = γ_y(−k θ_y (L_G + I) ± gradient_y);  θ̂̇_y = Proj(θ_y, ℵ_y)            MX product + mapped SX kernel

inside one MX Function ``rhs(x) -> ode``, which can be compiled as a whole by
:func:`lbgnn_sym.compiled.compile_function` (its C code holds one kernel per
network, not N copies). It is checked against ``ClosedLoop.rhs_function`` at
random states before it is timed. This lives in ``benchmarks/`` as a measured
proposal; the simulator owns the production right-hand side.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .local_kernel import local_network_terms

__all__ = ["local_rhs_function"]


def local_rhs_function(loop, parallelization: str = "serial") -> ca.Function:
    """MX ``rhs(x[size]) -> ode[size]`` equal to ``loop.rhs_function`` (a :class:`sims.closed_loop.ClosedLoop`)."""
    from sims import control
    from sims.dynamics import CASADI, interaction_symbolic, target_drift_terms

    c, g, A = loop.config, loop.config.gains, loop.adjacency
    L, N = loop.layout, c.n_agents
    n_small = L.theta1.start
    p1, p2 = L.p1, L.p2

    xs = ca.SX.sym("xs", n_small)
    cols = lambda sl: ca.reshape(xs[sl], 3, N)  # noqa: E731
    q, qd, qhat0, qhat0d = cols(L.q), cols(L.qd), cols(L.qhat0), cols(L.qhat0d)
    q0, q0d = xs[L.q0], xs[L.q0d]
    s1 = control.observer_feedback(qhat0, qhat0d, q0, q0d, A, loop.b, g.alpha1)
    r2 = control.regulation_error(q, qd, qhat0, qhat0d, g.alpha2)
    pre = ca.Function("lbgnn_pre", [xs], [ca.vertcat(qhat0, qhat0d), s1, loop.controller_input(q, qd), r2])

    phi1, corr1 = ca.SX.sym("phi1", 3, N), ca.SX.sym("corr1", 3, N)
    phi2, corr2 = ca.SX.sym("phi2", 3, N), ca.SX.sym("corr2", 3, N)
    qhat0dd = control.observer_acceleration(phi1, corr1, s1, g.k1)
    u = control.control_input(qhat0dd, phi2, corr2, r2, g.k2)
    h = ca.horzcat(*interaction_symbolic(q, qd, A, c.interaction))
    q0dd = ca.vertcat(*target_drift_terms(q0[0], q0[1], q0[2], q0d[0], q0d[1], q0d[2], ops=CASADI))
    small_ode = ca.vertcat(ca.vec(qd), ca.vec(h + u), ca.vec(qhat0d), ca.vec(qhat0dd), q0d, q0dd)
    post = ca.Function("lbgnn_post", [xs, phi1, corr1, phi2, corr2], [small_ode])

    def projector(p):  # eq. proj for one agent: (θ_i, ℵ_i) -> Proj(θ_i, ℵ_i), mapped over the agents
        th, y = ca.SX.sym("th", p), ca.SX.sym("y", p)
        return ca.Function(f"lbgnn_proj_{p}", [th, y], [control.projection(th, y, c.theta_bar, c.projection_margin)[0]])

    # consensus_leak(θ, A) column i = Σ_{j∈N_i}(θ_i − θ_j) + θ_i, i.e. θ (L_G + I)
    leak = ca.sparsify(ca.DM(np.diag(A.sum(axis=1)) - A + np.eye(N)))

    x = ca.MX.sym("x", L.size)
    xsm = x[:n_small]
    th1 = ca.reshape(x[L.theta1], p1, N)
    th2 = ca.reshape(x[L.theta2], p2, N)
    kappa1, s1m, R, r2m = pre(xsm)
    ph1, co1, gr1 = local_network_terms(loop.net1, kappa1, th1, s1m, parallelization)
    ph2, co2, gr2 = local_network_terms(loop.net2, R, th2, r2m, parallelization)
    al1 = g.gamma1 * (-g.k3 * ca.mtimes(th1, leak) + gr1)  # eq. aleph-1-i
    al2 = g.gamma2 * (-g.k4 * ca.mtimes(th2, leak) - gr2)  # eq. aleph-2-i
    th1d = projector(p1).map(N)(th1, al1)
    th2d = projector(p2).map(N)(th2, al2)
    out = ca.vertcat(post(xsm, ph1, co1, ph2, co2), ca.vec(th1d), ca.vec(th2d))
    return ca.Function(f"lbgnn_rhs_local_{parallelization}", [x], [out], ["x"], ["ode"])
