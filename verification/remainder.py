"""Lagrange-remainder checks, Lemmas ``lagrange-remainder-gnn`` and ``lagrange-remainder-gat``.

The lemmas claim that the per-node first Lagrange remainder of eq.
``taylor-approx``,

    T_{y,z} = φ_i(…, θ*_z, θ̂_{N̄_i^{k-1}∖z}) − φ_i(θ̂) − ∇_{θ_z}φ_i(θ̂) θ̃_z      (d_out vector),

obeys ‖T_{y,z}‖ ≤ ρ(‖κ‖) ‖θ̃_z‖² with ρ a polynomial of degree 2 (GNN) or 2k
(GAT) in the ensemble input norm ‖κ‖ (Frobenius norm of the ``d_in x N``
array κ), the proof going through ‖T_{y,z}‖ ≤ ‖θ̃_z‖² ‖∇²_{θ_z}φ_i‖_F
(eq. ``lagrange-bound-here``, the main text has the factor ½) with θ in the
projection ball 𝕗 = {‖θ_j‖ ≤ θ̄} and the complete graph.

What is computed here (all derivatives exact, CasADi AD):

* the remainder identity: T_z from the CasADi graph equals the integral
  (exact Lagrange) form ∫₀¹ (1−s) θ̃_zᵀ ∇²_{θ_z}φ_i(θ̂ + s e_z θ̃_z) θ̃_z ds
  (composite Gauss–Legendre), and the pointwise bound
  ‖T_z‖ ≤ ‖θ̃_z‖² ∫₀¹(1−s)‖∇²φ(s)‖_F ds ≤ ½ max_s‖∇²φ(s)‖_F ‖θ̃_z‖²;
* the per-node decomposition of eq. ``taylor-approx``: the full remainder
  φ_i(θ*) − φ_i(θ̂) − Σ_j ∇_{θ_j}φ_i θ̃_j against Σ_z T_z (they differ by the
  mixed blocks ∇_{θ_j}∇_{θ_l}φ_i, j ≠ l, which the paper's sum omits);
* the growth of sup‖∇²_{θ_z}φ_i‖_F and sup‖∇_{θ_z}φ_i‖_F over the ball with
  ‖κ‖ = r for log-spaced r, by random multi-start sampling plus local
  maximisation with IPOPT (small networks only). Every such number is a
  LOWER estimate of the supremum (``sup_lower_estimate``), never a bound;
* the Appendix constant g^(ℓ) (GNN proof, eq. ``gnn-gradient-bound``): the
  leading coefficient of the linear bound on ‖∂φ_i/∂vec(W_z^(q))‖_F is at most
  θ̄ g^(k−1); compared with the sampled slope of ‖∇_{θ_z}φ_i‖_F at large ‖κ‖.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Protocol

import casadi as ca
import numpy as np

from lbgnn_sym.networks import Network
from lbgnn_sym.progress import Progress
from lbgnn_sym.validation import (
    check_index,
    check_int,
    check_nonnegative,
    check_positive,
)
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable
from verification.remainder_bounds.setting import MAX_SCALE, SQUARED_REASON, NetworkSetting, check_ball

__all__ = [
    "RemainderConfig",
    "RemainderResult",
    "NormEvaluator",
    "node_remainder",
    "remainder_identity",
    "g_constant",
    "gradient_slope_bound",
    "lemma_degree",
    "fit_degree",
    "maximise_norms",
    "ipopt_solvers",
    "SamplingBudget",
    "rescale_point",
    "attention_family_point",
    "project_to_ball",
    "check_degree",
    "check_gradient_constant",
    "check_remainder",
    "default_audit_configs",
]

SYMBOLIC_MAX_PARAMS = 160  # per node; above this the dense symbolic Hessian (and IPOPT) is not used


@dataclass(frozen=True)
class RemainderConfig(NetworkSetting):
    """Settings of :func:`check_remainder` (frozen; validated on construction).

    The network, weight set and nodes are those of
    :class:`~verification.remainder_bounds.setting.NetworkSetting` (validated there), with
    arch "gnn" or "gat" (the lemmas cover these). ``ball="node"`` samples ‖θ_j‖ ≤ θ̄ for
    every node j (the projection set 𝕗 of eqs. ``update-law-1``/``update-law-2``, what the
    lemma assumes); ``"layer"`` samples ‖W_j^(ℓ)‖_F ≤ θ̄ and ‖a_j^(ℓ)‖ ≤ θ̄ per block (the
    weaker assumption used in the Appendix proof; a larger set).

    kappa_min, kappa_max, n_levels : the log-spaced input norms r (‖κ‖ = r).
    n_samples : random draws per level; n_starts : IPOPT starts per level
        (from the best draws; only when p ≤ SYMBOLIC_MAX_PARAMS); ipopt_max_iter.
    n_identity_draws : random (κ, θ̂, θ*) for the identity/decomposition checks.
    degree_margin : slack on the fitted log-log slope before ``violated``.
    seed : every random draw derives from it.
    """

    ARCHS: ClassVar[tuple[str, ...]] = ("gnn", "gat")
    TASK: ClassVar[str] = "the remainder check"

    kappa_min: float = 0.1
    kappa_max: float = 100.0
    n_levels: int = 7
    n_samples: int = 24
    n_starts: int = 3
    ipopt_max_iter: int = 150
    n_identity_draws: int = 4
    degree_margin: float = 0.25
    seed: int = 0

    def __post_init__(self):
        super().__post_init__()
        check_positive(self.kappa_min, "kappa_min", maximum=MAX_SCALE, why=SQUARED_REASON)
        check_positive(self.kappa_max, "kappa_max", maximum=MAX_SCALE, why=SQUARED_REASON)
        if self.kappa_max <= self.kappa_min:
            raise ValueError(f"kappa_max: expected > kappa_min = {self.kappa_min}, got {self.kappa_max}")
        check_int(self.n_levels, "n_levels", minimum=3)
        check_int(self.n_samples, "n_samples", minimum=1)
        check_int(self.n_starts, "n_starts", minimum=0)
        check_int(self.ipopt_max_iter, "ipopt_max_iter", minimum=1)
        check_int(self.n_identity_draws, "n_identity_draws", minimum=1)
        check_nonnegative(self.degree_margin, "degree_margin")
        check_int(self.seed, "seed", minimum=0)

    def levels(self) -> np.ndarray:
        """The input norms r, log-spaced from kappa_min to kappa_max."""
        return np.geomspace(self.kappa_min, self.kappa_max, self.n_levels)


# --------------------------------------------------------------------------- evaluation
class NormEvaluator:
    """(κ, θ) ↦ (‖∇²_{θ_z}φ_i‖_F, ‖∇_{θ_z}φ_i‖_F), exact.

    ‖∇²φ‖_F² = Σ_o ‖∇²φ_{i,o}‖_F² over the d_out output components (the
    Frobenius norm of the d_out x p x p tensor). Small networks use a dense
    symbolic SX Hessian (also used for IPOPT); large ones the network's
    Hessian-vector-product map.
    """

    def __init__(self, net: Network, i: int, z: int):
        self.net, self.i, self.z = net, check_index(i, "i", net.n_nodes), check_index(z, "z", net.n_nodes)
        self.symbolic = net.n_params <= SYMBOLIC_MAX_PARAMS
        if self.symbolic:
            kappa, theta, phi = net.symbols
            hess_sq: ca.SX | int = 0
            for o in range(net.d_out):
                hess_sq = hess_sq + ca.sumsqr(ca.hessian(phi[o, i], theta[:, z])[0])
            jac_sq = ca.sumsqr(ca.jacobian(phi[:, i], theta[:, z]))
            self.hess_sq, self.jac_sq = hess_sq, jac_sq
            self._f = ca.Function("norms", [kappa, theta], [ca.sqrt(hess_sq), ca.sqrt(jac_sq)])

    def __call__(self, kappa: np.ndarray, theta: np.ndarray) -> tuple[float, float]:
        if self.symbolic:
            h, g = self._f(kappa, theta)
            return float(h), float(g)
        H = self.net.hessian(kappa, theta, self.i, self.z)
        J = self.net.jacobian(kappa, theta, self.i, self.z)
        return float(np.linalg.norm(H.ravel())), float(np.linalg.norm(J))


def _directional_function(net: Network, i: int) -> ca.Function:
    """Function (κ, θ, V, s) -> (φ_i(θ+sV), d/ds, d²/ds²), each d_out x 1."""
    kappa = ca.SX.sym("kappa", net.d_in, net.n_nodes)
    theta = ca.SX.sym("theta", net.n_params, net.n_nodes)
    V = ca.SX.sym("V", net.n_params, net.n_nodes)
    s = ca.SX.sym("s")
    phi = net.expression(kappa, theta + s * V)[:, i]
    d1 = ca.jacobian(phi, s)
    d2 = ca.jacobian(d1, s)
    return ca.Function("directional", [kappa, theta, V, s], [phi, d1, d2])


def _gauss_nodes(n_panels: int = 8, order: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss–Legendre nodes/weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, 1.0, n_panels + 1)
    nodes, weights = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        nodes.append(0.5 * (b - a) * x + 0.5 * (a + b))
        weights.append(0.5 * (b - a) * w)
    return np.concatenate(nodes), np.concatenate(weights)


def node_remainder(net: Network, kappa, theta_hat, theta_tilde, i: int, nodes=None, panels: int = 8) -> dict:
    """First-order remainder of φ_i when only the columns ``nodes`` of θ move by θ̃.

    ``theta_tilde`` is p x N; columns outside ``nodes`` are ignored (``None``:
    all columns, the full remainder). Returns ``T`` (d_out), the exact
    integral form ``T_integral`` = ∫₀¹(1−s) d²/ds² φ_i(θ̂+sV) ds, ``phi_hat``,
    ``phi_star``, ``linear`` (= Σ_j ∇_{θ_j}φ_i θ̃_j over the moved nodes) and the
    sampled second directional derivatives ``g(s)`` for the mean-value form
    (at the nodes of ``panels`` Gauss–Legendre panels of 16 nodes).

    ``resolution`` is |∫₀¹ dφ/ds ds − (φ* − φ̂)| on the same nodes, scaled like the identity
    check: the quadrature reproduces this exact integral only where it resolves the segment
    (a saturated tanh makes dφ/ds a step and d²φ/ds² a spike between the nodes).
    """
    kappa, theta_hat = net.check_kappa(kappa), net.check_theta(theta_hat)
    theta_tilde = net.check_theta(theta_tilde)
    V = np.zeros_like(theta_tilde)
    cols = range(net.n_nodes) if nodes is None else list(nodes)
    for c in cols:
        V[:, c] = theta_tilde[:, c]
    fn = net.cached(("directional", i), lambda: _directional_function(net, i))
    phi0, d10, _ = (np.asarray(v).ravel() for v in fn(kappa, theta_hat, V, 0.0))
    phi1 = np.asarray(fn(kappa, theta_hat, V, 1.0)[0]).ravel()
    T = phi1 - phi0 - d10
    s, w = _gauss_nodes(panels)
    evals = [fn(kappa, theta_hat, V, float(si)) for si in s]
    d1 = np.column_stack([np.asarray(e[1]).ravel() for e in evals])  # d_out x n
    d2 = np.column_stack([np.asarray(e[2]).ravel() for e in evals])  # d_out x n
    T_int = d2 @ (w * (1.0 - s))
    scale = 1 + np.abs(phi1) + np.abs(phi0) + np.abs(d10)
    resolution = float(np.max(np.abs(d1 @ w - (phi1 - phi0)) / scale))
    return {
        "T": T,
        "T_integral": T_int,
        "phi_hat": phi0,
        "phi_star": phi1,
        "linear": d10,
        "s": s,
        "g": d2,
        "V": V,
        "resolution": resolution,
    }


def _draw_point(net: Network, rng, kappa_norm: float, theta_bar: float, ball: str, level_scale: float = 1.0):
    """A random feasible (κ, θ): ‖κ‖_F = kappa_norm, θ in the chosen ball.

    Block scales are log-uniform in [1e-3, 1] and, half of the time, the input
    layer W^(0) is shrunk by 1/max(1, ‖κ‖) so that pre-activations stay O(1)
    at large inputs (where tanh would otherwise saturate and hide the growth).
    """
    kappa = rng.standard_normal((net.d_in, net.n_nodes))
    if rng.random() < 0.3:  # concentrate the input on a few nodes
        kappa *= rng.random(net.n_nodes) < 0.5
    nk = np.linalg.norm(kappa)
    kappa = kappa * (kappa_norm / nk) if nk > 0 else np.full_like(kappa, kappa_norm / math.sqrt(kappa.size))
    theta = rng.standard_normal((net.n_params, net.n_nodes))
    shrink_input = rng.random() < 0.5
    for b in net.blocks:
        scale = 10.0 ** rng.uniform(-3, 0, size=net.n_nodes)
        if b.kind == "W" and b.layer == 0 and shrink_input:
            scale = scale / max(1.0, kappa_norm / level_scale)
        theta[b.start : b.stop] *= scale
    return kappa, project_to_ball(net, theta, theta_bar, ball, rng)


def project_to_ball(net: Network, theta: np.ndarray, theta_bar: float, ball: str, rng=None) -> np.ndarray:
    """Place weights in the weight set by radial scaling.

    Parameters
    ----------
    net : Network
        The network (its weight blocks define the ``"layer"`` groups).
    theta : numpy.ndarray
        Weights, shape ``(p, N)`` (one column per node).
    theta_bar : float
        θ̄, the radius of the set.
    ball : {"node", "layer"}
        ``"node"``: each column θ_j is scaled; ``"layer"``: each block W_j^(ℓ), a_j^(ℓ) of
        each column is scaled.
    rng : numpy.random.Generator, optional
        Without it every group is only shrunk, to norm min(‖·‖, θ̄) (a point inside stays);
        with it every group is scaled to a random radius: θ̄ with probability ½, else
        uniform in [0, θ̄).

    Returns
    -------
    numpy.ndarray
        A new ``(p, N)`` array in the set (groups of norm 0 stay 0).

    Raises
    ------
    ValueError
        If ``ball`` is not "node" or "layer".
    """
    check_ball(ball)
    theta = theta.copy()
    groups = [slice(0, net.n_params)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for g in groups:
        norms = np.linalg.norm(theta[g], axis=0)
        norms[norms == 0] = 1.0
        if rng is None:
            theta[g] *= np.minimum(1.0, theta_bar / norms)
        else:
            radius = np.where(rng.random(net.n_nodes) < 0.5, 1.0, rng.random(net.n_nodes)) * theta_bar
            theta[g] *= radius / norms
    return theta


def ipopt_solvers(net: Network, evaluator: NormEvaluator, ball: str, max_iter: int) -> dict:
    """IPOPT maximisers of ‖∇²_{θ_z}φ_i‖_F² and ‖∇_{θ_z}φ_i‖_F² on the sets of :func:`maximise_norms`.

    Only for a symbolic evaluator (p ≤ SYMBOLIC_MAX_PARAMS); the argument ``solvers`` of :func:`maximise_norms`.
    """
    check_ball(ball)
    if not evaluator.symbolic:
        raise ValueError(
            f"evaluator: IPOPT needs the symbolic Hessian (p ≤ {SYMBOLIC_MAX_PARAMS}), got p = {net.n_params}"
        )
    return {k: _ipopt_solver(net, evaluator, k, ball, max_iter) for k in ("hessian", "gradient")}


def _ipopt_solver(net: Network, evaluator: NormEvaluator, kind: str, ball: str, max_iter: int):
    kappa, theta, _ = net.symbols
    x = ca.veccat(kappa, theta)
    g = [ca.sumsqr(kappa)]
    groups = [slice(0, net.n_params)] if ball == "node" else [slice(b.start, b.stop) for b in net.blocks]
    for j in range(net.n_nodes):
        for sl in groups:
            g.append(ca.sumsqr(theta[sl, j]))
    obj = -(evaluator.hess_sq if kind == "hessian" else evaluator.jac_sq)
    opts: dict[str, bool | int | str] = {
        "ipopt.print_level": 0,
        "print_time": 0,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.max_iter": max_iter,
        "error_on_fail": False,
    }
    return ca.nlpsol(f"max_{kind}", "ipopt", {"x": x, "f": obj, "g": ca.vertcat(*g)}, opts), len(g) - 1


def rescale_point(net: Network, kappa: np.ndarray, theta: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(κ, θ) ↦ (factor·κ, θ with the non-bias rows of every W_j^(0) divided by factor).

    All pre-activations, attention logits and outputs are unchanged, the
    weight norms do not grow for factor ≥ 1 (the point stays in either ball),
    and the W^(0)–W^(0) Hessian block is multiplied by factor². Hence
    sup_{‖κ‖=r} ‖∇²φ‖_F is non-decreasing in r and grows at least like r²
    whenever that block is non-zero; used as a continuation start between levels.
    """
    factor = check_positive(factor, "factor")
    theta = theta.copy()
    b = next(b for b in net.blocks if b.kind == "W" and b.layer == 0)
    rows, cols = b.shape
    for j in range(net.n_nodes):
        W0 = theta[b.start : b.stop, j].reshape(rows, cols, order="F")
        W0[:-1, :] /= factor
        theta[b.start : b.stop, j] = W0.reshape(-1, order="F")
    return kappa * factor, theta


