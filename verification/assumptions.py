"""The paper's simulation setting against its own assumptions (no closed loop needed).

Checks of the *model* printed in the simulation section, which every closed-loop
run inherits:

* :func:`check_target_bound` — Assumption ``target-bound`` (‖q0(t)‖ ≤ q̄0,
  ‖q̇0(t)‖ ≤ q̄̇0 for all t) along the target's own trajectory q̈0 = f(Q0)
  from q0(0) = [−3, 2, 10], q̇0(0) = [−1, 0, −2]; the paper gives no bounds, so
  this is the check ``target-growth``;
* :func:`check_lipschitz_along_target` — Assumption ``lipschitz`` (f Lipschitz
  with a known L on 𝒴1,i): the local Lipschitz constant ‖∂f/∂Q0‖₂ along that
  trajectory;
* :func:`check_interaction_continuity` — eq. ``agent-dynamics`` requires h to be
  continuous (check ``h-continuous``); the printed h_x = Σ 1/(20000 (y_i − y_j)²) is not;
* :func:`check_initial_levels` — which phases of the regular N-gon put two
  agents level (the paper does not give the phase).

The rules behind the names ``target-growth``, ``lipschitz`` and ``h-continuous``
are those of :mod:`verification.theorem.assumptions` (shared with the run
certificate); this module supplies the paper's arrays and adds context to the
evidence. A finite simulation cannot prove that a trajectory is unbounded:
``target-growth`` is ``violated`` only when ‖q0‖ grows by more than 10× and is
still growing at the end, and says so in its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from lbgnn_sym.paper.dynamics import drift_expression, drift_jacobian, interaction, target_drift
from lbgnn_sym.paper.setting import Q0_INITIAL as PAPER_Q0
from lbgnn_sym.paper.setting import Q0D_INITIAL as PAPER_Q0D
from lbgnn_sym.validation import check_int, check_positive
from lbgnn_sym.verdict import Check, Verdict, combine
from verification.theorem import check_interaction_finite, check_lipschitz, check_target_growth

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


def check_target_bound(traj: TargetTrajectory | None = None, *, horizon: float = 60.0) -> Check:
    """Assumption ``target-bound`` along the paper's own target: the ``target-growth`` rule.

    The paper gives no q̄0, q̄̇0, so the rule of
    :func:`verification.theorem.check_target_growth` applies (growth by more
    than 10× within the paper's 60 s ``horizon`` and still growing at every
    sample of the last 20 % of the extended trajectory → ``violated``; never
    ``holds``). Added evidence: the sampled maximum of ‖f(Q0)‖ on the horizon
    (eq. ``target-dynamics``), ‖q0‖ ~ t^slope over the tail, and samples at
    0, 10, 30 s, the horizon and the end; the counterexample adds the initial
    state to replay.
    """
    traj = traj if traj is not None else target_trajectory()
    chk = check_target_growth(traj.t, traj.Q0[:, :3], traj.Q0[:, 3:], horizon=horizon)
    pos, vel = traj.position_norm, traj.velocity_norm
    if "growth_in_window" not in chk.evidence:  # non-finite trajectory
        return chk
    in_horizon = traj.t <= horizon + 1e-9
    tail = traj.t >= 0.8 * float(traj.t[-1])
    dt = float(traj.t[1] - traj.t[0])
    f_max = float(np.linalg.norm(target_drift(traj.Q0[in_horizon]), axis=1).max())
    extra = {
        "max_f_norm_within_horizon": f_max,
        "extended_horizon_s": float(traj.t[-1]),
        "loglog_slope_tail": float(np.polyfit(np.log(traj.t[tail]), np.log(pos[tail]), 1)[0]),
        "samples": {
            f"{t:g}": {"q0_norm": _value_at(traj, pos, t), "q0d_norm": _value_at(traj, vel, t)}
            for t in (0, 10, 30, horizon, float(traj.t[-1]))
        },
    }
    drift = (
        f". The drift itself does not grow with it: its sampled maximum on the {horizon:g} s horizon is "
        f"‖f(Q0)‖ = {f_max:.3g} m/s² (every {dt:.3g} s); it is the state q0, q̇0 that grows "
        f"(‖q0‖ ~ t^{extra['loglog_slope_tail']:.2f} at the end)"
    )
    ce = None if chk.counterexample is None else chk.counterexample | {"q0": list(PAPER_Q0), "q0d": list(PAPER_Q0D)}
    return replace(chk, evidence=chk.evidence | extra, reason=chk.reason + drift, counterexample=ce)


def check_lipschitz_along_target(
    traj: TargetTrajectory | None = None, L: float | None = None, *, horizon: float = 60.0
) -> Check:
    """Assumption ``lipschitz`` along the target: ‖∂f/∂Q0‖₂ at its states on [0, ``horizon``] s.

    The rule of :func:`verification.theorem.check_lipschitz`: the visited
    target states are in 𝒴1,i (up to the estimation error), so an L below
    their largest local constant is ``violated``; an L at or above it is
    ``inconclusive`` (samples cannot prove an upper bound; the paper proves
    none), as is no L (the paper prints none): the evidence gives the smallest
    L the trajectory allows.
    """
    traj = traj if traj is not None else target_trajectory()
    keep = traj.t <= horizon + 1e-9
    points = traj.Q0[keep]
    norms = np.array([np.linalg.norm(J, 2) for J in drift_jacobian(points)])
    where = f"along the paper's target on [0, {horizon:g}] s"
    chk = check_lipschitz(points, norms, L, times=traj.t[keep], where=where)
    extra = {"initial_local_lipschitz": float(norms[0]) if norms.size else math.nan, "horizon_s": horizon}
    return replace(chk, evidence=chk.evidence | extra)


def check_interaction_continuity() -> Check:
    """eq. ``agent-dynamics`` asks for a continuous h; the printed h_x is singular at y_i = y_j.

    The rule of :func:`verification.theorem.check_interaction_finite` at one
    planted configuration: two neighbours at the same height; the evidence
    adds the regularized variant (``+1`` in the denominator), finite there.
    """
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    q = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    qd = np.zeros((2, 3))
    chk = check_interaction_finite(q[None], qd[None], A, mode="paper")
    with np.errstate(divide="ignore", invalid="ignore"):
        literal = interaction(q, qd, A, mode="paper")
    regular = interaction(q, qd, A, mode="regularized")
    extra = {"h_paper_agent0": literal[0].tolist(), "h_regularized_agent0": regular[0].tolist()}
    reason = chk.reason
    if chk.verdict is Verdict.VIOLATED:
        reason = (
            "the printed h_x = Σ 1/(20000 (y_i − y_j)²) is infinite when two neighbours are level, "
            "so h is not continuous (eq. agent-dynamics assumes it is)"
        )
    return replace(chk, evidence=chk.evidence | extra, reason=reason)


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
