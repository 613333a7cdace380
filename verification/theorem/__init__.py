"""Theorem ``thm:stability-result`` (Theorem 1): its mathematics in one place.

Modules, each with one idea:

* :mod:`~verification.theorem.gains` — the sufficient gain conditions (eqs. ``epsilon3`` …
  ``k2``) and the constants of the analysis: λ1 … λ4, υ, c_ζ, the sets 𝒟, 𝒮, 𝒰
  (eqs. ``lambda1`` … ``upsilon-ball``, ``compact-domain``, ``initial-conditions``).
* :mod:`~verification.theorem.rho` — a certified ρ: the joint Hessian bound of the
  networks and the nondecreasing bound of the remainder terms of eq. ``aleph-ensemble-1``,
  with the projection's bound min(ρ_T, ρ_P) (:class:`ProjectedRho`) and, for networks of two
  or more hidden layers, the cross-node term G (:func:`cross_node_bound`, ρ_G = ε4 K), which
  the synthesis uses.
* :mod:`~verification.theorem.ideal_weights` — the ideal weights θ* (eqs.
  ``theta-star-1``, ``theta-star-2``), the approximation errors ε̄ and Assumption
  ``convex-loss``.
* :mod:`~verification.theorem.assumptions` — Assumptions ``ass:target-bound``,
  ``ass:lipschitz``, the input sets of eq. ``y1-i-1`` and 𝒴2,i and the continuity of h
  (eq. ``agent-dynamics``) judged on sampled arrays, one rule per check name.
* :mod:`~verification.theorem.synthesis` — gains that satisfy every hypothesis, or the
  proof that none do with this ρ; a candidate may use a domain radius c below the maximal
  c_ζ (``GainInputs.domain_radius``), so that its ε̄ cover only the domain ζ(t0) needs.

The names below are the subpackage's public surface: the packages above
``verification`` (``sims``) import Theorem 1 from here and from nowhere else in
``verification``. ``docs/theorem.md`` derives what the modules compute.
"""

from __future__ import annotations

from .assumptions import (
    check_input_sets,
    check_interaction_finite,
    check_lipschitz,
    check_target_bound,
    check_target_growth,
    input_set_radii,
    interaction_input_norms,
)
from .gains import GainInputs, GainReport, Rho, lambda_h_exact, verify_gains
from .ideal_weights import (
    FitResult,
    ball_sampler,
    closed_neighbourhood_mask,
    fit_ideal_weights,
    output_bound,
    per_node,
)
from .rho import (
    CrossNodeBound,
    JointHessianBound,
    ProjectedRho,
    TheoremRho,
    certified_inverse,
    cross_node_bound,
    joint_hessian_bound,
    projection_lower_constants,
    theorem_rho,
)
from .synthesis import (
    ApproximationBounds,
    Candidate,
    InitialSetBracket,
    SynthesisProblem,
    SynthesisResult,
    TailBounds,
    TheoremConstants,
    ZetaStart,
    initial_set_bracket,
    rho_relaxation,
    synthesize,
)

__all__ = [
    # Theorem 1's assumptions on sampled arrays (one rule per check name)
    "check_input_sets",
    "check_interaction_finite",
    "check_lipschitz",
    "check_target_bound",
    "check_target_growth",
    "input_set_radii",
    "interaction_input_norms",
    # gain conditions and constants
    "GainInputs",
    "GainReport",
    "Rho",
    "lambda_h_exact",
    "verify_gains",
    # the certified rho
    "CrossNodeBound",
    "JointHessianBound",
    "ProjectedRho",
    "TheoremRho",
    "certified_inverse",
    "cross_node_bound",
    "joint_hessian_bound",
    "projection_lower_constants",
    "theorem_rho",
    # ideal weights and approximation errors
    "FitResult",
    "ball_sampler",
    "closed_neighbourhood_mask",
    "fit_ideal_weights",
    "output_bound",
    "per_node",
    # synthesis
    "ApproximationBounds",
    "Candidate",
    "InitialSetBracket",
    "SynthesisProblem",
    "SynthesisResult",
    "TailBounds",
    "TheoremConstants",
    "ZetaStart",
    "initial_set_bracket",
    "rho_relaxation",
    "synthesize",
]