def attention_family_point(
    net: Network, kappa_norm: float, theta_bar: float, ball: str
) -> tuple[np.ndarray, np.ndarray] | None:
    """A structured GAT point where ‖∇²_{θ_z}φ_i‖_F grows like ‖κ‖⁴ (None if not applicable).

    κ_0 = −κ_1 = (r/√2) e_1 (other nodes 0); every node: W^(0)[0,0] = 1,
    W^(0)[bias,0] = 0.66, W^(ℓ)[0,0] = 1 for ℓ ≥ 1, a^(0) = e_{2d^(0)} (the
    neighbour half, second feature). The aggregate's first feature
    y = Σ_m β_m u_m stays 0.66 (β uniform) while the softmax logits depend on
    W^(0)[:,1]ᵀκ̄_m with slope ~ r, so ∂y/∂W^(0) ~ r·r and the Hessian gets
    σ''(y)(∂y)² ~ r⁴. Needs the GAT, d_in ≥ 1, d^(0) ≥ 2, N ≥ 2.
    """
    check_ball(ball)
    if not net.uses_attention or net.hidden[0] < 2 or net.n_nodes < 2:
        return None
    kappa = np.zeros((net.d_in, net.n_nodes))
    kappa[0, 0], kappa[0, 1] = kappa_norm / math.sqrt(2), -kappa_norm / math.sqrt(2)
    W = [np.zeros(b.shape) for b in net.blocks if b.kind == "W"]
    a = [np.zeros(b.shape) for b in net.blocks if b.kind == "a"]
    W[0][0, 0], W[0][-1, 0] = 1.0, 0.66
    for l in range(1, net.depth + 1):
        W[l][0, 0] = 1.0
    a[0][net.hidden[0] + 1] = 1.0
    col = net.pack(W, a)
    theta = np.repeat(col[:, None], net.n_nodes, axis=1)
    return kappa, project_to_ball(net, theta, theta_bar, ball)


