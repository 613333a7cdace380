"""The paper's simulation setting against its own assumptions (no closed loop needed).

Checks of the *model* printed in the simulation section, which every closed-loop
run inherits:

* :func:`check_target_bound` — Assumption ``target-bound`` (‖q0(t)‖ ≤ q̄0,
  ‖q̇0(t)‖ ≤ q̄̇0 for all t) along the target's own trajectory q̈0 = f(Q0)
  from q0(0) = [−3, 2, 10], q̇0(0) = [−1, 0, −2];
* :func:`check_lipschitz_along_target` — Assumption ``lipschitz`` (f Lipschitz
  with a known L on 𝒴1,i): the local Lipschitz constant ‖∂f/∂Q0‖₂ along that
  trajectory;
* :func:`check_interaction_continuity` — eq. ``agent-dynamics`` requires h to be
  continuous; the printed h_x = Σ 1/(20000 (y_i − y_j)²) is not;
* :func:`check_initial_levels` — which phases of the regular N-gon put two
  agents level (the paper does not give the phase).

A finite simulation cannot prove that a trajectory is unbounded; the target
check reports growth over the horizon and calls the assumption ``violated``
only when the growth leaves every ball of practical relevance (see
``growth_factor``), stating so in its reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from lbgnn_sym.paper.dynamics import drift_expression, drift_jacobian, interaction, target_drift
from lbgnn_sym.paper.setting import Q0_INITIAL as PAPER_Q0
from lbgnn_sym.paper.setting import Q0D_INITIAL as PAPER_Q0D
from lbgnn_sym.validation import check_int, check_positive
from lbgnn_sym.verdict import Check, Verdict, combine

__all__ = [
    "TargetTrajectory",
    "target_trajectory",
    "check_target_bound",
    "check_lipschitz_along_target",
    "check_interaction_continuity",
    "check_initial_levels",
    "drift_jacobian",  # re-exported from lbgnn_sym.paper.dynamics
    "level_phases",
    "AssumptionsReport",
    "check_assumptions",
]


@dataclass(frozen=True)
class TargetTrajectory:
    """Open-loop target trajectory: ``t`` (K,), ``Q0`` (K, 6) = [q0, q̇0] (m, m/s)."""

    t: np.ndarray
    Q0: np.ndarray

    @property
    def position_norm(self) -> np.ndarray:
        return np.linalg.norm(self.Q0[:, :3], axis=1)

    @property
    def velocity_norm(self) -> np.ndarray:
        return np.linalg.norm(self.Q0[:, 3:], axis=1)


def target_trajectory(
    t_final: float = 120.0, dt: float = 0.05, q0=PAPER_Q0, q0d=PAPER_Q0D, rtol: float = 1e-10
) -> TargetTrajectory:
    """Integrate q̈0 = f(Q0) (the paper's f, :mod:`lbgnn_sym.paper.dynamics`) with CVODES (BDF, tight tolerances)."""
    t_final = check_positive(t_final, "t_final")
    dt = check_positive(dt, "dt")
    x = ca.SX.sym("Q0", 6)
    acc = drift_expression(x)
    grid = np.arange(0.0, t_final + 0.5 * dt, dt)
    F = ca.integrator(
        "target", "cvodes", {"x": x, "ode": ca.vertcat(x[3:], acc)}, 0.0, grid[1:], {"abstol": 1e-10, "reltol": rtol}
    )
    x0 = np.concatenate([np.asarray(q0, float), np.asarray(q0d, float)])
    sol = np.asarray(F(x0=x0)["xf"]).T
    return TargetTrajectory(grid, np.vstack([x0, sol]))


def _value_at(traj: TargetTrajectory, values: np.ndarray, t: float) -> float:
    return float(values[int(np.argmin(np.abs(traj.t - t)))])


def check_target_bound(
    traj: TargetTrajectory | None = None, *, horizon: float = 60.0, growth_factor: float = 10.0
) -> Check:
    """Assumption ``target-bound`` along the paper's own target.

    ``violated`` when ‖q0‖ grows by more than ``growth_factor`` over the
    paper's 60 s horizon and keeps growing over the extended horizon (the
    trajectory has not settled): any admissible q̄0 must then exceed the
    observed maximum, and with it the sets 𝒴1, 𝒴2 of the analysis. A finite
    horizon cannot prove unboundedness; the reason says so.
    """
    traj = traj if traj is not None else target_trajectory()
    pos, vel = traj.position_norm, traj.velocity_norm
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
        return Check("target-bound", Verdict.INCONCLUSIVE, {}, reason="the target trajectory is not finite")
    t_end = float(traj.t[-1])
    samples = {
        f"{t:g}": {"q0_norm": _value_at(traj, pos, t), "q0d_norm": _value_at(traj, vel, t)}
        for t in (0, 10, 30, horizon, t_end)
    }
    in_horizon = traj.t <= horizon + 1e-9
    growth = float(pos[in_horizon].max() / pos[0])
    tail = traj.t >= 0.8 * t_end
    still_growing = bool(np.all(np.diff(pos[tail]) > 0))
    slope = float(np.polyfit(np.log(traj.t[tail]), np.log(pos[tail]), 1)[0])
    f_max = float(np.linalg.norm(target_drift(traj.Q0[in_horizon]), axis=1).max())  # eq. target-dynamics
    evidence = {
        "q0_norm_initial": float(pos[0]),
        "max_q0_norm_within_horizon": float(pos[in_horizon].max()),
        "max_q0d_norm_within_horizon": float(vel[in_horizon].max()),
        "max_f_norm_within_horizon": f_max,
        "horizon_s": horizon,
        "extended_horizon_s": t_end,
        "growth_factor_within_horizon": growth,
        "loglog_slope_tail": slope,
        "monotone_growth_tail": still_growing,
        "samples": samples,
    }
    if growth > growth_factor and still_growing:
        return Check(
            "target-bound",
            Verdict.VIOLATED,
            evidence,
            reason=(
                f"‖q0‖ grows from {pos[0]:.3g} m to {pos[in_horizon].max():.4g} m within {horizon:g} s and is still "
                f"growing monotonically at {t_end:g} s (‖q0‖ ~ t^{slope:.2f}); ‖q̇0‖ reaches "
                f"{vel[in_horizon].max():.3g} m/s. The drift itself does not grow with it: its sampled maximum on the "
                f"horizon is ‖f(Q0)‖ = {f_max:.3g} m/s² (every {traj.t[1] - traj.t[0]:.3g} s); it is the state q0, "
                "q̇0 that grows. A finite horizon cannot prove unboundedness, "
                "but any q̄0 the analysis uses must exceed the observed maximum, and 𝒴1, 𝒴2 and L grow with it."
            ),
            counterexample={
                "q0": list(PAPER_Q0),
                "q0d": list(PAPER_Q0D),
                "t": horizon,
                "q0_norm": float(pos[in_horizon].max()),
            },
        )
    return Check(
        "target-bound",
        Verdict.INCONCLUSIVE,
        evidence,
        reason=(
            f"‖q0‖ stays within {growth:.3g}× its initial value over {horizon:g} s; "
            "boundedness for all t cannot be decided numerically"
        ),
    )


def check_lipschitz_along_target(
    traj: TargetTrajectory | None = None, L: float | None = None, *, horizon: float = 60.0
) -> Check:
    """Assumption ``lipschitz``: is the L of the gain conditions at least ‖∂f/∂Q0‖₂ along the target?

    The local Lipschitz constant of f on a set is at least the largest
    ‖∂f/∂Q0‖₂ on it; the visited target states are in 𝒴1,i (up to the
    estimation error), so an L below this maximum is ``violated``. With no L
    given (the paper prints none) the item is ``inconclusive`` and reports the
    smallest L the trajectory allows.
    """
    traj = traj if traj is not None else target_trajectory()
    keep = traj.t <= horizon + 1e-9
    norms = np.array([np.linalg.norm(J, 2) for J in drift_jacobian(traj.Q0[keep])])
    if not np.all(np.isfinite(norms)):
        return Check("lipschitz", Verdict.INCONCLUSIVE, {}, reason="non-finite drift Jacobian along the trajectory")
    k = int(np.argmax(norms))
    evidence = {
        "max_local_lipschitz": float(norms[k]),
        "at_time_s": float(traj.t[keep][k]),
        "initial_local_lipschitz": float(norms[0]),
        "L_used": L,
        "horizon_s": horizon,
    }
    if L is None:
        return Check(
            "lipschitz",
            Verdict.INCONCLUSIVE,
            evidence,
            reason=(
                f"the paper gives no L; along its own target trajectory L must be at least {norms[k]:.4g} "
                f"(at t = {traj.t[keep][k]:.3g} s, from {norms[0]:.3g} at t = 0)"
            ),
        )
    L = float(L)
    if L >= norms[k]:
        return Check(
            "lipschitz", Verdict.HOLDS, evidence, reason=f"L = {L:g} ≥ max ‖∂f/∂Q0‖₂ = {norms[k]:.4g} along the target"
        )
    return Check(
        "lipschitz",
        Verdict.VIOLATED,
        evidence,
        reason=f"L = {L:g} < ‖∂f/∂Q0‖₂ = {norms[k]:.4g} at t = {traj.t[keep][k]:.3g} s on the target's own trajectory",
        counterexample={"Q0": traj.Q0[keep][k].tolist(), "t": float(traj.t[keep][k]), "jacobian_norm": float(norms[k])},
    )


def check_interaction_continuity() -> Check:
    """eq. ``agent-dynamics`` asks for a continuous h; the printed h_x is singular at y_i = y_j.

    Counterexample: two neighbours at the same height; the regularized
    variant (``+1`` in the denominator) is finite there.
    """

    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    q = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    qd = np.zeros((2, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        literal = interaction(q, qd, A, mode="paper")
    regular = interaction(q, qd, A, mode="regularized")
    evidence = {"h_paper_agent0": literal[0].tolist(), "h_regularized_agent0": regular[0].tolist()}
    if np.all(np.isfinite(literal)):
        return Check("h-continuous", Verdict.HOLDS, evidence, reason="the printed h is finite at y_i = y_j")
    return Check(
        "h-continuous",
        Verdict.VIOLATED,
        evidence,
        reason=(
            "the printed h_x = Σ 1/(20000 (y_i − y_j)²) is infinite when two neighbours are level, "
            "so h is not continuous (eq. agent-dynamics assumes it is)"
        ),
        counterexample={"q": q.tolist(), "qd": qd.tolist(), "adjacency": A.tolist()},
    )


def level_phases(n_agents: int = 6) -> list[float]:
    """Phases (degrees, in [0, 360/N)) of the regular N-gon at which two vertices share a y coordinate.

    Vertices at φ + 360° m/N; y_a = y_b iff the angles are symmetric about the
    y-axis: 2φ + 360°(a+b)/N ≡ 180° (mod 360°).
    """
    n = check_int(n_agents, "n_agents", minimum=2)
    period = 360.0 / n
    out = set()
    for s in range(2 * n):
        phi = (90.0 - 180.0 * s / n) % period
        out.add(round(phi, 9) % period)
    return sorted(out)


def check_initial_levels(
    n_agents: int = 6, phase_deg: float = 0.0, radius: float = 10.0, topology: str = "path"
) -> Check:
    """Does the N-gon start with two neighbours level (h_x infinite at t = 0 in the literal model)?"""
    from lbgnn_sym.graph import named_graph

    ang = np.deg2rad(phase_deg + 360.0 * np.arange(n_agents) / n_agents)
    y = radius * np.sin(ang)
    A = named_graph(topology, n_agents)
    pairs = [(int(i), int(j), float(abs(y[i] - y[j]))) for i, j in zip(*np.nonzero(np.triu(A)), strict=True)]
    i, j, d = min(pairs, key=lambda r: r[2])
    evidence = {
        "phase_deg": phase_deg,
        "topology": topology,
        "closest_neighbours": [i, j],
        "min_abs_dy_m": d,
        "level_phases_deg": level_phases(n_agents),
    }
    if d < 1e-9 * radius:
        return Check(
            f"initial-levels(phase={phase_deg:g}°)",
            Verdict.VIOLATED,
            evidence,
            reason=(
                f"agents {i} and {j} are neighbours on the {topology} and start at the same y: "
                "the printed h is infinite at t = 0"
            ),
            counterexample={"phase_deg": phase_deg, "agents": [i, j], "y": [float(y[i]), float(y[j])]},
        )
    return Check(
        f"initial-levels(phase={phase_deg:g}°)",
        Verdict.HOLDS,
        evidence,
        reason=f"closest neighbours {i},{j} differ by {d:.3g} m in y",
    )


@dataclass
class AssumptionsReport:
    """The checks of this module on the paper's setting."""

    checks: list = field(default_factory=list)

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    def to_dict(self) -> dict:
        return {"verdict": self.verdict.value, "checks": [c.to_dict() for c in self.checks]}

    def summary(self) -> str:
        return "\n".join(f"- {c.name}: {c.verdict.value} — {c.reason}" for c in self.checks)


def check_assumptions(L: float | None = None, phase_deg: float = 15.0) -> AssumptionsReport:
    """Every check of this module with the paper's data (and our default phase 15°)."""
    traj = target_trajectory()
    return AssumptionsReport(
        [
            check_target_bound(traj),
            check_lipschitz_along_target(traj, L),
            check_interaction_continuity(),
            check_initial_levels(phase_deg=0.0),
            check_initial_levels(phase_deg=phase_deg),
        ]
    )
