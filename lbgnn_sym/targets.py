"""Target scenarios q̈0 = f(Q0) (eq. ``target-dynamics``): the paper's f and a bounded oscillator.

The paper's drift (:mod:`lbgnn_sym.paper.dynamics`) is not bounded along its
own solutions, so Assumption ``ass:target-bound`` (‖q0(t)‖ ≤ q̄0,
‖q̇0(t)‖ ≤ q̄̇0 for all t) fails and no run with it can meet the hypotheses of
Theorem ``thm:stability-result``. This module adds a target for which the
assumptions are *proven*, and puts both behind one interface (:class:`Target`)
so that the closed loop, the metrics and the certificate evaluate whichever
target a run selects in the same way:

* :class:`PaperTarget` — the paper's f, delegating to
  :mod:`lbgnn_sym.paper.dynamics`; it has no proven bounds or Lipschitz
  constant (``None``);
* :class:`OscillatorTarget` — the isotropic harmonic oscillator
  q̈0 = −ω² (q0 − c), whose energy is invariant, which gives q̄0, q̄̇0 in closed
  form (:meth:`OscillatorTarget.position_bound`,
  :meth:`OscillatorTarget.speed_bound`), and whose f is globally Lipschitz
  with constant ω² (:meth:`OscillatorTarget.lipschitz_constant`).

:func:`make_target` builds one by name (:data:`TARGETS`). Q0 = [q0; q̇0] =
[x0, y0, z0, ẋ0, ẏ0, ż0] (m, m/s) throughout, n = 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.intervals import up
from lbgnn_sym.paper import dynamics as paper_dynamics
from lbgnn_sym.paper.dynamics import NUMPY, Ops, Symbolic, Term
from lbgnn_sym.validation import as_float_array, check_finite, check_nonnegative, check_positive

__all__ = [
    "TARGETS",
    "OSCILLATOR_OMEGA",
    "Target",
    "PaperTarget",
    "OscillatorTarget",
    "make_target",
]

#: Names of the target scenarios, the first one the default.
TARGETS = ("paper", "oscillator")
#: ω of the oscillator when none is given (rad/s): see :class:`OscillatorTarget` for the choice.
OSCILLATOR_OMEGA = 0.5

#: A CasADi matrix type the oscillator's f is evaluated on: symbols (SX, MX) or numbers (DM).
Matrix = TypeVar("Matrix", ca.SX, ca.MX, ca.DM)


class Target(Protocol):
    """What a run needs from its target: f in every form, and its proven constants when it has any."""

    name: ClassVar[str]

    def drift_terms(
        self, x0: Term, y0: Term, z0: Term, xd0: Term, yd0: Term, zd0: Term, ops: Ops = NUMPY
    ) -> tuple[Term, Term, Term]: ...

    def drift(self, Q0: ArrayLike) -> np.ndarray: ...

    def drift_expression(self, Q0: Symbolic) -> Symbolic: ...

    def drift_jacobian(self, Q0: ArrayLike) -> np.ndarray: ...

    def proven_bounds(self, Q0_initial: ArrayLike) -> tuple[float, float] | None: ...

    def proven_lipschitz(self) -> float | None: ...

    def drift_norm_bound(self, radius: float) -> float | None: ...


def _states(Q0: ArrayLike, name: str) -> np.ndarray:
    """``Q0`` as a finite float array of shape (6,) or (M, 6); ValueError naming ``name`` otherwise."""
    arr = as_float_array(Q0, name, finite=False)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 6:
        raise ValueError(f"{name}: expected shape (6,) or (M, 6), got {arr.shape}")
    return as_float_array(arr, name)


def _state(Q0: ArrayLike, name: str) -> np.ndarray:
    """``Q0`` as a finite float array of shape (6,); ValueError naming ``name`` otherwise."""
    return as_float_array(Q0, name, (6,))


def _jacobian_points(Q0: ArrayLike) -> np.ndarray:
    """``Q0`` as a float array of shape (K, 6) (the rows where a Jacobian is wanted)."""
    arr = np.asarray(Q0, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ValueError(f"Q0: expected shape (K, 6), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class PaperTarget:
    """The paper's target drift f (section ``sec:simulation``) behind the :class:`Target` interface.

    Every method delegates to :mod:`lbgnn_sym.paper.dynamics`. f is not bounded
    along its solutions (Assumption ``ass:target-bound`` fails) and the paper
    gives no Lipschitz constant (``ass:lipschitz``), so :meth:`proven_bounds`
    and :meth:`proven_lipschitz` return ``None``.
    """

    name: ClassVar[str] = "paper"

    def drift_terms(
        self, x0: Term, y0: Term, z0: Term, xd0: Term, yd0: Term, zd0: Term, ops: Ops = NUMPY
    ) -> tuple[Term, Term, Term]:
        """(ẍ0, ÿ0, z̈0) in m/s² of eq. ``target-dynamics``; see :func:`lbgnn_sym.paper.dynamics.target_drift_terms`."""
        return paper_dynamics.target_drift_terms(x0, y0, z0, xd0, yd0, zd0, ops=ops)

    def drift(self, Q0: ArrayLike) -> np.ndarray:
        """f(Q0) (m/s²), Q0 of shape (6,) or (M, 6) → (3,) or (M, 3); :func:`lbgnn_sym.paper.dynamics.target_drift`."""
        return paper_dynamics.target_drift(Q0)

    def drift_expression(self, Q0: Symbolic) -> Symbolic:
        """f(Q0) as a CasADi ``3 x 1`` expression of a ``6 x 1`` symbol ``Q0`` (SX or MX)."""
        return paper_dynamics.drift_expression(Q0)

    def drift_jacobian(self, Q0: ArrayLike) -> np.ndarray:
        """∂f/∂Q0 (K, 3, 6) at the rows of ``Q0`` (K, 6), exact AD: :func:`lbgnn_sym.paper.dynamics.drift_jacobian`."""
        return paper_dynamics.drift_jacobian(Q0)

    def proven_bounds(self, Q0_initial: ArrayLike) -> tuple[float, float] | None:
        """``None``: the paper's f has no bounds q̄0, q̄̇0 (Assumption ``ass:target-bound`` fails along it)."""
        _state(Q0_initial, "Q0_initial")
        return None

    def proven_lipschitz(self) -> float | None:
        """``None``: the paper gives no Lipschitz constant L of its f (Assumption ``ass:lipschitz``)."""
        return None

    def drift_norm_bound(self, radius: float) -> float | None:
        """``None``: no bound of ‖f‖ on a ball is derived for the paper's f."""
        return None