class SamplingBudget(Protocol):
    """What :func:`maximise_norms` reads of its configuration (a :class:`RemainderConfig` has it)."""

    @property
    def n_samples(self) -> int: ...

    @property
    def n_starts(self) -> int: ...

    @property
    def theta_bar(self) -> float: ...

    @property
    def ball(self) -> str: ...


def maximise_norms(
    net: Network,
    evaluator: NormEvaluator,
    kappa_norm: float,
    config: SamplingBudget,
    rng,
    solvers=None,
    extra_points=(),
) -> dict:
    """Lower estimates of sup ‖∇²_{θ_z}φ_i‖_F and sup ‖∇_{θ_z}φ_i‖_F at ‖κ‖ = kappa_norm.

    Multi-start random sampling, then (if ``solvers`` is given) IPOPT from the
    best draws; each IPOPT result is projected back into the feasible set and
    re-evaluated exactly, so every reported value is attained at a feasible
    point (returned as ``kappa``/``theta`` for replay). Values are
    ``sup_lower_estimate``: the true supremum may be larger.
    """
    draws = []
    for kappa, theta in extra_points:
        h, g = evaluator(kappa, theta)
        draws.append((h, g, kappa, theta))
    for _ in range(config.n_samples):
        kappa, theta = _draw_point(net, rng, kappa_norm, config.theta_bar, config.ball)
        h, g = evaluator(kappa, theta)
        draws.append((h, g, kappa, theta))
    out = {}
    for idx, kind in ((0, "hessian"), (1, "gradient")):
        finite = [d for d in draws if np.isfinite(d[idx])]
        if not finite:
            out[kind] = {"sup_lower_estimate": float("nan"), "method": "sampling", "n_evaluated": len(draws)}
            continue
        ranked = sorted(finite, key=lambda d: -d[idx])
        best = {
            "value": ranked[0][idx],
            "kappa": ranked[0][2],
            "theta": ranked[0][3],
            "method": "structured/continuation"
            if any(ranked[0] is d for d in draws[: len(extra_points)])
            else "sampling",
        }
        n_ipopt, statuses = 0, []
        if solvers is not None and config.n_starts > 0:
            solver, n_theta_cons = solvers[kind]
            nk = net.d_in * net.n_nodes
            for d in ranked[: config.n_starts]:
                x0 = np.concatenate([d[2].ravel(order="F"), d[3].ravel(order="F")])
                sol = solver(
                    x0=x0,
                    lbg=np.r_[kappa_norm**2, np.zeros(n_theta_cons)],
                    ubg=np.r_[kappa_norm**2, np.full(n_theta_cons, config.theta_bar**2)],
                )
                statuses.append(solver.stats().get("return_status", "?"))
                n_ipopt += 1
                xs = np.asarray(sol["x"]).ravel()
                if not np.all(np.isfinite(xs)):
                    continue
                kap = xs[:nk].reshape(net.d_in, net.n_nodes, order="F")
                th = xs[nk:].reshape(net.n_params, net.n_nodes, order="F")
                nrm = np.linalg.norm(kap)
                if nrm == 0:
                    continue
                kap = kap * (kappa_norm / nrm)
                th = project_to_ball(net, th, config.theta_bar, config.ball)
                val = evaluator(kap, th)[idx]
                if np.isfinite(val) and val > best["value"]:
                    best = {"value": val, "kappa": kap, "theta": th, "method": "ipopt"}
        out[kind] = {
            "sup_lower_estimate": float(best["value"]),
            "method": best["method"],
            "n_evaluated": len(draws),
            "n_ipopt_starts": n_ipopt,
            "ipopt_status": statuses,
            "argmax": {"kappa": best["kappa"], "theta": best["theta"]},
        }
    return out


# --------------------------------------------------------------------------- constants
def lemma_degree(arch: str, depth: int) -> int:
    """Degree of ρ claimed by the lemmas: 2 (GNN), 2k (GAT)."""
    return 2 if arch == "gnn" else 2 * depth


