"""What the bound methods return: certified upper bounds per input region, and ρ(r) as a polynomial.

:class:`UpperBounds` is the result of
:func:`~verification.remainder_bounds.analytic.analytic_bounds` and
:func:`~verification.remainder_bounds.interval.interval_bounds`;
:class:`RhoPolynomial` that of
:func:`~verification.remainder_bounds.analytic.analytic_polynomial`. Both are frozen;
``to_dict()`` gives the JSON record of ``lbgnn remainder --upper --json``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

__all__ = ["QUANTITIES", "STATUSES", "UpperBounds", "RhoPolynomial"]

#: the four bounded quantities: (Hessian or gradient, norm)
QUANTITIES = ("hessian_fro", "hessian_spec", "gradient_fro", "gradient_spec")

#: ``upper_bound``: every value is certified; ``inconclusive``: NaN/overflow or no activation bounds;
#: ``not_applicable``: the method was not run (too large, or an operation it has no rule for)
STATUSES = ("upper_bound", "inconclusive", "not_applicable")


@dataclass(frozen=True, eq=False)
class UpperBounds:
    """Upper bounds of sup‖∇²_{θ_z}φ_i‖ and sup‖∇_{θ_z}φ_i‖ (Frobenius and operator norm) per input region.

    Attributes
    ----------
    method : str
        ``"analytic"`` or ``"interval"``.
    status : str
        One of :data:`STATUSES`; the values are certified only for ``"upper_bound"``
        (otherwise they are NaN).
    reason : str
        Why the status is not ``"upper_bound"`` (empty otherwise).
    hessian_fro, hessian_spec, gradient_fro, gradient_spec : numpy.ndarray
        One bound per input region (radius or box), shape ``(n_regions,)``.
    split_lower : mapping of str to numpy.ndarray
        Analytic method: per quantity, the bound function's best value at a feasible
        split of θ̄ between blocks (how much the split search left open), shape
        ``(n_regions,)``; for ``ball="node"`` only ``hessian_fro`` (the refined quantity).
    cover : numpy.ndarray or None
        Analytic method, ``ball="node"``: the upper corners (n_cells, n_blocks) of the final
        cover of the split set, for :func:`~verification.remainder_bounds.analytic.analytic_polynomial`.
    n_boxes, n_live : tuple of int or None
        Interval method: boxes evaluated and boxes in the final cover, per region.
    """

    method: str
    status: str
    reason: str
    hessian_fro: np.ndarray
    hessian_spec: np.ndarray
    gradient_fro: np.ndarray
    gradient_spec: np.ndarray
    split_lower: Mapping[str, np.ndarray] = field(default_factory=dict)
    cover: np.ndarray | None = None
    n_boxes: tuple[int, ...] | None = None
    n_live: tuple[int, ...] | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status: expected one of {STATUSES}, got {self.status!r}")

    @classmethod
    def unavailable(cls, method: str, status: str, reason: str, n_regions: int) -> UpperBounds:
        """A result without bounds: every quantity NaN over ``n_regions`` regions."""

        def nan() -> np.ndarray:
            return np.full(n_regions, np.nan)

        return cls(method, status, reason, nan(), nan(), nan(), nan())

    @property
    def certified(self) -> bool:
        """Whether the values are certified upper bounds (``status == "upper_bound"``)."""
        return self.status == "upper_bound"

    def value(self, quantity: str) -> np.ndarray:
        """The bounds of one of :data:`QUANTITIES`, shape ``(n_regions,)``."""
        if quantity not in QUANTITIES:
            raise ValueError(f"quantity: expected one of {QUANTITIES}, got {quantity!r}")
        return getattr(self, quantity)

    def to_dict(self) -> dict:
        """The JSON record: method, status, reason, each quantity (then its ``_split_lower``), n_boxes, n_live."""
        out: dict = {"method": self.method, "status": self.status, "reason": self.reason}
        for q in QUANTITIES:
            out[q] = getattr(self, q)
            if q in self.split_lower:
                out[f"{q}_split_lower"] = self.split_lower[q]
        if self.n_boxes is not None:
            out["n_boxes"] = list(self.n_boxes)
        if self.n_live is not None:
            out["n_live"] = list(self.n_live)
        return out


@dataclass(frozen=True)
class RhoPolynomial:
    """ρ(r) = Σ_j c_j r^j, an upper bound of one quantity for every input radius r ≥ 0.

    Attributes
    ----------
    status : str
        ``"upper_bound"`` or ``"inconclusive"`` (then no coefficients).
    reason : str
        Why the status is ``"inconclusive"`` (empty otherwise).
    coefficients : tuple of float
        c_0 … c_D, trailing zeros removed (empty when inconclusive).
    degree : int or None
        D (None when inconclusive).
    """

    status: str
    reason: str
    coefficients: tuple[float, ...] = ()
    degree: int | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status: expected one of {STATUSES}, got {self.status!r}")
        object.__setattr__(self, "coefficients", tuple(float(c) for c in self.coefficients))

    def __call__(self, r: float) -> float:
        """ρ(r) (NaN without coefficients)."""
        if not self.coefficients:
            return float("nan")
        return float(sum(c * r**j for j, c in enumerate(self.coefficients)))

    def to_dict(self) -> dict:
        """The JSON record: status, reason, coefficients (a list), degree."""
        return {
            "status": self.status,
            "reason": self.reason,
            "coefficients": list(self.coefficients),
            "degree": self.degree,
        }
