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

**The cross-node term.** The observer and controller use node i's own error θ̃_i with the
summed Jacobian Σ_j ∇_{θ̂_j}φ̂_i (eqs. ``observer-sub``, ``controller-sub``), so the χ of the
closed loop is the remainder above *plus* G_{y,i} = Σ_{j≠i} ∇_{θ̂_j}φ̂_{y,i} (θ*_j − θ*_i), a term
of order one unless the ideal weights agree across each neighbourhood. G vanishes when every
φ_i depends on θ_i alone (one hidden layer, or the DNN). Otherwise :func:`cross_node_bound`
bounds ‖G_i‖ ≤ g(r) = 2θ̄*·max_i Σ_{j≠i} sup‖∇_{θ_j}φ_i‖₂, and ``theorem_rho(...,
cross_node=(g1, g2), epsilon4=ε4)`` absorbs it with Young's inequality (eqs. ``chi-lagrange-1``/``-2``):
ρ gains ρ_G(s) = ε4·½max(λ̄_ℋ g1(r1(s))², g2(r2(s))²), so ρ(0) > 0, and υ keeps its
N(1 + λ̄_ℋ)/(2ε4) term. :attr:`TheoremRho.complete` is True when G vanishes or is included.
Without ``cross_node`` the ρ of a deeper network is only a part of what the proof needs, and
the part only grows when G is added, so a proof that 𝒮 is empty with it stays a proof.