def lemma_gradient_degree(arch: str, depth: int) -> int:
    """Degree of the gradient bound in the proofs.

    1 for the GNN (eq. ``gnn-gradient-bound``), k for the GAT (eq. ``dgat-dweights-bound``).
    """
    return 1 if arch == "gnn" else depth


def g_constant(ell: int, theta_bar: float, n_nodes: int, hidden, sigma_prime_bar: float = 1.0) -> float:
    """g^(ℓ) = θ̄^ℓ N^{1/2+3ℓ/2} (d^(0))^{1/2} ∏_{i=0}^{ℓ} σ̄'^(i)(d^(i))^{1/2} ∏_{i=0}^{ℓ−2}(d^(i)+1)^{1/2}.

    (Proof of Lemma ``lagrange-remainder-gnn``.) ``hidden`` are d^(0…k−1);
    σ̄' = sup|σ'| (1 for tanh), the same for every layer.
    """
    ell = check_int(ell, "ell", minimum=0)
    hidden = list(hidden)
    if ell >= len(hidden):
        raise ValueError(f"ell: expected 0..{len(hidden) - 1} (a hidden layer), got {ell}")
    val = theta_bar**ell * n_nodes ** (0.5 + 1.5 * ell) * math.sqrt(hidden[0])
    for i in range(ell + 1):
        val *= sigma_prime_bar * math.sqrt(hidden[i])
    for i in range(ell - 1):
        val *= math.sqrt(hidden[i] + 1)
    return float(val)


def gradient_slope_bound(theta_bar: float, n_nodes: int, hidden, sigma_prime_bar: float = 1.0) -> float:
    """θ̄ g^(k−1): the paper's bound on the leading coefficient of ‖∂φ_i/∂vec(W_z^(q))‖_F in ‖κ‖."""
    return theta_bar * g_constant(len(list(hidden)) - 1, theta_bar, n_nodes, hidden, sigma_prime_bar)


def sigma_prime_bar(net: Network) -> float:
    """sup|σ'| sampled on [-20, 20] (exact for tanh: 1 at 0)."""
    xs = np.linspace(-20, 20, 40001)
    return float(np.max(np.abs(net.activation.numpy(xs, 1))))


# --------------------------------------------------------------------------- fits and checks
def fit_degree(norms, values) -> dict:
    """Observed polynomial degree of values(r): log-log slopes.

    ``slope_lsq`` (the decision quantity, "the degree at large ‖κ‖"): least
    squares of log v against log r over the last decade, r ≥ r_max/10 (at
    least the two largest levels); ``slope_last``: between the two largest r;
    ``slope_upper_half``: least squares over r ≥ median(r). A polynomial of
    degree d has log-log slope → d from below as r → ∞, so at finite r these
    slopes under-estimate the degree of the dominating term. NaN if any value
    is not positive and finite.
    """
    r, v = np.asarray(norms, float), np.asarray(values, float)
    if r.shape != v.shape or r.size < 2:
        raise ValueError("norms, values: expected two arrays of the same length >= 2")
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        return {
            "slope_last": float("nan"),
            "slope_lsq": float("nan"),
            "slope_upper_half": float("nan"),
            "lsq_levels": [],
        }
    sel = r >= r[-1] / 10 * (1 - 1e-12)
    if sel.sum() < 2:
        sel = np.zeros_like(sel)
        sel[-2:] = True
    half = r >= np.median(r)
    slope_lsq = float(np.polyfit(np.log(r[sel]), np.log(v[sel]), 1)[0])
    slope_half = float(np.polyfit(np.log(r[half]), np.log(v[half]), 1)[0]) if half.sum() >= 2 else float("nan")
    slope_last = float(np.log(v[-1] / v[-2]) / np.log(r[-1] / r[-2]))
    return {
        "slope_last": slope_last,
        "slope_lsq": slope_lsq,
        "slope_upper_half": slope_half,
        "lsq_levels": r[sel].tolist(),
    }


def check_degree(
    name: str,
    norms,
    values,
    claimed: int,
    margin: float,
    argmax=None,
    what: str = "sup‖∇²_{θ_z}φ_i‖_F",
    probe: dict | None = None,
) -> Check:
    """``holds`` if the observed degree ≤ claimed + margin, else ``violated``.

    The observed degree is the least-squares log-log slope over the last
    decade of the measured range (:func:`fit_degree`) or, if larger, the
    slope of ``probe`` (attained values beyond the range, see ``_probe``).
    A growth slower than the claimed degree is consistent with the lemma
    being an upper bound (``tight`` is false). The values are attained at
    feasible points (lower estimates of the supremum), so a faster growth is a
    counterexample over the probed range: the attaining points are in the
    counterexample.
    """
    fit = fit_degree(norms, values)
    ev = {
        "kappa_norms": list(map(float, norms)),
        "sup_lower_estimate": list(map(float, values)),
        "claimed_degree": claimed,
        "margin": margin,
        **fit,
    }
    if probe:
        ev.update(probe)
    if not np.isfinite(fit["slope_lsq"]) or not np.isfinite(fit["slope_last"]):
        return Check(
            name, Verdict.INCONCLUSIVE, ev, reason="non-finite or non-positive sampled norms; no degree could be fitted"
        )
    slope = fit["slope_lsq"]
    if probe and np.isfinite(probe.get("probe_slope", float("nan"))):
        slope = max(slope, probe["probe_slope"])
    ev["observed_degree"] = slope
    ev["tight"] = bool(abs(slope - claimed) <= margin)
    if slope <= claimed + margin:
        return Check(
            name,
            Verdict.INCONCLUSIVE,
            ev,
            reason=f"no faster growth sampled: {what} grows with observed degree {slope:.2f} ≤ claimed {claimed} "
            f"(+{margin}) over the measured range"
            + (", about tight" if ev["tight"] else "")
            + "; attained values are lower estimates and cannot prove the lemma's bound "
            "(the certified upper bound of lbgnn remainder --upper can)",
        )
    cex = {"kappa_norms": list(map(float, norms[-2:])), "values": list(map(float, values[-2:])), "fitted_degree": slope}
    if argmax is not None:
        cex["argmax"] = argmax[-2:]
    if probe:
        cex.update(probe)
    return Check(
        name,
        Verdict.VIOLATED,
        ev,
        reason=(
            f"{what} grows with observed degree {slope:.2f} > claimed {claimed} (+{margin}) "
            f"(last decade of ‖κ‖ ≤ {norms[-1]:.3g}, or the probe beyond it); "
            "a finite range cannot prove an asymptotic rate, but these are attained values"
        ),
        counterexample=cex,
    )


