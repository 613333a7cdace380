"""Remark ``rem:univ-approx`` for the paper's Φ1: a floor under ε̄1 that no width and no weights remove.

The remark says that for any prescribed ε̄1 there is a GNN Φ1 and weights θ1 with
sup over Ω1 of ‖F(Q̂0) − Φ1(Q̂0, θ1)‖ ≤ ε̄1, where F stacks f(Q̂0,i) at every node. For the
architectures of the simulation study — k = 2 message-passing layers, GNN or GAT — this
fails on any graph with a leaf (a node ℓ of degree 1, neighbour m; the paper's path has two):

* **The leaf cannot tell its own input from its neighbour's.** With k ≤ 2, φ_ℓ(κ) is a
  symmetric function of (κ_ℓ, κ_m). GNN (eq. ``deep-gnn-architecture``): layer 0 feeds
  node ℓ with κ̄_ℓ + κ̄_m and node m with κ̄_ℓ + κ̄_m + Σ_{n∈N_m∖ℓ} κ̄_n, both symmetric;
  layer 1 at ℓ sums the two, and the output layer reads only ℓ. GAT (eqs.
  ``deep-gat-architecture``, ``attention-coeff``): the logit c_{i,n} = a_iᵀ[W_iᵀφ̄_i; W_iᵀφ̄_n]
  has an own part common to every n, which cancels in the softmax, so each aggregate is
  a symmetric function of the multiset of its members' features. (With k = 3 the
  neighbour's second layer reads κ_n for n ≠ ℓ and the symmetry breaks.)
* **Hence a floor.** Let κ have columns κ_ℓ = a, κ_m = b and κ' the same with a and b
  exchanged; both lie in 𝒴1 when ‖a‖, ‖b‖ ≤ the radius of 𝒴1,i. Then φ_ℓ(κ) = φ_ℓ(κ') = φ
  while F_ℓ(κ) = f(a), F_ℓ(κ') = f(b), so for every θ1 and every width
  max(‖f(a) − φ‖, ‖f(b) − φ‖) ≥ ½‖f(a) − f(b)‖, and sup ‖F − Φ1‖ ≥ ½‖f(a) − f(b)‖.
  Every such pair gives a lower bound, not the supremum itself.

Whatever the unknown constants, 𝒴1,i contains the ball of radius ‖Q0(t0)‖ (its radius
2(q̄0 + q̄̇0) + c_ζ(2 + α1) exceeds ‖q0(t0)‖ + ‖q̇0(t0)‖), so a, b are drawn there. The
symmetry is proved above and confirmed numerically at random weights and inputs; the
floor is then ½‖f(a) − f(b)‖ in floating point for the best of the sampled pairs (shrunk
by a relative 10⁻¹⁵ for rounding, not outward-rounded): a lower bound of sup ‖F − Φ1‖,
not its value. It is not even the largest floor of this kind: the best pair over the
ball (an optimiser over a, b) gives more (about 60 m/s² where the sampled pairs give
46.5 at the paper's start), and for a given θ the supremum can be larger still.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lbgnn_sym.graph import named_graph
from lbgnn_sym.networks import make_network
from lbgnn_sym.paper import setting as paper
from lbgnn_sym.paper.dynamics import target_drift
from lbgnn_sym.validation import check_int, check_positive
from lbgnn_sym.verdict import Check, Verdict

__all__ = ["LeafFloorConfig", "leaf_symmetry_residual", "leaf_floor", "check_leaf_floor"]


@dataclass(frozen=True)
class LeafFloorConfig:
    """The network and the search for a, b (validated here).

    ``arch`` "gnn" or "gat" (Φ1 of the paper: d_in = 6, d_out = 3, hidden ``hidden``) on the
    ``topology`` graph of ``n_agents`` nodes; ``leaf`` the node examined (degree 1);
    ``radius`` the ball for a, b (None: ‖Q0(t0)‖ of the paper's start, metres and m/s);
    ``pairs`` random pairs tried; ``trials`` random (θ, κ) for the symmetry; ``seed``.
    """

    arch: str = "gat"
    topology: str = "path"
    n_agents: int = paper.N_AGENTS
    hidden: tuple[int, ...] = paper.HIDDEN_GNN
    leaf: int = 0
    radius: float | None = None
    pairs: int = 4000
    trials: int = 4
    seed: int = 0

    def __post_init__(self):
        if self.arch not in ("gnn", "gat"):
            raise ValueError(f"arch: expected 'gnn' or 'gat' (the DNN reads its own input only), got {self.arch!r}")
        check_int(self.n_agents, "n_agents", minimum=2)
        check_int(self.pairs, "pairs", minimum=1)
        check_int(self.trials, "trials", minimum=1)
        check_int(self.seed, "seed", minimum=0)
        if self.radius is not None:
            object.__setattr__(self, "radius", check_positive(self.radius, "radius"))
        A = named_graph(self.topology, self.n_agents)
        leaf = check_int(self.leaf, "leaf", minimum=0, maximum=self.n_agents - 1)
        if int(A[leaf].sum()) != 1:
            raise ValueError(f"leaf: node {leaf} of the {self.topology} graph has degree {int(A[leaf].sum())}, not 1")

    @property
    def neighbour(self) -> int:
        return int(np.flatnonzero(named_graph(self.topology, self.n_agents)[self.leaf])[0])

    @property
    def ball(self) -> float:
        return (
            self.radius if self.radius is not None else float(np.linalg.norm([*paper.Q0_INITIAL, *paper.Q0D_INITIAL]))
        )


def _network(config: LeafFloorConfig):
    return make_network(config.arch, named_graph(config.topology, config.n_agents), 6, 3, config.hidden)


def leaf_symmetry_residual(config: LeafFloorConfig) -> float:
    """max over random θ and κ of ‖φ_ℓ(κ) − φ_ℓ(κ')‖ / (1 + ‖φ_ℓ(κ)‖), κ' = κ with κ_ℓ ↔ κ_m.

    θ: std 0.3 and 1 in turn, a different draw at every node.
    """
    net = _network(config)
    rng = np.random.default_rng(config.seed)
    worst = 0.0
    for k in range(config.trials):
        theta = net.init_theta(config.seed + k, 0.3 if k % 2 == 0 else 1.0, attention_std=1.0, shared=False)
        kappa = rng.standard_normal((6, config.n_agents)) * config.ball / 3
        swapped = kappa.copy()
        swapped[:, [config.leaf, config.neighbour]] = kappa[:, [config.neighbour, config.leaf]]
        a, b = net.forward(kappa, theta)[:, config.leaf], net.forward(swapped, theta)[:, config.leaf]
        worst = max(worst, float(np.linalg.norm(a - b) / (1 + np.linalg.norm(a))))
    return worst


def leaf_floor(config: LeafFloorConfig) -> dict:
    """The sampled pair (a, b) in the ball with the largest ‖f(a) − f(b)‖, and its floor ½‖f(a) − f(b)‖ (m/s²).

    A lower bound of sup ‖F − Φ1‖ from 2·``pairs`` random pairs, not the supremum and
    not the largest such floor (no optimisation over a, b).
    """
    rng = np.random.default_rng(config.seed)
    x = rng.standard_normal((config.pairs, 6))
    x *= config.ball / np.linalg.norm(x, axis=1, keepdims=True)
    y = rng.standard_normal((config.pairs, 6))
    y *= config.ball * rng.random((config.pairs, 1)) ** (1 / 6) / np.linalg.norm(y, axis=1, keepdims=True)
    cands = np.concatenate([np.stack([x, -x], axis=1), np.stack([x, y], axis=1)])  # (2P, 2, 6)
    gaps = np.linalg.norm(target_drift(cands[:, 0]) - target_drift(cands[:, 1]), axis=1)
    k = int(np.argmax(gaps))
    a, b = cands[k, 0], cands[k, 1]
    scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(b))) / config.ball
    if scale > 1:  # rounding of the normalisation: pull both inside the ball
        a, b = a / (scale * (1 + 1e-15)), b / (scale * (1 + 1e-15))
    gap = float(np.linalg.norm(target_drift(a) - target_drift(b)))
    return {"a": a.tolist(), "b": b.tolist(), "f_a": target_drift(a).tolist(), "f_b": target_drift(b).tolist(),
            "floor": 0.5 * gap * (1 - 1e-15), "radius": config.ball}  # fmt: skip


def check_leaf_floor(config: LeafFloorConfig | None = None) -> Check:
    """Remark ``rem:univ-approx`` against the floor of the module docstring, for one architecture."""
    c = config or LeafFloorConfig()
    name = f"univ-approx: Phi1 ({c.arch}, k = {len(c.hidden)}) can reach any eps_bar1 [{c.topology}, leaf {c.leaf}]"
    residual = leaf_symmetry_residual(c)
    ev = {"symmetry_residual": residual, "leaf": c.leaf, "neighbour": c.neighbour, "hidden": list(c.hidden)}
    if len(c.hidden) > 2 or not residual <= 1e-12:
        reason = f"phi_leaf is not symmetric in (kappa_leaf, kappa_neighbour) here (residual {residual:.3g})"
        return Check(name, Verdict.INCONCLUSIVE, ev, reason=reason)
    floor = leaf_floor(c)
    ev.update(floor_m_s2=floor["floor"], radius=floor["radius"])
    reason = (
        f"phi_{c.leaf} is symmetric in (kappa_{c.leaf}, kappa_{c.neighbour}) (residual {residual:.1e} at random "
        f"weights), so for every width and every theta: sup ||F - Phi1|| >= |f(a) - f(b)|/2 = {floor['floor']:.4g} "
        f"m/s^2 with |a|, |b| <= {floor['radius']:.4g} (inside Y1 whatever its constants); a lower bound from "
        f"the best of {2 * c.pairs} sampled pairs (a, b), not the supremum"
    )
    if not math.isfinite(floor["floor"]) or floor["floor"] <= 0:
        return Check(name, Verdict.INCONCLUSIVE, ev, reason="no pair with f(a) != f(b) found")
    return Check(name, Verdict.VIOLATED, ev, reason=reason, counterexample=floor)