@dataclass(frozen=True)
class OscillatorTarget:
    """The isotropic harmonic oscillator q̈0 = f(Q0) = −ω² (q0 − c), a bounded target (eq. ``target-dynamics``).

    Every solution is periodic (period 2π/ω) and stays on an ellipse centred at
    c, so Assumption ``ass:target-bound`` holds with the bounds of
    :meth:`position_bound` and :meth:`speed_bound`, and f is globally
    Lipschitz with constant ω² (:meth:`lipschitz_constant`), which bounds its
    Lipschitz constant on every set 𝒴1,i (eq. ``y1-i-1``, Assumption
    ``ass:lipschitz``).

    Attributes
    ----------
    omega : float
        ω (rad/s), > 0 and finite. Default 0.5: from the paper's initial state
        q0(0) = (−3, 2, 10) m, q̇0(0) = (−1, 0, −2) m/s it gives a period of
        4π ≈ 12.6 s (about five orbits in the paper's 60 s), ‖q0‖ ≤ 11.5 m
        (the agents start on a hexagon of radius 10 m) and ‖q̇0‖ ≤ 5.8 m/s,
        close to what the paper's target does in its first 6 s (‖q0‖ between
        4.9 and 11.4 m, ‖q̇0‖ between 1.6 and 4.8 m/s) before it grows without
        bound; ‖f(Q0(0))‖ = 2.7 m/s² against the paper's sampled maximum of
        3.7 m/s².
    centre : tuple of 3 floats
        c (m), finite. Default (0, 0, 0), the centre of the agents' hexagon.
    """

    omega: float = OSCILLATOR_OMEGA
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)

    name: ClassVar[str] = "oscillator"

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", check_positive(self.omega, "omega"))
        c = self.centre
        if isinstance(c, (str, bytes)) or not hasattr(c, "__len__") or len(c) != 3:
            raise ValueError(f"centre: expected 3 finite numbers (m), got {c!r}")
        object.__setattr__(self, "centre", tuple(check_finite(x, "centre") for x in c))

    # ------------------------------------------------------------------ f
    def drift_terms(
        self, x0: Term, y0: Term, z0: Term, xd0: Term, yd0: Term, zd0: Term, ops: Ops = NUMPY
    ) -> tuple[Term, Term, Term]:
        """The three components of f = −ω² (q0 − c) (eq. ``target-dynamics``), for any backend.

        Parameters
        ----------
        x0, y0, z0 : numpy arrays of one shape, or CasADi scalars (SX, MX)
            Target position components (m).
        xd0, yd0, zd0 : like ``x0``
            Target velocity components (m/s); f does not depend on them.
        ops : Ops
            Accepted for the same call as :meth:`PaperTarget.drift_terms`
            (``ops=CASADI`` in the closed loop); f is linear and needs none.

        Returns
        -------
        tuple (ẍ0, ÿ0, z̈0) of ``x0``'s type and shape (m/s²). Nothing is checked,
        so NaN propagates (numpy arrays of any shape are accepted).
        """
        w2 = self.omega**2
        cx, cy, cz = self.centre
        return -w2 * (x0 - cx), -w2 * (y0 - cy), -w2 * (z0 - cz)

    def drift(self, Q0: ArrayLike) -> np.ndarray:
        """f(Q0) = −ω² (q0 − c) (eq. ``target-dynamics``), numpy.

        Parameters
        ----------
        Q0 : array_like, shape (6,) or (M, 6)
            [q0; q̇0] = [x0, y0, z0, ẋ0, ẏ0, ż0] (m, m/s), one row per state; finite.

        Returns
        -------
        ndarray, shape (3,) or (M, 3): the target acceleration (m/s²).
        """
        arr = _states(Q0, "Q0")
        return -(self.omega**2) * (arr[..., :3] - np.asarray(self.centre))

    def drift_expression(self, Q0: Matrix) -> Matrix:
        """f(Q0) as a CasADi ``3 x 1`` expression of a ``6 x 1`` symbol or matrix ``Q0`` = [q0; q̇0] (SX, MX or DM)."""
        x0, y0, z0, xd0, yd0, zd0 = (Q0[k] for k in range(6))
        terms: tuple[Matrix, Matrix, Matrix] = self.drift_terms(x0, y0, z0, xd0, yd0, zd0)
        return ca.vertcat(*terms)

    def drift_jacobian(self, Q0: ArrayLike) -> np.ndarray:
        """∂f/∂Q0 = [−ω² I_3, 0_3] at the rows of ``Q0`` (K, 6) → (K, 3, 6) (1/s²; the velocity block is 0)."""
        arr = _jacobian_points(Q0)
        J = np.zeros((arr.shape[0], 3, 6))
        J[:, [0, 1, 2], [0, 1, 2]] = -(self.omega**2)
        return J

    # ------------------------------------------------------------------ invariants and bounds
    def energy(self, Q0: ArrayLike) -> float | np.ndarray:
        """E = ‖q̇0‖² + ω² ‖q0 − c‖² (m²/s²), invariant along every solution of eq. ``target-dynamics``.

        dE/dt = 2 q̇0ᵀ q̈0 + 2 ω² (q0 − c)ᵀ q̇0 = 2 q̇0ᵀ (−ω² (q0 − c)) + 2 ω² (q0 − c)ᵀ q̇0 = 0.

        Parameters
        ----------
        Q0 : array_like, shape (6,) or (M, 6)
            [q0; q̇0] (m, m/s); finite.

        Returns
        -------
        float for one state, ndarray (M,) for M states.
        """
        arr = _states(Q0, "Q0")
        d = arr[..., :3] - np.asarray(self.centre)
        E = np.sum(arr[..., 3:] ** 2, axis=-1) + self.omega**2 * np.sum(d * d, axis=-1)
        return float(E) if arr.ndim == 1 else E

    def position_bound(self, Q0_initial: ArrayLike) -> float:
        """q̄0 = ‖c‖ + sqrt(E)/ω (m) of Assumption ``ass:target-bound``: PROVEN for all t, not a trajectory maximum.

        Proof: E is invariant (:meth:`energy`), so ω² ‖q0(t) − c‖² ≤ E(t) = E(0)
        for all t, and ‖q0(t)‖ ≤ ‖c‖ + ‖q0(t) − c‖ ≤ ‖c‖ + sqrt(E(0))/ω.

        The bound is attained when the orbit is a segment through c
        (q̇0(0) parallel to q0(0) − c) and c is 0 or parallel to it; otherwise it
        lies above the orbit's exact maximum (:meth:`orbit_extent`).

        Parameters
        ----------
        Q0_initial : array_like, shape (6,)
            [q0(0); q̇0(0)] (m, m/s).
        """
        E = self.energy(_state(Q0_initial, "Q0_initial"))
        return float(np.linalg.norm(self.centre) + np.sqrt(E) / self.omega)

    def speed_bound(self, Q0_initial: ArrayLike) -> float:
        """q̄̇0 = sqrt(E) (m/s) of Assumption ``ass:target-bound``: PROVEN for all t, not a trajectory maximum.

        Proof: E is invariant (:meth:`energy`), so ‖q̇0(t)‖² ≤ ‖q̇0(t)‖² +
        ω² ‖q0(t) − c‖² = E(t) = E(0) for all t.

        The bound is attained where q0(t) = c, which the orbit reaches only when
        it is a segment through c (q̇0(0) parallel to q0(0) − c); otherwise it
        lies above the orbit's exact maximum speed (:meth:`orbit_extent`).

        Parameters
        ----------
        Q0_initial : array_like, shape (6,)
            [q0(0); q̇0(0)] (m, m/s).
        """
        return float(np.sqrt(self.energy(_state(Q0_initial, "Q0_initial"))))

    def proven_bounds(self, Q0_initial: ArrayLike) -> tuple[float, float]:
        """(q̄0 (m), q̄̇0 (m/s)) of Assumption ``ass:target-bound``: :meth:`position_bound`, :meth:`speed_bound`."""
        return self.position_bound(Q0_initial), self.speed_bound(Q0_initial)

    def orbit_extent(self, Q0_initial: ArrayLike) -> tuple[float, float]:
        """The exact suprema over t of ‖q0(t) − c‖ (m) and ‖q̇0(t)‖ (m/s), attained on every period.

        With a = q0(0) − c and b = q̇0(0), q0(t) − c = a cos ωt + (b/ω) sin ωt
        and q̇0(t) = −ω a sin ωt + b cos ωt (:meth:`exact_solution`); as ωt runs
        over a period, (cos ωt, sin ωt) runs over the unit circle, so the suprema
        are the largest singular values of the 3 × 2 matrices [a, b/ω] and
        [ω a, b]. They are at most sqrt(E)/ω and sqrt(E) (:meth:`position_bound`,
        :meth:`speed_bound`), with equality iff a and b are parallel.

        Parameters
        ----------
        Q0_initial : array_like, shape (6,)
            [q0(0); q̇0(0)] (m, m/s).
        """
        Q = _state(Q0_initial, "Q0_initial")
        a, b, w = Q[:3] - np.asarray(self.centre), Q[3:], self.omega
        radius = np.linalg.norm(np.stack([a, b / w], axis=1), ord=2)
        speed = np.linalg.norm(np.stack([w * a, b], axis=1), ord=2)
        return float(radius), float(speed)

    def lipschitz_constant(self) -> float:
        """ω² (1/s²): the global Lipschitz constant of f in the Euclidean norm of Q0 (Assumption ``ass:lipschitz``).

        ‖f(Q) − f(Q')‖ = ω² ‖q − q'‖ ≤ ω² ‖Q − Q'‖ for all Q = [q; q̇], Q' = [q'; q̇'],
        with equality when q̇ = q̇'; so ω² is the smallest constant on R^6 and an
        upper bound of f's Lipschitz constant on every set 𝒴1,i (eq. ``y1-i-1``).
        """
        return self.omega**2

    def proven_lipschitz(self) -> float:
        """The proven L of Assumption ``ass:lipschitz``: :meth:`lipschitz_constant`."""
        return self.lipschitz_constant()

    def drift_norm_bound(self, radius: float) -> float:
        """sup ‖f(Q0)‖ over ‖Q0‖ ≤ ``radius`` (m/s²), from above: ω²(radius + ‖c‖) (‖q0 − c‖ ≤ ‖q0‖ + ‖c‖)."""
        r = check_nonnegative(radius, "radius")
        value = self.omega**2 * (r + float(np.linalg.norm(self.centre)))
        return float(up(value * (1 + 4 * np.finfo(float).eps)))

    # ------------------------------------------------------------------ solution
    def exact_solution(self, Q0_initial: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Q0(t) of eq. ``target-dynamics`` in closed form, from Q0(0) = ``Q0_initial``.

        q0(t) = c + (q0(0) − c) cos ωt + q̇0(0)/ω sin ωt,
        q̇0(t) = −ω (q0(0) − c) sin ωt + q̇0(0) cos ωt.

        Parameters
        ----------
        Q0_initial : array_like, shape (6,)
            [q0(0); q̇0(0)] (m, m/s).
        t : float or array_like, shape (K,)
            Times (s) since the initial state, finite.

        Returns
        -------
        ndarray, shape (6,) for a scalar ``t``, (K, 6) for ``t`` of shape (K,): [q0(t); q̇0(t)].
        """
        Q = _state(Q0_initial, "Q0_initial")
        times = as_float_array(t, "t")
        if times.ndim > 1:
            raise ValueError(f"t: expected a number or shape (K,), got {times.shape}")
        a, b, w = Q[:3] - np.asarray(self.centre), Q[3:], self.omega
        cos, sin = np.cos(w * times)[..., None], np.sin(w * times)[..., None]
        q = np.asarray(self.centre) + a * cos + (b / w) * sin
        qd = -w * a * sin + b * cos
        return np.concatenate([q, qd], axis=-1)


def make_target(name: str, omega: float = OSCILLATOR_OMEGA) -> PaperTarget | OscillatorTarget:
    """The target scenario ``name`` (one of :data:`TARGETS`); ``omega`` (rad/s) is used by ``"oscillator"`` only.

    ValueError naming ``target`` for an unknown name (and ``omega`` for a bad ω).
    """
    if name == "paper":
        return PaperTarget()
    if name == "oscillator":
        return OscillatorTarget(omega=omega)
    raise ValueError(f"target: expected one of {', '.join(TARGETS)}, got {name!r}")