def check_gradient_constant(
    norms, grad_values, bound_slope: float, margin: float = 0.01, argmax=None, probe: dict | None = None
) -> Check:
    """Sampled slope of sup‖∇_{θ_z}φ_i‖_F in ‖κ‖ vs the paper's θ̄ g^(k−1): ``violated`` or ``inconclusive``.

    The slope is the least-squares slope of value vs r over the upper half of
    the levels (the bound is c₁‖κ‖ + c₀ with c₁ ≤ θ̄ g^(k−1) and an unknown
    c₀, so only the slope is comparable); the ratio value/r at the largest r
    is reported too.
    """
    r, v = np.asarray(norms, float), np.asarray(grad_values, float)
    half = r >= np.median(r)
    ev = {"bound_slope": bound_slope, "margin": margin}
    if not np.all(np.isfinite(v[half])) or not np.isfinite(bound_slope):
        return Check(
            "gradient-constant (gnn-gradient-bound)",
            Verdict.INCONCLUSIVE,
            ev,
            reason="non-finite sampled gradient norms or bound",
        )
    slope = float(np.polyfit(r[half], v[half], 1)[0])
    ev["measured_range_slope"] = slope
    if (
        probe
        and len(probe.get("probe_sup_lower_estimate", [])) == 2
        and np.all(np.isfinite(probe["probe_sup_lower_estimate"]))
    ):
        (r1, r2), (v1, v2) = probe["probe_kappa_norms"], probe["probe_sup_lower_estimate"]
        ev["probe_slope_coefficient"] = float((v2 - v1) / (r2 - r1))
        slope = max(slope, ev["probe_slope_coefficient"])
    ev.update(
        {
            "sampled_slope": slope,
            "ratio_at_kappa_max": float(v[-1] / r[-1]),
            "slack_factor": float(bound_slope / slope) if slope > 0 else float("inf"),
        }
    )
    if slope <= bound_slope * (1 + margin):
        return Check(
            "gradient-constant (gnn-gradient-bound)",
            Verdict.INCONCLUSIVE,
            ev,
            reason=f"no counterexample sampled: slope {slope:.4g} ≤ θ̄ g^(k−1) = {bound_slope:.4g} "
            f"(slack ×{ev['slack_factor']:.3g}); a sampled slope is a lower estimate and cannot prove the constant",
        )
    cex = {
        "kappa_norms": r[half].tolist(),
        "values": v[half].tolist(),
        "sampled_slope": slope,
        "bound_slope": bound_slope,
    }
    if argmax is not None:
        cex["argmax"] = [a for a, h in zip(argmax, half, strict=True) if h][-2:]
    return Check(
        "gradient-constant (gnn-gradient-bound)",
        Verdict.VIOLATED,
        ev,
        reason=f"sampled slope {slope:.4g} > θ̄ g^(k−1) = {bound_slope:.4g}",
        counterexample=cex,
    )


def remainder_identity(
    net: Network, config: RemainderConfig, rng, n_draws: int, kappa_norm: float = 1.0, tol: float = 1e-10
) -> tuple[list[Check], dict]:
    """Checks of the remainder machinery and of eq. ``taylor-approx``'s decomposition.

    For ``n_draws`` random κ (‖κ‖ = kappa_norm), θ̂, θ* in the ball:

    * ``remainder-identity``: |T_z − ∫₀¹(1−s)θ̃_zᵀ∇²φ θ̃_z ds| ≤ tol·(1 + |φ*| + |φ̂| + |∇φ θ̃|)
      component-wise (the scale accounts for the cancellation in T);
    * ``remainder-bound-pointwise``: ‖T_z‖ ≤ ‖θ̃_z‖² ∫₀¹(1−s)‖∇²_{θ_z}φ_i(s)‖_F ds (≤ ½ max‖∇²φ‖_F‖θ̃_z‖²);
    * ``taylor-approx-decomposition``: the full remainder (all θ_j moved) against
      Σ_{z∈N̄_i^{k-1}} T_z of eq. ``taylor-approx``.
    """
    i, z = config.node_i, config.z
    ev_worst, rows = 0.0, []
    bound_rows, decomp = [], []
    evaluator = NormEvaluator(net, i, z)
    hood = net.weight_neighbourhood(i)
    for d in range(n_draws):
        kappa, theta_hat = _draw_point(net, rng, kappa_norm, config.theta_bar, config.ball)
        _, theta_star = _draw_point(net, rng, kappa_norm, config.theta_bar, config.ball)
        tilde = theta_star - theta_hat
        rz = node_remainder(net, kappa, theta_hat, tilde, i, nodes=[z])
        row = _identity_row(rz, d)
        if not (row["rel_error"] <= tol and row["mean_value_form_enclosed"]):
            row = _refined_identity_row(net, kappa, theta_hat, tilde, i, z, rz, row, tol)
            rz = {**rz, "resolution_fine": row["resolution"]}
        err = row["rel_error"]
        ev_worst = max(ev_worst, err) if np.isfinite(err) else float("nan")
        rows.append(row)
        bound_rows.append(_pointwise_bound_row(evaluator, kappa, theta_hat, tilde, z, rz, d))
        decomp.append(_decomposition_row(net, kappa, theta_hat, theta_star, i, hood, d))
    ev = {
        "tol": tol,
        "max_scaled_error": ev_worst,
        "draws": rows,
        "quadrature": (
            f"composite Gauss-Legendre, 8 panels x 16 nodes; a failing draw is redone on {_REFINED_PANELS} "
            "panels and is inconclusive when none reproduces the exact ∫dφ/ds ds = φ* − φ̂ to tol (the segment "
            "is not resolved: tanh saturates at large weights and d²φ/ds² is a spike)"
        ),
    }
    bev = {"draws": bound_rows}
    dev = {
        "neighbourhood": hood,
        "draws": [{k: v for k, v in r.items() if k not in ("kappa", "theta_hat", "theta_star")} for r in decomp],
        "tol": 1e-9,
    }
    checks = [
        _identity_check(ev, ev_worst, rows, tol, config.seed),
        _pointwise_bound_check(bev, bound_rows, config.seed),
        _decomposition_check(dev, decomp, hood, i, config.seed),
    ]
    return checks, {"identity": ev, "bound": bev, "decomposition": dev}


def _identity_row(rz: dict, d: int) -> dict:
    """T_z against its integral form (scaled error) and the mean-value (Lagrange) form 2T_m = g_m(s_m), s_m ∈ [0, 1]."""
    scale = 1 + np.abs(rz["phi_star"]) + np.abs(rz["phi_hat"]) + np.abs(rz["linear"])
    err = float(np.max(np.abs(rz["T"] - rz["T_integral"]) / scale))
    g = rz["g"]
    inside = bool(np.all((2 * rz["T"] >= g.min(axis=1) - 1e-9 * scale) & (2 * rz["T"] <= g.max(axis=1) + 1e-9 * scale)))
    return {
        "draw": d,
        "T": rz["T"],
        "T_integral": rz["T_integral"],
        "rel_error": err,
        "mean_value_form_enclosed": inside,
    }


#: panels of the two refined quadratures that decide a failing identity / bound draw
_REFINED_PANELS = (32, 64)


def _scale(rz: dict) -> np.ndarray:
    """Magnitude of the terms T = φ* − φ̂ − ∇φθ̃ is computed from (its rounding error is about eps times this)."""
    return 1 + np.abs(rz["phi_star"]) + np.abs(rz["phi_hat"]) + np.abs(rz["linear"])


def _refined_identity_row(
    net: Network,
    kappa: np.ndarray,
    theta_hat: np.ndarray,
    tilde: np.ndarray,
    i: int,
    z: int,
    rz: dict,
    row: dict,
    tol: float,
) -> dict:
    """A draw that failed on the default quadrature, redone on the finer ones of :data:`_REFINED_PANELS`.

    It is decided on the first finer quadrature that resolves the segment (``resolution`` ≤ tol,
    see :func:`node_remainder`); when none does it is ``unresolved``: inconclusive, not a
    counterexample, since the identity T = ∫(1−s) d²φ/ds² ds is exact and only a resolved
    quadrature can contradict it.
    """
    scale = _scale(rz)
    fine = None
    for panels in _REFINED_PANELS:
        fine = node_remainder(net, kappa, theta_hat, tilde, i, nodes=[z], panels=panels)
        if fine["resolution"] <= tol:
            break
    assert fine is not None
    err = float(np.max(np.abs(rz["T"] - fine["T_integral"]) / scale))
    g = fine["g"]
    margin = 1e-9 * scale
    inside = bool(np.all((2 * rz["T"] >= g.min(axis=1) - margin) & (2 * rz["T"] <= g.max(axis=1) + margin)))
    return {
        **row,
        "rel_error_coarse": row["rel_error"],
        "rel_error": err,
        "mean_value_form_enclosed": inside,
        "refined_panels": len(fine["s"]) // 16,
        "resolution": fine["resolution"],
        "unresolved": bool(not fine["resolution"] <= tol),
    }