**With the projection** (``theorem_rho(..., projection_radius=T)``, T = θ̄ + θ̄*): the
projection (eq. ``proj``) keeps every ‖θ̂_j‖ ≤ θ̄ and θ* lies in its inner ball, so every
‖θ̃_j‖ ≤ T and step 2 also gives ‖χ_y‖ ≤ ½ M_y c_y √D_y T ‖θ̃_y‖ (D_y = the largest number
of nodes whose weights one φ_i depends on, :attr:`JointHessianBound.fan_in`); step 3 with
a_y b_y ≤ (a_y² + b_y²)/2 gives ρ_P(s) = T·max(λ̄_ℋ c1 √D1 M1(·), c2 √D2 M2(·))/4, and
ρ = min(ρ_T, ρ_P) (:class:`ProjectedRho`) with ρ_T the polynomial above. It is
nondecreasing with ρ(0) = ρ_T(0) = 0, and its generalized inverse is the larger of the
two inverses (:meth:`ProjectedRho.bar_inverse`, :meth:`TheoremRho.inverse`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.intervals import down, up
from lbgnn_sym.networks import Network
from lbgnn_sym.validation import check_int, check_nonnegative, check_positive
from verification.remainder_bounds.algebra import POLY_TERMS, Numeric, Poly
from verification.remainder_bounds.analytic import ActivationBounds, activation_bounds, ball_inputs, propagate

from .gains import Rho

__all__ = [
    "JointHessianBound",
    "joint_hessian_bound",
    "input_gains",
    "compose_affine",
    "TheoremRho",
    "theorem_rho",
    "ProjectedRho",
    "certified_inverse",
    "projection_lower_constants",
    "CrossNodeBound",
    "cross_node_bound",
    "cross_node_polynomial",
]

_U = np.finfo(float).eps / 2


@dataclass(frozen=True)
class JointHessianBound:
    """M(r) = Σ_j c_j r^j ≥ max_i sup ‖∇²_θ φ_i‖₂ over ‖κ‖_F ≤ r and block norms ≤ θ̄.

    ``coefficients`` (c_0, …, c_D); ``reach`` = max_j #{i : φ_i depends on θ_j}, and
    ``dependency`` = √reach, c of step 2 (the factor from per-node remainders to the
    ensemble's); ``status`` "upper_bound" or "inconclusive" with ``reason``.
    ``fan_in`` = max_i #{j : φ_i depends on θ_j} (D of the projection-aware ρ,
    :func:`theorem_rho` with ``projection_radius``); 0 when not computed.
    """

    coefficients: tuple[float, ...]
    reach: int
    theta_bar: float
    status: str
    reason: str = ""
    fan_in: int = 0

    @property
    def dependency(self) -> float:
        if self.reach <= 0:
            return math.nan
        root = math.isqrt(self.reach)
        return float(root) if root * root == self.reach else float(up(math.sqrt(self.reach)))

    def __call__(self, r: float) -> float:
        return float(sum(c * r**j for j, c in enumerate(self.coefficients)))

    def coefficient(self, j: int) -> float:
        """c_j, 0 past the degree."""
        return self.coefficients[j] if len(self.coefficients) > j else 0.0


def _reach(net: Network, act: ActivationBounds, theta_bar: float) -> int:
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


def _fan_in(net: Network, act: ActivationBounds, theta_bar: float) -> int:
    """max_i #{j : φ_i depends on θ_j} (D of :func:`theorem_rho`'s projection part), from nonzero gradient bounds.

    A zero gradient bound proves that φ_i does not depend on θ_j, so the count is an upper bound.
    """
    A = Numeric()
    inputs = ball_inputs(A, net, np.array([1.0]))
    tz = np.full((len(net.blocks), 1, 1), float(theta_bar))
    best = 0
    for i in range(net.n_nodes):
        count = 0
        for j in range(net.n_nodes):
            g = propagate(A, net, i, j, act, tz, theta_bar, inputs)["gradient_spec"]
            count += bool(np.any(g > 0))
        best = max(best, count)
    return best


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
    return JointHessianBound(
        tuple(float(c) for c in up(coef)),
        _reach(net, act, theta_bar),
        theta_bar,
        "upper_bound",
        fan_in=_fan_in(net, act, theta_bar),
    )


@dataclass(frozen=True)
class CrossNodeBound:
    """g(r) = Σ_k c_k r^k ≥ ‖G_i‖ for every node i of one network: its cross-node term bounded.

    G_i = Σ_{j≠i} ∇_{θ̂_j}φ̂_i (θ*_j − θ*_i) (a d_out-vector) is what the observer's and the
    controller's linearisation leave in ṙ1,i and ṙ2,i besides the Lagrange remainder
    (eqs. ``observer-sub``, ``controller-sub``; ``docs/theorem.md``). With ‖θ*_j‖ ≤ θ̄*,
    ‖G_i‖ ≤ 2θ̄* Σ_{j≠i} ‖∇_{θ_j}φ_i‖₂, and the sum is bounded over every ensemble input
    ‖κ‖_F ≤ r and every weight vector whose blocks have norm ≤ θ̄ (a superset of the projection
    ball) by the certified operator-norm gradient bounds of
    :func:`~verification.remainder_bounds.analytic.propagate`.

    ``gradient_sum`` (γ_0, γ_1, …): Γ(r) ≥ max_i Σ_{j≠i} sup ‖∇_{θ_j}φ_i‖₂ (output units per
    weight unit); ``coefficients`` = 2θ̄*·Γ's, rounded up (output units, m/s² for Φ1). Both are
    polynomials in r with non-negative coefficients, so g is nondecreasing. ``status``
    "upper_bound" or "inconclusive" (then both are empty) with ``reason``.
    """

    coefficients: tuple[float, ...]
    gradient_sum: tuple[float, ...]
    theta_bar: float
    theta_star_bar: float
    status: str
    reason: str = ""

    @property
    def vanishes(self) -> bool:
        """True when the bound proves G ≡ 0: every φ_i is independent of every θ_j, j ≠ i (depth ≤ 1, DNN)."""
        return self.status == "upper_bound" and not any(c > 0 for c in self.coefficients)

    def __call__(self, r: float) -> float:
        """g(r) ≥ max_i ‖G_i‖ over ‖κ‖_F ≤ r, rounded up (r ≥ 0)."""
        if not self.coefficients:
            return math.nan
        return _value_bounds(Rho(self.coefficients), float(r))[1]

    def ensemble(self, r: float, n_agents: int) -> float:
        """‖G‖ = (Σ_i ‖G_i‖²)^{1/2} ≤ √N g(r), rounded up: the whole network's cross-node term."""
        return float(up(_root(check_int(n_agents, "n_agents", minimum=1)) * self(r) * (1 + 2 * _U)))


def _up_positive(x: ArrayLike) -> np.ndarray:
    """One ulp up where x > 0; exact zeros (sums and products of zeros) stay 0."""
    x = np.asarray(x, dtype=float)
    return np.where(x > 0, up(x), x)


def _gradient_sum(net: Network, act: ActivationBounds, theta_bar: float) -> np.ndarray:
    """Coefficients (POLY_TERMS,) of Γ(r) ≥ max_i Σ_{j≠i} sup ‖∇_{θ_j}φ_i‖₂ (partial sums rounded up)."""
    A = Poly()
    tz = np.full((len(net.blocks), 1), float(theta_bar))
    inputs = ball_inputs(A, net, A.monomial(1))
    best = np.zeros(POLY_TERMS)
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(net.n_nodes):
            acc = np.zeros(POLY_TERMS)
            for j in range(net.n_nodes):
                if j != i:
                    g = propagate(A, net, i, j, act, tz, theta_bar, inputs)["gradient_spec"]
                    acc = acc + np.asarray(g).reshape(-1, POLY_TERMS).max(axis=0)
                    acc = _up_positive(acc)
            best = np.maximum(best, acc)
    return best


def cross_node_bound(net: Network, theta_bar: float, theta_star_bar: float) -> CrossNodeBound:
    """The bound g(r) of :class:`CrossNodeBound` for ``net`` (any architecture and depth).

    ``theta_bar`` θ̄ > 0 bounds ‖θ̂_j‖ (the projection ball of eq. ``proj``), ``theta_star_bar``
    θ̄* ≥ 0 bounds ‖θ*_j‖ (θ*'s search space, eqs. ``theta-star-1``/``-2``). For one hidden layer
    and the DNN every gradient bound with j ≠ i is zero, and so is g.
    """
    theta_bar = check_positive(theta_bar, "theta_bar")
    star = check_nonnegative(theta_star_bar, "theta_star_bar")
    act = activation_bounds(net)
    if act is None:
        reason = f"no certified derivative bounds for activation {net.activation.name!r}"
        return CrossNodeBound((), (), theta_bar, star, "inconclusive", reason)
    total = _gradient_sum(net, act, theta_bar)
    if not np.all(np.isfinite(total)):
        return CrossNodeBound((), (), theta_bar, star, "inconclusive", "NaN or overflow in the gradient bound")
    nz = np.flatnonzero(total > 0)
    total = total[: int(nz[-1]) + 1] if nz.size else total[:1]
    coef = _up_positive(total * (2.0 * star) * (1 + 4 * _U))
    return CrossNodeBound(tuple(float(c) for c in coef), tuple(float(c) for c in total), theta_bar, star, "upper_bound")


def input_gains(alpha1: float, alpha2: float) -> tuple[float, float]:
    """(σ1, σ2) of step 4: how much ‖ζ‖ can move Φ1's and Φ2's inputs (largest singular values, rounded up)."""
    a1, a2 = check_positive(alpha1, "alpha1"), check_positive(alpha2, "alpha2")
    s1 = np.linalg.norm(np.array([[1.0, 0.0], [-a1, 1.0]]), 2)
    s2 = np.linalg.norm(np.array([[1.0, 1.0, 0.0, 0.0], [a1, a2, -1.0, -1.0]]), 2)
    return float(up(s1 * (1 + 8 * _U))), float(up(s2 * (1 + 8 * _U)))


def compose_affine(coefficients: ArrayLike, offset: float, slope: float) -> np.ndarray:
    """Coefficients of p(offset + slope·s) for p with non-negative coefficients, offset, slope ≥ 0 (rounded up)."""
    c = np.asarray(coefficients, dtype=float)
    out = np.zeros(len(c))
    for j, cj in enumerate(c):
        for k in range(j + 1):
            out[k] += cj * math.comb(j, k) * offset ** (j - k) * slope**k
    ops = max(1, len(c)) ** 2 * 4
    return np.asarray(up(out * (1 + 2 * ops * _U)), dtype=float)


def _root(count: int) -> float:
    """√count, exact for perfect squares and rounded up otherwise (count ≥ 1)."""
    root = math.isqrt(count)
    return float(root) if root * root == count else float(up(math.sqrt(count)))


@dataclass(frozen=True)
class ProjectedRho(Rho):
    """ρ(s) = min(ρ_T(s), ρ_P(s)): the remainder polynomial and the projection's, both with non-negative coefficients.

    ``coefficients`` are those of ρ_T (the polynomial of the module docstring, eqs.
    ``chi-lagrange-1``/``-2`` without the projection) and ``projection`` those of ρ_P
    (valid where every ‖θ̃_j‖ ≤ θ̄ + θ̄*, which the projection of eq. ``proj`` keeps). The
    minimum of two nondecreasing functions is nondecreasing, and it bounds the remainder
    terms of eq. ``lyap-dot-lambda-3`` wherever each of the two does.
    :meth:`bar_inverse` is the generalized inverse the domain radius of eq.
    ``compact-domain`` needs: sup{s ≥ 0 : ρ(s) − ρ(0) ≤ y} = the larger of the two parts'
    inverses at y + ρ(0). Code that reads ``coefficients`` alone sees ρ_T, which is ≥ ρ
    (a valid but looser bound, and *not* a lower bound of ρ).
    """

    projection: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        proj = tuple(check_nonnegative(c, f"projection[{j}]") for j, c in enumerate(self.projection))
        if not proj:
            raise ValueError("projection: expected at least one coefficient (c0, c1, ...)")
        object.__setattr__(self, "projection", proj)

    @property
    def remainder_part(self) -> Rho:
        """ρ_T as a :class:`~verification.theorem.gains.Rho`."""
        return Rho(self.coefficients)

    @property
    def projection_part(self) -> Rho:
        """ρ_P as a :class:`~verification.theorem.gains.Rho`."""
        return Rho(self.projection)

    @property
    def parts(self) -> tuple[Rho, Rho]:
        return self.remainder_part, self.projection_part

    @property
    def is_constant(self) -> bool:
        """True when min(ρ_T, ρ_P) is constant on [0, ∞) (then ρ̄ ≡ 0)."""
        a, b = self.parts
        if a.is_constant and b.is_constant:
            return True
        return (a.is_constant and a(0.0) <= b(0.0)) or (b.is_constant and b(0.0) <= a(0.0))

    def __call__(self, s: float) -> float:
        a, b = self.parts
        return min(a(s), b(s))

    def bar(self, s: float) -> float:
        """ρ̄(s) = ρ(s) − ρ(0)."""
        return self(s) - self(0.0)

    def bar_inverse(self, y: float) -> float:
        """sup{s ≥ 0 : ρ̄(s) ≤ y} for y ≥ 0: the larger of the parts' inverses at level y + ρ(0).

        {s : min(ρ_T, ρ_P)(s) ≤ v} = {s : ρ_T(s) ≤ v} ∪ {s : ρ_P(s) ≤ v}, a union of two
        intervals [0, ·] (a part with ρ_·(0) > v contributes nothing). Each part is inverted by
        :meth:`~verification.theorem.gains.Rho.bar_inverse` (bisection midpoint, the same
        accuracy as for a polynomial ρ); ``inf`` when a constant part stays at or below the level,
        ``nan`` for y < 0 or NaN.
        """
        if not math.isfinite(y) or y < 0:
            return float("nan")
        level = y + self(0.0)
        best = 0.0
        for part in self.parts:
            base = part(0.0)
            if base > level:
                continue
            if part.is_constant:
                return float("inf")
            best = max(best, part.bar_inverse(level - base))
        return best


def _value_bounds(rho: Rho, s: float) -> tuple[float, float]:
    """(lower, upper) bounds of the exact value of ρ at s ≥ 0, around its floating-point evaluation.

    For a polynomial with non-negative coefficients and s ≥ 0 nothing cancels: each term
    c_j·s^j carries at most three roundings (pow within an ulp), and the sum of the terms
    one per term, so a relative widening of 8(n + 2)u covers the error (n coefficients).
    For :class:`ProjectedRho` the bounds of the two parts are combined by min.
    """
    parts = rho.parts if isinstance(rho, ProjectedRho) else (rho,)
    lows, highs = [], []
    for part in parts:
        value = Rho.polynomial(part, s, 0)
        k = 8 * (len(part.coefficients) + 2) * _U
        lows.append(float(down(value * (1 - k))) if math.isfinite(value) else value)
        highs.append(float(up(value * (1 + k))) if math.isfinite(value) else value)
    return max(0.0, min(lows)), min(highs)


def certified_inverse(rho: Rho, value: float, side: str = "below") -> float:
    """c = sup{s ≥ 0 : ρ(s) ≤ value} bounded from one side (eq. ``compact-domain``: c_ζ at value = λ3 − λ4).

    ``rho`` is a :class:`~verification.theorem.gains.Rho` or a :class:`ProjectedRho`, nondecreasing and
    continuous on s ≥ 0, so {ρ ≤ value} = [0, c]. ``side="below"`` returns s with ρ(s) ≤ value
    certified (outward-rounded evaluation, :func:`_value_bounds`), hence s ≤ c: a domain radius
    on which ρ ≤ λ3 − λ4 holds (the sufficient conditions). ``side="above"`` returns s with
    ρ(s) > value certified, hence s > c (the necessary condition's upper bound of c_ζ). The
    bisection stops at a relative width of 4u. ``nan`` when value < 0 or NaN, or when the
    set cannot be certified non-empty (below: the upper bound of ρ(0) exceeds value) or is
    certainly empty (above: the lower bound of ρ(0) exceeds value); ``inf`` below only when a
    constant part stays at or below value, ``inf`` above when ρ stays ≤ value up to 1e300.

    Note ρ(0) is not subtracted: sup{ρ ≤ value} = ρ̄⁻¹(value − ρ(0)) for any ρ(0), including the
    ρ(0) = ε4 K(0) > 0 of the cross-node term (:func:`theorem_rho` with ``cross_node``).
    """
    if side not in ("below", "above"):
        raise ValueError(f"side: expected 'below' or 'above', got {side!r}")
    if not math.isfinite(value) or value < 0:
        return float("nan")
    pick = 1 if side == "below" else 0  # the upper evaluation certifies ρ ≤ value, the lower ρ > value

    def fits(s: float) -> bool:
        return _value_bounds(rho, s)[pick] <= value

    if not fits(0.0):
        return float("nan")
    lo, hi = 0.0, 1.0
    while fits(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 1e300:
            if side == "above":
                return float("inf")
            parts = rho.parts if isinstance(rho, ProjectedRho) else (rho,)
            constant = any(p.is_constant and _value_bounds(p, 0.0)[1] <= value for p in parts)
            return float("inf") if constant else lo
    for _ in range(2000):
        if hi - lo <= 4 * _U * hi:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo if side == "below" else hi


def projection_lower_constants(
    h1: JointHessianBound,
    h2: JointHessianBound,
    *,
    lam_max: float,
    closed_degree: int,
    projection_radius: float,
    fan_in: tuple[int, int],
) -> tuple[float, float]:
    """(P1, P2) with ρ_P(s) ≥ P1·m·s and ρ_P(s) ≥ P2·m²·s² when α1, α2 ≥ m (rounded down).

    The projection part of :func:`theorem_rho` is ρ_P(s) = T·max(λ̄_ℋ c1 √D1 M1(r1), c2 √D2 M2(r2))/4
    with r1 ≥ σ1 s, r2 ≥ √d̄ σ2 s and σ1, σ2 ≥ m (the singular values of step 4 dominate a
    row or column norm ≥ α), and M_y(r) ≥ M_{y,1} r + M_{y,2} r². The necessary condition's high
    tail needs these because ρ_P, unlike ρ_T, grows only like s·M(s): a lower bound of
    ρ_T is no lower bound of min(ρ_T, ρ_P).
    """
    t = check_positive(projection_radius, "projection_radius")
    d1, d2 = (_root(check_int(d, "fan_in", minimum=1)) for d in fan_in)
    root_d = math.sqrt(closed_degree)
    w1 = lam_max * h1.dependency * d1
    w2 = h2.dependency * d2
    p1 = max(w1 * h1.coefficient(1), w2 * root_d * h2.coefficient(1))
    p2 = max(w1 * h1.coefficient(2), w2 * closed_degree * h2.coefficient(2))
    scale = t / 4 * (1 - 16 * _U)
    return float(down(p1 * scale)), float(down(p2 * scale))


def _square(coefficients: np.ndarray) -> np.ndarray:
    """Coefficients of p(s)² for p with non-negative coefficients (rounded up)."""
    c = np.asarray(coefficients, dtype=float)
    return _up_positive(np.convolve(c, c) * (1 + 2 * (len(c) + 1) * _U))


def _padded_max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    size = max(len(a), len(b))
    return np.maximum(np.pad(a, (0, size - len(a))), np.pad(b, (0, size - len(b))))


def _padded_sum(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """a + b coefficient-wise, rounded up (non-negative coefficients)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    size = max(len(a), len(b))
    return _up_positive(np.pad(a, (0, size - len(a))) + np.pad(b, (0, size - len(b))))


def cross_node_polynomial(
    g1: CrossNodeBound,
    g2: CrossNodeBound,
    *,
    lam_max: float,
    inputs1: tuple[float, float],
    inputs2: tuple[float, float],
) -> np.ndarray:
    """Coefficients of K(s) = ½·max(λ̄_ℋ g1(r1(s))², g2(r2(s))²), ρ_G = ε4·K (rounded up).

    ``inputs1`` = (offset, slope) of Φ1's input radius r1(s) = √N Q̄ + σ1 s, ``inputs2`` the same
    for Φ2 (step 4 of the module docstring). Young's inequality with ε4 (eqs. ``chi-lagrange-1``/``-2``)
    gives λ̄_ℋ‖r1‖‖G1‖ + ‖r2‖‖G2‖ ≤ ε4·K(‖ζ‖)‖ζ‖² + N(1 + λ̄_ℋ)/(2ε4) when ‖G_y‖ ≤ √N g_y
    (``docs/theorem.md``, *The cross-node term G*).
    """
    a = _square(compose_affine(g1.coefficients, *inputs1)) * lam_max
    b = _square(compose_affine(g2.coefficients, *inputs2))
    return _up_positive(_padded_max(a, b) * 0.5 * (1 + 4 * _U))


@dataclass(frozen=True)
class TheoremRho:
    """ρ(s) of the module docstring with the pieces it came from (all upper bounds).

    With the projection (:func:`theorem_rho` with ``projection_radius``) ``rho`` is a
    :class:`ProjectedRho`, ``projection_radius`` = T = θ̄ + θ̄* and ``fan_in`` = (D1, D2);
    otherwise ``rho`` is the polynomial ρ_T and both are ``None``.
    """

    rho: Rho
    input_offset1: float
    input_slope1: float
    input_offset2: float
    input_slope2: float
    hessian1: JointHessianBound
    hessian2: JointHessianBound
    projection_radius: float | None = None
    fan_in: tuple[int, int] | None = None
    cross_node: tuple[CrossNodeBound, CrossNodeBound] | None = None
    epsilon4: float | None = None
    cross_node_coefficients: tuple[float, ...] = ()

    def inverse(self, value: float, side: str = "below") -> float:
        """sup{s ≥ 0 : ρ(s) ≤ value} from one side (:func:`certified_inverse`); c_ζ at value = λ3 − λ4.

        For the projection-aware ρ = min(ρ_T, ρ_P) this is the larger of the two parts'
        inverses (eq. ``compact-domain``: ρ̄⁻¹(λ3 − λ4 − ρ(0)), also when ρ(0) > 0 with ``cross_node``).
        """
        return certified_inverse(self.rho, value, side)

    @property
    def covers_cross_node(self) -> bool:
        """True when ``rho`` includes ρ_G = ε4·K for both networks' cross-node terms G (or they vanish)."""
        return self.cross_node is not None and all(g.status == "upper_bound" for g in self.cross_node)

    @property
    def complete(self) -> bool:
        """True when ρ covers all of χ: G ≡ 0 (every φ_i depends on θ_i alone) or ρ_G is included."""
        return (self.hessian1.reach == 1 and self.hessian2.reach == 1) or self.covers_cross_node

    def upsilon_floor(self, n_agents: int, lam_max: float, gap: float) -> float:
        """N(1 + λ̄_ℋ)K(0)/(2·gap) rounded down: υ's ε4-term is above it for every ε4 with ρ_G(0) < gap.

        ρ(0) ≥ ρ_G(0) = ε4 K(0), so λ3 − λ4 − ρ(0) > 0 (eq. ``compact-domain``) needs ε4 < gap/K(0)
        with gap = λ3 − λ4, and then N(1 + λ̄_ℋ)/(2ε4) (eq. ``upsilon-ball``) exceeds this floor; 0
        when K(0) = 0 (G vanishes). ``lam_max`` is the λ̄_ℋ of υ.
        """
        k0 = self.cross_node_coefficients[0] if self.cross_node_coefficients else 0.0
        if k0 == 0.0:
            return 0.0
        gap = check_positive(gap, "gap")
        return float(down(n_agents * (1 + lam_max) * k0 / (2 * gap) * (1 - 8 * _U)))

    def to_dict(self) -> dict:
        return (
            {
                "rho_coefficients": list(self.rho.coefficients),
                "phi1_input_radius": {"offset": self.input_offset1, "slope": self.input_slope1},
                "phi2_input_radius": {"offset": self.input_offset2, "slope": self.input_slope2},
                "hessian1_coefficients": list(self.hessian1.coefficients),
                "hessian2_coefficients": list(self.hessian2.coefficients),
                "dependency": [self.hessian1.dependency, self.hessian2.dependency],
                "complete": self.complete,
                "kind": "upper_bound" if self.complete else "upper_bound of the remainder part only (G not covered)",
            }
            | self._projection_dict()
            | self._cross_node_dict()
        )

    def _cross_node_dict(self) -> dict:
        """The cross-node entries of :meth:`to_dict` (none without ``cross_node``)."""
        if self.cross_node is None:
            return {}
        return {
            "covers_cross_node": self.covers_cross_node,
            "epsilon4": self.epsilon4,
            "cross_node_rho_per_epsilon4": list(self.cross_node_coefficients),
            "cross_node_bound1": list(self.cross_node[0].coefficients),
            "cross_node_bound2": list(self.cross_node[1].coefficients),
        }

    def _projection_dict(self) -> dict:
        """The projection part's entries of :meth:`to_dict` (none without the projection)."""
        if not isinstance(self.rho, ProjectedRho):
            return {}
        return {
            "rho_form": "min(rho_coefficients, projection_rho_coefficients)",
            "projection_rho_coefficients": list(self.rho.projection),
            "projection_radius": self.projection_radius,
            "fan_in": list(self.fan_in) if self.fan_in is not None else None,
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
    projection_radius: float | None = None,
    fan_in: tuple[int, int] | None = None,
    cross_node: tuple[CrossNodeBound, CrossNodeBound] | None = None,
    epsilon4: float | None = None,
) -> TheoremRho:
    """ρ(s) for Theorem 1 from the joint Hessian bounds of Φ1 (``h1``) and Φ2 (``h2``).

    ``lam_max`` = λ̄_ℋ, ``q_bar``/``qd_bar`` = q̄0, q̄̇0 (Assumption ``target-bound``, m and
    m/s), ``closed_degree`` = d̄ (max_m |N̄_m|). Raises ValueError if a bound is inconclusive.

    ``projection_radius`` = T ≥ every ‖θ̃_{y,j}‖ (θ̄ + θ̄* when θ̂ stays in the projection
    ball of eq. ``proj`` and θ* lies in its inner ball): the result's ``rho`` is then the
    :class:`ProjectedRho` min(ρ_T, ρ_P) with

        ρ_P(s) = T · max(λ̄_ℋ c1 √D1 M1(√N Q̄ + σ1 s), c2 √D2 M2(√d̄ (√N Q̄ + σ2 s))) / 4,

    coefficients rounded up; ρ_T (the polynomial without it) is unchanged. ``fan_in`` = (D1, D2),
    D_y ≥ max_i #{j : φ_{y,i} depends on θ_j}; by default each bound's
    :attr:`JointHessianBound.fan_in`, or ``n_agents`` when that is not computed (always valid).
    ``docs/theorem.md`` derives ρ_P.

    ``cross_node`` = (g1, g2), the :func:`cross_node_bound` of Φ1 and Φ2, adds the cross-node
    term G: ρ_G(s) = ε4·K(s) (:func:`cross_node_polynomial`) is added to every part of ρ
    (min(ρ_T, ρ_P) + ρ_G = min(ρ_T + ρ_G, ρ_P + ρ_G)), so ρ(0) = ε4 K(0) > 0 unless G vanishes, and
    υ's N(1 + λ̄_ℋ)/(2ε4) term (eq. ``upsilon-ball``, as printed) pays for it. ``epsilon4`` > 0 is
    then required unless both bounds vanish (then ρ's numbers are unchanged). The result is
    :attr:`TheoremRho.complete` for networks of any depth. Raises ValueError for an
    inconclusive bound.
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
    coeffs = up(np.concatenate([[0.0], _padded_max(p1, p2) / (3 * math.sqrt(3))]) * (1 + 16 * _U))
    cross = _cross_node_part(cross_node, epsilon4, lam_max, (big_q, s1), (off2, slope2))
    rho_g = None if cross is None else cross[1]
    if rho_g is not None:
        coeffs = _padded_sum(coeffs, rho_g)
    e4, k_coef = (None, ()) if cross is None else (cross[0], cross[2])
    node = None if cross is None else cross_node
    if projection_radius is None:
        rho_t = Rho(tuple(float(c) for c in coeffs))
        return TheoremRho(rho_t, big_q, s1, off2, slope2, h1, h2, None, None, node, e4, k_coef)
    t = check_positive(projection_radius, "projection_radius")
    given = fan_in if fan_in is not None else (h1.fan_in or n_agents, h2.fan_in or n_agents)
    fans = (check_int(given[0], "fan_in", minimum=1), check_int(given[1], "fan_in", minimum=1))
    # ρ_P: the same polynomials as ρ_T's, weighted by √D_y, times T/4 (no factor s: linear in ‖θ̃‖)
    proj = up(_padded_max(p1 * _root(fans[0]), p2 * _root(fans[1])) * (t / 4) * (1 + 16 * _U))
    if rho_g is not None:
        proj = _padded_sum(proj, rho_g)
    rho = ProjectedRho(tuple(float(c) for c in coeffs), projection=tuple(float(c) for c in proj))
    return TheoremRho(rho, big_q, s1, off2, slope2, h1, h2, t, fans, node, e4, k_coef)


def _cross_node_part(
    cross_node: tuple[CrossNodeBound, CrossNodeBound] | None,
    epsilon4: float | None,
    lam_max: float,
    inputs1: tuple[float, float],
    inputs2: tuple[float, float],
) -> tuple[float | None, np.ndarray | None, tuple[float, ...]] | None:
    """(ε4, ρ_G coefficients or None when G vanishes, K coefficients) of :func:`theorem_rho`; None without G."""
    if cross_node is None:
        return None
    g1, g2 = cross_node
    for g, name in ((g1, "cross_node[0]"), (g2, "cross_node[1]")):
        if not isinstance(g, CrossNodeBound):
            raise ValueError(f"{name}: expected a CrossNodeBound, got {type(g).__name__}")
        if g.status != "upper_bound":
            raise ValueError(f"{name}: the cross-node bound is {g.status}: {g.reason}")
    if g1.vanishes and g2.vanishes:
        e4 = None if epsilon4 is None else check_positive(epsilon4, "epsilon4")
        return e4, None, (0.0,)
    if epsilon4 is None:
        raise ValueError("epsilon4: required when a cross-node bound does not vanish (rho_G = epsilon4 K)")
    e4 = check_positive(epsilon4, "epsilon4")
    k = cross_node_polynomial(g1, g2, lam_max=lam_max, inputs1=inputs1, inputs2=inputs2)
    rho_g = _up_positive(k * e4 * (1 + 2 * _U))
    return e4, rho_g, tuple(float(c) for c in k)
