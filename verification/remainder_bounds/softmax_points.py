"""Structured GAT points where ‖∇²_{θ_i}φ_i‖ nearly reaches the input layer's term of rule-softmax (lower estimates).

The largest input-layer term of eq. ``rule-softmax`` is the σ'' term of ∂z/∂a_2 = S W_top ∂a_2:
‖∂x/∂a‖ = ‖W_topᵀ S W_top‖ ≤ t_W²·Var_β κ with Var_β κ ≤ r²/2, and ‖∇²φ‖ ≈ t_out·|σ''(x*)|·(t_W² r²/2)².
A point reaches it when two members of N̄_i carry opposite inputs ±ρ e_1 (ρ ≈ r/√2) with equal
weights and the others are suppressed, the active hidden unit sits at x* = atanh(1/√3) (|tanh''|
largest) and the attention vector is small:

* κ_i = (ρ, ε), κ_n = (−ρ, ε) for one neighbour n, every other κ = 0 (so Σ‖κ‖² = r²);
* W_i^(0): unit 1 reads κ_1 with weight t and has bias x*; unit 2 reads κ_2 with weight s;
  a_i^(0) has α on unit 2 of its neighbour half, so δ_i = δ_n = sαε = L and the other members
  (δ = 0) get weight e^{−L} relative: z_1 = 0, x_1 = x*, Var_β κ ≈ ρ²;
* later layers pass unit 1 on with weight t_ℓ and a bias that puts it at x* or 0, and their
  attention reads unit 2 (saturated near 1 on node i, 0 elsewhere) so that node i gets most
  of the weight; the last layer reads unit 1 with t_k; every other node's weights are 0.

The radii follow the maximiser of t⁴·Π_ℓ t_ℓ on t² + Σ_ℓ t_ℓ² = const (t² about 4/(4 + k) of
it), with four values of (s = α, L) and, for k ≥ 2, two of the later layers' (target, tag): at
most eight points per radius (twelve for k = 1, with three radius shares). Each point is feasible
(projected into the weight set), so its value is a lower bound of the supremum, never an upper bound.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from lbgnn_sym.networks import Network

__all__ = ["two_pole_points"]

#: the pre-activation where |tanh''| is largest (tanh x* = 1/√3)
X_STAR = float(np.arctanh(1.0 / np.sqrt(3.0)))

#: (s = α, logit spread L) of the attention's suppression of the other members
POLE_SETTINGS = ((0.5, 2.0), (1.0, 4.0), (1.5, 2.0), (4.0, 4.0))

#: (pre-activation target of unit 1, attention tag weight) of the layers after the first
LATER_SETTINGS = ((X_STAR, 1.5), (X_STAR, 3.0))

#: offsets of W^(0)'s radius share from 4/(4 + k): (k ≥ 2, k = 1)
_FRACS = ((-0.05,), (-0.1, 0.0, 0.1))


def two_pole_points(net: Network, i: int, z: int, r: float, theta_bar: float, ball: str) -> list:
    """The points of the module docstring for output node i = perturbed node z at ‖κ‖ = r.

    Empty unless the network has attention, k ≥ 1, d_in ≥ 2, d^(0) ≥ 2, |N̄_i| ≥ 2 and z = i.
    Returns a list of (κ (d_in, N), θ (p, N)).
    """
    from verification.remainder import project_to_ball

    members = net.members[i]
    if not net.uses_attention or net.depth < 1 or net.d_in < 2 or net.hidden[0] < 2 or len(members) < 2 or z != i:
        return []
    other = next(m for m in members if m != i)
    k = net.depth
    out = []
    later = [(0.0, 0.0)] if k == 1 else LATER_SETTINGS
    for s, L in POLE_SETTINGS:
        eps = L / (s * s)
        if eps > r / 2:
            continue
        rho = math.sqrt(r * r / 2 - eps * eps)
        kappa = np.zeros((net.d_in, net.n_nodes))
        kappa[:2, i], kappa[:2, other] = (rho, eps), (-rho, eps)
        for frac, (target, tag) in itertools.product(_FRACS[k == 1], later):
            theta = np.zeros((net.n_params, net.n_nodes))
            theta[:, i] = _weights(net, len(members), (s, 4.0 / (4.0 + k) + frac, target, tag), theta_bar, ball)
            out.append((kappa, project_to_ball(net, theta, theta_bar, ball)))
    return out


def _weights(net: Network, n_members: int, setting: tuple, theta_bar: float, ball: str) -> np.ndarray:
    """θ_i of one point: W^(0) (t, s, bias x*), a^(0) = s on unit 2 of the neighbour half, pass-through layers.

    ``setting`` = (s, frac, target, tag): the radius share frac of W^(0), the pre-activation target of
    unit 1 in the later layers, and the weight tag of their attention on the saturated unit 2.
    """
    s, frac, target, tag = setting
    k = net.depth
    if ball == "node":
        room = max(theta_bar**2 - 2 * s * s - X_STAR**2 - 2 * (k - 1) * tag * tag, 0.0)
        t = math.sqrt(frac * room)
        rest = [math.sqrt((1 - frac) * room / k)] * k
    else:
        t = math.sqrt(max(theta_bar**2 - s * s - X_STAR**2, 0.0))
        rest = [theta_bar] * k
    W = [np.zeros(b.shape) for b in net.blocks if b.kind == "W"]
    a = [np.zeros(b.shape) for b in net.blocks if b.kind == "a"]
    W[0][0, 0], W[0][1, 1], W[0][-1, 0] = t, s, X_STAR
    a[0][net.hidden[0] + 1] = s
    y, beta = math.tanh(X_STAR), 1.0 / n_members
    for layer in range(1, k):
        W[layer][0, 0] = rest[layer - 1]
        if tag > 0 and net.hidden[layer] >= 2:
            # unit 2 (saturated near 1 on node i, 0 on the others) tags node i: logit spread ≈ tag²
            W[layer][1, 1] = a[layer][net.hidden[layer] + 1] = tag
            e = math.exp(0.9 * tag * tag)  # unit 2 of node i is ≈ 0.9 or more
            beta = e / (e + n_members - 1)
        W[layer][-1, 0] = target - rest[layer - 1] * y * beta  # x_1 = target
        y, beta = math.tanh(target), 1.0 / n_members
    W[k][0, 0] = rest[-1]
    return net.pack(W, a)