def _pointwise_bound_row(
    evaluator: NormEvaluator,
    kappa: np.ndarray,
    theta_hat: np.ndarray,
    tilde: np.ndarray,
    z: int,
    rz: dict,
    d: int,
) -> dict:
    """‖T_z‖ against ‖θ̃_z‖²∫₀¹(1−s)‖∇²φ(s)‖_F ds, the Hessian norm sampled along the segment θ̂ + s e_z θ̃_z.

    ``holds`` on the default 4 x 8 nodes; a draw that fails is redone on the two refined quadratures and
    is ``unresolved`` when they disagree (the sampled norms miss the spike of a saturated tanh) or when
    ‖T_z‖ exceeds the bound by less than its own rounding error (eps · the magnitude of its terms).
    """
    sq = float(np.sum(tilde[:, z] ** 2))

    def integral(panels: int, order: int) -> tuple[float, float]:
        s, w = _gauss_nodes(panels, order)
        norms = []
        for si in s:
            th = theta_hat.copy()
            th[:, z] += si * tilde[:, z]
            norms.append(evaluator(kappa, th)[0])
        hn = np.array(norms)
        return float(np.sum(w * (1 - s) * hn)) * sq, 0.5 * float(hn.max()) * sq

    bound, half_max = integral(4, 8)
    tnorm = float(np.linalg.norm(rz["T"]))
    row = {"draw": d, "norm_T": tnorm, "integral_bound": bound, "half_max_bound": half_max}
    if tnorm <= bound * (1 + 1e-9) + 1e-12:
        return {**row, "holds": True}
    panels = _REFINED_PANELS[-1]
    fine_bound, fine_half_max = integral(panels, 8)
    rounding = 64 * np.finfo(float).eps * float(np.linalg.norm(_scale(rz)))
    holds = bool(tnorm <= fine_bound * (1 + 1e-9) + 1e-12)
    # the segment's resolution on 16-node panels as many as the bound's 8-node panels (a finer grid)
    resolution = rz["resolution"] if "resolution_fine" not in rz else rz["resolution_fine"]
    unresolved = bool(
        not holds and (not np.isfinite(fine_bound) or resolution > 1e-10 or tnorm - fine_bound <= rounding)
    )
    return {
        **row,
        "integral_bound_coarse": bound,
        "integral_bound": fine_bound,
        "half_max_bound": max(half_max, fine_half_max),
        "refined_panels": panels,
        "resolution": resolution,
        "rounding_of_T": rounding,
        "holds": holds,
        "unresolved": unresolved,
    }


def _decomposition_row(
    net: Network, kappa: np.ndarray, theta_hat: np.ndarray, theta_star: np.ndarray, i: int, hood: list[int], d: int
) -> dict:
    """eq. taylor-approx: the full remainder (every θ_j of N̄_i^{k-1} moved) against the sum of the per-node T_j."""
    tilde = theta_star - theta_hat
    full = node_remainder(net, kappa, theta_hat, tilde, i, nodes=hood)["T"]
    parts = sum(node_remainder(net, kappa, theta_hat, tilde, i, nodes=[j])["T"] for j in hood)
    gap = float(np.linalg.norm(full - parts))
    return {
        "draw": d,
        "norm_full": float(np.linalg.norm(full)),
        "norm_sum_of_node_terms": float(np.linalg.norm(parts)),
        "gap": gap,
        "rel_gap": gap / max(float(np.linalg.norm(full)), 1e-300),
        "kappa": kappa,
        "theta_hat": theta_hat,
        "theta_star": theta_star,
    }


def _identity_check(ev: dict, ev_worst: float, rows: list[dict], tol: float, seed: int) -> Check:
    """``remainder-identity`` from the worst scaled error and the mean-value enclosure of every draw."""
    if not np.isfinite(ev_worst):
        return Check("remainder-identity", Verdict.INCONCLUSIVE, ev, reason="NaN in the remainder or its integral form")
    if ev_worst <= tol and all(r["mean_value_form_enclosed"] for r in rows):
        refined = sum("refined_panels" in r for r in rows)
        return Check(
            "remainder-identity",
            Verdict.HOLDS,
            ev,
            reason=(
                f"T = ∫(1−s)θ̃ᵀ∇²φθ̃ ds to {ev_worst:.2g} (tol {tol:g}); 2T_m within the range of θ̃ᵀ∇²φ_mθ̃ on the segment"
                + (f" ({refined} draws on the refined quadrature)" if refined else "")
            ),
        )
    failing = [r for r in rows if not (r["rel_error"] <= tol and r["mean_value_form_enclosed"])]
    if all(r.get("unresolved") for r in failing):
        return Check(
            "remainder-identity",
            Verdict.INCONCLUSIVE,
            ev,
            reason=(
                f"{len(failing)} draws not resolved by the quadrature (up to {_REFINED_PANELS[-1]} panels of 16 nodes "
                f"miss ∫dφ/ds ds = φ* − φ̂ by {max(r['resolution'] for r in failing):.3g}): at these weights tanh "
                "saturates and d²φ/ds² is a spike between the nodes; no counterexample (the identity is exact)"
            ),
        )
    return Check(
        "remainder-identity",
        Verdict.VIOLATED,
        ev,
        reason=f"scaled error {ev_worst:.3g} > {tol:g} or mean-value form not enclosed",
        counterexample={"seed": seed, "draws": rows},
    )


def _pointwise_bound_check(bev: dict, bound_rows: list[dict], seed: int) -> Check:
    """``remainder-bound-pointwise``: the Lagrange bound on ‖T_z‖ held on every draw."""
    if all(r["holds"] for r in bound_rows):
        return Check(
            "remainder-bound-pointwise",
            Verdict.HOLDS,
            bev,
            reason="‖T_z‖ ≤ ‖θ̃_z‖²∫(1−s)‖∇²φ‖_F ds ≤ ½ max‖∇²φ‖_F‖θ̃_z‖² on every draw",
        )
    failing = [r for r in bound_rows if not r["holds"]]
    if all(r.get("unresolved") for r in failing):
        return Check(
            "remainder-bound-pointwise",
            Verdict.INCONCLUSIVE,
            bev,
            reason=(
                f"{len(failing)} draws exceed the sampled bound only where the Hessian-norm quadrature is not "
                "resolved or by less than the rounding error of T: no counterexample"
            ),
        )
    return Check(
        "remainder-bound-pointwise",
        Verdict.VIOLATED,
        bev,
        reason="‖T_z‖ exceeds its Lagrange bound",
        counterexample={"seed": seed, "draws": bound_rows},
    )


def _decomposition_check(dev: dict, decomp: list[dict], hood: list[int], i: int, seed: int) -> Check:
    """``taylor-approx-decomposition``: full remainder = Σ_z T_z up to a relative 1e-9 (always so for one node)."""
    worst = max(decomp, key=lambda r: r["rel_gap"])
    if not np.isfinite(worst["rel_gap"]):
        return Check("taylor-approx-decomposition", Verdict.INCONCLUSIVE, dev, reason="NaN remainder")
    if len(hood) == 1 or worst["rel_gap"] <= 1e-9:
        return Check(
            "taylor-approx-decomposition",
            Verdict.HOLDS,
            dev,
            reason=f"full remainder = Σ_z T_z (|N̄_i^(k-1)| = {len(hood)}; max rel. gap {worst['rel_gap']:.2g})",
        )
    return Check(
        "taylor-approx-decomposition",
        Verdict.VIOLATED,
        dev,
        reason=(
            f"φ_i(θ*) − φ_i(θ̂) − Σ_j∇_{{θ_j}}φ_iθ̃_j ≠ Σ_j T_j: the largest relative gap "
            f"‖full − Σ_j T_j‖/‖full‖ over {len(decomp)} random draws of (κ, θ̂, θ*) is {worst['rel_gap']:.3g} "
            "(a sampled maximum: the gap depends on the direction θ̃ of each draw and bounds nothing); "
            "the mixed blocks ∇_{θ_j}∇_{θ_l}φ_i (j ≠ l) are missing from eq. taylor-approx"
        ),
        counterexample={
            "seed": seed,
            "i": i,
            "gap": worst["gap"],
            "n_draws": len(decomp),
            "norm_full": worst["norm_full"],
            "kappa": worst["kappa"],
            "theta_hat": worst["theta_hat"],
            "theta_star": worst["theta_star"],
        },
    )


