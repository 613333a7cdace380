"""The paper's target drift f and agent interaction h (Section VI), numpy and CasADi.

Both are written once, in terms of a small set of element-wise operations
(:class:`Ops`), and evaluated either with numpy (arrays, for metrics and
tests) or with CasADi (SX or MX symbols, for right-hand sides and exact
derivatives such as :func:`drift_jacobian`).

Target (eq. ``target-dynamics``, q̈0 = f(Q0), Q0 = [x0, y0, z0, ẋ0, ẏ0, ż0]):

    ẍ0 = cos(ẋ0) − sin(ẏ0) + cos(2 ż0)
    ÿ0 = ẋ0 − ẏ0 + ż0 + y0 / sqrt(1 + |y0|)
    z̈0 = sin(ẏ0) − ẋ0 ż0

This f is not bounded along its own solutions from the paper's initial
condition: |q0| grows to about 10³ m over 60 s, so Assumption
``target-bound`` fails. f is kept as printed; the checks of the assumptions
report the growth. :mod:`lbgnn_sym.targets` puts it behind one interface with
a bounded alternative (a harmonic oscillator) that runs may select.

Agents (eq. ``agent-dynamics``, q̈_i = h(R_i) + u_i): with q_i = [x_i, y_i, z_i]

    h_x = Σ_{j∈N_i} 1 / (20000 (y_i − y_j)²)                       (interaction="paper")
        = Σ_{j∈N_i} 1 / (20000 (y_i − y_j)² + 1)                   (interaction="regularized", default)
    h_y = Σ_{j∈N_i} (ż_i − ż_j) cos(ẋ_i)
    h_z = Σ_{j∈N_i} cos(ż_i ż_j) (ẋ_i − ẋ_j) / sqrt(1 + |ẋ_i − ẋ_j|)

h depends on R_i only through Q_m, m ∈ N̄_i, as the paper requires. The
printed x-term is infinite when two neighbours are level (y_i = y_j), which
the agents approach as they converge on the target; ``"regularized"`` adds 1
to the denominator (bounded by 1 per neighbour, equal to the printed term to
within 1/(20000 Δy²)² relative for |Δy| ≫ 1/141 m). The |·| inside the square
roots (of f_y and h_z) is not differentiable at 0; it is kept as printed
(CasADi ``fabs``): f and h are Lipschitz but not C¹ there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeAlias, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.graph import GraphLike, as_adjacency
from lbgnn_sym.intervals import up
from lbgnn_sym.validation import as_float_array

__all__ = [
    "Ops",
    "NUMPY",
    "CASADI",
    "INTERACTION_GAIN",
    "target_drift",
    "target_drift_terms",
    "interaction",
    "pair_interaction",
    "interaction_symbolic",
    "interaction_norm_bound",
    "level_neighbours",
    "drift_jacobian",
    "drift_expression",
]

INTERACTION_GAIN = 20000.0  # the 20,000 of the paper's h_x

#: A component f and h are evaluated on: a numpy array, a CasADi SX/MX expression or a JAX array,
#: whichever the :class:`Ops` in use accept. No common static type covers the three.
Term: TypeAlias = Any
#: A CasADi symbolic type: the expressions of one call are all SX or all MX.
Symbolic = TypeVar("Symbolic", ca.SX, ca.MX)


@dataclass(frozen=True)
class Ops:
    """The element-wise operations f and h need, for one backend."""

    cos: Callable
    sin: Callable
    sqrt: Callable
    fabs: Callable
    fmax: Callable


NUMPY = Ops(np.cos, np.sin, np.sqrt, np.abs, np.maximum)
CASADI = Ops(ca.cos, ca.sin, ca.sqrt, ca.fabs, ca.fmax)


def target_drift_terms(
    x0: Term, y0: Term, z0: Term, xd0: Term, yd0: Term, zd0: Term, ops: Ops = NUMPY
) -> tuple[Term, Term, Term]:
    """The three components of the paper's f (section ``sec:simulation``), for any backend.

    Arguments are the target's position (m) and velocity (m/s) components
    (numpy arrays of one shape, or CasADi scalars); returns (ẍ0, ÿ0, z̈0) in m/s².
    """
    ax = ops.cos(xd0) - ops.sin(yd0) + ops.cos(2 * zd0)
    ay = xd0 - yd0 + zd0 + y0 / ops.sqrt(1 + ops.fabs(y0))
    az = ops.sin(yd0) - xd0 * zd0
    return ax, ay, az


def target_drift(Q0: ArrayLike) -> np.ndarray:
    """f(Q0), eq. ``target-dynamics`` with the paper's f.

    Parameters
    ----------
    Q0 : array_like, shape (6,) or (K, 6)
        [q0; q̇0] = [x0, y0, z0, ẋ0, ẏ0, ż0] (m, m/s), one row per sample.

    Returns
    -------
    ndarray, shape (3,) or (K, 3): the target acceleration (m/s²).
    """
    arr = np.asarray(Q0, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 6:
        raise ValueError(f"Q0: expected shape (6,) or (K, 6), got {arr.shape}")
    arr = as_float_array(arr, "Q0")
    x0, y0, z0, xd0, yd0, zd0 = (arr[..., c] for c in range(6))
    ax, ay, az = target_drift_terms(x0, y0, z0, xd0, yd0, zd0, ops=NUMPY)
    return np.stack([ax, ay, az], axis=-1)


def drift_expression(Q0: Symbolic) -> Symbolic:
    """f(Q0) as a CasADi ``3 x 1`` expression of a ``6 x 1`` symbol ``Q0`` = [q0; q̇0]."""
    x0, y0, z0, xd0, yd0, zd0 = (Q0[c] for c in range(6))
    terms: tuple[Symbolic, Symbolic, Symbolic] = target_drift_terms(x0, y0, z0, xd0, yd0, zd0, ops=CASADI)
    return ca.vertcat(*terms)


def drift_jacobian(Q0: ArrayLike) -> np.ndarray:
    """∂f/∂Q0 of the paper's f by CasADi's exact AD (eq. ``target-dynamics``).

    Parameters
    ----------
    Q0 : array_like, shape (K, 6)
        [q0; q̇0] per row (m, m/s).

    Returns
    -------
    ndarray, shape (K, 3, 6): row k is ∂f/∂Q0 at ``Q0[k]`` (1/s², 1/s). At the
    kinks of |y0| (y0 = 0) CasADi's ``fabs`` has derivative sign(0) = 0.
    """
    arr = np.asarray(Q0, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ValueError(f"Q0: expected shape (K, 6), got {arr.shape}")
    if arr.shape[0] == 0:
        return np.zeros((0, 3, 6))
    x = ca.SX.sym("Q0", 6)
    J = ca.Function("drift_jacobian", [x], [ca.jacobian(drift_expression(x), x)]).map(arr.shape[0])
    flat = np.asarray(J(arr.T))  # 3 x (6 K): blocks [J_1 | J_2 | …]
    return flat.reshape(3, arr.shape[0], 6).transpose(1, 0, 2)


def pair_interaction(
    qi: Term, qdi: Term, qj: Term, qdj: Term, mode: str = "regularized", ops: Ops = NUMPY
) -> tuple[Term, Term, Term]:
    """Contribution of neighbour j to h(R_i): the summand of the paper's h, for any backend.

    ``qi, qdi, qj, qdj`` are sequences of 3 components (numpy arrays of one
    shape, or CasADi scalars). Returns the (x, y, z) components (m/s²).
    """
    _check_mode(mode)
    dy = qi[1] - qj[1]
    denom = INTERACTION_GAIN * dy * dy
    if mode == "regularized":
        denom = denom + 1
    hx = 1 / denom
    hy = (qdi[2] - qdj[2]) * ops.cos(qdi[0])
    dxd = qdi[0] - qdj[0]
    hz = ops.cos(qdi[2] * qdj[2]) * dxd / ops.sqrt(1 + ops.fabs(dxd))
    return hx, hy, hz


def _check_mode(mode: str) -> None:
    if mode not in ("regularized", "paper"):
        raise ValueError(f"interaction: expected 'regularized' or 'paper', got {mode!r}")


def interaction(q: ArrayLike, qd: ArrayLike, adjacency: GraphLike, mode: str = "regularized") -> np.ndarray:
    """h(R_i) for every agent (numpy), eq. ``agent-dynamics`` with the paper's h.

    Parameters
    ----------
    q, qd : array_like, shape (N, 3)
        Agent positions (m) and velocities (m/s), one row per agent.
    adjacency : array_like, shape (N, N)
        The communication graph (N_i = neighbours of i).
    mode : "regularized" or "paper"
        See the module docstring. With ``"paper"`` a level pair of neighbours
        gives ``inf`` (numpy division by zero, no exception).

    Returns
    -------
    ndarray, shape (N, 3): row i is h(R_i) (m/s²).
    """
    _check_mode(mode)
    A = as_adjacency(adjacency, name="adjacency")
    N = A.shape[0]
    q = as_float_array(q, "q", (N, 3))
    qd = as_float_array(qd, "qd", (N, 3))
    out = np.zeros((N, 3))
    with np.errstate(divide="ignore"):
        for i in range(N):
            for j in np.flatnonzero(A[i]):
                out[i] += np.array(pair_interaction(q[i], qd[i], q[j], qd[j], mode, NUMPY), dtype=float)
    return out


def interaction_norm_bound(speed: float, degree: int, mode: str = "regularized") -> float:
    """An upper bound of ‖h(R_i)‖ (m/s²) when every agent's speed ‖q̇_m‖ is at most ``speed`` (m/s).

    Per neighbour j of the ``degree`` neighbours, with |Δż|, |Δẋ| ≤ 2·speed:
    |h_x| ≤ 1 (regularized), |h_y| ≤ |Δż| ≤ 2v and |h_z| ≤ |Δẋ|/sqrt(1 + |Δẋ|) ≤ 2v/sqrt(1 + 2v)
    (increasing in |Δẋ|), so ‖h(R_i)‖ ≤ degree·sqrt(1 + 4v² + 4v²/(1 + 2v)), rounded up.
    The printed interaction (``mode="paper"``) is unbounded near level neighbours: ``inf``.
    """
    _check_mode(mode)
    if mode == "paper":
        return float("inf")
    v = float(speed)
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"speed: expected a finite number >= 0, got {speed!r}")
    value = degree * np.sqrt(1 + 4 * v * v + 4 * v * v / (1 + 2 * v))
    return float(up(value * (1 + 8 * np.finfo(float).eps)))


def interaction_symbolic(
    q_cols: Symbolic, qd_cols: Symbolic, adjacency: GraphLike, mode: str = "regularized"
) -> list[Symbolic | ca.DM]:
    """h(R_i) for every agent as CasADi expressions.

    ``q_cols``, ``qd_cols``: CasADi ``3 x N`` matrices (column i = agent i).
    Returns a list of N ``3 x 1`` expressions.
    """
    _check_mode(mode)
    A = as_adjacency(adjacency, name="adjacency")
    out: list[Symbolic | ca.DM] = []  # an agent without neighbours gets the DM zeros
    for i in range(A.shape[0]):
        acc: list[Symbolic | int] = [0, 0, 0]
        for j in np.flatnonzero(A[i]).tolist():
            terms: tuple[Symbolic, Symbolic, Symbolic] = pair_interaction(
                [q_cols[c, i] for c in range(3)],
                [qd_cols[c, i] for c in range(3)],
                [q_cols[c, j] for c in range(3)],
                [qd_cols[c, j] for c in range(3)],
                mode,
                CASADI,
            )
            acc = [a + t for a, t in zip(acc, terms, strict=True)]
        out.append(ca.vertcat(*acc))
    return out


def level_neighbours(q: ArrayLike, adjacency: GraphLike) -> tuple[float, tuple[int, int] | None]:
    """Smallest |y_i − y_j| over neighbouring pairs and the pair that attains it.

    ``q``: shape (N, 3). Returns ``(distance_m, (i, j))`` (``(inf, None)`` without edges).
    This is the distance to the singularity of the paper's h_x.
    """
    A = as_adjacency(adjacency, name="adjacency")
    q = np.asarray(q, dtype=float)
    best, pair = float("inf"), None
    for i, j in zip(*np.nonzero(np.triu(A)), strict=True):
        d = abs(float(q[i, 1] - q[j, 1]))
        if d < best:  # NaN positions are skipped
            best, pair = d, (int(i), int(j))
    return best, pair
