"""Observer, controller, update laws and projection of the paper (Section IV).

Every function works on per-agent columns and accepts CasADi SX or MX
expressions (the closed loop in :mod:`sims.model.closed_loop` is wired from
them for every backend); the feedback terms and the projection also accept
numpy arrays. Notation
(3 = n, N agents, p weights per agent):

* ``A`` adjacency (N x N), ``b`` pinning (N,), both numeric;
* columns ``X[:, i]`` of ``3 x N`` matrices are per-agent vectors;
* θ is ``p x N`` (column i = θ̂_i, see docs/conventions.md).

Equations implemented (labels of ``lbgnn-paper.tex``):

* q̃_i = q0 − q̂0,i (``state-est-error``), ê_i = q̂0,i − q_i (``state-est-reg-error``);
* the implementable form of r1,i used by the observer and Φ1's update law,
  s1,i = b_i q̃̇_i + Σ_{j∈N_i}(q̂̇0,j − q̂̇0,i) + α1 Σ_{j∈N_i}(q̂0,j − q̂0,i) + α1 b_i q̃_i
  (:func:`observer_feedback`; it equals (ℋ r1)_i with ℋ = (L_G + B) ⊗ I_n, the
  term of eqs. ``state-est-error-ensemble`` and ``aleph-ensemble-1``);
* r2,i = ê̇_i + α2 ê_i (``aux-state-est-reg-error``, :func:`regulation_error`);
* observer ``observer``: q̂̈0,i = φ̂1,i + Σ_{j∈N_i^{k−1}} ∇_{θ̂1,j}φ̂1,i (θ̂1,i − θ̂1,j) + k1 s1,i.
  The paper prints (θ̂_i − θ̂_j) without the subscript 1: a typo, the
  weights are those of Φ1;
* controller ``controller``: u_i = q̂̈0,i − φ̂2,i − Σ_{j∈N_i^{k−1}} ∇_{θ̂2,j}φ̂2,i (θ̂2,i − θ̂2,j) + k2 r2,i;
* update laws ``update-law-1``/``aleph-1-i`` and ``update-law-2``/``aleph-2-i``
  with Γ = γ I (:func:`aleph1`, :func:`aleph2`, :func:`projection`).

The Jacobian terms never form ∇_θφ: with J_{ij} = ∇_{θ_j}φ_i,

    Σ_{j} J_{ij}(θ_i − θ_j) = (Σ_j J_{ij}) θ_i − Σ_j J_{ij} θ_j      (j = i cancels)

is one "summed" Jacobian-vector product per agent (direction θ_i for every
θ_j) minus one ordinary JVP with direction θ, and the update laws need the
summed vector-Jacobian product Σ_j J_{ij}ᵀ w_i (one reverse sweep of φ_i per
agent). All three come from ``casadi.jtimes`` on the network's SX graph
(:func:`network_terms`), as in :meth:`lbgnn_sym.networks.Network.summed_jvp_function`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from lbgnn_sym.paper.dynamics import CASADI, NUMPY, Ops

__all__ = [
    "network_terms",
    "observer_feedback",
    "regulation_error",
    "observer_acceleration",
    "control_input",
    "consensus_leak",
    "aleph1",
    "aleph2",
    "projection",
    "projection_boundary",
]


def network_terms(net, kappa, theta, w):
    """Φ̂, the observer/controller Jacobian correction and the update-law product.

    Parameters
    ----------
    net : lbgnn_sym.networks.Network
    kappa : SX, ``d_in x N``   node inputs (Q̂0,i for Φ1, R_i for Φ2)
    theta : SX, ``p x N``      weights θ̂ (symbols, not expressions of other symbols)
    w : SX, ``d_out x N``      the error each agent multiplies ∇φᵀ with (s1,i or r2,i)

    Returns
    -------
    phi : SX ``d_out x N``, column i = φ̂_i
    correction : SX ``d_out x N``, column i = Σ_{j∈N_i^{k−1}} ∇_{θ̂_j}φ̂_i (θ̂_i − θ̂_j)
    gradient : SX ``p x N``, column i = Σ_{j∈N̄_i^{k−1}} ∇_{θ̂_j}φ̂_iᵀ w_i
    """
    N, p = net.n_nodes, net.n_params
    phi = net.expression(kappa, theta)
    vec_theta = ca.vec(theta)
    plain = ca.jtimes(ca.vec(phi), vec_theta, vec_theta)  # Σ_j J_ij θ_j, stacked
    plain = ca.reshape(plain, net.d_out, N)
    corr_cols, grad_cols = [], []
    for i in range(N):
        summed = ca.jtimes(phi[:, i], vec_theta, ca.repmat(theta[:, i], N, 1))  # (Σ_j J_ij) θ_i
        corr_cols.append(summed - plain[:, i])
        g = ca.reshape(ca.jtimes(phi[:, i], vec_theta, w[:, i], True), p, N)  # [J_ijᵀ w_i]_j
        grad_cols.append(ca.sum2(g))
    return phi, ca.horzcat(*corr_cols), ca.horzcat(*grad_cols)


def _neighbour_sum(X, adjacency, i):
    """Σ_{j∈N_i} (X_j − X_i) for the columns of X (numpy or CasADi)."""
    acc = 0
    for j in np.flatnonzero(adjacency[i]):
        acc = acc + (X[:, j] - X[:, i])
    return acc


def observer_feedback(qhat0, qhat0d, q0, q0d, adjacency, b, alpha1):
    """s1 (``3 x N``): the bracket multiplied by k1 in eq. ``observer`` (and by ∇φ̂1ᵀ in ``aleph-1-i``).

    s1,i = b_i q̃̇_i + Σ_{j∈N_i}(q̂̇0,j − q̂̇0,i) + α1 Σ_{j∈N_i}(q̂0,j − q̂0,i) + α1 b_i q̃_i,
    q̃_i = q0 − q̂0,i. Inputs: ``qhat0``, ``qhat0d`` 3 x N; ``q0``, ``q0d`` 3 x 1 (m, m/s).
    Only pinned agents (b_i = 1) use the target's relative state (Assumption ``binary``).
    """
    cols = []
    for i in range(adjacency.shape[0]):
        col = _neighbour_sum(qhat0d, adjacency, i) + alpha1 * _neighbour_sum(qhat0, adjacency, i)
        if b[i]:
            col = col + b[i] * ((q0d - qhat0d[:, i]) + alpha1 * (q0 - qhat0[:, i]))
        cols.append(col)
    return _hcat(cols, qhat0)


def regulation_error(q, qd, qhat0, qhat0d, alpha2):
    """r2 = ê̇ + α2 ê with ê = q̂0 − q (eqs. ``state-est-reg-error``, ``aux-state-est-reg-error``), 3 x N."""
    return (qhat0d - qd) + alpha2 * (qhat0 - q)


def observer_acceleration(phi1, correction1, s1, k1):
    """q̂̈0 (``3 x N``), eq. ``observer``: φ̂1 + Σ_j ∇_{θ̂1,j}φ̂1 (θ̂1,i − θ̂1,j) + k1 s1."""
    return phi1 + correction1 + k1 * s1


def control_input(qhat0dd, phi2, correction2, r2, k2):
    """u (``3 x N``), eq. ``controller``: q̂̈0 − φ̂2 − Σ_j ∇_{θ̂2,j}φ̂2 (θ̂2,i − θ̂2,j) + k2 r2."""
    return qhat0dd - phi2 - correction2 + k2 * r2


def consensus_leak(theta, adjacency):
    """Column i: Σ_{j∈N_i}(θ̂_i − θ̂_j) + θ̂_i (the bracket multiplied by −k3 / −k4), p x N.

    That is θ̂ (L_G + I). For CasADi MX (matrix graphs) it is written as that
    one sparse product; for SX and numpy column by column.
    """
    if isinstance(theta, ca.MX):
        A = np.asarray(adjacency, dtype=float)
        leak = ca.sparsify(ca.DM(np.diag(A.sum(axis=1)) - A + np.eye(A.shape[0])))
        return ca.mtimes(theta, leak)
    cols = [-_neighbour_sum(theta, adjacency, i) + theta[:, i] for i in range(adjacency.shape[0])]
    return _hcat(cols, theta)


def aleph1(theta1, gradient1, adjacency, gamma1, k3):
    """ℵ1 (``p x N``), eq. ``aleph-1-i`` with Γ1 = γ1 I:
    γ1 (−k3 (Σ_{j∈N_i}(θ̂1,i − θ̂1,j) + θ̂1,i) + Σ_j ∇_{θ̂1,j}φ̂1,iᵀ s1,i).
    ``gradient1`` is the ``gradient`` of :func:`network_terms` with w = s1."""
    return gamma1 * (-k3 * consensus_leak(theta1, adjacency) + gradient1)


def aleph2(theta2, gradient2, adjacency, gamma2, k4):
    """ℵ2 (``p x N``), eq. ``aleph-2-i`` with Γ2 = γ2 I:
    γ2 (−k4 (Σ_{j∈N_i}(θ̂2,i − θ̂2,j) + θ̂2,i) − Σ_j ∇_{θ̂2,j}φ̂2,iᵀ r2,i).
    ``gradient2`` is the ``gradient`` of :func:`network_terms` with w = r2."""
    return gamma2 * (-k4 * consensus_leak(theta2, adjacency) - gradient2)


def projection_boundary(theta_norm_sq, theta_bar, margin):
    """The convex function f(θ) = ((1+ε)‖θ‖² − θ̄²)/(ε θ̄²) of the Lavretsky–Gibson projection.

    f ≤ 0 on the inner ball ‖θ‖ ≤ θ̄/√(1+ε), f = 1 on the sphere ‖θ‖ = θ̄.
    """
    return ((1 + margin) * theta_norm_sq - theta_bar**2) / (margin * theta_bar**2)


def projection(theta, y, theta_bar, margin, ops: Ops | None = None):
    """Smooth projection of the update direction y onto the ball ‖θ‖ ≤ θ̄ (eq. ``proj``), per column.

    The paper cites Krstić et al. (Appendix E) but gives neither the convex
    function 𝒫 nor θ̄. We use the Lavretsky–Gibson form with
    f(θ) = ((1+ε)‖θ‖² − θ̄²)/(ε θ̄²) (:func:`projection_boundary`), ∇f ∝ θ:

        Proj(θ, y) = y − θ θᵀ y / ‖θ‖² · f(θ)   if f(θ) > 0 and θᵀy > 0,
                   = y                           otherwise.

    With Γ = γ I the paper's Γ∇𝒫∇𝒫ᵀ/(∇𝒫ᵀΓ∇𝒫) is ∇f∇fᵀ/‖∇f‖² = θθᵀ/‖θ‖², and
    for ‖θ‖ ≤ θ̄ (f ≤ 1) this is the paper's min{1, 𝒫/c} form; outside the
    ball (which exact solutions never reach) f > 1 pulls θ back. The map is
    continuous and locally Lipschitz (the correction vanishes where either
    switching condition becomes an equality), written without branches as
    θ · max(f, 0) · max(θᵀy, 0) / max(‖θ‖², θ̄²/(1+ε)), which equals the above
    since f > 0 implies ‖θ‖² > θ̄²/(1+ε). Invariant: ‖θ(0)‖ ≤ θ̄ ⇒ ‖θ(t)‖ ≤ θ̄
    (θᵀ Proj(θ, y) = θᵀy (1 − f) ≤ 0 on the sphere).

    Parameters
    ----------
    theta, y : ``p x N`` (CasADi SX or numpy), columns per agent
    theta_bar : float > 0, θ̄;  margin : float > 0, ε

    Returns
    -------
    (projected, active): ``p x N`` and ``1 x N`` (1.0 where the correction is
    switched on, i.e. f(θ_i) > 0 and θ_iᵀ y_i > 0; else 0.0).
    """
    symbolic = isinstance(theta, (ca.SX, ca.MX)) or isinstance(y, (ca.SX, ca.MX))
    ops = ops or (CASADI if symbolic else NUMPY)
    if symbolic:
        norm_sq = ca.sum1(theta * theta)
        inner = ca.sum1(theta * y)
    else:
        theta, y = np.asarray(theta, dtype=float), np.asarray(y, dtype=float)
        norm_sq = np.sum(theta * theta, axis=0, keepdims=True)
        inner = np.sum(theta * y, axis=0, keepdims=True)
    f = projection_boundary(norm_sq, theta_bar, margin)
    scale = ops.fmax(f, 0) * ops.fmax(inner, 0) / ops.fmax(norm_sq, theta_bar**2 / (1 + margin))
    if symbolic:
        # θ diag(scale), not θ ∘ repmat(scale): MX builds repmat(·, p, 1) as p copies, so its graph grows with p
        projected = y - (theta * scale if scale.shape == (1, 1) else ca.mtimes(theta, ca.diag(scale)))
        active = (f > 0) * (inner > 0)
    else:
        projected = y - theta * scale
        active = ((f > 0) & (inner > 0)).astype(float)
    return projected, active


def _hcat(cols, like):
    if isinstance(like, (ca.SX, ca.MX, ca.DM)):
        return ca.horzcat(*cols)
    return np.stack([np.asarray(c, dtype=float).reshape(-1) for c in cols], axis=1)