def _probe(net: Network, evaluator: NormEvaluator, last_level: dict, kind: str, config: RemainderConfig) -> dict:
    """Beyond the measured range, at 10x and 100x kappa_max: the larger of the
    last maximiser rescaled by :func:`rescale_point` and (GAT) the
    :func:`attention_family_point`.

    Each value is attained at a feasible point, so it is a lower estimate of
    the supremum at that radius; the slope between them shows the growth the
    measured range may not yet reach.
    """
    arg = last_level[kind].get("argmax")
    if arg is None:
        return {}
    idx = 0 if kind == "hessian" else 1
    radii, vals = [], []
    for factor in (10.0, 100.0):
        radius = config.kappa_max * factor
        k2, t2 = rescale_point(net, arg["kappa"], arg["theta"], radius / last_level["kappa_norm"])
        val = evaluator(k2, t2)[idx]
        fam = attention_family_point(net, radius, config.theta_bar, config.ball)
        if fam is not None:
            val = max(val, evaluator(*fam)[idx])
        radii.append(radius)
        vals.append(val)
    slope = (
        float(np.log(vals[1] / vals[0]) / np.log(10.0)) if all(np.isfinite(vals)) and min(vals) > 0 else float("nan")
    )
    return {"probe_kappa_norms": radii, "probe_sup_lower_estimate": vals, "probe_slope": slope}


def _with_probe(chk: Check, probe: dict) -> Check:
    if not probe:
        return chk
    reason = (
        chk.reason + f"; beyond the range (last maximiser rescaled to ‖κ‖ = {probe['probe_kappa_norms'][0]:.3g}, "
        f"{probe['probe_kappa_norms'][1]:.3g}) the log-log slope is {probe['probe_slope']:.2f}"
    )
    return Check(chk.name, chk.verdict, {**chk.evidence, **probe}, reason, chk.counterexample)


#: RemainderConfig fields and the ``lbgnn remainder`` options that set them (one home for both directions).
CLI_OPTIONS = {
    "arch": "--arch",
    "graph": "--graph",
    "n_nodes": "--N",
    "d_in": "--d-in",
    "d_out": "--d-out",
    "hidden": "--hidden",
    "theta_bar": "--theta-bar",
    "ball": "--ball",
    "kappa_min": "--kappa-min",
    "kappa_max": "--kappa-max",
    "n_levels": "--levels",
    "n_samples": "--samples",
    "n_starts": "--starts",
    "node_i": "--i",
    "node_z": "--z",
    "seed": "--seed",
}


def replay_command(config: RemainderConfig, quick: bool) -> str | None:
    """The ``lbgnn remainder`` command that reruns ``config`` (``quick`` as given), or None if no command can.

    Every field that differs from :class:`RemainderConfig`'s default is
    written out; a field the command line cannot set makes it None.
    """
    import shlex
    from dataclasses import fields

    default = RemainderConfig()
    parts = ["lbgnn", "remainder"]
    for f in fields(RemainderConfig):
        value, base = getattr(config, f.name), getattr(default, f.name)
        if value == base:
            continue
        if f.name not in CLI_OPTIONS:
            return None
        text = (
            ",".join(map(str, value))
            if isinstance(value, tuple)
            else f"{value:g}"
            if isinstance(value, float)
            else str(value)
        )
        parts += [CLI_OPTIONS[f.name], shlex.quote(text)]
    return " ".join(parts + (["--quick"] if quick else []))


def _with_replay(chk: Check, replay: str | None) -> Check:
    """A violated check's counterexample carries the command that reproduces it (when one can)."""
    if chk.counterexample is None or replay is None:
        return chk
    return Check(chk.name, chk.verdict, chk.evidence, chk.reason, {**chk.counterexample, "replay": replay})


# --------------------------------------------------------------------------- driver
@dataclass
class RemainderResult:
    """Outcome of :func:`check_remainder`: verdict, checks and the measured numbers."""

    config: RemainderConfig
    verdict: Verdict
    checks: list[Check]
    levels: list[dict]
    constants: dict
    assumptions: dict
    identity: dict
    notes: list[str] = field(default_factory=list)

    @property
    def lemma_verdict(self) -> Verdict:
        """Verdict of the lemma's per-node bound alone (degree and constant checks, plus the tool's identity check);
        ``verdict`` also includes the eq. ``taylor-approx`` decomposition check."""
        return combine(c for c in self.checks if c.name != "taylor-approx-decomposition")

    def to_dict(self) -> dict:
        lemma = "lagrange-remainder-gnn" if self.config.arch == "gnn" else "lagrange-remainder-gat"
        return jsonable(
            {
                "lemma": lemma,
                "verdict": self.verdict,
                "lemma_verdict": self.lemma_verdict,
                "config": asdict(self.config),
                "checks": [c.to_dict() for c in self.checks],
                "levels": [
                    {
                        k: ({kk: vv for kk, vv in v.items() if kk != "argmax"} if isinstance(v, dict) else v)
                        for k, v in lv.items()
                    }
                    for lv in self.levels
                ],
                "constants": self.constants,
                "assumptions": self.assumptions,
                "identity": self.identity,
                "notes": self.notes,
            }
        )

    def summary(self) -> str:
        c = self.config
        lemma = "lagrange-remainder-gnn" if c.arch == "gnn" else "lagrange-remainder-gat"
        lines = [
            f"Lemma {lemma}: {c.arch.upper()} N={c.n_nodes} ({c.graph}), d_in={c.d_in}, hidden={c.hidden}, "
            f"d_out={c.d_out}, "
            f"θ̄={c.theta_bar:g} ({c.ball} ball), i={c.node_i}, z={c.z}"
        ]
        lines.append(f"{'‖κ‖':>10} {'sup‖∇²φ‖_F ≥':>14} {'sup‖∇φ‖_F ≥':>14}  method")
        for lv in self.levels:
            lines.append(
                f"{lv['kappa_norm']:>10.4g} {lv['hessian']['sup_lower_estimate']:>14.5g} "
                f"{lv['gradient']['sup_lower_estimate']:>14.5g}  "
                f"{lv['hessian']['method']}/{lv['gradient']['method']}"
            )
        lines.append("(sampled maxima are lower estimates of the suprema, not bounds)")
        for chk in self.checks:
            lines.append(f"  [{chk.verdict.value:>12}] {chk.name}: {chk.reason}")
        for n in self.notes:
            lines.append(f"  note: {n}")
        lines.append(f"verdict: {self.verdict.value} (the lemma's per-node bound alone: {self.lemma_verdict.value})")
        return "\n".join(lines)


def default_audit_configs() -> list[RemainderConfig]:
    """Small settings for ``lbgnn audit`` (small enough for the dense Hessian and IPOPT): GNN k=2, GAT k=2, GAT k=1.

    The lemmas are stated for every k; the GAT with k = 1 is where the claimed
    degree 2k = 2 fails (the attention family grows like ‖κ‖⁴).
    """
    return [
        RemainderConfig(arch="gnn", hidden=(3, 3)),
        RemainderConfig(arch="gat", hidden=(3, 3)),
        RemainderConfig(arch="gat", hidden=(3,)),
    ]


