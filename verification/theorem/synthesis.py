"""Gain synthesis for Theorem 1: admissible gains with every margin, or a proof that none exist.

The hypotheses of Theorem ``thm:stability-result`` are the sufficient conditions
(eqs. ``epsilon3`` … ``k2``), λ3 > λ4 + ρ(radius of 𝒰), and ζ(t0) ∈ 𝒮 (eq.
``initial-conditions``); with ρ from :mod:`verification.theorem.rho` the domain radius is
c_ζ = ρ̄⁻¹(λ3 − λ4 − ρ(0)) (eq. ``compact-domain``; ρ(0) = 0 unless ρ covers the cross-node
term G, below). ρ is the
projection-aware min(ρ_T, ρ_P) (:class:`~verification.theorem.rho.ProjectedRho`, T = θ̄ + θ̄*;
``SynthesisProblem.projection=False`` gives ρ_T alone), everywhere below: 𝒟, 𝒮, 𝒰, the
cells, both tails and :func:`rho_relaxation`. ``docs/theorem.md`` derives the search below.

**A domain below the maximal one.** The paper's 𝒟 takes the maximal c_ζ. Any
0 < c ≤ c_ζ serves the proof as well (``GainInputs.domain_radius``): ρ is nondecreasing, so
ρ(‖ζ‖) ≤ λ3 − λ4 on 𝒟_c = {‖z‖ ≤ c} and eq. ``lyap-dot-small`` holds while ζ ∈ 𝒟_c; the
chain to eq. ``norm-zeta-upper-bound`` is unchanged, and eq. ``s-def`` with c in place of c_ζ,
i.e. ζ(t0) ∈ 𝒮_c = {‖z‖ < √(λ1/λ2)c − √(υ/λ4)}, gives ‖ζ(t)‖ < c: ζ never leaves 𝒟_c, and
ε̄1, ε̄2 are needed only on the input sets of 𝒟_c. Since radius(𝒮_c) ≤ radius(𝒮), the
necessary condition below covers every c. The construction
therefore also tries c = (1 + μ)c_need (μ in ``SynthesisProblem.domain_margins``), with
c_need the c at which ζ(t0) reaches the boundary of 𝒮_c for the construction's largest υ,
so that the smallest-k1 candidate does not pay for a domain it does not need.

Two corrections to the paper's constants are applied throughout: υ's θ̄² becomes
θ̄_υ² = N(1 + λ)²/(1 + 2λ)·θ̄*², λ = λ_max(L_G) (:attr:`SynthesisProblem.upsilon_theta_bar`:
the 𝒥θ* term that eq. ``aleph-ensemble-1`` drops, and the per-node search space), and θ*
lies in the projection's inner ball (radius θ̄* = θ̄/√(1 + ε)).

**A necessary condition** (used for the proof of non-existence). Every admissible
choice has λ3 ≤ min(α1, α2, k3/2, k4/2) (eq. ``lambda-3``), so with m = λ3 and
t = λ4/m ∈ (0, 1): α1, α2 ≥ m, k3 + k4 ≥ 4m, hence υ ≥ 2mθ̄_υ² (eq. ``upsilon-ball``);
ρ is non-decreasing in α1, α2 (they only widen the inputs), so c_ζ ≤ ρ_m⁻¹(m(1 − t))
with ρ_m the ρ at α1 = α2 = m; λ1/λ2 ≤ r_ℋ = min(1, λ̲_ℋ)/max(1, λ̄_ℋ) (eqs. ``lambda1``,
``lambda2``); and ‖ζ(t0)‖ ≥ Z(m) = its smallest value over α1, α2 ≥ m. Hence

    radius(𝒮) − ‖ζ(t0)‖ ≤ U(m, t) = √r_ℋ ρ_m⁻¹(m(1 − t)) − θ̄_υ √(2/t) − Z(m).

On a cell [m_a, m_b] × (t_a, t_b] every term is monotone, so
U ≤ √r_ℋ ρ_{m_a}⁻¹(m_b(1 − t_a)) − θ̄_υ√(2/t_b) − Z(m_a): if this is ≤ 0 on every cell
of a cover of [m_lo, m_hi] × (0, 1), no gains with λ3 in [m_lo, m_hi] satisfy the
hypotheses with this ρ — whatever ε1…ε4, k1, k2, Γ and L.

**The cross-node term G** (networks of two or more hidden layers; ``SynthesisProblem.cross1``,
``cross2``). The certified ρ is then ρ + ρ_G with ρ_G = ε4 K (:mod:`verification.theorem.rho`),
so ρ(0) = ε4 K(0) > 0 and 𝒟 needs ε4 K(0) < λ3 − λ4. The necessary condition keeps ρ without
ρ_G, a lower bound of ρ for every ε4, and adds υ's floor: ε4 < m_b(1 − t_a)/K(0) on the cell, so
υ's ε4-term exceeds F = N(1 + λ̄)K(0)/(2 m_b(1 − t_a)) and the υ-term becomes
√(2θ̄_υ²/t_b + F/(t_b m_b)). Without cross-node bounds (``cross1 = cross2 = None``) the floor is
0, which is still sound for refusing: adding G only raises ρ and υ.

**A construction** (used where U > 0). At a point (m, t): α1 = α2 = m/(1 − η),
k3 = k4 = 2m, λ4 = tm, ε1, ε2, ε3 that cost each of the first two λ3-terms a
fraction η, k1 and k2 just above what makes their λ3-terms equal m *and* the
ε̄-terms of υ at most a fraction δ of 2mθ̄_υ², ε4 such that N(1 + λ̄)/(2ε4) is too unless
ρ_G(0) = ε4 K(0) would then exceed ``g_share``·(λ3 − λ4) (then ε4 = g_share·(λ3 − λ4)/K(0)),
Γ1 = Γ2 = I, and c_ζ = ρ̄⁻¹(λ3 − λ4 − ρ(0)) with the complete ρ. ε̄1, ε̄2 are upper bounds
on the input sets of 𝒟_c, c = c_ζ or the cap (from :class:`ApproximationBounds`). The candidate is then checked by
:func:`verification.theorem.gains.verify_gains` (the one home of every formula, given θ̄_υ as
``theta_bar_upsilon``, the radius of υ's θ̄-term, and the problem's λ̲_ℋ, λ̄_ℋ) and by
‖ζ(t0)‖ < radius(𝒮); it is admissible only when ρ is complete (G vanishes, or ρ_G is
included: :attr:`~verification.theorem.rho.TheoremRho.complete`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from lbgnn_sym.graph import laplacian, pinning
from lbgnn_sym.intervals import up
from lbgnn_sym.validation import check_int, check_nonnegative, check_positive
from lbgnn_sym.verdict import Check, Verdict, format_pair

from .gains import (
    GainInputs,
    GainReport,
    Rho,
    compact_domain_radius,
    initial_set_radius,
    lambda1,
    lambda2,
    lambda_h_exact,
    verify_gains,
)
from .rho import (
    CrossNodeBound,
    JointHessianBound,
    ProjectedRho,
    TheoremRho,
    input_gains,
    projection_lower_constants,
    theorem_rho,
)

#: a cell (m_a, m_b, t_a, t_b) of the necessary condition's cover: λ3 ∈ [m_a, m_b], λ4/λ3 ∈ (t_a, t_b]
Cell = tuple[float, float, float, float]
#: a cell with its bound of radius(𝒮) − ‖ζ(t0)‖ (inf for a cell left unexamined)
Bounded = tuple[Cell, float]

__all__ = [
    "ZetaStart",
    "ApproximationBounds",
    "SynthesisProblem",
    "Candidate",
    "SynthesisResult",
    "TailBounds",
    "TheoremConstants",
    "necessary_bound",
    "construct",
    "synthesize",
    "InitialSetBracket",
    "initial_set_bracket",
    "rho_relaxation",
]


@dataclass(frozen=True)
class ZetaStart:
    """The parts of ζ(t0) that the state fixes, and a bound on the rest.

    ``qtilde``, ``qtilde_dot``, ``ehat``, ``ehat_dot``: q̃(t0), its derivative, ê(t0) and its
    derivative, each ``n x N`` (metres, m/s). ``theta_tilde_upper``: an upper bound of
    ‖[θ̃1(t0); θ̃2(t0)]‖ (θ* is unknown; with ‖θ*_j‖ ≤ θ̄*, the square root of Σ_j (θ̄* + ‖θ̂_j(t0)‖)²
    over the nodes of both networks bounds it). r1 = q̃̇ + α1 q̃ and r2 = ê̇ + α2 ê depend on α.
    """

    qtilde: np.ndarray
    qtilde_dot: np.ndarray
    ehat: np.ndarray
    ehat_dot: np.ndarray
    theta_tilde_upper: float

    def __post_init__(self) -> None:
        shape = None
        for name in ("qtilde", "qtilde_dot", "ehat", "ehat_dot"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: expected a finite n x N array, got shape {a.shape}")
            if shape is not None and a.shape != shape:
                raise ValueError(f"{name}: expected shape {shape} like qtilde, got {a.shape}")
            shape = a.shape
            object.__setattr__(self, name, a)
        object.__setattr__(self, "theta_tilde_upper", check_nonnegative(self.theta_tilde_upper, "theta_tilde_upper"))

    def norm(self, alpha1: float, alpha2: float) -> float:
        """‖ζ(t0)‖ with the θ̃ part at its upper bound (an upper bound of ‖ζ(t0)‖)."""
        r1 = self.qtilde_dot + alpha1 * self.qtilde
        r2 = self.ehat_dot + alpha2 * self.ehat
        parts = [self.qtilde, self.ehat, r1, r2]
        return math.sqrt(sum(float(np.sum(p * p)) for p in parts) + self.theta_tilde_upper**2)

    def known_norm_lower(self, alpha_min: float) -> float:
        """min over α1, α2 ≥ alpha_min of ‖(q̃, ê, r1, r2)‖ — Z(m) without the unknown θ̃ part."""
        base = float(np.sum(self.qtilde**2) + np.sum(self.ehat**2))
        return math.sqrt(
            base + _min_sq(self.qtilde_dot, self.qtilde, alpha_min) + _min_sq(self.ehat_dot, self.ehat, alpha_min)
        )


def _min_sq(d: np.ndarray, x: np.ndarray, alpha_min: float) -> float:
    """min over α ≥ alpha_min of ‖d + α x‖² (a convex quadratic in α)."""
    xx = float(np.sum(x * x))
    best = alpha_min if xx == 0 else max(alpha_min, -float(np.sum(d * x)) / xx)
    return float(np.sum((d + best * x) ** 2))


@dataclass(frozen=True)
class ApproximationBounds:
    """Upper bounds of ε̄1, ε̄2 as functions of the per-node input radii (Remark ``rem:univ-approx``).

    ``drift_sup(R)`` ≥ sup ‖f(Q)‖ over ‖Q‖ ≤ R (m/s²); ``interaction_sup(R)`` ≥ sup ‖h(R_i)‖
    when every agent has ‖Q_m‖ ≤ R; ``phi1_sup``, ``phi2_sup`` ≥ sup ‖Φ_y(κ, θ)‖ of the
    ensemble over the weight set (e.g. :func:`verification.theorem.ideal_weights.output_bound`).
    Then ε̄_y ≤ √N sup‖target‖ + sup‖Φ_y‖, valid for every θ* in the search space.
    """

    drift_sup: Callable[[float], float]
    interaction_sup: Callable[[float], float]
    phi1_sup: float
    phi2_sup: float

    def eps_bars(self, n_agents: int, radius1: float, radius2: float) -> tuple[float, float]:
        root = math.sqrt(n_agents) * (1 + 1e-15)
        e1 = root * float(self.drift_sup(radius1)) + self.phi1_sup
        e2 = root * float(self.interaction_sup(radius2)) + self.phi2_sup
        return e1 * (1 + 4e-16), e2 * (1 + 4e-16)


@dataclass(frozen=True)
class SynthesisProblem:
    """Everything the search needs; validated here.

    ``adjacency`` (N x N) and ``pinned`` fix λ̲_ℋ, λ̄_ℋ (centralised mode); ``L`` the Lipschitz
    bound on 𝒴1; ``theta_bar`` θ̄, the projection radius ‖θ̂_j‖ ≤ θ̄ (eq. ``proj``);
    ``theta_star_bar`` the per-node radius of θ*'s search space (≤ θ̄; the projection's
    bound of eqs. ``proj-bound-1/2`` needs θ* inside its inner ball); ``q_bar``, ``qd_bar``
    q̄0, q̄̇0; ``hessian1``, ``hessian2`` the joint Hessian bounds of Φ1, Φ2; ``start`` ζ(t0); ``approx`` the ε̄ bounds;
    ``lambda3_range`` the searched λ3 = m; ``eta`` the fraction of α1, α2 the ε-terms may
    cost; ``deltas`` the fractions of 2mθ̄_υ² tried for the ε̄- and ε4-terms of υ
    (larger: smaller k1, k2).
    """

    adjacency: np.ndarray
    pinned: tuple[int, ...]
    L: float
    theta_bar: float
    theta_star_bar: float
    q_bar: float
    qd_bar: float
    hessian1: JointHessianBound
    hessian2: JointHessianBound
    start: ZetaStart
    approx: ApproximationBounds
    lambda3_range: tuple[float, float] = (1e-4, 1e4)
    eta: float = 1e-3
    deltas: tuple[float, ...] = (0.3, 0.1, 0.03, 0.01, 1e-3)
    max_cells: int = 20000
    #: ρ is divided by this in the necessary condition only (:func:`rho_relaxation`); 1 = the certified ρ
    rho_divisor: float = 1.0
    #: ρ = min(ρ_T, ρ_P) with the projection's bound (:meth:`rho_at`); False: ρ_T alone (for comparisons)
    projection: bool = True
    #: the cross-node bounds g1, g2 of Φ1, Φ2 (:func:`verification.theorem.rho.cross_node_bound`); None: G not covered
    cross1: CrossNodeBound | None = None
    cross2: CrossNodeBound | None = None
    #: the largest fraction of λ3 − λ4 that ρ_G(0) = ε4 K(0) may take in :func:`construct` (0 < g_share < 1)
    g_share: float = 0.5
    #: relative margins over c_need of the capped domains tried besides the maximal one (:func:`construct`)
    domain_margins: tuple[float, ...] = (0.1,)

    def __post_init__(self) -> None:
        a = np.asarray(self.adjacency, dtype=float)
        object.__setattr__(self, "adjacency", a)
        object.__setattr__(self, "pinned", tuple(check_int(p, "pinned", minimum=0) for p in self.pinned))
        for name in ("L", "q_bar", "qd_bar"):
            object.__setattr__(self, name, check_nonnegative(getattr(self, name), name))
        object.__setattr__(self, "theta_bar", check_positive(self.theta_bar, "theta_bar"))
        star = check_positive(self.theta_star_bar, "theta_star_bar")
        if star > self.theta_bar:
            raise ValueError(f"theta_star_bar: expected at most theta_bar = {self.theta_bar:g}, got {star:g}")
        object.__setattr__(self, "theta_star_bar", star)
        lo, hi = (check_positive(v, "lambda3_range") for v in self.lambda3_range)
        if not lo < hi:
            raise ValueError(f"lambda3_range: expected lo < hi, got {self.lambda3_range}")
        if not 0 < self.eta < 1:
            raise ValueError(f"eta: expected 0 < eta < 1, got {self.eta}")
        if not self.deltas or not all(0 < d for d in self.deltas):
            raise ValueError(f"deltas: expected positive fractions, got {self.deltas}")
        if not 0 < self.g_share < 1:
            raise ValueError(f"g_share: expected 0 < g_share < 1, got {self.g_share}")
        for name in ("cross1", "cross2"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), CrossNodeBound):
                raise ValueError(f"{name}: expected a CrossNodeBound or None, got {type(getattr(self, name)).__name__}")
        if not all(0 < d for d in self.domain_margins):
            raise ValueError(f"domain_margins: expected positive margins, got {self.domain_margins}")
        if self.start.qtilde.shape[1] != a.shape[0]:
            raise ValueError(f"start: expected n x {a.shape[0]} arrays, got {self.start.qtilde.shape}")

    @property
    def n_agents(self) -> int:
        return int(self.adjacency.shape[0])

    @property
    def closed_degree(self) -> int:
        return int(np.max(np.sum(self.adjacency != 0, axis=1))) + 1

    @cached_property
    def upsilon_theta_bar(self) -> float:
        """The θ̄ that eq. ``upsilon-ball`` needs: θ̄_υ = √(N (1 + λ)²/(1 + 2λ)) θ̄*, λ = λ_max(L_G).

        The per-node laws (eqs. ``aleph-1-i``, ``aleph-2-i``) leak through M = (L_G + I) ⊗ I_p,
        which eq. ``aleph-ensemble-1`` drops (its 𝒥θ* part). With V ∋ ½θ̃ᵀΓ⁻¹θ̃ and ℵ = Γ(… − k3Mθ̂)
        (eq. ``proj-bound-1``), V̇ ∋ k3 θ̃ᵀMθ̂ = −k3 θ̃ᵀMθ̃ + k3 θ̃ᵀMθ*; the paper keeps −(k3/2)‖θ̃‖²
        for λ3 (its k3/2 term) and puts the rest into υ. Its maximum over θ̃ is
        (k3/4) θ*ᵀM(M − I/2)⁻¹Mθ* ≤ (k3/4) max_μ μ²/(μ − ½) ‖θ*‖² over the eigenvalues μ ∈ [1, 1 + λ]
        of M, and μ²/(μ − ½) increases on μ ≥ 1, so it is at most (k3/2)(1 + λ)²/(1 + 2λ)‖θ*‖², with
        ‖θ*‖² ≤ N θ̄*² for the per-node search space. The same holds for k4, θ̃2. The paper's υ has θ̄²
        there; N(1 + λ)θ̄*² (Young's inequality in the M-inner product) is a looser sufficient radius.
        The adjacency must be symmetric (L_G symmetric; ValueError otherwise). λ is raised past the
        eigensolver's error and the result past its rounding.
        """
        lap = laplacian(self.adjacency)
        if not np.allclose(lap, lap.T, rtol=0.0, atol=0.0):
            raise ValueError("adjacency: expected a symmetric (undirected) graph for the consensus leak bound")
        lam = float(np.linalg.eigvalsh(lap).max()) if self.n_agents > 1 else 0.0
        lam = max(lam, 0.0) * (1 + 1e-12) + 1e-12
        factor = (1.0 + lam) ** 2 / (1.0 + 2.0 * lam)
        return float(math.sqrt(self.n_agents * factor) * self.theta_star_bar * (1 + 1e-12))

    @cached_property
    def lambda_H(self) -> tuple[float, float]:
        """(λ̲_ℋ, λ̄_ℋ) of H = (L_G + B) ⊗ I_n for this graph and pinning, computed once per problem.

        Centralised, by :func:`verification.theorem.gains.lambda_h_exact` with n the spatial
        dimension of ``start``: the very call :func:`~verification.theorem.gains.verify_gains`
        would make, so the candidates' reports, which are given these values, are unchanged.
        """
        n_dim = int(self.start.qtilde.shape[0])
        return lambda_h_exact(self.adjacency, np.diag(pinning(self.pinned, self.n_agents)), n_dim)

    @property
    def projection_radius(self) -> float:
        """T = θ̄ + θ̄*: every ‖θ̃_j‖ ≤ T (θ̂_j in the projection ball, θ* in its inner ball)."""
        return float(up(self.theta_bar + self.theta_star_bar))  # one rounding of the sum, ≤ ½ ulp

    @property
    def cross_node(self) -> tuple[CrossNodeBound, CrossNodeBound] | None:
        """(g1, g2) when both cross-node bounds are given and certified, else None (then ρ does not cover G).

        An inconclusive bound (``status`` not "upper_bound") counts as not given: the necessary
        condition then has no floor (still sound) and a deep network's candidates are not admissible.
        """
        if self.cross1 is None or self.cross2 is None:
            return None
        if self.cross1.status != "upper_bound" or self.cross2.status != "upper_bound":
            return None
        return self.cross1, self.cross2

    def cross_floor(self, lam_max: float, gap: float) -> float:
        """A lower bound of υ's ε4-term N(1 + λ̄)/(2ε4) for every ε4 with ε4 K(0) < ``gap`` (0 without G).

        ρ(0) ≥ ρ_G(0) = ε4 K(0) and 𝒟 needs λ3 − λ4 − ρ(0) > 0 (eq. ``compact-domain``), so with
        gap ≥ λ3 − λ4 every admissible ε4 is below gap/K(0) and the term is above
        N(1 + λ̄)K(0)/(2·gap) (:meth:`~verification.theorem.rho.TheoremRho.upsilon_floor`, rounded
        down). K(0) does not depend on α. With ``rho_divisor`` f (ρ/f, :func:`rho_relaxation`) the
        floor is divided by f too: a ρ f times smaller has ρ_G(0) f times smaller.
        """
        if self.cross_node is None:
            return 0.0
        floor = self.unit_rho(lam_max).upsilon_floor(self.n_agents, lam_max, gap)
        return floor / self.rho_divisor * (1 - 1e-15)

    def unit_rho(self, lam_max: float) -> TheoremRho:
        """:meth:`rho_at` (1, 1, ``lam_max``, ε4 = 1), built once per λ̄_ℋ and kept.

        What the search reads from it does not depend on α or ε4: K(0), the constant term of
        K(s) = ½·max(λ̄_ℋ g1(r1(s))², g2(r2(s))²), is g_y at the input offsets (σ enters only
        the higher terms), and :attr:`~verification.theorem.rho.TheoremRho.complete` is the
        same for every ε4 > 0. :meth:`cross_floor` asks for it on every cell of the cover.
        """
        cache = self._unit_rhos
        if lam_max not in cache:
            cache[lam_max] = self.rho_at(1.0, 1.0, lam_max, epsilon4=1.0)
        return cache[lam_max]

    @cached_property
    def _unit_rhos(self) -> dict[float, TheoremRho]:
        return {}

    def rho_at(self, alpha1: float, alpha2: float, lam_max: float, epsilon4: float | None = None) -> TheoremRho:
        """ρ of :func:`verification.theorem.rho.theorem_rho` at these α's (certified: no ``rho_divisor``).

        With :attr:`projection` (the default) ρ = min(ρ_T, ρ_P), a
        :class:`~verification.theorem.rho.ProjectedRho` with T = :attr:`projection_radius`;
        otherwise the polynomial ρ_T alone. With ``epsilon4`` and :attr:`cross_node`, ρ also
        contains ρ_G = ε4 K (``cross_node``): it is then complete for networks of any depth, with
        ρ(0) = ε4 K(0). Without ``epsilon4`` it is ρ without ρ_G, a lower bound of ρ for every
        ε4 > 0 (ρ_G ≥ 0), which is what the necessary condition and the tails use.
        """
        cross = self.cross_node if epsilon4 is not None else None
        return theorem_rho(
            self.hessian1,
            self.hessian2,
            lam_max=lam_max,
            alpha1=alpha1,
            alpha2=alpha2,
            q_bar=self.q_bar,
            qd_bar=self.qd_bar,
            n_agents=self.n_agents,
            closed_degree=self.closed_degree,
            projection_radius=self.projection_radius if self.projection else None,
            cross_node=cross,
            epsilon4=epsilon4 if cross is not None else None,
        )


# --------------------------------------------------------------------------- the necessary condition
def _inverse(rho: Rho, y: float) -> float:
    """ρ̄⁻¹(y) from above (the bisection's midpoint, raised past its 1e-15 relative width)."""
    return rho.bar_inverse(y) * (1 + 1e-12) if y > 0 else 0.0


def _divided(rho: Rho, divisor: float) -> Rho:
    """ρ/f; for min(ρ_T, ρ_P) both parts are divided (min(ρ_T, ρ_P)/f = min(ρ_T/f, ρ_P/f))."""
    if divisor == 1.0:
        return rho
    scaled = tuple(c / divisor for c in rho.coefficients)
    if isinstance(rho, ProjectedRho):
        return ProjectedRho(scaled, projection=tuple(c / divisor for c in rho.projection))
    return Rho(scaled)


def necessary_parts(problem: SynthesisProblem, lam: tuple[float, float], cell: Cell) -> dict[str, float]:
    """The three terms of the cell bound of U over ``(m_a, m_b, t_a, t_b)``; ``lam`` = (λ̲_ℋ, λ̄_ℋ).

    ``domain_term`` ≥ √(λ1/λ2)·c_ζ (with ρ without ρ_G, a lower bound of ρ for every ε4),
    ``upsilon_term`` ≤ √(υ/λ4) = √(2θ̄_υ²/t_b + F/(t_b m_b)) with F the floor of υ's ε4-term for
    λ3 − λ4 ≤ m_b(1 − t_a) (:meth:`SynthesisProblem.cross_floor`, 0 when G vanishes or is not
    covered), ``zeta0_term`` ≤ ‖ζ(t0)‖ (known part only); ``bound`` = domain − upsilon − zeta0
    ≥ radius(𝒮) − ‖ζ(t0)‖.
    """
    m_a, m_b, t_a, t_b = cell
    r_h = min(1.0, lam[0]) / max(1.0, lam[1])
    rho = _divided(problem.rho_at(m_a, m_a, lam[1]).rho, problem.rho_divisor)
    domain = math.sqrt(r_h) * _inverse(rho, m_b * (1 - t_a))
    floor = problem.cross_floor(lam[1], m_b * (1 - t_a)) if t_a < 1 else 0.0
    ups = math.sqrt(2 * problem.upsilon_theta_bar**2 / t_b + floor / (t_b * m_b)) * (1 - 1e-15)
    z0 = problem.start.known_norm_lower(m_a)
    return {"domain_term": domain, "upsilon_term": ups, "zeta0_term": z0, "bound": domain - ups - z0}


def necessary_bound(problem: SynthesisProblem, lam: tuple[float, float], cell: Cell) -> float:
    """Upper bound of radius(𝒮) − ‖ζ(t0)‖ over the cell (see :func:`necessary_parts`)."""
    return necessary_parts(problem, lam, cell)["bound"]


def tail_parts(problem: SynthesisProblem, lam: tuple[float, float]) -> dict:
    """The cell bound on the two tails λ3 ≤ m_lo and λ3 ≥ m_hi of the searched range.

    Below m_lo: ρ is smallest as α → 0, so c_ζ ≤ ρ_0⁻¹(m_lo). Above m_hi: with M_y(r) ≥
    M_{y,1} r + M_{y,2} r² and σ1, σ2 ≥ α ≥ m, ρ_T(s) ≥ C1 m s² and ≥ C2 m² s³, so
    {ρ_T ≤ m} ⊂ [0, min(1/√C1, (C2 m)^(-1/3))]. With the projection, ρ_P(s) ≥ P1 m s and
    ≥ P2 m² s² (:func:`~verification.theorem.rho.projection_lower_constants`), so
    {ρ_P ≤ m} ⊂ [0, min(1/P1, (P2 m)^(-1/2))], and {min(ρ_T, ρ_P) ≤ m} is the union: c_ζ is
    at most the larger of the two caps at m = m_hi (both decrease in m). Both tails use
    υ/λ4 > 2θ̄_υ² (t < 1); below m_lo, υ's ε4-term adds F/(t m) with F the floor at gap
    m(1 − t) (:meth:`SynthesisProblem.cross_floor`, F ∝ 1/gap), and t(1 − t) ≤ ¼, m ≤ m_lo give
    υ/λ4 ≥ 2θ̄_υ² + 4F(m_lo)/m_lo. ρ here is without ρ_G (a lower bound for every ε4).
    ``bound`` = inf when a tail cannot be closed (a part without a linear or quadratic term in M).
    """
    lo, hi = problem.lambda3_range
    r_h = math.sqrt(min(1.0, lam[0]) / max(1.0, lam[1]))
    ups = problem.upsilon_theta_bar * math.sqrt(2.0)
    ups_low = math.sqrt(ups**2 + 4 * problem.cross_floor(lam[1], lo) / lo) * (1 - 1e-15)
    rho0 = _divided(problem.rho_at(1e-300, 1e-300, lam[1]).rho, problem.rho_divisor)
    low = r_h * _inverse(rho0, lo) - ups_low - problem.start.known_norm_lower(0.0)
    cap = _high_tail_cap(problem, lam[1])
    high = r_h * cap - ups - problem.start.known_norm_lower(hi) if math.isfinite(cap) else math.inf
    return {"low_tail_bound": low, "high_tail_bound": high}


def _high_tail_cap(problem: SynthesisProblem, lam_max: float) -> float:
    """An upper bound of c_ζ for every λ3 ≥ m_hi (:func:`tail_parts`); inf when none is proven."""
    hi = problem.lambda3_range[1]
    c1, c2 = _tail_constants(problem, lam_max)
    cap = _smallest([1 / math.sqrt(c1) if c1 > 0 else math.inf, (c2 * hi) ** (-1 / 3) if c2 > 0 else math.inf])
    if not problem.projection:
        return cap
    p1, p2 = _projection_tail_constants(problem, lam_max)
    cap_p = _smallest([1 / p1 if p1 > 0 else math.inf, (p2 * hi) ** (-1 / 2) if p2 > 0 else math.inf])
    return max(cap, cap_p)


def _smallest(caps: list[float]) -> float:
    """The smallest cap, raised past the rounding of its division and power (relative 1e-12)."""
    best = min(caps)
    return best * (1 + 1e-12) if math.isfinite(best) else math.inf


def _projection_tail_constants(problem: SynthesisProblem, lam_max: float) -> tuple[float, float]:
    """(P1, P2) with ρ_P(s)/f ≥ P1 m s and ≥ P2 m² s² for α1 = α2 = m (f = ``rho_divisor``; rounded down)."""
    fan_in = problem.rho_at(1.0, 1.0, lam_max).fan_in or (problem.n_agents, problem.n_agents)
    p1, p2 = projection_lower_constants(
        problem.hessian1,
        problem.hessian2,
        lam_max=lam_max,
        closed_degree=problem.closed_degree,
        projection_radius=problem.projection_radius,
        fan_in=fan_in,
    )
    scale = (1 - 1e-15) / problem.rho_divisor
    return p1 * scale, p2 * scale


def _tail_constants(problem: SynthesisProblem, lam_max: float) -> tuple[float, float]:
    """(C1, C2) with ρ_m(s) ≥ C1 m s² and ≥ C2 m² s³ for α1 = α2 = m (rounded down)."""
    h1, h2 = problem.hessian1, problem.hessian2
    w1, w2 = lam_max * h1.dependency, h2.dependency * math.sqrt(problem.closed_degree)
    coef = [
        (w1 * h1.coefficient(1), w1 * h1.coefficient(2)),
        (w2 * h2.coefficient(1), w2 * h2.coefficient(2) * math.sqrt(problem.closed_degree)),
    ]
    scale = 1 / (3 * math.sqrt(3)) * (1 - 1e-12) / problem.rho_divisor
    return max(c[0] for c in coef) * scale, max(c[1] for c in coef) * scale


def _at_centre(problem: SynthesisProblem, lam: tuple[float, float], cell: Cell) -> float:
    """U(m, t) at the cell's centre (the bound of a degenerate cell): > 0 marks a promising point."""
    m_a, m_b, t_a, t_b = cell
    m, t = math.sqrt(m_a * m_b), 0.5 * (t_a + t_b)
    return necessary_bound(problem, lam, (m, m, t, t))


def _cover(problem: SynthesisProblem, lam: tuple[float, float]) -> tuple[list[Bounded], list[Bounded]]:
    """Branch and bound over (m, t): cells whose bound is > 0 are split until small; returns (open, closed) cells.

    The cells tile [lo, hi] × [0, 1] exactly (outer edges pinned to the range), geometric in m.
    """
    lo, hi = problem.lambda3_range
    edges = np.geomspace(lo, hi, 41)
    edges[0], edges[-1] = lo, hi
    t_edges = [0.0, 1e-6, 1e-4, 1e-2, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 1.0]
    cells: list[Cell] = [
        (float(a), float(b), ta, tb)
        for a, b in zip(edges[:-1], edges[1:], strict=True)
        for ta, tb in zip(t_edges[:-1], t_edges[1:], strict=True)
    ]
    closed: list[Bounded] = []
    open_: list[Bounded] = []
    while cells and len(closed) + len(cells) < problem.max_cells:
        cell = cells.pop()
        m_a, m_b, ta, tb = cell
        bound = necessary_bound(problem, lam, cell)
        if bound <= 0:
            closed.append((cell, bound))
        elif _at_centre(problem, lam, cell) > 0 or (math.log(m_b / m_a) < 1e-3 and tb - ta < 1e-3):
            open_.append((cell, bound))
        else:
            mid, tmid = math.sqrt(m_a * m_b), 0.5 * (ta + tb)
            cells += [(m_a, mid, ta, tmid), (mid, m_b, ta, tmid), (m_a, mid, tmid, tb), (mid, m_b, tmid, tb)]
    open_ += [(cell, math.inf) for cell in cells]
    return open_, closed


# --------------------------------------------------------------------------- the construction
@dataclass(frozen=True)
class TheoremConstants:
    """The constants of Theorem 1 at a candidate's gains (all > 0).

    λ1, λ2 (eqs. ``lambda1``, ``lambda2``), λ3 (eq. ``lambda-3``), λ4 (the chosen decay,
    λ4 < λ3) and υ (eq. ``upsilon-ball``, with the corrected θ̄_υ), units of ζ² per second
    for λ3, λ4 and of ζ² for υ; eq. ``norm-zeta`` bounds ‖ζ(t)‖² with them.
    """

    lambda1: float
    lambda2: float
    lambda3: float
    lambda4: float
    upsilon: float


@dataclass(frozen=True)
class Candidate:
    """One constructed set of gains with its report and the ζ(t0) ∈ 𝒮 margin.

    ``c_zeta`` is the maximal domain radius ρ̄⁻¹(λ3 − λ4 − ρ(0)) (eq. ``compact-domain``, from
    above); ``domain_radius`` the radius c ≤ c_ζ of the domain 𝒟_c the candidate uses: the one
    its ε̄1, ε̄2 cover (input radii ``input_radius1``, ``input_radius2``) and its radius(𝒮) is
    computed with (``GainInputs.domain_radius``; c_ζ itself when the domain is not capped).
    """

    inputs: GainInputs
    report: GainReport
    rho: TheoremRho
    zeta0_upper: float
    radius_S: float
    c_zeta: float
    radius_U: float
    input_radius1: float
    input_radius2: float
    theta_bar: float
    theta_star_bar: float
    domain_radius: float = math.nan

    @property
    def admissible(self) -> bool:
        """Every condition holds, ζ(t0) ∈ 𝒮, and ρ covers all of χ (:attr:`TheoremRho.complete`)."""
        return self.rho.complete and self.report.verdict is Verdict.HOLDS and self.zeta0_upper < self.radius_S

    @property
    def margin(self) -> float:
        return self.radius_S - self.zeta0_upper

    @property
    def capped(self) -> bool:
        """The domain is capped below the maximal c_ζ (``GainInputs.domain_radius`` given)."""
        return self.inputs.domain_radius is not None

    @property
    def radius_S_without_projection(self) -> float:
        """radius(𝒮) for the same gains and ε̄ with ρ_T alone: its domain is min(c, ρ_T⁻¹(λ3 − λ4)).

        The ε̄ cover 𝒟_c only, so without the projection the domain is the smaller of c and
        ρ_T's own radius; NaN when the report has no υ or λ4.
        """
        rho = self.inputs.rho
        if rho is None or "upsilon" not in self.report.constants or self.inputs.lambda4 is None:
            return math.nan
        rho_t = rho.remainder_part if isinstance(rho, ProjectedRho) else rho
        k = self.constants
        c = min(self.domain_radius, compact_domain_radius(k.lambda3, k.lambda4, rho_t))
        return initial_set_radius(k.lambda1, k.lambda2, c, k.upsilon, k.lambda4)

    @property
    def constants(self) -> TheoremConstants:
        """λ1 … λ4 and υ of :attr:`report` (ValueError naming the one a report without υ or λ4 lacks)."""
        k = self.report.constants
        for name in ("lambda1", "lambda2", "upsilon"):
            if name not in k:
                raise ValueError(f"candidate: {name} is missing")
        if self.inputs.lambda4 is None:
            raise ValueError("candidate: lambda4 is missing")
        return TheoremConstants(
            float(k["lambda1"]), float(k["lambda2"]), float(self.report.lambda3), float(self.inputs.lambda4),
            float(k["upsilon"]),
        )  # fmt: skip


def _eps_choice(m: float, eta: float, n: int, L: float, lam: tuple[float, float]) -> dict:
    """α's, ε1, ε2, ε3 and the k1, k2 that make every gain λ3-term ≥ m (eq. ``lambda-3``)."""
    lmin, lmax = lam
    alpha = m / (1 - eta)
    a, b, c = 1 + alpha**2 * lmax, 1 + alpha**2, n * L * lmax * (1 + alpha)
    eps1 = a / (eta * alpha)
    eps3 = c / (eta * alpha) if c > 0 else 1.0
    eps2 = 2 * eta * alpha / b
    k1 = 2 * (m + alpha * lmax + a * eps1 / 2 + c * eps3 / 2 + n * L * lmax) / lmin**2
    k2 = 2 * (m + alpha + b / (2 * eps2))
    return {"alpha": alpha, "eps1": eps1, "eps2": eps2, "eps3": eps3, "k1": k1, "k2": k2}


def construct(
    problem: SynthesisProblem,
    lam: tuple[float, float],
    m: float,
    t: float,
    delta: float,
    domain_margin: float | None = None,
) -> Candidate:
    """The construction of the module docstring at λ3 = m, λ4 = t·m and υ-fraction ``delta``.

    ``lam`` is ``problem.lambda_H`` (λ̲_ℋ, λ̄_ℋ), handed on to the candidate's
    :func:`~verification.theorem.gains.verify_gains` so that it does not recompute them.
    ``domain_margin`` = μ > 0 caps the domain at c = (1 + μ)·c_need (:func:`_needed_domain`)
    when that is below the maximal c_ζ, so that ε̄1, ε̄2 cover only 𝒟_c; None (or a c_need
    at or above c_ζ) keeps the maximal domain.
    """
    n, th = problem.n_agents, problem.upsilon_theta_bar
    e = _eps_choice(m, problem.eta, n, problem.L, lam)
    alpha = e["alpha"]
    lam4 = t * m
    budget = delta * 2 * m * th**2
    eps4 = _eps4_choice(problem, lam, m - lam4, budget)
    rho = problem.rho_at(alpha, alpha, lam[1], epsilon4=eps4)
    gap = m - lam4 - rho.rho(0.0)
    c_zeta = _inverse(rho.rho, gap) if gap > 0 else math.nan
    z0 = problem.start.norm(alpha, alpha)
    cap = None
    if domain_margin is not None:
        upsilon_upper = 2 * m * th**2 + 2 * budget + n * (1 + lam[1]) / (2 * eps4)
        need = _needed_domain(lam, z0, upsilon_upper * (1 + 1e-12), lam4) * (1 + domain_margin)
        cap = need if need < c_zeta / (1 + 1e-9) else None
    radius = c_zeta if cap is None else cap
    s1, s2 = input_gains(alpha, alpha)
    big_q = math.hypot(problem.q_bar, problem.qd_bar)
    radius1 = (big_q + s1 * radius) * (1 + 1e-15)
    radius2 = (big_q + s2 * radius) * (1 + 1e-15)
    eb1, eb2 = problem.approx.eps_bars(n, radius1, radius2)
    k1 = max(e["k1"], lam[1] ** 2 * eb1**2 / (2 * lam[0] ** 2 * budget)) * (1 + 1e-6)
    k2 = max(e["k2"], eb2**2 / (2 * budget)) * (1 + 1e-6)
    inputs = GainInputs(
        N=n, n=problem.start.qtilde.shape[0], L=problem.L, alpha1=alpha, alpha2=alpha, k1=k1, k2=k2,
        k3=2 * m, k4=2 * m, gamma1=1.0, gamma2=1.0, eps1=e["eps1"], eps2=e["eps2"], eps3=e["eps3"],
        eps_bar1=eb1, eps_bar2=eb2, theta_bar_upsilon=th, eps4=eps4, lambda4=lam4, rho=rho.rho,
        domain_radius=cap,
    )  # fmt: skip
    report = verify_gains(inputs, problem.adjacency, problem.pinned, lambda_H=lam)
    k = report.constants
    r_s = float(k.get("radius_S", math.nan))
    r_u = float(k.get("radius_U", math.nan))
    used = float(k.get("domain_radius", k.get("c_zeta", math.nan)))
    return Candidate(
        inputs, report, rho, z0, r_s, c_zeta, r_u, radius1, radius2, problem.theta_bar, problem.theta_star_bar, used
    )


def _eps4_choice(problem: SynthesisProblem, lam: tuple[float, float], gap: float, budget: float) -> float:
    """ε4 = min(N(1 + λ̄)/(2·budget), g_share·gap/K(0)): υ's ε4-term at most the budget, ρ_G(0) a share of λ3 − λ4.

    ``gap`` = λ3 − λ4 > 0. Without G (or when it vanishes, K(0) = 0) the first alone: υ's ε4-term
    is then exactly the budget. With G the second keeps ρ(0) = ε4 K(0) ≤ g_share·(λ3 − λ4)
    (up to rounding), so 𝒟 is not empty (eq. ``compact-domain``); υ's ε4-term is then larger than
    the budget, and :func:`construct`'s c_need uses the term itself.
    """
    eps4 = problem.n_agents * (1 + lam[1]) / (2 * budget)
    if problem.cross_node is None:
        return eps4
    k = problem.unit_rho(lam[1]).cross_node_coefficients  # K(0) does not depend on α
    k0 = k[0] if k else 0.0
    return min(eps4, problem.g_share * gap / k0) if k0 > 0 else eps4


def _needed_domain(lam: tuple[float, float], zeta0: float, upsilon_upper: float, lam4: float) -> float:
    """c_need: the c with ‖ζ(t0)‖ = √(λ1/λ2) c − √(υ/λ4) (eq. ``initial-conditions``), Γ1 = Γ2 = I.

    ``upsilon_upper`` ≥ υ of the construction: its ε̄-terms are at most the budget each (k1, k2
    are chosen so), its ε4-term is N(1 + λ̄)/(2ε4) (the budget when G vanishes, larger when
    ε4 is held down by ρ_G(0), :func:`_eps4_choice`) and its θ̄-term (k3 + k4)θ̄_υ²/2 = 2mθ̄_υ², so
    υ ≤ 2mθ̄_υ² + 2·budget + N(1 + λ̄)/(2ε4) whatever ε̄1, ε̄2 are: c_need does not depend on
    the domain it sizes. Any c above it puts ζ(t0) in 𝒮_c; the candidate is re-verified by
    :func:`~verification.theorem.gains.verify_gains` with the υ it actually has.
    """
    l1, l2 = lambda1(lam[0], 1.0, 1.0), lambda2(lam[1], 1.0, 1.0)
    return math.sqrt(l2 / l1) * (zeta0 + math.sqrt(upsilon_upper / lam4)) * (1 + 1e-12)


# --------------------------------------------------------------------------- the search
@dataclass(frozen=True)
class TailBounds:
    """The cell bound on the λ3 tails outside the searched range, and the ρ relaxation (:func:`tail_parts`).

    ``low_tail_bound`` (λ3 ≤ m_lo) and ``high_tail_bound`` (λ3 ≥ m_hi) bound radius(𝒮) − ‖ζ(t0)‖
    there (≤ 0: no gains); ``rho_relaxation`` is :func:`rho_relaxation`'s factor (None: none ≤ 1e30).
    """

    low_tail_bound: float
    high_tail_bound: float
    rho_relaxation: float | None

    @property
    def excluded(self) -> bool:
        """Both tails are excluded: with the searched range, no λ3 > 0 admits gains."""
        return self.low_tail_bound <= 0 and self.high_tail_bound <= 0

    def to_dict(self) -> dict:
        return {
            "low_tail_bound": self.low_tail_bound,
            "high_tail_bound": self.high_tail_bound,
            "rho_relaxation": self.rho_relaxation,
        }


@dataclass(frozen=True)
class SynthesisResult:
    """Admissible gains (the one with the smallest k1), or the proof that none exist in the range.

    ``tails``: the bounds outside the range and the ρ relaxation, only when every cell of the
    range was excluded (None otherwise). ``widest``: the admissible candidate with the largest
    radius(𝒮) (None without one), which can differ from ``best`` when the smallest k1 comes
    with a capped domain.
    """

    problem: SynthesisProblem
    lambda_H: tuple[float, float]
    best: Candidate | None
    closest: Candidate | None
    proof_cells: int
    open_cells: int
    best_necessary: float
    checks: tuple[Check, ...] = field(default_factory=tuple)
    tails: TailBounds | None = None
    widest: Candidate | None = None

    @property
    def verdict(self) -> Verdict:
        from lbgnn_sym.verdict import combine

        return combine(self.checks)


def _candidates(problem: SynthesisProblem, lam: tuple[float, float], open_cells: list[Bounded]) -> list[Candidate]:
    """Constructions at the centres of the 40 most promising open cells, every δ, the maximal and the capped domains."""
    pts = sorted(open_cells, key=lambda c: -c[1])[:40]
    out = []
    for (m_a, m_b, t_a, t_b), _ in pts:
        m, t = math.sqrt(m_a * m_b), 0.5 * (t_a + t_b)
        for delta in problem.deltas:
            out.append(construct(problem, lam, m, t, delta))
            capped = (construct(problem, lam, m, t, delta, mu) for mu in problem.domain_margins)
            out += [c for c in capped if c.capped]
    return out


def synthesize(problem: SynthesisProblem) -> SynthesisResult:
    """Search the λ3 range: a proof of non-existence over a cover, else constructed candidates.

    The cover uses the necessary condition of the module docstring (with ρ = min(ρ_T, ρ_P)
    when ``problem.projection``); where cells stay open, :func:`construct` builds candidates on
    the maximal domain and on the capped ones of ``problem.domain_margins``, each re-verified
    by :func:`~verification.theorem.gains.verify_gains`. The admissible one with the smallest
    k1 (then k2) is ``best``; the one with the largest radius(𝒮) is ``widest``.

    Examples
    --------
    Two agents on a path, one-hidden-layer GNNs of width 2, θ̄ = 0.01, the agents 1 cm off an
    oscillating target (ω = 0.5 rad/s), λ3 searched in [0.1, 10]:

    >>> import math
    >>> import numpy as np
    >>> from lbgnn_sym.graph import named_graph
    >>> from lbgnn_sym.networks import make_network
    >>> from verification.theorem.rho import joint_hessian_bound
    >>> from verification.theorem.synthesis import ApproximationBounds, SynthesisProblem, ZetaStart, synthesize
    >>> A = named_graph("path", 2)
    >>> h1 = joint_hessian_bound(make_network("gnn", A, 6, 3, (2,)), 0.01)
    >>> h2 = joint_hessian_bound(make_network("gnn", A, 12, 3, (2,)), 0.01)
    >>> qtilde, qtilde_dot, zero = np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2))
    >>> qtilde[0], qtilde_dot[1] = (0.01, -0.01), 0.05
    >>> start = ZetaStart(qtilde, qtilde_dot, zero, zero, theta_tilde_upper=0.02)
    >>> approx = ApproximationBounds(lambda r: 0.25 * r, lambda r: math.sqrt(1 + 4 * r * r + 2 * r), 0.025, 0.025)
    >>> problem = SynthesisProblem(A, (0,), L=0.25, theta_bar=0.01, theta_star_bar=0.01 / math.sqrt(1.1),
    ...     q_bar=0.1415, qd_bar=0.0708, hessian1=h1, hessian2=h2, start=start, approx=approx,
    ...     lambda3_range=(0.1, 10.0), deltas=(0.3,))
    >>> result = synthesize(problem)
    >>> best = result.best
    >>> result.verdict.value, type(best.inputs.rho).__name__, best.capped
    ('holds', 'ProjectedRho', True)
    >>> best.zeta0_upper < best.radius_S, best.domain_radius < best.c_zeta
    (True, True)
    >>> result.widest.radius_S > best.radius_S  # a wider 𝒮, paid for with larger gains
    True
    """
    lam = problem.lambda_H
    open_cells, closed = _cover(problem, lam)
    best_nec = max([b for _, b in open_cells] + [b for _, b in closed])
    cands = _candidates(problem, lam, open_cells) if open_cells else []
    ok = [c for c in cands if c.admissible]
    best = min(ok, key=lambda c: (c.inputs.k1, c.inputs.k2)) if ok else None  # k1 ties (λ3-term-bound): smaller k2
    widest = max(ok, key=lambda c: c.radius_S) if ok else None
    full = [c for c in ok if not c.capped]
    uncapped = min(full, key=lambda c: (c.inputs.k1, c.inputs.k2)) if full else None
    closest = max(cands, key=lambda c: c.margin if math.isfinite(c.margin) else -math.inf) if cands else None
    tails = None
    if not open_cells:
        parts = tail_parts(problem, lam)
        tails = TailBounds(parts["low_tail_bound"], parts["high_tail_bound"], rho_relaxation(problem))
    check = _verdict_check(problem, lam, best, closest, open_cells, closed, tails, (widest, uncapped))
    return SynthesisResult(problem, lam, best, closest, len(closed), len(open_cells), best_nec, (check,), tails, widest)


def _relaxation_text(f: float | None) -> str:
    if f is None:
        return "; no rho/s with s <= 1e30 leaves room either"
    return f"; a valid rho would have to be {f:.3g} times smaller than the certified one to leave room"


def _found_evidence(best: Candidate, others: tuple[Candidate | None, Candidate | None]) -> dict:
    """The holds-check's evidence: the kept gains' radii with and without the projection, and two other candidates.

    ``others`` = (the admissible candidate with the widest 𝒮, the smallest-k1 one on the maximal
    domain c_ζ), each reported with its radius(𝒮) with and without the projection and its k1, k2.
    """
    ev = {
        "radius_S": best.radius_S,
        "zeta0_upper": best.zeta0_upper,
        "k1": best.inputs.k1,
        "domain_radius": best.domain_radius,
        "domain_capped": best.capped,
        "c_zeta": best.c_zeta,
        "radius_S_without_projection": best.radius_S_without_projection,
        "rho_form": "min(rho_T, rho_P)" if isinstance(best.inputs.rho, ProjectedRho) else "rho_T",
    }
    for prefix, c in zip(("widest", "maximal_domain"), others, strict=True):
        if c is not None:
            ev[f"{prefix}_radius_S"] = c.radius_S
            ev[f"{prefix}_radius_S_without_projection"] = c.radius_S_without_projection
            ev[f"{prefix}_k1"] = c.inputs.k1
            ev[f"{prefix}_k2"] = c.inputs.k2
    return ev


def _verdict_check(
    problem: SynthesisProblem,
    lam: tuple[float, float],
    best: Candidate | None,
    closest: Candidate | None,
    open_cells: list[Bounded],
    closed: list[Bounded],
    tails: TailBounds | None,
    others: tuple[Candidate | None, Candidate | None] = (None, None),
) -> Check:
    lo, hi = problem.lambda3_range
    everywhere = tails is not None and tails.excluded
    region = "with any lambda3 > 0" if everywhere else f"with lambda3 in [{lo:g}, {hi:g}]"
    name = f"Theorem 1 hypotheses, with the certified rho, satisfiable by some gains {region}"
    if best is not None:
        z0, r_s = format_pair(best.zeta0_upper, best.radius_S)
        where = (
            f"domain capped at c = {best.domain_radius:.4g} <= c_zeta = {best.c_zeta:.4g}"
            if best.capped
            else (f"maximal domain c_zeta = {best.c_zeta:.4g}")
        )
        reason = (
            f"admissible gains found: ||zeta(t0)|| <= {z0} < {r_s} = radius_S ({where}), every sufficient "
            "condition holds"
        )
        widest = others[0]
        if widest is not None and widest is not best:
            reason += f"; the widest S found has radius {widest.radius_S:.4g} (k1 = {widest.inputs.k1:.3g})"
        return Check(name, Verdict.HOLDS, _found_evidence(best, others), reason=reason)
    if not open_cells:
        assert tails is not None  # synthesize bounds the tails whenever every cell is closed
        (m_a, m_b, t_a, t_b), bound = max(closed, key=lambda c: c[1])
        parts = necessary_parts(problem, lam, (m_a, m_b, t_a, t_b))
        reason = (
            f"no admissible gains {region}: zeta(t0) in S needs "
            "sqrt(lambda1/lambda2) c_zeta > sqrt(upsilon/lambda4) + ||zeta(t0)||, and on every one of the "
            f"{len(closed)} cells covering lambda3 in [{lo:g}, {hi:g}] x lambda4/lambda3 in (0, 1) the left side is "
            f"at most the right; closest cell lambda3 in [{m_a:.4g}, {m_b:.4g}], "
            f"lambda4/lambda3 in ({t_a:g}, {t_b:g}]: "
            f"{parts['domain_term']:.6g} <= {parts['upsilon_term']:.6g} + {parts['zeta0_term']:.6g}; tails below "
            f"{lo:g} and above {hi:g}: bounds {tails.low_tail_bound:.6g}, {tails.high_tail_bound:.6g}"
            + ("" if everywhere else " (a tail is not excluded)")
            + _relaxation_text(tails.rho_relaxation)
        )
        ev = {"largest_cell_bound": bound, "cells": len(closed), **parts, **tails.to_dict()}
        return Check(name, Verdict.VIOLATED, ev, reason=reason, counterexample={"cell": [m_a, m_b, t_a, t_b]})
    margin = closest.margin if closest is not None else math.nan
    reason = (
        f"{len(open_cells)} cells not excluded by the necessary condition but no constructed candidate was "
        f"admissible (closest: radius_S - ||zeta(t0)|| = {margin:.6g})"
    )
    return Check(name, Verdict.INCONCLUSIVE, {"open_cells": len(open_cells)}, reason=reason)


def rho_relaxation(problem: SynthesisProblem, max_divisor: float = 1e30) -> float | None:
    """The smallest f (to a factor 1.1) for which ρ/f no longer excludes every cell (None: no f ≤ ``max_divisor``).

    How far the certified ρ is from letting the theorem cover ζ(t0): a tighter valid ρ must be
    at least this many times smaller before the necessary condition leaves any room.
    """
    lam = problem.lambda_H

    def closed(f: float) -> bool:
        p = dataclasses.replace(problem, rho_divisor=f, max_cells=2000)
        open_cells, _ = _cover(p, lam)
        return not open_cells

    if not closed(1.0):
        return 1.0
    if closed(max_divisor):
        return None
    lo, hi = 0.0, math.log(max_divisor)
    while hi - lo > math.log(1.1):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if closed(math.exp(mid)) else (lo, mid)
    return math.exp(hi)


# --------------------------------------------------------------------------- how large 𝒮 can be
@dataclass(frozen=True)
class InitialSetBracket:
    """sup over all gains (λ3 in the range) of the radius of 𝒮, bracketed: ``lower`` ≤ sup ≤ ``upper``.

    ``lower`` is attained by constructed gains (``at``: their λ3, λ4/λ3, δ; ``None`` when ρ cannot
    cover all of χ, i.e. G does not vanish and the problem has no cross-node bounds, so no
    constructed radius is certified); ``upper`` is the largest cell bound of the necessary
    condition without the ‖ζ(t0)‖ term, over a grid of cells covering the range and both tails:
    ρ without ρ_G (a lower bound of ρ for every ε4) and υ's ε4-floor, so it bounds radius(𝒮)
    from above for every ε4. An initial condition with ‖ζ(t0)‖ ≥ ``upper`` is outside 𝒮 for
    every choice of gains.
    """

    lower: float | None
    upper: float
    at: tuple[float, float, float] | None


def initial_set_bracket(problem: SynthesisProblem, n_m: int = 80, n_t: int = 24) -> InitialSetBracket:
    """Bracket the largest radius of 𝒮 any gains give (see :class:`InitialSetBracket`)."""
    n = problem.start.qtilde.shape
    free = ZetaStart(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), 0.0)
    bare = dataclasses.replace(problem, start=free)
    lam = problem.lambda_H
    m_edges = np.geomspace(*problem.lambda3_range, n_m + 1)
    t_edges = np.concatenate(
        [[0.0], np.geomspace(1e-6, 0.5, n_t // 2), 1 - np.geomspace(0.5, 1e-4, n_t // 2)[1:], [1.0]]
    )
    upper = max(
        necessary_bound(bare, lam, (a, b, ta, tb))
        for a, b in zip(m_edges[:-1], m_edges[1:], strict=True)
        for ta, tb in zip(t_edges[:-1], t_edges[1:], strict=True)
    )
    tails = tail_parts(bare, lam)
    upper = max(upper, tails["low_tail_bound"], tails["high_tail_bound"])
    if not problem.unit_rho(lam[1]).complete:  # completeness does not depend on ε4
        return InitialSetBracket(None, max(upper, 0.0), None)
    lower, at = -math.inf, None
    for m in np.sqrt(m_edges[:-1] * m_edges[1:])[:: max(1, n_m // 40)]:
        for t in (0.05, 0.2, 0.4, 0.6, 0.8):
            for delta in problem.deltas:
                c = construct(bare, lam, float(m), t, delta)
                if c.rho.complete and c.report.verdict is Verdict.HOLDS and c.radius_S > lower:
                    lower, at = c.radius_S, (float(m), t, delta)
    return InitialSetBracket(max(lower, 0.0) if at else 0.0, max(upper, 0.0), at)
