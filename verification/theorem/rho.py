"""A certified ρ for Theorem 1: the remainder terms of V̇ bounded by ρ(‖ζ‖)‖ζ‖².

The proof of Theorem ``thm:stability-result`` needs a strictly increasing ρ with

    |r1ᵀ ℋ χ1| + |r2ᵀ χ2| ≤ ρ(‖ζ‖) ‖ζ‖²     for every ζ in the domain 𝒟,

(eqs. ``chi-lagrange-1``, ``chi-lagrange-2``, ``r1-chi-bound``, ``r2-chi-bound``,
``lyap-dot-lambda-3``), where χ_y = Φ_y(θ_y*) − Φ_y(θ̂_y) − ∇_θΦ_y(θ̂_y) θ̃_y is the
first Lagrange remainder of the whole network y ∈ {1, 2} (eqs. ``taylor-approx``,
``second-taylor-approx``). This module builds one from certified upper bounds,
in four steps (``docs/theorem.md`` gives the derivation):

1. **Joint Hessian bound.** M_y(r) ≥ sup ‖∇²_θ φ_{y,i}(κ, θ)‖₂ over every node i,
   every ensemble input ‖κ‖_F ≤ r and every weight vector whose blocks have norm
   ≤ θ̄ (a superset of the projection set ‖θ_j‖ ≤ θ̄), differentiating all nodes'
   weights together (:func:`~verification.remainder_bounds.analytic.propagate` with
   every node in ``z``). The paper splits χ into per-node remainders Σ_j T_{y,j}
   bounded one block at a time (Lemmas ``lagrange-remainder-gnn``/``-gat``); that
   split drops the cross terms θ̃_jᵀ∇²_{θ_j θ_m}φ θ̃_m, so it is not used here.
2. **Remainder of the ensemble.** With the integral form of Taylor's theorem on the
   segment between θ̂ and θ* (inside the convex weight set),
   ‖χ_{y,i}‖ ≤ ½ M_y ‖θ̃_{y,dep(i)}‖², and ‖χ_y‖ ≤ ½ M_y c_y ‖θ̃_y‖², where dep(i)
   are the nodes whose weights φ_i depends on and c_y = √(max_j #{i : j ∈ dep(i)})
   (Σ_i x_i² ≤ max_i x_i · Σ_i x_i with x_i = ‖θ̃_{dep(i)}‖² ≤ ‖θ̃‖²).
3. **Budget.** With a1 = ‖r1‖, b1 = ‖θ̃1‖, a2 = ‖r2‖, b2 = ‖θ̃2‖ and Σ a² + b² ≤ s²,
   λ̄_ℋ a1 (½M1c1) b1² + a2 (½M2c2) b2² ≤ max(λ̄_ℋ M1 c1, M2 c2) s³ / (3√3)
   (the maximum of a b² on a² + b² = s² is 2s³/(3√3); the sum of two such terms
   with a shared budget is at most the larger coefficient's). No ε4 is needed.
4. **Inputs.** The networks' ensemble inputs are bounded through ζ (Assumption
   ``target-bound``): ‖Q̂0‖_F ≤ √N Q̄ + σ1(α1) s and ‖R‖_F ≤ √d̄ (√N Q̄ + σ2(α1, α2) s),
   Q̄ = √(q̄0² + q̄̇0²), σ1 = σ_max([[1, 0], [−α1, 1]]) (Q̂0,i = Q0 − (q̃_i, r1,i − α1 q̃_i)),
   σ2 = σ_max([[1, 1, 0, 0], [α1, α2, −1, −1]]) (Q_i = Q0 − (q̃_i + ê_i, r1,i − α1 q̃_i + r2,i − α2 ê_i)),
   d̄ = the largest closed-neighbourhood size (how many R_i contain one Q_m).

So ρ(s) = s·max(λ̄_ℋ c1 M1(√N Q̄ + σ1 s), c2 M2(√d̄ (√N Q̄ + σ2 s)))/(3√3), a polynomial
with non-negative coefficients and ρ(0) = 0; every coefficient is rounded upward.

**What it does not cover.** The observer and controller use node i's own error θ̃_i
with the summed Jacobian Σ_j ∇_{θ̂_j}φ̂_i (eqs. ``observer-sub``, ``controller-sub``), so
the χ of the closed loop is the remainder above *plus* G_{y,i} = Σ_j ∇_{θ̂_j}φ̂_{y,i}
(θ*_j − θ*_i), a term of order one unless the ideal weights agree across each
neighbourhood. G vanishes when every φ_i depends on θ_i alone (one hidden layer, or
the DNN): :attr:`TheoremRho.complete`. Otherwise this ρ is only a part of what the
proof needs (the paper's ε4-terms are there for G), and the part only grows when G is
added, so a proof that 𝒮 is empty with this ρ stays a proof.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lbgnn_sym.intervals import up
from lbgnn_sym.networks import Network
from lbgnn_sym.validation import check_nonnegative, check_positive
from verification.remainder_bounds.algebra import POLY_TERMS, Numeric, Poly
from verification.remainder_bounds.analytic import activation_bounds, ball_inputs, propagate

from .gains import Rho

__all__ = [
    "JointHessianBound",
    "joint_hessian_bound",
    "input_gains",
    "compose_affine",
    "TheoremRho",
    "theorem_rho",
]

_U = np.finfo(float).eps / 2


@dataclass(frozen=True)
class JointHessianBound:
    """M(r) = Σ_j c_j r^j ≥ max_i sup ‖∇²_θ φ_i‖₂ over ‖κ‖_F ≤ r and block norms ≤ θ̄.

    ``coefficients`` (c_0, …, c_D); ``reach`` = max_j #{i : φ_i depends on θ_j}, and
    ``dependency`` = √reach, c of step 2 (the factor from per-node remainders to the
    ensemble's); ``status`` "upper_bound" or "inconclusive" with ``reason``.
    """

    coefficients: tuple[float, ...]
    reach: int
    theta_bar: float
    status: str
    reason: str = ""

    @property
    def dependency(self) -> float:
        if self.reach <= 0:
            return math.nan
        root = math.isqrt(self.reach)
        return float(root) if root * root == self.reach else float(up(math.sqrt(self.reach)))

    def __call__(self, r: float) -> float:
        return float(sum(c * r**j for j, c in enumerate(self.coefficients)))


def _reach(net: Network, act, theta_bar: float) -> int:
    """max_j #{i : φ_i depends on θ_j}, from which gradient bounds are nonzero."""
    A = Numeric()
    inputs = ball_inputs(A, net, np.array([1.0]))
    tz = np.full((len(net.blocks), 1, 1), float(theta_bar))
    counts = np.zeros(net.n_nodes)
    for i in range(net.n_nodes):
        for j in range(net.n_nodes):
            g = propagate(A, net, i, j, act, tz, theta_bar, inputs)["gradient_spec"]
            counts[j] += bool(np.any(g > 0))
    return int(counts.max())


def joint_hessian_bound(net: Network, theta_bar: float) -> JointHessianBound:
    """The polynomial M(r) of step 1 for ``net`` (any architecture and depth) and θ̄ > 0."""
    theta_bar = check_positive(theta_bar, "theta_bar")
    act = activation_bounds(net)
    if act is None:
        reason = f"no certified derivative bounds for activation {net.activation.name!r}"
        return JointHessianBound((), 0, theta_bar, "inconclusive", reason)
    A = Poly()
    tz = np.full((len(net.blocks), 1), theta_bar)
    nodes = tuple(range(net.n_nodes))
    inputs = ball_inputs(A, net, A.monomial(1))
    with np.errstate(over="ignore", invalid="ignore"):
        per_node = [propagate(A, net, i, nodes, act, tz, theta_bar, inputs)["hessian_spec"] for i in nodes]
    coef = np.max(np.stack([p.reshape(-1, POLY_TERMS).max(axis=0) for p in per_node]), axis=0)
    if not np.all(np.isfinite(coef)):
        return JointHessianBound((), 0, theta_bar, "inconclusive", "NaN or overflow in the Hessian bound")
    nz = np.flatnonzero(coef > 0)
    coef = coef[: int(nz[-1]) + 1] if nz.size else coef[:1]
    return JointHessianBound(tuple(float(c) for c in up(coef)), _reach(net, act, theta_bar), theta_bar, "upper_bound")


def input_gains(alpha1: float, alpha2: float) -> tuple[float, float]:
    """(σ1, σ2) of step 4: how much ‖ζ‖ can move Φ1's and Φ2's inputs (largest singular values, rounded up)."""
    a1, a2 = check_positive(alpha1, "alpha1"), check_positive(alpha2, "alpha2")
    s1 = np.linalg.norm(np.array([[1.0, 0.0], [-a1, 1.0]]), 2)
    s2 = np.linalg.norm(np.array([[1.0, 1.0, 0.0, 0.0], [a1, a2, -1.0, -1.0]]), 2)
    return float(up(s1 * (1 + 8 * _U))), float(up(s2 * (1 + 8 * _U)))


def compose_affine(coefficients, offset: float, slope: float) -> np.ndarray:
    """Coefficients of p(offset + slope·s) for p with non-negative coefficients, offset, slope ≥ 0 (rounded up)."""
    c = np.asarray(coefficients, dtype=float)
    out = np.zeros(len(c))
    for j, cj in enumerate(c):
        for k in range(j + 1):
            out[k] += cj * math.comb(j, k) * offset ** (j - k) * slope**k
    ops = max(1, len(c)) ** 2 * 4
    return np.asarray(up(out * (1 + 2 * ops * _U)), dtype=float)


@dataclass(frozen=True)
class TheoremRho:
    """ρ(s) of the module docstring with the pieces it came from (all upper bounds)."""

    rho: Rho
    input_offset1: float
    input_slope1: float
    input_offset2: float
    input_slope2: float
    hessian1: JointHessianBound
    hessian2: JointHessianBound

    @property
    def complete(self) -> bool:
        """True when ρ covers all of χ: every φ_i depends on θ_i alone in both networks (G ≡ 0)."""
        return self.hessian1.reach == 1 and self.hessian2.reach == 1

    def to_dict(self) -> dict:
        return {
            "rho_coefficients": list(self.rho.coefficients),
            "phi1_input_radius": {"offset": self.input_offset1, "slope": self.input_slope1},
            "phi2_input_radius": {"offset": self.input_offset2, "slope": self.input_slope2},
            "hessian1_coefficients": list(self.hessian1.coefficients),
            "hessian2_coefficients": list(self.hessian2.coefficients),
            "dependency": [self.hessian1.dependency, self.hessian2.dependency],
            "complete": self.complete,
            "kind": "upper_bound" if self.complete else "upper_bound of the remainder part only (G not covered)",
        }


def theorem_rho(
    h1: JointHessianBound,
    h2: JointHessianBound,
    *,
    lam_max: float,
    alpha1: float,
    alpha2: float,
    q_bar: float,
    qd_bar: float,
    n_agents: int,
    closed_degree: int,
) -> TheoremRho:
    """ρ(s) for Theorem 1 from the joint Hessian bounds of Φ1 (``h1``) and Φ2 (``h2``).

    ``lam_max`` = λ̄_ℋ, ``q_bar``/``qd_bar`` = q̄0, q̄̇0 (Assumption ``target-bound``, m and
    m/s), ``closed_degree`` = d̄ (max_m |N̄_m|). Raises ValueError if a bound is inconclusive.
    """
    for h, name in ((h1, "h1"), (h2, "h2")):
        if h.status != "upper_bound":
            raise ValueError(f"{name}: the Hessian bound is {h.status}: {h.reason}")
    lam_max = check_positive(lam_max, "lam_max")
    q_bar, qd_bar = check_nonnegative(q_bar, "q_bar"), check_nonnegative(qd_bar, "qd_bar")
    s1, s2 = input_gains(alpha1, alpha2)
    big_q = float(up(math.hypot(q_bar, qd_bar) * math.sqrt(n_agents) * (1 + 8 * _U)))
    root_d = float(up(math.sqrt(closed_degree) * (1 + 4 * _U)))
    off2, slope2 = float(up(root_d * big_q * (1 + 4 * _U))), float(up(root_d * s2 * (1 + 4 * _U)))
    p1 = compose_affine(h1.coefficients, big_q, s1) * (lam_max * h1.dependency)
    p2 = compose_affine(h2.coefficients, off2, slope2) * h2.dependency
    size = max(len(p1), len(p2))
    merged = np.maximum(np.pad(p1, (0, size - len(p1))), np.pad(p2, (0, size - len(p2))))
    coeffs = up(np.concatenate([[0.0], merged / (3 * math.sqrt(3))]) * (1 + 16 * _U))
    return TheoremRho(Rho(tuple(float(c) for c in coeffs)), big_q, s1, off2, slope2, h1, h2)