def check_remainder(
    config: RemainderConfig = RemainderConfig(), *, quick: bool = False, use_ipopt: bool = True
) -> RemainderResult:
    """Run every remainder check for one architecture (see the module docstring).

    ``quick=True`` caps the budget (4 levels, 8 draws, 1 IPOPT start, 2
    identity draws) for ``lbgnn audit``.
    """
    if not isinstance(config, RemainderConfig):
        raise ValueError(f"config: expected a RemainderConfig, got {type(config).__name__}")
    replay = replay_command(config, quick)
    if quick:
        config = _quick(config)
    net = config.network()
    i, z = config.node_i, config.z
    evaluator = NormEvaluator(net, i, z)
    solvers = None
    ipopt_used = bool(use_ipopt and evaluator.symbolic and config.n_starts > 0)
    if ipopt_used:
        solvers = {
            k: _ipopt_solver(net, evaluator, k, config.ball, config.ipopt_max_iter) for k in ("hessian", "gradient")
        }
    rng = np.random.default_rng([config.seed, 0])
    checks, identity = remainder_identity(net, config, rng, config.n_identity_draws)
    levels = _measure_levels(net, evaluator, config, solvers)
    h_vals = [lv["hessian"]["sup_lower_estimate"] for lv in levels]
    g_vals = [lv["gradient"]["sup_lower_estimate"] for lv in levels]
    h_arg = [{"kappa_norm": lv["kappa_norm"], **lv["hessian"].get("argmax", {})} for lv in levels]
    g_arg = [{"kappa_norm": lv["kappa_norm"], **lv["gradient"].get("argmax", {})} for lv in levels]
    r = config.levels()
    lemma = "lagrange-remainder-gnn" if config.arch == "gnn" else "lagrange-remainder-gat"
    deg = lemma_degree(config.arch, config.depth)
    probes = {kind: _probe(net, evaluator, levels[-1], kind, config) for kind in ("hessian", "gradient")}
    chk = check_degree(
        f"{lemma}: degree of sup‖∇²φ‖_F in ‖κ‖", r, h_vals, deg, config.degree_margin, h_arg, probe=probes["hessian"]
    )
    checks.append(_with_replay(_with_probe(chk, probes["hessian"]), replay))
    gdeg = lemma_gradient_degree(config.arch, config.depth)
    chk = check_degree(
        f"{lemma} (proof): degree of sup‖∇_θzφ_i‖_F in ‖κ‖",
        r,
        g_vals,
        gdeg,
        config.degree_margin,
        g_arg,
        what="sup‖∇_{θ_z}φ_i‖_F",
        probe=probes["gradient"],
    )
    checks.append(_with_replay(_with_probe(chk, probes["gradient"]), replay))
    spb = sigma_prime_bar(net)
    constants: dict[str, Any] = {"sigma_prime_bar": spb, "lemma_degree": deg, "proof_gradient_degree": gdeg}
    if config.arch == "gnn":
        constants["g"] = [
            g_constant(l, config.theta_bar, config.n_nodes, config.hidden, spb) for l in range(config.depth)
        ]
        constants["theta_bar_g_k_minus_1"] = gradient_slope_bound(config.theta_bar, config.n_nodes, config.hidden, spb)
        checks.append(
            check_gradient_constant(
                r, g_vals, constants["theta_bar_g_k_minus_1"], argmax=g_arg, probe=probes["gradient"]
            )
        )
    notes = _notes(config, net, evaluator, ipopt_used)
    verdict = combine(checks)
    return RemainderResult(
        config, verdict, checks, levels, constants, _assumptions(config, net, ipopt_used), identity, notes
    )


def _quick(config: RemainderConfig) -> RemainderConfig:
    """The small budget of ``quick=True``: ≤ 4 levels, 8 draws, 1 IPOPT start of ≤ 60 iterations, 2 identity draws."""
    from dataclasses import replace

    return replace(
        config,
        n_levels=min(config.n_levels, 4),
        n_samples=min(config.n_samples, 8),
        n_starts=min(config.n_starts, 1),
        n_identity_draws=min(config.n_identity_draws, 2),
        ipopt_max_iter=min(config.ipopt_max_iter, 60),
    )


def _measure_levels(net: Network, evaluator: NormEvaluator, config: RemainderConfig, solvers) -> list[dict]:
    """:func:`maximise_norms` at every level ‖κ‖ = r, warm-started from the previous level's maximisers rescaled
    by :func:`rescale_point` (and, for the GAT, the :func:`attention_family_point`)."""
    levels: list[dict] = []
    radii = config.levels()
    with Progress(len(radii), "remainder: ‖κ‖ levels", unit=" levels", announce=True) as bar:
        for li, r in enumerate(radii):
            levels.append(_measure_level(net, evaluator, config, solvers, levels, li, float(r)))
            bar.update(li + 1)
    return levels


def _measure_level(
    net: Network, evaluator: NormEvaluator, config: RemainderConfig, solvers, levels: list[dict], li: int, r: float
) -> dict:
    """Level ``li`` (‖κ‖ = r) of :func:`_measure_levels`, warm-started from the last of ``levels``."""
    extra = []
    if levels:
        prev = levels[-1]
        for kind in ("hessian", "gradient"):
            arg = prev[kind].get("argmax")
            if arg is not None:
                extra.append(rescale_point(net, arg["kappa"], arg["theta"], r / prev["kappa_norm"]))
    fam = attention_family_point(net, r, config.theta_bar, config.ball)
    if fam is not None:
        extra.append(fam)
    res = maximise_norms(net, evaluator, r, config, np.random.default_rng([config.seed, 1, li]), solvers, extra)
    return {"level": li, "kappa_norm": r, **res}


def _notes(config: RemainderConfig, net: Network, evaluator: NormEvaluator, ipopt_used: bool) -> list[str]:
    """What the run could not check and how the levels were measured."""
    notes = []
    if config.arch != "gnn":
        notes.append("the GAT proof gives no explicit constants (only degrees), so no constant is checked for the GAT")
    if config.graph != "complete":
        notes.append("the Appendix proofs assume the complete graph; this run uses " + config.graph)
    if not evaluator.symbolic:
        notes.append(
            f"p = {net.n_params} > {SYMBOLIC_MAX_PARAMS}: sampling only (no IPOPT), "
            "Hessians from Hessian-vector products"
        )
    elif not ipopt_used:
        notes.append("IPOPT not used (disabled); sampling only")
    notes.append(
        "for one fixed θ, ‖∇²φ‖_F is not monotone in ‖κ‖ (tanh saturates: it grows, then decays once the "
        "pre-activations are large); "
        "the supremum over the ball is non-decreasing in r "
        "(rescale_point keeps every pre-activation and shrinks W^(0)), "
        "and each level is warm-started from the previous level's maximiser rescaled that way"
    )
    return notes


def _assumptions(config: RemainderConfig, net: Network, ipopt_used: bool) -> dict:
    """The weight and input sets, graph, Hessian block and solver of the run (reported with the result)."""
    return {
        "weight_set": "‖θ_j‖ ≤ θ̄ for every node j (projection set of eqs. update-law-1/2)"
        if config.ball == "node"
        else "‖W_j^(ℓ)‖_F ≤ θ̄ and ‖a_j^(ℓ)‖ ≤ θ̄ per block (Appendix proof's assumption; contains the node ball)",
        "input_set": "‖κ‖_F = r exactly (ensemble input, d_in x N)",
        "graph": config.graph,
        "hessian_block": (
            f"∇²_θz φ_i with i={config.node_i}, z={config.z}, d_out x p x p, Frobenius norm over all components"
        ),
        "ipopt": ipopt_used,
        "activation": net.activation.name,
    }
