"""Theorem 1 for one run's configuration: the scenarios, the synthesis problem, the run with the gains found.

Two scenarios (:data:`SCENARIOS`):

* ``"bounded"`` — a setting chosen so that the hypotheses of Theorem
  ``thm:stability-result`` *can* hold: the oscillator target
  (:class:`lbgnn_sym.targets.OscillatorTarget`, proven q̄0, q̄̇0 and L), two agents on
  a path, one-hidden-layer GNNs of width 2, θ̄ = 0.001, agents and target starting
  within a few centimetres of the origin, initial weights inside the projection ball.
* ``"paper-size"`` — the paper's networks and start (GAT+GNN, 2 × 24 hidden, six agents
  on a 10 m hexagon, θ̄ = 50) with the oscillator in place of the paper's unbounded f,
  which has no q̄0, q̄̇0 (Assumption ``ass:target-bound``).
* ``"frontier"`` — the paper's graph and depth (six agents on a path, pinned {0, 2, 4},
  GAT+GNN with two hidden layers) on the oscillator target, which starts at the origin
  moving at 1 cm/s, so that every agent starts at distance ``radius`` (m) from it; the widths
  (``hidden_gnn``), θ̄ (``theta_bar``) and ``radius`` are the parameters that
  :mod:`sims.theorem.frontier` varies.

:func:`theorem_problem` turns a :class:`~sims.model.config.SimConfig` into the
:class:`verification.theorem.synthesis.SynthesisProblem` of its closed loop: the networks'
joint Hessian bounds and cross-node bounds (the term G of networks with two or more hidden
layers), the target's proven constants, ζ(t0) from the initial state
(``docs/theorem.md`` gives the layout of ζ), and upper bounds of ε̄1, ε̄2.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from lbgnn_sym.paper.dynamics import NUMPY, interaction_norm_bound, pair_interaction
from lbgnn_sym.paper.setting import Gains
from sims.model.closed_loop import ClosedLoop
from sims.model.config import SimConfig
from verification.theorem import (
    ApproximationBounds,
    Candidate,
    SynthesisProblem,
    ZetaStart,
    cross_node_bound,
    joint_hessian_bound,
    output_bound,
)

__all__ = [
    "SCENARIOS",
    "scenario_config",
    "theta_star_radius",
    "zeta_start",
    "theorem_problem",
    "config_with_gains",
    "interaction_target",
]

SCENARIOS = ("bounded", "paper-size", "frontier")

_BOUNDED: dict[str, Any] = dict(
    topology="path",
    n_agents=2,
    pinned=(0,),
    phi1="gnn",
    phi2="gnn",
    hidden_gnn=(2,),
    theta_bar=0.001,
    weight_std=1e-4,
    target="oscillator",
    target_omega=0.5,
    q0=(0.02, 0.0, 0.0),
    q0d=(0.0, 0.01, 0.0),
    radius=0.01,
    rhs="monolithic",
    t_final=20.0,
    save_weights="all",
)

_PAPER_SIZE: dict[str, Any] = dict(target="oscillator", target_omega=0.5)

_FRONTIER: dict[str, Any] = dict(
    topology="path",
    n_agents=6,
    pinned=(0, 2, 4),
    phi1="gat",
    phi2="gnn",
    hidden_gnn=(2, 2),
    theta_bar=0.001,
    weight_std=1e-6,
    gat_weight_std=1e-6,
    target="oscillator",
    target_omega=0.5,
    q0=(0.0, 0.0, 0.0),
    q0d=(0.0, 0.01, 0.0),
    radius=0.01,
    rhs="monolithic",
    t_final=20.0,
    save_weights="all",
)

_BASES: dict[str, dict[str, Any]] = {"bounded": _BOUNDED, "paper-size": _PAPER_SIZE, "frontier": _FRONTIER}


def scenario_config(name: str, **overrides) -> SimConfig:
    """The :class:`SimConfig` of scenario ``name`` (see the module docstring), with ``overrides`` on top."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario: expected one of {', '.join(SCENARIOS)}, got {name!r}")
    base: dict[str, Any] = dict(_BASES[name])
    base.update(overrides)
    return SimConfig(**base)


def theta_star_radius(config: SimConfig) -> float:
    """θ̄* = θ̄/√(1 + ε): θ*'s per-node search space, the inner ball of the projection (margin ε).

    :func:`sims.model.control.projection` satisfies eqs. ``proj-bound-1/2``
    (θ̃ᵀ(Proj(ℵ) − ℵ) ≥ 0) only for θ* there.
    """
    return config.theta_bar / math.sqrt(1.0 + config.projection_margin)


