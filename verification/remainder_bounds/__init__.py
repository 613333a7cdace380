"""Certified upper bounds of the Lagrange-remainder Hessians, Lemmas ``lagrange-remainder-gnn`` / ``-gat``.

Modules (one method each, plus what they share)

:mod:`~verification.remainder_bounds.algebra`
    the two arithmetics of the analytic bound: floats, and polynomials in ‖κ‖.
:mod:`~verification.remainder_bounds.analytic` — :func:`analytic_bounds`, :func:`analytic_polynomial`
    layer-by-layer norm products through the network recursion, the split of θ̄
    between blocks by branch and bound; ρ(r) as an explicit polynomial.
:mod:`~verification.remainder_bounds.interval` — :func:`interval_bounds`
    outward-rounded interval arithmetic on the exact SX Hessian, branch and bound on boxes.
:mod:`~verification.remainder_bounds.setting` — :class:`NetworkSetting`
    the network, weight set and nodes both configurations share, validated once.
:mod:`~verification.remainder_bounds.results` — :class:`UpperBounds`, :class:`RhoPolynomial`
    what the methods return (frozen; ``to_dict()`` is the JSON record).
:mod:`~verification.remainder_bounds.bracket` — :func:`compute_bracket`, :func:`upper_bracket_checks`
    [attained, certified] per radius, the ratio, ρ's degree against the lemma's, the audit's section.

Every bound is labelled ``upper_bound`` with its method, or ``inconclusive`` /
``not_applicable`` with a reason; NaN or overflow never becomes a number. The
derivation and the measured brackets: ``docs/remainder-bounds.md``.
"""

from .analytic import KNOWN_ACTIVATIONS, ActivationBounds, analytic_bounds, analytic_polynomial
from .bracket import BracketConfig, BracketResult, compute_bracket, upper_bracket_checks, upper_bracket_section
from .interval import IntervalSettings, interval_bounds
from .results import QUANTITIES, RhoPolynomial, UpperBounds
from .setting import BALLS, NetworkSetting, check_ball

__all__ = [
    "ActivationBounds",
    "KNOWN_ACTIVATIONS",
    "analytic_bounds",
    "analytic_polynomial",
    "interval_bounds",
    "IntervalSettings",
    "BracketConfig",
    "BracketResult",
    "compute_bracket",
    "upper_bracket_checks",
    "upper_bracket_section",
    "QUANTITIES",
    "UpperBounds",
    "RhoPolynomial",
    "BALLS",
    "NetworkSetting",
    "check_ball",
]
