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

For k ≥ 2 an *amplifier* design adds points where layer 1's attention multiplies the input
layer's derivative: its logit u = a·g·e_1 reads node i's moving unit 1 (equal on every member,
so β^(1) stays uniform), while a third unit, saturated at +tanh b3 on node i and −tanh b3 on
its neighbours, spreads the members apart; then ∂z^(1)_3 = Cov_β(φ_3, ∂δ) ∝ a·g·∂φ_{i,1} and
layer 1 reads unit 3 with weight α at x*. The σ'' term grows like α²g²a²t⁴ (t the radius of
W^(0)): on the path-6 GAT of width 3 at θ̄ = 50 these points reach about 10⁴ times the
two-pole ones, which shows that the certified bound's high powers of θ̄ are largely real.

The two-pole radii follow the maximiser of t⁴·Π_ℓ t_ℓ on t² + Σ_ℓ t_ℓ² = const (t² about 4/(4 + k) of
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

#: shares of W^(0)'s radius in the amplifier design (against 2 for each of α, g, a and 1 for the output)
AMPLIFIER_SHARES = (4.0, 6.0)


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
        if k >= 2 and net.hidden[0] >= 3 and net.hidden[1] >= 2:
            for first in AMPLIFIER_SHARES:
                theta = _amplifier(net, i, s, min(3.0, 0.3 * theta_bar), first, theta_bar)
                out.append((kappa, project_to_ball(net, theta, theta_bar, ball)))
    return out


def _amplifier(net: Network, i: int, s: float, b3: float, first: float, theta_bar: float) -> np.ndarray:
    """θ (p, N) of the amplifier design (module docstring): layer 1's logit reads node i's moving unit 1.

    Node i: W^(0) as the two-pole design plus a bias b3 on unit 3; W^(1) reads unit 3 into unit 1
    (weight α, bias putting it at x*) and unit 1 into unit 2 (weight g), a^(1) has a on unit 2 of its
    neighbour half (so u = a·g·e_1); later layers pass unit 1 on; the last reads it. Every neighbour
    has unit 1 at x* and unit 3 at −b3 (biases only), so β^(1) is uniform while unit 3 differs.
    With room in the ball, units 3 … 2 + n_s (n_s ≤ d^(0) − 2 spread units, each costing b3²) all do
    so and W^(1) reads each with α/√n_s: the spread ‖e_i‖ grows like √n_s.
    The free radii share what the node ball leaves in proportion to the exponents of the σ'' term
    (first : 2 : 2 : 2 : 2 per later layer : 1), scaled down so that the bias fits.
    """
    k, members = net.depth, net.members[i]
    n_m, y3 = len(members), math.tanh(b3)
    n_s = max(1, min(net.hidden[0] - 2, int(0.25 * theta_bar**2 / (b3 * b3))))
    shares = np.array([first, 2.0, 2.0, 2.0] + [2.0] * (k - 2) + [1.0])
    fixed = 2 * s * s + X_STAR**2 + n_s * b3 * b3
    free = np.sqrt(max(theta_bar**2 - fixed, 0.0) * shares / shares.sum())
    shift = y3 * (n_m - 2) / n_m * math.sqrt(n_s)  # −E_β(Σ_spread φ_k)/√n_s under uniform β

    def norm2(c: float) -> float:
        return fixed + c * c * float(free @ free) + (X_STAR + c * free[1] * shift) ** 2

    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if norm2(mid) <= theta_bar**2 else (lo, mid)
    t0, alpha, g, a, *rest = lo * free
    W = [np.zeros(b.shape) for b in net.blocks if b.kind == "W"]
    att = [np.zeros(b.shape) for b in net.blocks if b.kind == "a"]
    spread = slice(2, 2 + n_s)
    W[0][0, 0], W[0][1, 1], W[0][-1, 0] = t0, s, X_STAR
    W[0][-1, spread] = b3
    att[0][net.hidden[0] + 1] = s
    W[1][spread, 0] = alpha / math.sqrt(n_s)
    W[1][0, 1], W[1][-1, 0] = g, X_STAR + alpha * shift
    att[1][net.hidden[1] + 1] = a
    for layer in range(2, k):
        W[layer][0, 0] = rest[layer - 2]
        W[layer][-1, 0] = -rest[layer - 2] * math.tanh(X_STAR) / n_m  # x_1 = 0 under uniform β
    W[k][0, 0] = rest[-1]
    theta = np.zeros((net.n_params, net.n_nodes))
    theta[:, i] = net.pack(W, att)
    for n in members:
        if n != i:
            Wn = [np.zeros(b.shape) for b in net.blocks if b.kind == "W"]
            Wn[0][-1, 0] = X_STAR
            Wn[0][-1, spread] = -b3
            theta[:, n] = net.pack(Wn, [np.zeros(b.shape) for b in net.blocks if b.kind == "a"])
    return theta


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