def zeta_start(loop: ClosedLoop, theta_star_bar: float | None = None) -> ZetaStart:
    """ζ(t0)'s known parts from the loop's initial state; θ̃(t0) bounded by Σ_j (θ̄* + ‖θ̂_j(t0)‖)² (θ* unknown).

    ``theta_star_bar``: θ̄* when the caller has it (default :func:`theta_star_radius` of the loop's
    configuration). ValueError naming ``theta_bar`` when an initial weight lies outside the
    projection ball (Theorem 1's projection needs ‖θ̂_j(t0)‖ ≤ θ̄).
    """
    c = loop.config
    star = theta_star_radius(c) if theta_star_bar is None else theta_star_bar
    x = loop.layout.split(loop.initial_state())
    norms = np.concatenate([np.linalg.norm(x["theta1"], axis=1), np.linalg.norm(x["theta2"], axis=1)])
    if np.any(norms > c.theta_bar):
        raise ValueError(
            f"theta_bar: the initial weights (largest node norm {norms.max():.4g}) lie outside the projection "
            f"ball theta_bar = {c.theta_bar:g}; lower weight_std or raise theta_bar"
        )
    q0, q0d = x["q0"][None, :], x["q0d"][None, :]
    return ZetaStart(
        qtilde=(q0 - x["qhat0"]).T,
        qtilde_dot=(q0d - x["qhat0d"]).T,
        ehat=(x["qhat0"] - x["q"]).T,
        ehat_dot=(x["qhat0d"] - x["qd"]).T,
        theta_tilde_upper=float(math.sqrt(np.sum((star + norms) ** 2)) * (1 + 1e-15)),
    )


def _approximation_bounds(loop: ClosedLoop) -> ApproximationBounds:
    c = loop.config
    target = c.target_model()
    if target.drift_norm_bound(1.0) is None:
        raise ValueError(f"target: {c.target!r} has no bound of |f| on a ball; Theorem 1 needs one (use oscillator)")
    if c.interaction != "regularized":
        raise ValueError("interaction: the printed h is unbounded near level neighbours; use 'regularized'")
    degree = int(np.max(np.sum(loop.adjacency != 0, axis=1)))
    sups = []
    for net in (loop.net1, loop.net2):
        if net.depth == 0:  # output_bound's radius-free form needs a hidden layer
            raise ValueError("hidden_gnn: Theorem 1 runs need at least one hidden layer (hidden=() is linear in κ)")
        value, reason = output_bound(net, c.theta_bar, 1.0)
        if value is None:
            raise ValueError(f"phi1/phi2: no bound of the network output: {reason}")
        sups.append(value)
    return ApproximationBounds(
        drift_sup=lambda R: float(target.drift_norm_bound(R)),  # type: ignore[arg-type]
        interaction_sup=lambda R: interaction_norm_bound(R, degree, c.interaction),
        phi1_sup=sups[0],
        phi2_sup=sups[1],
    )


def theorem_problem(
    config: SimConfig, *, loop: ClosedLoop | None = None, lambda3_range: tuple[float, float] = (1e-4, 1e4)
) -> SynthesisProblem:
    """The synthesis problem of ``config``'s closed loop (ValueError naming the field when Theorem 1 cannot apply).

    ``loop``: that closed loop when the caller has built it (its configuration must be ``config``);
    θ̄* (:func:`theta_star_radius`) is computed here once and is the problem's ``theta_star_bar``.
    """
    if loop is None:
        loop = ClosedLoop(config)
    elif loop.config is not config:
        raise ValueError("loop: expected the closed loop of this config (loop.config is config)")
    star = theta_star_radius(config)
    target = config.target_model()
    Q0 = np.concatenate([np.asarray(config.q0, float), np.asarray(config.q0d, float)])
    bounds, L = target.proven_bounds(Q0), target.proven_lipschitz()
    if bounds is None or L is None:
        raise ValueError(
            f"target: {config.target!r} has no proven q_bar0, qd_bar0, L (Assumptions target-bound, lipschitz)"
        )
    return SynthesisProblem(
        adjacency=loop.adjacency,
        pinned=tuple(config.pinned_agents),
        L=L,
        theta_bar=config.theta_bar,
        theta_star_bar=star,
        q_bar=bounds[0],
        qd_bar=bounds[1],
        hessian1=joint_hessian_bound(loop.net1, config.theta_bar),
        hessian2=joint_hessian_bound(loop.net2, config.theta_bar),
        cross1=cross_node_bound(loop.net1, config.theta_bar, star),
        cross2=cross_node_bound(loop.net2, config.theta_bar, star),
        start=zeta_start(loop, star),
        approx=_approximation_bounds(loop),
        lambda3_range=lambda3_range,
    )


def config_with_gains(config: SimConfig, candidate: Candidate) -> SimConfig:
    """``config`` with the candidate's α1, α2, k1 … k4, Γ1, Γ2 (:class:`lbgnn_sym.paper.setting.Gains`)."""
    g = candidate.inputs
    fields = {k: getattr(g, k) for k in asdict(Gains())}
    return config.with_(gains=Gains(**fields))


def interaction_target(adjacency, mode: str = "regularized"):
    """H as an ensemble target for Φ2: R (``6N x N``, column i stacks Q_m for m ∈ N̄_i) ↦ [h(R_i)]_i (``3 x N``).

    Agent i's h sums :func:`lbgnn_sym.paper.dynamics.pair_interaction` over its neighbours,
    reading q_i, q̇_i and q_j, q̇_j from the blocks of column i (eq. ``agent-dynamics``).
    """
    A = np.asarray(adjacency)
    N = A.shape[0]

    def target(R: np.ndarray) -> np.ndarray:
        out = np.zeros((3, N))
        for i in range(N):
            Qi = R[6 * i : 6 * i + 6, i]
            for j in np.flatnonzero(A[i]):
                Qj = R[6 * j : 6 * j + 6, i]
                out[:, i] += np.array(pair_interaction(Qi[:3], Qi[3:], Qj[:3], Qj[3:], mode, NUMPY), dtype=float)
        return out

    return target
