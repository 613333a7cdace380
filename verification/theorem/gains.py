"""Gain conditions and constants of the stability analysis (Section V of the paper).

The domain 𝒟 is the paper's (radius c_ζ, eq. ``compact-domain``) unless
``GainInputs.domain_radius`` caps it at a smaller c, validated against c_ζ; 𝒮 is then
𝒮_c (``docs/theorem.md``, *A domain radius below the maximal one*).

One home for each formula, each citing its equation label. Notation:
``lam_min`` = λ̲_H = λ_min(H), ``lam_max`` = λ̄_H = λ_max(H) (H of eq.
``graph-interaction-matrix``); the short-hands ``a = 1 + α1² λ̄_H`` and
``c = N L λ̄_H (1 + α1)`` appear in eqs. ``epsilon1``, ``k1`` and ``lambda-3``;
``b = 1 + α2²`` in eqs. ``epsilon2``, ``k2``.

The five λ3-terms that involve gains (eq. ``lambda-3``) are

* T1 = α1 − a/(2ε1) − c/(2ε3)            (coefficient of ‖q̃‖²)
* T2 = α2 − b ε2/2                       (‖ê‖²)
* T3 = k1 λ̲²/2 − α1 λ̄ − a ε1/2 − c ε3/2 − N L λ̄   (‖r1‖²)
* T4 = k2/2 − α2 − b/(2ε2)               (‖r2‖²)
* T5 = k3/2, T6 = k4/2                   (‖θ̃1‖², ‖θ̃2‖²)

and ``T1 > 0 ⇔ (epsilon3) ∧ (epsilon1)``, ``T2 > 0 ⇔ (epsilon2)``,
``T3 > 0 ⇔ (k1)``, ``T4 > 0 ⇔ (k2)`` (checked symbolically in
:mod:`verification.algebra`), so ``λ3 > 0`` exactly when the paper's
sufficient conditions hold.

Choice of ε1, ε2, ε3 when the user gives none (documented decision)
--------------------------------------------------------------------
* ``k1_min``/``k2_min`` are then the *infima* over the admissible open set:
  ``inf k1 = (2α1λ̄ + 2NLλ̄ + (a + c)²/(2α1)) / λ̲²`` (approached at
  ε1 = ε3 = (a + c)/(2α1), on the boundary ε1 = ε1_min(ε3), so not attained),
  ``inf k2 = 2α2 + b²/(2α2)`` (approached as ε2 ↑ 2α2/b).
* The ε's used for the conditions and for λ3 are the maximiser of λ3 over
  ε > 0 (closed form: ε1 = ε3 = e with s e² + 2(α1 − K) e − s = 0,
  s = a + c, K = k1λ̲²/2 − α1λ̄ − NLλ̄; and b ε2² + (k2 − 4α2) ε2 − b = 0).
  It lies strictly inside the admissible set exactly when k1 > inf k1
  (resp. k2 > inf k2), so the verdict "the conditions can be met" is
  decided without a tolerance. When the gain is too small the maximiser is
  not admissible; then the point attaining the infimum is moved inside the
  open set by a relative 1e-9 (ε1 = ε1_min(ε3)(1 + 1e-9), ε2 = ε2_max(1 − 1e-9))
  and the k-condition is reported ``violated`` with the numbers.

User-given ε's outside their admissible range (ε3 not above eq.
``epsilon3``'s bound, ε1 not above eq. ``epsilon1``'s, ε2 not below eq.
``epsilon2``'s) are bad input (``ValueError``); gains below the required minima
are not errors but a ``violated`` verdict.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import InitVar, asdict, dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.graph import GraphLike, as_adjacency, interaction_matrix, is_connected
from lbgnn_sym.paper import setting as paper
from lbgnn_sym.validation import check_int, check_nonnegative, check_positive
from lbgnn_sym.verdict import Check, Verdict, combine, compare, format_pair, jsonable

__all__ = [
    "Rho",
    "GainInputs",
    "GainReport",
    "lambda_h_bounds",
    "lambda_h_exact",
    "epsilon3_min",
    "epsilon1_min",
    "epsilon2_max",
    "k1_min",
    "k2_min",
    "k1_infimum",
    "k2_infimum",
    "lambda3_terms",
    "lambda3_maximising_eps",
    "tolerable_L",
    "lambda1",
    "lambda2",
    "upsilon",
    "final_set_radius",
    "compact_domain_radius",
    "initial_set_radius",
    "verify_gains",
    "LAMBDA3_TERM_NAMES",
    "NUDGE",
    "MAX_AGENTS",
]

#: relative step used to move a boundary point into the open admissible set
NUDGE = 1e-9

#: largest N accepted: 2^53 − 1, so that N and N + 1 = λ̄_H are exact in double precision
MAX_AGENTS = 2**53 - 1

LAMBDA3_TERM_NAMES = (
    "alpha1 - (1+alpha1^2 lam_max)/(2 eps1) - N L lam_max (1+alpha1)/(2 eps3)",
    "alpha2 - (1+alpha2^2) eps2/2",
    "k1 lam_min^2/2 - alpha1 lam_max - (1+alpha1^2 lam_max) eps1/2 - N L lam_max (1+alpha1) eps3/2 - N L lam_max",
    "k2/2 - alpha2 - (1+alpha2^2)/(2 eps2)",
    "k3/2",
    "k4/2",
)


# --------------------------------------------------------------------------- ρ
@dataclass(frozen=True)
class Rho:
    """ρ(s) = Σ_j c_j s^j with c_j ≥ 0 (the ρ of eqs. ``compact-domain``, ``lyap-dot-lambda-3``).

    ``coefficients = (c0, c1, c2, ...)``; ρ(0) = c0 and ρ̄(s) = ρ(s) − ρ(0).
    The paper needs ρ strictly increasing, i.e. some c_j > 0 with j ≥ 1; a
    constant ρ is accepted (``--rho0``) and then ρ̄ ≡ 0 is not invertible:
    :meth:`bar_inverse` returns ``inf`` for a positive argument (the bound
    eq. ``lyap-dot-lambda-3`` then holds on the whole space).
    """

    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        coeffs = tuple(check_nonnegative(c, f"rho[{j}]") for j, c in enumerate(self.coefficients))
        if not coeffs:
            raise ValueError("rho: expected at least one coefficient (c0, c1, ...)")
        object.__setattr__(self, "coefficients", coeffs)

    @property
    def is_constant(self) -> bool:
        return all(c == 0 for c in self.coefficients[1:])

    def polynomial(self, s: float, first: int = 0) -> float:
        """Σ_{j ≥ first} c_j s^j for s ≥ 0; ``inf`` when a power overflows (zero coefficients skipped, so no 0·inf).

        The polynomial of :attr:`coefficients` itself, also where a subclass defines ρ otherwise.
        """
        total = 0.0
        for j, c in enumerate(self.coefficients):
            if j < first or c == 0:
                continue
            try:
                total += c * s**j
            except OverflowError:
                return math.inf
        return float(total)

    def __call__(self, s: float) -> float:
        return self.polynomial(s, 0)

    def bar(self, s: float) -> float:
        """ρ̄(s) = ρ(s) − ρ(0)."""
        return self.polynomial(s, 1)

    def bar_inverse(self, y: float) -> float:
        """ρ̄⁻¹(y) for y ≥ 0 by bisection (ρ̄ is increasing; nan for y < 0 or NaN)."""
        if not math.isfinite(y) or y < 0:
            return float("nan")
        if y == 0:
            return 0.0
        if self.is_constant:
            return float("inf")
        hi = 1.0
        while self.bar(hi) < y:
            hi *= 2.0
            if hi > 1e300:
                return float("inf")
        lo = 0.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.bar(mid) < y:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * max(1.0, hi):
                break
        return 0.5 * (lo + hi)


# --------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class GainInputs:
    """Gains and constants of Theorem ``thm:stability-result``.

    Required: ``N`` agents (≥ 1), spatial dimension ``n`` (≥ 1), Lipschitz
    bound ``L`` ≥ 0 (Assumption ``lipschitz``), α1, α2, k1…k4 > 0, and the
    update-law gains Γ1 = ``gamma1`` I_p, Γ2 = ``gamma2`` I_p (> 0; Section VI uses
    0.875). Optional: ε1, ε2, ε3 > 0 (chosen automatically when ``None``), the
    approximation-error bounds ε̄1, ε̄2 ≥ 0, the weight bound θ̄ ≥ 0, ε4 > 0,
    λ4 > 0 and ρ (a :class:`Rho` or its coefficient tuple). Without the
    optional constants λ1, λ2 are still computed; υ, the radii of 𝒰, 𝒟, 𝒮
    and the Theorem-1 condition are reported ``inconclusive``.

    ``domain_radius`` = c caps the domain 𝒟_c = {‖z‖ ≤ c} below the maximal
    c_ζ = ρ̄⁻¹(λ3 − λ4 − ρ(0)) of eq. ``compact-domain`` (``None``: c = c_ζ, the paper's 𝒟).
    Any 0 < c ≤ c_ζ serves the proof: ρ is nondecreasing, so ρ(‖ζ‖) ≤ λ3 − λ4 on 𝒟_c, and
    the chain of eqs. ``lyap-dot-small`` … ``s-def`` with c in place of c_ζ keeps every solution
    from 𝒮_c = {‖z‖ < √(λ1/λ2) c − √(υ/λ4)} inside 𝒟_c, with ε̄1, ε̄2 needed only on 𝒟_c's
    input sets. A c above c_ζ is reported ``violated`` (and radius_S is then NaN).

    ``theta_bar`` is the radius in the (k3 + k4)θ̄²/2 term of eq. ``upsilon-ball`` and
    nothing else: the paper's θ̄ as printed, or the corrected radius
    θ̄_υ = √(N(1 + λ_max(L_G))) θ̄* of :mod:`verification.theorem.synthesis`
    (θ̄* the per-node radius of θ*'s search space). A caller that passes the latter
    says so with the keyword ``theta_bar_upsilon``, which is stored in ``theta_bar``
    (it is not a field of its own, so :meth:`GainReport.to_dict` is unchanged);
    giving both is a ``ValueError``.
    """

    N: int
    n: int
    L: float
    alpha1: float
    alpha2: float
    k1: float
    k2: float
    k3: float
    k4: float
    gamma1: float
    gamma2: float
    eps1: float | None = None
    eps2: float | None = None
    eps3: float | None = None
    eps_bar1: float | None = None
    eps_bar2: float | None = None
    theta_bar: float | None = None
    eps4: float | None = None
    lambda4: float | None = None
    rho: Rho | None = None
    domain_radius: float | None = None
    theta_bar_upsilon: InitVar[float | None] = None

    def __post_init__(self, theta_bar_upsilon: float | None = None) -> None:
        if theta_bar_upsilon is not None:
            if self.theta_bar is not None:
                raise ValueError("theta_bar_upsilon: give theta_bar or theta_bar_upsilon (the same radius), not both")
            object.__setattr__(self, "theta_bar", check_nonnegative(theta_bar_upsilon, "theta_bar_upsilon"))
        object.__setattr__(self, "N", check_int(self.N, "N", minimum=1, maximum=MAX_AGENTS))
        object.__setattr__(self, "n", check_int(self.n, "n", minimum=1))
        object.__setattr__(self, "L", check_nonnegative(self.L, "L"))
        for name in ("alpha1", "alpha2", "k1", "k2", "k3", "k4", "gamma1", "gamma2"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("eps1", "eps2", "eps3", "eps4", "lambda4", "domain_radius"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("eps_bar1", "eps_bar2", "theta_bar"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_nonnegative(getattr(self, name), name))
        if self.rho is not None and not isinstance(self.rho, Rho):
            try:
                coeffs = tuple(self.rho)
            except TypeError as exc:
                raise ValueError(f"rho: expected a Rho or a tuple of coefficients, got {self.rho!r}") from exc
            object.__setattr__(self, "rho", Rho(coeffs))

    @classmethod
    def paper(cls, **overrides: Any) -> GainInputs:
        """The simulation study's gains (:mod:`lbgnn_sym.paper.setting`; N = 6, n = 3).

        L = 1 is *not* from the paper, which gives none.
        """
        base = dict(N=paper.N_AGENTS, n=paper.N_DIM, L=1.0, **asdict(paper.Gains()))
        base.update(overrides)
        return cls(**base)


# ---------------------------------------------------------------- eigenvalues
def lambda_h_bounds(N: int) -> tuple[float, float]:
    """Decentralised (λ̲_H, λ̄_H) from N alone, Lemma ``lambda-bounds``.

    Returns ``(2(1 + cos(2Nπ/(2N+1))), N + 1)``: the lemma's value of the
    minimum (a lower bound over connected graphs and pinnings) and its upper
    bound on the maximum. Both are used in the conservative direction.

    The minimum is evaluated as 4 sin²(π/(2(2N+1))), the same number without the
    cancellation of 1 + cos(≈π) (in double precision the printed form loses about
    log10(N²) digits and is exactly 0 from N ≈ 10^8 on, which made every threshold
    divide by zero), in 30-digit arithmetic and rounded once: the double nearest
    to the lemma's value for every N (exactly 1 for N = 1).
    """
    import mpmath

    N = check_int(N, "N", minimum=1, maximum=MAX_AGENTS)
    with mpmath.workdps(30):
        lam_min = float(4 * mpmath.sin(mpmath.pi / (2 * (2 * mpmath.mpf(N) + 1))) ** 2)
    return lam_min, float(N + 1)


def lambda_h_exact(A: ArrayLike, b: ArrayLike, n_dim: int = 1) -> tuple[float, float]:
    """Centralised (λ_min(H), λ_max(H)) of H = (L_G + B) ⊗ I_n, eq. ``graph-interaction-matrix``.

    ``A``: N × N adjacency; ``b``: 0/1 pinning vector of length N. Raises
    ``ValueError`` when H is not positive definite (graph not connected or no
    agent pinned: Assumption ``binary`` and Remark ``pos-def`` are violated).
    """
    A = as_adjacency(A)
    if not is_connected(A):
        raise ValueError("graph: expected a connected graph (Remark pos-def needs it for H > 0)")
    b = np.asarray(b, dtype=float)
    if b.shape == (A.shape[0],) and not np.any(b):
        raise ValueError("pinned: expected at least one pinned agent (Assumption binary: b_i = 1 for some i)")
    H = interaction_matrix(A, b, n_dim)
    ev = np.linalg.eigvalsh(H)
    return float(ev[0]), float(ev[-1])


# ---------------------------------------------------------- sufficient conditions
def _c(N: float, L: float, alpha1: float, lam_max: float) -> float:
    return N * L * lam_max * (1.0 + alpha1)


def _a(alpha1: float, lam_max: float) -> float:
    return 1.0 + alpha1**2 * lam_max


def epsilon3_min(N: float, L: float, alpha1: float, lam_max: float) -> float:
    """Eq. ``epsilon3``: ε3 must exceed N L λ̄_H (1/(2α1) + 1/2)."""
    return N * L * lam_max * (1.0 / (2.0 * alpha1) + 0.5)


def epsilon1_min(N: float, L: float, alpha1: float, lam_max: float, eps3: float) -> float:
    """Eq. ``epsilon1``: ε1 must exceed (1 + α1²λ̄_H) / (2α1 − N L λ̄_H (1+α1)/ε3).

    Needs ε3 above :func:`epsilon3_min` (else the denominator is ≤ 0).
    """
    den = 2.0 * alpha1 - _c(N, L, alpha1, lam_max) / eps3
    if not den > 0:
        raise ValueError(
            f"eps3: expected eps3 > {epsilon3_min(N, L, alpha1, lam_max):.6g} (eq. epsilon3), got {eps3:.6g}; "
            "the denominator of eq. epsilon1 is not positive"
        )
    return _a(alpha1, lam_max) / den


def epsilon2_max(alpha2: float) -> float:
    """Eq. ``epsilon2``: ε2 must be below 2α2/(1 + α2²)."""
    return 2.0 * alpha2 / (1.0 + alpha2**2)


def k1_min(N: float, L: float, alpha1: float, lam_min: float, lam_max: float, eps1: float, eps3: float) -> float:
    """Eq. ``k1``: k1 > (λ̄/λ̲²)(2α1 + α1²ε1 + NL(2 + ε3 + α1ε3)) + ε1/λ̲²."""
    return (
        lam_max / lam_min**2 * (2 * alpha1 + alpha1**2 * eps1 + N * L * (2 + eps3 + alpha1 * eps3)) + eps1 / lam_min**2
    )


def k2_min(alpha2: float, eps2: float) -> float:
    """Eq. ``k2``: k2 > 2α2 + (1 + α2²)/ε2."""
    return 2 * alpha2 + (1 + alpha2**2) / eps2


def k1_infimum(N: float, L: float, alpha1: float, lam_min: float, lam_max: float) -> tuple[float, float, float]:
    """inf of eq. ``k1``'s threshold over the admissible (ε1, ε3) of eqs. ``epsilon3``, ``epsilon1``.

    Returns ``(inf_k1, eps1*, eps3*)`` with ε1* = ε3* = (a + c)/(2α1) and
    inf = (2α1λ̄ + 2NLλ̄ + (a + c)²/(2α1))/λ̲². The point is on the boundary
    ε1 = ε1_min(ε3*) (so not admissible; the infimum is not attained).
    Derivation (checked with sympy in :mod:`verification.algebra`): the
    threshold increases in ε1, so put ε1 = a ε3/(2α1ε3 − c); with
    s = 2α1ε3 − c > 0 the ε-dependent part is ((a+c)² − 2ac + a²c/s + cs)/(2α1)… minimised at s = a.
    """
    a, c = _a(alpha1, lam_max), _c(N, L, alpha1, lam_max)
    e = (a + c) / (2 * alpha1)
    inf = (2 * alpha1 * lam_max + 2 * N * L * lam_max + (a + c) ** 2 / (2 * alpha1)) / lam_min**2
    return inf, e, e


def k2_infimum(alpha2: float) -> tuple[float, float]:
    """inf over ε2 < 2α2/(1+α2²) of eq. ``k2``: 2α2 + (1+α2²)²/(2α2), approached as ε2 ↑ ε2_max."""
    b = 1 + alpha2**2
    return 2 * alpha2 + b**2 / (2 * alpha2), epsilon2_max(alpha2)


def lambda3_terms(
    N: float,
    L: float,
    alpha1: float,
    alpha2: float,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
    lam_min: float,
    lam_max: float,
    eps1: float,
    eps2: float,
    eps3: float,
) -> tuple[float, ...]:
    """The six terms of eq. ``lambda-3`` in the paper's order; λ3 is their minimum."""
    a, c, b = _a(alpha1, lam_max), _c(N, L, alpha1, lam_max), 1 + alpha2**2
    return (
        alpha1 - a / (2 * eps1) - c / (2 * eps3),
        alpha2 - b * eps2 / 2,
        k1 * lam_min**2 / 2 - alpha1 * lam_max - a * eps1 / 2 - c * eps3 / 2 - N * L * lam_max,
        k2 / 2 - alpha2 - b / (2 * eps2),
        k3 / 2,
        k4 / 2,
    )


def _positive_root(s: float, q: float) -> float:
    """Positive root of s x² + 2 q x − s = 0 (s > 0), computed without cancellation."""
    r = math.hypot(q, s)
    return s / (q + r) if q >= 0 else (r - q) / s


def lambda3_maximising_eps(
    N: float, L: float, alpha1: float, alpha2: float, k1: float, k2: float, lam_min: float, lam_max: float
) -> tuple[float, float, float]:
    """(ε1, ε2, ε3) > 0 maximising λ3 of eq. ``lambda-3`` (closed form).

    T1 increases and T3 decreases in (ε1, ε3); the KKT conditions give
    ε1 = ε3 = e and T1 = T3, i.e. s e² + 2(α1 − K)e − s = 0 with s = a + c,
    K = k1λ̲²/2 − α1λ̄ − NLλ̄. T2 decreases and T4 increases in ε2; T2 = T4
    gives b ε2² + (k2 − 4α2)ε2 − b = 0.
    """
    a, c, b = _a(alpha1, lam_max), _c(N, L, alpha1, lam_max), 1 + alpha2**2
    K = k1 * lam_min**2 / 2 - alpha1 * lam_max - N * L * lam_max
    e = _positive_root(a + c, alpha1 - K)
    eps2 = _positive_root(b, (k2 - 4 * alpha2) / 2)
    return e, eps2, e


def tolerable_L(N: float, alpha1: float, k1: float, lam_min: float, lam_max: float) -> float | None:
    """Supremum of the L ≥ 0 for which some admissible (ε1, ε3) satisfies eq. ``k1`` with this k1.

    Solves inf_k1(L) = k1 (:func:`k1_infimum` increases in L) for x = NLλ̄:
    (1+α1)² x² + (2a(1+α1) + 4α1) x + a² + 4α1²λ̄ − 2α1 k1 λ̲² = 0.
    Returns ``None`` when even L = 0 is not enough. Every L below the
    returned value works; the value itself does not (strict inequalities).
    """
    a = _a(alpha1, lam_max)
    A2 = (1 + alpha1) ** 2
    B = 2 * a * (1 + alpha1) + 4 * alpha1
    C = a**2 + 4 * alpha1**2 * lam_max - 2 * alpha1 * k1 * lam_min**2
    if not C < 0:
        return None
    # x = −2C / (B + sqrt(B² − 4 A2 C)), with B factored out so that B² cannot overflow
    x = (-2 * C / B) / (1 + math.sqrt(1 - 4 * A2 * (C / B) / B))
    return x / (N * lam_max)


# ---------------------------------------------------------------- constants
def lambda1(lam_min: float, gamma1_max: float, gamma2_max: float) -> float:
    """Eq. ``lambda1``: ½ min{1, λ_min(H), 1/λ_max(Γ1), 1/λ_max(Γ2)}."""
    return 0.5 * min(1.0, lam_min, 1.0 / gamma1_max, 1.0 / gamma2_max)


def lambda2(lam_max: float, gamma1_min: float, gamma2_min: float) -> float:
    """Eq. ``lambda2``: ½ max{1, λ_max(H), 1/λ_min(Γ1), 1/λ_min(Γ2)}."""
    return 0.5 * max(1.0, lam_max, 1.0 / gamma1_min, 1.0 / gamma2_min)


def upsilon(
    N: float,
    lam_min: float,
    lam_max: float,
    k1: float,
    k2: float,
    k3: float,
    k4: float,
    eps_bar1: float,
    eps_bar2: float,
    theta_bar: float,
    eps4: float,
) -> float:
    """Eq. ``upsilon-ball``: λ̄²ε̄1²/(2λ̲²k1) + ε̄2²/(2k2) + (k3+k4)θ̄²/2 + N(1+λ̄)/(2ε4)."""
    return (
        lam_max**2 * eps_bar1**2 / (2 * lam_min**2 * k1)
        + eps_bar2**2 / (2 * k2)
        + (k3 / 2 + k4 / 2) * theta_bar**2
        + N / (2 * eps4) * (1 + lam_max)
    )


def final_set_radius(lam1: float, lam2: float, ups: float, lam4: float) -> float:
    """Radius of 𝒰, eq. ``final-set``: sqrt(λ2 υ/(λ1 λ4)) (the paper prints ``z ≤``; read ‖z‖ ≤)."""
    return math.sqrt(lam2 * ups / (lam1 * lam4))


def compact_domain_radius(lam3: float, lam4: float, rho: Rho) -> float:
    """c_ζ = ρ̄⁻¹(λ3 − λ4 − ρ(0)), eq. ``compact-domain`` (nan when the argument is negative: 𝒟 empty)."""
    return rho.bar_inverse(lam3 - lam4 - rho(0.0))


def initial_set_radius(lam1: float, lam2: float, c_zeta: float, ups: float, lam4: float) -> float:
    """Radius of 𝒮, eq. ``initial-conditions``: sqrt(λ1/λ2) c_ζ − sqrt(υ/λ4) (𝒮 empty when ≤ 0)."""
    return math.sqrt(lam1 / lam2) * c_zeta - math.sqrt(ups / lam4)


# ------------------------------------------------------------ double precision
class _OutOfRange(ArithmeticError):
    """A quantity of the analysis is not representable in double precision (overflow, or lost to rounding)."""


def _require_finite(name: str, value: float) -> float:
    """``value`` if it is a finite float, else :class:`_OutOfRange` naming the quantity."""
    if not math.isfinite(value):
        raise _OutOfRange(f"{name} = {value} is outside double precision")
    return value


def _range_reason(exc: ArithmeticError, g: GainInputs) -> str:
    """Why (part of) the analysis could not be evaluated, for an inconclusive check."""
    if isinstance(exc, _OutOfRange):
        what = str(exc)
    elif isinstance(exc, ZeroDivisionError):
        what = "a quantity underflowed to 0 and is divided by (ZeroDivisionError)"
    else:
        what = f"a power of the inputs exceeds the largest double, 1.8e308 ({type(exc).__name__})"
    extreme = [
        f"{f.name} = {v:g}"
        for f in fields(g)
        if isinstance(v := getattr(g, f.name), (int, float)) and v != 0 and not 1e-100 <= abs(v) <= 1e100
    ]
    return f"not evaluable in double precision: {what}" + (
        f" (extreme inputs: {', '.join(extreme)})" if extreme else ""
    )


# ------------------------------------------------------------------- report
@dataclass(frozen=True)
class GainReport:
    """Result of :func:`verify_gains`; ``to_dict()`` has the keys of ``lbgnn verify-gains --json``."""

    inputs: GainInputs
    mode: str
    graph: dict | None
    lambda_H_min: float
    lambda_H_max: float
    eps_choice: dict
    eps3_min: float
    eps1_min: float
    eps2_max: float
    k1_min: float
    k2_min: float
    k1_inf: float
    k2_inf: float
    k1_min_at_eps: float
    k2_min_at_eps: float
    lambda3: float
    lambda3_terms: tuple[float, ...]
    conditions: tuple[Check, ...]
    theorem: tuple[Check, ...]
    constants: dict
    missing_inputs: tuple[str, ...]
    L_tolerable: float | None
    findings: tuple[str, ...] = field(default_factory=tuple)
    #: why the sufficient conditions could not be evaluated in double precision ("" when they were)
    out_of_range: str = ""

    @property
    def satisfied(self) -> bool:
        """All sufficient gain conditions (eqs. ``epsilon3``…``k2``) hold."""
        return all(c.holds for c in self.conditions)

    @property
    def checks(self) -> tuple[Check, ...]:
        return self.conditions + self.theorem

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    @property
    def exit_ok(self) -> bool:
        """The overall verdict holds, i.e. ``lbgnn verify-gains`` exits 0 (:func:`lbgnn_sym.cli.exit_status`).

        A Theorem-1 item that is inconclusive for missing inputs makes the verdict
        inconclusive, so this is False then (it used to ignore missing inputs, and
        the command exited 0 while printing ``overall verdict: inconclusive``).
        """
        return self.verdict is Verdict.HOLDS

    def to_dict(self) -> dict:
        def cond(c: Check) -> dict:
            ev = c.evidence
            return {
                "name": c.name,
                "lhs": ev.get("lhs"),
                "relation": ev.get("relation"),
                "rhs": ev.get("rhs"),
                "holds": c.holds,
                "verdict": c.verdict.value,
                "reason": c.reason,
            }

        inp = {f.name: getattr(self.inputs, f.name) for f in fields(self.inputs)}
        inp["rho"] = None if self.inputs.rho is None else list(self.inputs.rho.coefficients)
        projection = getattr(self.inputs.rho, "projection", None)  # ρ = min(ρ_T, ρ_P): ρ_P's coefficients too
        if projection is not None:
            inp["rho_projection"] = list(projection)
            inp["rho_form"] = "min(rho, rho_projection)"
        return jsonable(
            {
                "mode": self.mode,
                "graph": self.graph,
                "inputs": inp,
                "lambda_H_min": self.lambda_H_min,
                "lambda_H_max": self.lambda_H_max,
                "eps_choice": self.eps_choice,
                "eps3_min": self.eps3_min,
                "eps1_min": self.eps1_min,
                "eps2_max": self.eps2_max,
                "k1_min": self.k1_min,
                "k2_min": self.k2_min,
                "k1_inf": self.k1_inf,
                "k2_inf_closed_form": self.k2_inf,
                "k1_min_at_eps": self.k1_min_at_eps,
                "k2_min_at_eps": self.k2_min_at_eps,
                "L_tolerable": self.L_tolerable,
                "lambda3": self.lambda3,
                "lambda3_terms": list(self.lambda3_terms),
                "lambda3_term_names": list(LAMBDA3_TERM_NAMES),
                "conditions": [cond(c) for c in self.conditions],
                "satisfied": self.satisfied,
                "theorem": [c.to_dict() for c in self.theorem],
                "constants": self.constants,
                "missing_inputs": list(self.missing_inputs),
                "verdict": self.verdict.value,
                "findings": list(self.findings),
                "out_of_range": self.out_of_range or None,
            }
        )

    def summary(self) -> str:
        g = self.inputs
        where = "" if not self.graph else ": " + self.graph["spec"] + " pinned " + str(self.graph["pinned"])
        if self.out_of_range:
            return "\n".join(
                [
                    f"verify-gains ({self.mode}{where}): N={g.N} n={g.n} L={g.L:g} α1={g.alpha1:g} α2={g.alpha2:g} "
                    f"k1={g.k1:g} k2={g.k2:g} k3={g.k3:g} k4={g.k4:g}",
                    f"  λ_min(H) = {self.lambda_H_min:.6g}   λ_max(H) = {self.lambda_H_max:.6g}",
                    *(f"    [{c.verdict.value:>12}] {c.name}: {c.reason}" for c in self.checks),
                    f"sufficient conditions satisfied: {self.satisfied}; overall verdict: {self.verdict.value}",
                ]
            )
        eps = self.eps_choice
        lines = [
            f"verify-gains ({self.mode}{where}): N={g.N} n={g.n} L={g.L:g} α1={g.alpha1:g} α2={g.alpha2:g} "
            f"k1={g.k1:g} k2={g.k2:g} k3={g.k3:g} k4={g.k4:g}",
            f"  λ_min(H) = {self.lambda_H_min:.6g}   λ_max(H) = {self.lambda_H_max:.6g}",
            f"  ε choice: {eps['how']}  ε1={eps['eps1']:.6g} ε2={eps['eps2']:.6g} ε3={eps['eps3']:.6g}",
            f"  ε3 > {self.eps3_min:.6g}   ε1 > {self.eps1_min:.6g}   ε2 < {self.eps2_max:.6g}",
            f"  required k1 > {self.k1_min:.6g}   k2 > {self.k2_min:.6g}"
            + "   ("
            + ("k1: infimum over admissible ε1, ε3" if self.eps_choice["free_eps1_eps3"] else "k1: at the given ε")
            + "; "
            + ("k2: infimum over admissible ε2" if self.eps_choice["free_eps2"] else "k2: at the given ε2")
            + ")",
            "  tolerable L (with this k1): "
            + ("none (even L = 0 is not enough)" if self.L_tolerable is None else f"L < {self.L_tolerable:.6g}"),
            "  λ3 = " + f"{self.lambda3:.6g}" + "  terms: " + ", ".join(f"{t:.4g}" for t in self.lambda3_terms),
            "  conditions:",
        ]
        for c in self.conditions:
            ev = c.evidence
            lhs, rhs = format_pair(float(ev.get("lhs", math.nan)), float(ev.get("rhs", math.nan)))
            lines.append(f"    [{c.verdict.value:>12}] {c.name}: {lhs} {ev.get('relation')} {rhs}")
        for c in self.conditions:
            if c.verdict is Verdict.INCONCLUSIVE:
                lines.append(f"      ({c.name}: {c.reason})")
        lines.append("  Theorem 1:")
        for c in self.theorem:
            lines.append(f"    [{c.verdict.value:>12}] {c.name}: {c.reason}")
        if self.missing_inputs:
            lines.append("  missing inputs: " + ", ".join(self.missing_inputs))
        for f in self.findings:
            lines.append("  * " + f)
        lines.append(f"sufficient conditions satisfied: {self.satisfied}; overall verdict: {self.verdict.value}")
        return "\n".join(lines)


def _admissible_given_eps(g: GainInputs, lam_max: float) -> None:
    """Bad input: a user-given ε outside its admissible range (eqs. epsilon3, epsilon1, epsilon2)."""
    if g.eps3 is not None:
        lo = _require_finite("eps3_min (eq. epsilon3)", epsilon3_min(g.N, g.L, g.alpha1, lam_max))
        if not g.eps3 > lo:
            raise ValueError(
                f"eps3: expected eps3 > {lo:.6g} (eq. epsilon3: N L λ̄_H (1/(2α1) + 1/2)), got {g.eps3:.6g}"
            )
    if g.eps1 is not None and g.eps3 is not None:
        lo = epsilon1_min(g.N, g.L, g.alpha1, lam_max, g.eps3)
        if not g.eps1 > lo:
            raise ValueError(f"eps1: expected eps1 > {lo:.6g} (eq. epsilon1 at eps3 = {g.eps3:.6g}), got {g.eps1:.6g}")
    if g.eps2 is not None:
        hi = _require_finite("eps2_max (eq. epsilon2)", epsilon2_max(g.alpha2))
        if not g.eps2 < hi:
            raise ValueError(f"eps2: expected 0 < eps2 < {hi:.6g} (eq. epsilon2: 2α2/(1+α2²)), got {g.eps2:.6g}")


def _choose_eps(g: GainInputs, lam_min: float, lam_max: float) -> tuple[float, float, float, dict]:
    k1inf, e1s, e3s = k1_infimum(g.N, g.L, g.alpha1, lam_min, lam_max)
    k2inf, e2s = k2_infimum(g.alpha2)
    m1, m2, m3 = lambda3_maximising_eps(g.N, g.L, g.alpha1, g.alpha2, g.k1, g.k2, lam_min, lam_max)
    how = {}
    # (ε1, ε3): given, or the λ3 maximiser when admissible, else the nudged infimum point
    if g.eps1 is not None and g.eps3 is not None:
        e1, e3, how["eps1_eps3"] = g.eps1, g.eps3, "given"
    elif g.eps3 is not None:  # ε3 given, ε1 free: smallest admissible ε1 minimises k1; use the λ3-best ε1 if admissible
        e3 = g.eps3
        lo = epsilon1_min(g.N, g.L, g.alpha1, lam_max, e3)
        e1, how["eps1_eps3"] = lo * (1 + NUDGE), "eps3 given; eps1 = eps1_min(eps3)(1+1e-9)"
    elif g.eps1 is not None:
        raise ValueError("eps1: give eps3 as well (eq. epsilon1's bound depends on eps3)")
    else:
        T1 = lambda3_terms(g.N, g.L, g.alpha1, g.alpha2, g.k1, g.k2, g.k3, g.k4, lam_min, lam_max, m1, m2, m3)[0]
        if T1 > 0 and m3 > epsilon3_min(g.N, g.L, g.alpha1, lam_max):
            e1, e3, how["eps1_eps3"] = m1, m3, "lambda3-maximising (admissible)"
        else:
            e3 = e3s
            e1 = e1s * (1 + NUDGE)  # = epsilon1_min(e3s): at ε3* = (a+c)/(2α1) the bound of eq. epsilon1 is ε3* itself
            how["eps1_eps3"] = "k1 below inf: infimum point eps1 = eps3 = (a+c)/(2 alpha1), eps1 moved inside by 1e-9"
    if g.eps2 is not None:
        e2, how["eps2"] = g.eps2, "given"
    elif (
        m2 < e2s
        and lambda3_terms(g.N, g.L, g.alpha1, g.alpha2, g.k1, g.k2, g.k3, g.k4, lam_min, lam_max, e1, m2, e3)[1] > 0
    ):
        e2, how["eps2"] = m2, "lambda3-maximising (admissible)"
    else:
        e2, how["eps2"] = e2s * (1 - NUDGE), "k2 below inf: eps2 = eps2_max (1 - 1e-9)"
    choice = {
        "free": g.eps1 is None and g.eps2 is None and g.eps3 is None,
        "free_eps1_eps3": g.eps1 is None and g.eps3 is None,
        "free_eps2": g.eps2 is None,
        "how": "; ".join(f"{k}: {v}" for k, v in how.items()),
        "eps1": e1,
        "eps2": e2,
        "eps3": e3,
        "k1_infimum_point": {"eps1": e1s, "eps3": e3s, "note": "boundary of the open admissible set; not attained"},
        "k2_infimum_point": {"eps2": e2s, "note": "boundary eps2 = 2 alpha2/(1+alpha2^2); not attained"},
        "lambda3_maximiser": {"eps1": m1, "eps2": m2, "eps3": m3},
    }
    return e1, e2, e3, choice


def verify_gains(
    inputs: GainInputs,
    graph: GraphLike | None = None,
    pinned: Iterable[int] | None = None,
    *,
    graph_spec: str | None = None,
    lambda_H: tuple[float, float] | None = None,
) -> GainReport:
    """Evaluate the paper's sufficient gain conditions and Theorem-1 constants.

    Parameters
    ----------
    inputs : GainInputs
    graph : adjacency (N × N) or networkx graph, optional
        Centralised mode: exact eigenvalues of H for this graph and ``pinned``.
        Without it, decentralised mode: Lemma ``lambda-bounds`` from N alone.
    pinned : iterable of node indices, optional
        Pinned agents (b_i = 1); default the even agents 0, 2, 4, … (the
        paper's study pins half the agents).
    graph_spec : str, optional
        Label for the report (e.g. ``"path"``).
    lambda_H : (float, float), optional
        (λ_min(H), λ_max(H)) of H = (L_G + B) ⊗ I_n for ``graph`` and ``pinned``
        (eq. ``graph-interaction-matrix``), when the caller has them already
        (:attr:`verification.theorem.synthesis.SynthesisProblem.lambda_H`, computed by
        :func:`lambda_h_exact` as here): the eigendecomposition is then skipped. Only with
        a graph; 0 < λ_min ≤ λ_max.

    Returns
    -------
    GainReport
        The conditions, Theorem 1's checks (eqs. ``compact-domain``, ``initial-conditions`` and
        λ3 > λ4 + ρ(radius of 𝒰); with ``inputs.domain_radius`` also c ≤ c_ζ) and the constants.

    Examples
    --------
    One pinned agent (λ̲_H = 1, λ̄_H ≤ 2 from N alone), given ε's, ρ(s) = 0.01 + 0.001 s:
    λ3 = 0.1, c_ζ = ρ̄⁻¹(0.1 − 0.05 − 0.01) = 40 and radius(𝒮) = √(λ1/λ2)·40 − √(υ/λ4).

    >>> import dataclasses
    >>> from verification.theorem.gains import GainInputs, verify_gains
    >>> g = GainInputs(N=1, n=1, L=1.0, alpha1=1.0, alpha2=1.0, k1=40.0, k2=10.0, k3=0.2, k4=0.4,
    ...                gamma1=0.5, gamma2=0.5, eps1=4.0, eps2=0.5, eps3=4.0, eps_bar1=1.0, eps_bar2=2.0,
    ...                theta_bar=1.0, eps4=1.0, lambda4=0.05, rho=(0.01, 0.001))
    >>> report = verify_gains(g)
    >>> report.verdict.value, round(report.lambda3, 9), round(report.constants["c_zeta"], 6)
    ('holds', 0.1, 40.0)
    >>> round(report.constants["radius_S"], 4)
    21.8811

    A domain capped at c = 20 ≤ c_ζ gives the smaller 𝒮_c; a c above c_ζ is violated:

    >>> capped = verify_gains(dataclasses.replace(g, domain_radius=20.0))
    >>> capped.verdict.value, round(capped.constants["radius_S"], 4)
    ('holds', 7.739)
    >>> verify_gains(dataclasses.replace(g, domain_radius=41.0)).verdict.value
    'violated'
    """
    if not isinstance(inputs, GainInputs):
        raise ValueError(f"inputs: expected a GainInputs, got {type(inputs).__name__}")
    g = inputs
    if graph is None:
        if pinned is not None:
            raise ValueError("pinned: only meaningful with a graph (centralised mode)")
        if lambda_H is not None:
            raise ValueError("lambda_H: only meaningful with a graph (centralised mode)")
        lam_min, lam_max = lambda_h_bounds(g.N)
        mode, ginfo = "decentralised", None
    else:
        lam_min, lam_max, ginfo = _centralised_eigenvalues(g, graph, pinned, graph_spec, lambda_H)
        mode = "centralised"

    try:
        _admissible_given_eps(g, lam_max)
        e1, e2, e3, choice = _choose_eps(g, lam_min, lam_max)
        suff = _sufficient_conditions(g, lam_min, lam_max, e1, e2, e3, choice)
        L_tol = tolerable_L(g.N, g.alpha1, g.k1, lam_min, lam_max)
        if L_tol is not None:
            _require_finite("tolerable L", L_tol)
        k1_inf_L0 = _require_finite("inf k1 at L = 0", k1_infimum(g.N, 0.0, g.alpha1, lam_min, lam_max)[0])
    except ArithmeticError as exc:  # OverflowError, ZeroDivisionError, _OutOfRange
        return _out_of_range_report(g, mode, ginfo, lam_min, lam_max, _range_reason(exc, g))

    lam1 = lambda1(lam_min, g.gamma1, g.gamma2)
    lam2 = lambda2(lam_max, g.gamma1, g.gamma2)
    constants: dict[str, Any] = {
        "lambda1": lam1,
        "lambda2": lam2,
        "Gamma1": f"{g.gamma1:g} I_p",
        "Gamma2": f"{g.gamma2:g} I_p",
        "k1_inf_at_L0": k1_inf_L0,
    }
    missing = _missing_theorem_inputs(g)
    theorem, floor = _theorem_part(g, lam_min, lam_max, suff.lam3, lam1, lam2, missing, constants)
    findings = _findings(g, mode, lam_min, lam_max, suff, L_tol, k1_inf_L0, floor)

    return GainReport(
        inputs=g,
        mode=mode,
        graph=ginfo,
        lambda_H_min=lam_min,
        lambda_H_max=lam_max,
        eps_choice=choice,
        eps3_min=suff.e3min,
        eps1_min=suff.e1min,
        eps2_max=suff.e2max,
        k1_min=suff.k1inf if choice["free_eps1_eps3"] else suff.k1_at,
        k2_min=suff.k2inf if choice["free_eps2"] else suff.k2_at,
        k1_inf=suff.k1inf,
        k2_inf=suff.k2inf,
        k1_min_at_eps=suff.k1_at,
        k2_min_at_eps=suff.k2_at,
        lambda3=suff.lam3,
        lambda3_terms=suff.terms,
        conditions=suff.conditions,
        theorem=tuple(theorem),
        constants=constants,
        missing_inputs=tuple(missing),
        L_tolerable=L_tol,
        findings=tuple(findings),
    )


def _theorem_part(
    g: GainInputs,
    lam_min: float,
    lam_max: float,
    lam3: float,
    lam1: float,
    lam2: float,
    missing: list[str],
    constants: dict[str, Any],
) -> tuple[list[Check], float]:
    """Theorem 1's checks and the floor of radius_U / θ̄ (also into ``constants``); ``inconclusive``/NaN on overflow."""
    try:
        r_U, r_S = _theorem_constants(g, lam_min, lam_max, lam3, lam1, lam2, missing, constants)
        theorem = _theorem_checks(g, lam3, r_U, r_S, missing, constants)
        floor = _require_finite("radius_U floor", math.sqrt(lam2 * (g.k3 + g.k4) / (lam1 * min(g.k3, g.k4))))
        constants["radius_U_floor_over_theta_bar"] = floor
        constants["radius_U_floor_any_gains_over_theta_bar"] = _any_gains_floor(lam_min, lam_max)
    except ArithmeticError as exc:
        reason = _range_reason(exc, g)
        names = ("Theorem 1: lambda3 > lambda4 + rho(radius_U)", "initial-conditions: S nonempty (radius_S > 0)")
        return [Check(name, Verdict.INCONCLUSIVE, {"error": str(exc)}, reason=reason) for name in names], math.nan
    return list(theorem), floor


def _any_gains_floor(lam_min: float, lam_max: float) -> float:
    """radius of 𝒰 / θ̄ can never go below sqrt(2 max(1, λ̄_H) / min(1, λ_H)), whatever the gains.

    λ1 ≤ ½ min(1, λ_H) and λ2 ≥ ½ max(1, λ̄_H) (eqs. ``lambda1``, ``lambda2``)
    and (k3 + k4)/min(k3, k4) ≥ 2 in the floor of :func:`_theorem_part`.
    """
    return math.sqrt(2 * max(1.0, lam_max) / min(1.0, lam_min))


def _out_of_range_report(
    g: GainInputs, mode: str, ginfo: dict | None, lam_min: float, lam_max: float, reason: str
) -> GainReport:
    """The report when the sufficient conditions cannot be evaluated in double precision: ``inconclusive``, with why.

    The thresholds and ε are not reported (NaN): no number that overflowed is passed on as a result.
    """
    nan = float("nan")
    check = Check(
        "sufficient gain conditions (eqs. epsilon3 ... k2, lambda-3)", Verdict.INCONCLUSIVE, {}, reason=reason
    )
    theorem = Check("Theorem 1: lambda3 > lambda4 + rho(radius_U)", Verdict.INCONCLUSIVE, {}, reason=reason)
    choice = {"free": None, "free_eps1_eps3": None, "free_eps2": None, "how": "not evaluated: " + reason}
    return GainReport(
        inputs=g,
        mode=mode,
        graph=ginfo,
        lambda_H_min=lam_min,
        lambda_H_max=lam_max,
        eps_choice=choice,
        eps3_min=nan,
        eps1_min=nan,
        eps2_max=nan,
        k1_min=nan,
        k2_min=nan,
        k1_inf=nan,
        k2_inf=nan,
        k1_min_at_eps=nan,
        k2_min_at_eps=nan,
        lambda3=nan,
        lambda3_terms=(),
        conditions=(check,),
        theorem=(theorem,),
        constants={},
        missing_inputs=tuple(_missing_theorem_inputs(g)),
        L_tolerable=None,
        findings=(reason,),
        out_of_range=reason,
    )


def _given_lambda_h(lambda_H: Any) -> tuple[float, float]:
    """``lambda_H`` = (λ_min(H), λ_max(H)) as given to :func:`verify_gains`, checked (0 < λ_min ≤ λ_max)."""
    try:
        lo, hi = lambda_H
    except (TypeError, ValueError) as exc:
        raise ValueError(f"lambda_H: expected (lambda_min, lambda_max), got {lambda_H!r}") from exc
    lo, hi = check_positive(lo, "lambda_H"), check_positive(hi, "lambda_H")
    if not lo <= hi:
        raise ValueError(f"lambda_H: expected lambda_min <= lambda_max, got {lambda_H!r}")
    return lo, hi


def _centralised_eigenvalues(
    g: GainInputs,
    graph: GraphLike | None,
    pinned: Iterable[int] | None,
    graph_spec: str | None,
    lambda_H: tuple[float, float] | None = None,
) -> tuple[float, float, dict]:
    """λ_min(H), λ_max(H) of ``graph`` with ``pinned`` (default: the even agents) and the report's graph entry.

    ``lambda_H``: the two eigenvalues when the caller has them (no eigendecomposition then).
    """
    A = as_adjacency(graph)
    if A.shape[0] != g.N:
        raise ValueError(f"graph: expected {g.N} nodes (N), got {A.shape[0]}")
    pins = list(range(0, g.N, 2)) if pinned is None else sorted({int(p) for p in pinned})
    for p in pins:
        if not 0 <= p < g.N:
            raise ValueError(f"pinned: expected node indices in 0..{g.N - 1}, got {p}")
    b = np.zeros(g.N)
    b[pins] = 1.0
    lam_min, lam_max = lambda_h_exact(A, b, g.n) if lambda_H is None else _given_lambda_h(lambda_H)
    bmin, bmax = lambda_h_bounds(g.N)
    ginfo = {
        "spec": graph_spec or "adjacency",
        "pinned": pins,
        "edges": [[int(i), int(j)] for i, j in zip(*np.nonzero(np.triu(A)), strict=True)],
        "lemma_bounds": {"lambda_min_bound": bmin, "lambda_max_bound": bmax},
    }
    return lam_min, lam_max, ginfo


@dataclass(frozen=True)
class _Sufficient:
    """The ε bounds, the k thresholds, the λ3 terms and the checks of eqs. ``epsilon3`` … ``k2``, ``lambda-3``."""

    e3min: float
    e1min: float
    e2max: float
    k1_at: float
    k2_at: float
    k1inf: float
    k2inf: float
    terms: tuple[float, ...]
    lam3: float
    conditions: tuple[Check, ...]


def _sufficient_conditions(
    g: GainInputs, lam_min: float, lam_max: float, e1: float, e2: float, e3: float, choice: dict
) -> _Sufficient:
    """The sufficient gain conditions at the chosen ε (and, for a free ε, the 'exists ε' form of eqs. k1, k2)."""
    args = (g.N, g.L, g.alpha1)
    e3min = epsilon3_min(*args, lam_max)
    e1min = _epsilon1_bound(g, lam_max, e3, choice) if e3 > e3min else float("inf")
    e2max = epsilon2_max(g.alpha2)
    k1_at = k1_min(*args, lam_min, lam_max, e1, e3)
    k2_at = k2_min(g.alpha2, e2)
    k1inf = k1_infimum(*args, lam_min, lam_max)[0]
    k2inf = k2_infimum(g.alpha2)[0]
    terms = lambda3_terms(g.N, g.L, g.alpha1, g.alpha2, g.k1, g.k2, g.k3, g.k4, lam_min, lam_max, e1, e2, e3)
    for name, value in (
        ("eps3_min", e3min),
        ("eps2_max", e2max),
        ("k1 threshold at eps", k1_at),
        ("k2 threshold at eps", k2_at),
        ("inf k1", k1inf),
        ("inf k2", k2inf),
        *((f"lambda-3 term {t + 1}", v) for t, v in enumerate(terms)),
    ):
        _require_finite(name, value)
    lam3 = min(terms)
    conds = [
        compare("epsilon3", e3, ">", e3min),
        compare("epsilon1", e1, ">", e1min),
        compare("epsilon2", e2, "<", e2max),
        compare("k1", g.k1, ">", k1_at),
        compare("k2", g.k2, ">", k2_at),
    ]
    if choice["free_eps1_eps3"]:
        conds.append(compare("k1 > inf over admissible eps (exists eps)", g.k1, ">", k1inf))
    if choice["free_eps2"]:
        conds.append(compare("k2 > inf over admissible eps (exists eps)", g.k2, ">", k2inf))
    conds.append(compare("lambda-3 > 0", lam3, ">", 0.0, evidence={"terms": list(terms)}))
    return _Sufficient(e3min, e1min, e2max, k1_at, k2_at, k1inf, k2inf, terms, lam3, tuple(conds))


def _epsilon1_bound(g: GainInputs, lam_max: float, e3: float, choice: dict) -> float:
    """Eq. ``epsilon1``'s bound at ε3 > eq. ``epsilon3``'s; a denominator lost to rounding is a range error."""
    try:
        return epsilon1_min(g.N, g.L, g.alpha1, lam_max, e3)
    except ValueError:
        if not choice["free_eps1_eps3"] and g.eps3 is not None:
            raise  # a given ε3 too close to its bound: bad input
        raise _OutOfRange(
            "the denominator 2 alpha1 - N L lam_max (1+alpha1)/eps3 of eq. epsilon1 is lost to rounding "
            f"(alpha1 = {g.alpha1:g}, N L = {g.N * g.L:g})"
        ) from None


#: Inputs of eq. ``upsilon-ball`` (υ).
_UPSILON_INPUTS = ("eps_bar1", "eps_bar2", "theta_bar", "eps4")


def _missing_theorem_inputs(g: GainInputs) -> list[str]:
    """The optional Theorem-1 inputs that are not given (υ's, then λ4, then ρ)."""
    missing = [k for k in _UPSILON_INPUTS if getattr(g, k) is None]
    if g.lambda4 is None:
        missing.append("lambda4")
    if g.rho is None:
        missing.append("rho")
    return missing


def _theorem_constants(
    g: GainInputs,
    lam_min: float,
    lam_max: float,
    lam3: float,
    lam1: float,
    lam2: float,
    missing: list[str],
    constants: dict[str, Any],
) -> tuple[float, float]:
    """Add υ, the radius of 𝒰, λ3 − λ4 − ρ(0), c_ζ and the radius of 𝒮 to ``constants`` as far as the inputs allow.

    𝒮 is 𝒮_c with c = ``g.domain_radius`` when given (also under ``domain_radius``; radius_S NaN
    when c > c_ζ), else c = c_ζ. Returns ``(radius_U, radius_S)``, NaN where not computed.
    """
    ups = r_U = r_S = float("nan")
    if not any(k in missing for k in _UPSILON_INPUTS):
        assert g.eps_bar1 is not None and g.eps_bar2 is not None and g.theta_bar is not None and g.eps4 is not None
        ups = upsilon(g.N, lam_min, lam_max, g.k1, g.k2, g.k3, g.k4, g.eps_bar1, g.eps_bar2, g.theta_bar, g.eps4)
        constants["upsilon"] = ups
    if "upsilon" in constants and g.lambda4 is not None:
        r_U = final_set_radius(lam1, lam2, ups, g.lambda4)
        constants["radius_U"] = r_U
    if g.rho is not None and g.lambda4 is not None:
        constants["lambda3_minus_lambda4_minus_rho0"] = lam3 - g.lambda4 - g.rho(0.0)
        cz = compact_domain_radius(lam3, g.lambda4, g.rho)
        constants["c_zeta"] = cz
        c = cz
        if g.domain_radius is not None:
            constants["domain_radius"] = g.domain_radius
            c = g.domain_radius if g.domain_radius <= cz else float("nan")  # NaN ≤ cz is False: nan
        if "upsilon" in constants:
            r_S = (
                initial_set_radius(lam1, lam2, c, ups, g.lambda4)
                if math.isfinite(c)
                else (float("inf") if c == float("inf") else float("nan"))
            )
            constants["radius_S"] = r_S
    return r_U, r_S


def _domain_radius_check(c: float, c_zeta: float) -> Check:
    """The given domain radius c against the maximal c_ζ = ρ̄⁻¹(λ3 − λ4 − ρ(0)): 𝒟_c ⊂ 𝒟 needs c ≤ c_ζ."""
    return compare(
        "compact-domain: domain radius c <= c_zeta = rho-bar^-1(lambda3 - lambda4 - rho(0))",
        c,
        "<=",
        c_zeta,
        evidence={"domain_radius": c, "c_zeta": c_zeta},
    )


def _theorem_checks(
    g: GainInputs, lam3: float, r_U: float, r_S: float, missing: list[str], constants: dict[str, Any]
) -> list[Check]:
    """Eq. ``compact-domain`` (𝒟 nonempty), Theorem 1's λ3 > λ4 + ρ(radius of 𝒰) and eq. ``initial-conditions``."""
    theorem: list[Check] = []
    if g.rho is not None and g.lambda4 is not None:
        arg = constants["lambda3_minus_lambda4_minus_rho0"]
        theorem.append(compare("compact-domain nonempty: lambda3 - lambda4 - rho(0) > 0", arg, ">", 0.0))
        if g.domain_radius is not None:
            theorem.append(_domain_radius_check(g.domain_radius, constants["c_zeta"]))
    reason_missing = "missing inputs: " + ", ".join(missing)
    if "radius_U" in constants and not math.isfinite(r_U) and g.rho is not None:
        theorem.append(
            Check(
                "Theorem 1: lambda3 > lambda4 + rho(radius_U)",
                Verdict.INCONCLUSIVE,
                {"radius_U": r_U},
                reason=f"radius_U = {r_U} is outside double precision (sqrt(lambda2 upsilon/(lambda1 lambda4)))",
            )
        )
    elif math.isfinite(r_U) and g.rho is not None and g.lambda4 is not None:
        theorem.append(
            compare(
                "Theorem 1: lambda3 > lambda4 + rho(radius_U)",
                lam3,
                ">",
                g.lambda4 + g.rho(r_U),
                evidence={"radius_U": r_U},
            )
        )
    else:
        theorem.append(
            Check(
                "Theorem 1: lambda3 > lambda4 + rho(radius_U)",
                Verdict.INCONCLUSIVE,
                {"missing_inputs": missing},
                reason=reason_missing,
            )
        )
    if g.rho is not None and g.lambda4 is not None and not constants["lambda3_minus_lambda4_minus_rho0"] > 0:
        theorem.append(
            Check(
                "initial-conditions: S nonempty (radius_S > 0)",
                Verdict.VIOLATED,
                {"lambda3_minus_lambda4_minus_rho0": constants["lambda3_minus_lambda4_minus_rho0"]},
                reason="lambda3 - lambda4 - rho(0) <= 0: rho-bar^-1 undefined, D and hence S are empty",
                counterexample={"lambda3": lam3, "lambda4": g.lambda4, "rho0": g.rho(0.0)},
            )
        )
    elif "radius_S" in constants:
        if r_S == float("inf"):
            theorem.append(
                Check(
                    "initial-conditions: S nonempty",
                    Verdict.HOLDS,
                    {"radius_S": r_S},
                    reason=(
                        "rho constant: the bound holds on the whole space "
                        "(rho-bar not invertible; the paper wants rho strictly increasing)"
                    ),
                )
            )
        else:
            theorem.append(compare("initial-conditions: S nonempty (radius_S > 0)", r_S, ">", 0.0))
    else:
        theorem.append(
            Check(
                "initial-conditions: S nonempty (radius_S > 0)",
                Verdict.INCONCLUSIVE,
                {"missing_inputs": missing},
                reason=reason_missing,
            )
        )
    return theorem


def _findings(
    g: GainInputs,
    mode: str,
    lam_min: float,
    lam_max: float,
    suff: _Sufficient,
    L_tol: float | None,
    k1_inf_at_L0: float,
    floor: float,
) -> list[str]:
    """The report's plain-language findings: what the numbers mean for the given gains."""
    k1inf, k2inf = suff.k1inf, suff.k2inf
    findings = []
    if mode == "decentralised":
        findings.append(
            f"lambda_H_min = {lam_min:.6g} is the lemma's value 2(1+cos(2N pi/(2N+1))) "
            "(a lower bound over graphs and pinnings); "
            f"lambda_H_max = N+1 = {lam_max:g} is an upper bound; both are used in the conservative direction"
        )
    if g.k1 > k1inf:
        findings.append(f"k1 = {g.k1:g} > inf k1 = {k1inf:.6g}: eq. k1 can be met")
    else:
        findings.append(
            f"k1 = {g.k1:g} violates eq. k1 for every admissible eps: "
            f"inf k1 = {k1inf:.6g} ({k1inf / g.k1:.3g} x the given k1)"
        )
    findings.append(
        f"k2 = {g.k2:g} {'>' if g.k2 > k2inf else '<='} inf k2 = 2 alpha2 + (1+alpha2^2)^2/(2 alpha2) = {k2inf:.6g}"
    )
    if L_tol is None:
        findings.append(
            f"no Lipschitz constant L >= 0 is tolerable with k1 = {g.k1:g} (even L = 0 needs k1 > {k1_inf_at_L0:.6g})"
        )
    else:
        findings.append(f"with k1 = {g.k1:g} the sufficient conditions can be met exactly for L < {L_tol:.6g}")
    findings.append("lambda3 <= min(k3, k4)/2 = %.6g whatever k1, k2 are (terms 5 and 6)" % (min(g.k3, g.k4) / 2))
    if math.isfinite(floor):
        findings.append(_floor_finding(g, mode, lam_min, lam_max, floor, suff.lam3))
    return findings


def _floor_finding(g: GainInputs, mode: str, lam_min: float, lam_max: float, floor: float, lam3: float) -> str:
    """How far the radius of 𝒰 (eq. ``final-set``) lies above θ̄, and what that number depends on."""
    where = (
        "with the two decentralised bounds together (no single graph attains both)"
        if mode == "decentralised"
        else "for this graph"
    )
    return (
        f"for any gains with these k3 = {g.k3:g}, k4 = {g.k4:g}, Gamma1 = {g.gamma1:g} I, Gamma2 = {g.gamma2:g} I "
        "and any admissible lambda4 < lambda3 <= min(k3,k4)/2, the radius of U exceeds "
        f"theta_bar sqrt(lambda2 (k3+k4)/(lambda1 min(k3,k4))) = {floor:.4g} theta_bar "
        f"(the theta_bar term of eq. upsilon-ball; {where}: lambda_H in [{lam_min:.4g}, {lam_max:.4g}]); "
        "whatever the gains, sqrt(2 max(1, lambda_H_max)/min(1, lambda_H_min)) = "
        f"{_any_gains_floor(lam_min, lam_max):.4g} theta_bar remains (at least 2 theta_bar on any graph with N >= 2)"
        + (f"; with these gains lambda3 = {lam3:.4g} <= 0, so no lambda4 is admissible at all" if lam3 <= 0 else "")
    )
