"""Ideal weights θ* (eqs. ``theta-star-1``, ``theta-star-2``) and approximation errors ε̄ (``rem:univ-approx``).

The paper defines θ1* as the minimiser over the search space 𝕗1 of the regularised
loss of eq. ``first-loss``,

    L1(θ) = ∫_{Ω1} (‖F(Q̂0) − Φ1(Q̂0, θ)‖² + σ‖θ‖²) dμ(Q̂0),

with Ω1 = G × 𝒴1 (eq. ``omega-1-1``) and 𝒴1 the ensemble inputs whose node blocks
lie in the ball of eq. ``y1-i-1``; θ2* is the same for Φ2 fitted to the interaction
H over 𝒴2 (eqs. ``first-loss-2``, ``theta-star-2``). This module computes them for a
:class:`lbgnn_sym.networks.Network` as follows.

* **The set.** Every node column of κ (``d_in x N``) lies in the Euclidean ball of
  radius r (``radius``): the product of the per-node balls, as 𝒴1 and 𝒴2 are. The
  default sampler is uniform on it (each column independently uniform in its ball).
  A caller's sampler or sample arrays may draw from a subset, e.g. Φ2's masked
  inputs R_i (only the rows of the blocks of N̄_i are non-zero,
  :func:`closed_neighbourhood_mask`); every sample is checked to lie in the set.
* **The search space** is the projection set 𝕗 = {θ : ‖θ_j‖ ≤ θ̄ for every node j}
  (eq. ``proj`` applied per node), the set the update laws keep θ̂ in. It is compact
  and convex and contains 0 in its interior; its boundary is not smooth where two
  constraints meet, and the paper's max_{θ∈𝕗}‖θ‖ is √N θ̄.
* **The integral** is replaced by the Monte Carlo mean over S samples κ_s:

      L̂(θ) = (1/S) Σ_s ‖F(κ_s) − Φ(κ_s, θ)‖² + σ‖θ‖²,

  with the default sampler an unbiased estimate of L(θ)/μ(Ω) (G is fixed, so μ is
  the Lebesgue measure of 𝒴; a caller's sampler sets its own distribution).
  Dividing by μ(Ω) changes neither the minimiser nor the meaning of σ. The first
  term is reported as ``loss_fit``, the second as ``loss_reg``.
* **Norms.** ‖·‖ of an ensemble value (``d_out x N``) is the Euclidean norm of all
  its entries: the paper's ‖ε1‖ of the stacked vector in R^{nN}.

Minimisers (the loss is not convex in general; nothing here proves that a
minimum is global, so θ* below is the best point found):

* ``"lm"`` (default): projected Levenberg–Marquardt. The Gauss–Newton matrix
  B = (2/S) Σ JᵀJ + 2σI comes from the exact Jacobians ∂φ_i/∂θ_{N̄_i^{k-1}} (block
  sparse; one p x p block per node for the DNN), damped with Marquardt's diag(B)
  scaling. On a node whose constraint is active (on the sphere, −∇L̂ outward) the
  step is kept tangent to the sphere and the estimated multiplier term 2μ_j I of
  the Lagrangian Hessian is added; the step is then projected onto 𝕗 and accepted
  by the gain ratio (Nielsen's update of the damping). B is positive
  semi-definite, so every step is a descent step of the model.
* ``"ipopt"``: IPOPT with CasADi's exact Hessian of L̂ and the constraints
  ‖θ_j‖² ≤ θ̄², for small problems (it forms the pN x pN Hessian at every iteration).
* ``"ipopt-lbfgs"``: the same with IPOPT's limited-memory quasi-Newton Hessian.

Levenberg–Marquardt is the default because it did best on these fits: from
starts near planted weights it reaches L̂ ≈ 1e-30 where IPOPT's Newton steps on the
indefinite exact Hessian often leave the basin for another stationary point, and
at the paper's sizes (pN ≈ 5000) it lowers L̂ by orders of magnitude within tens
of iterations, where the limited-memory IPOPT makes little progress.

Every start is a seeded Gaussian draw scaled to the input radius (or the caller's
``theta0``); the best start (lowest L̂) is reported. The result is moved onto 𝕗 by
the per-node projection, so ‖θ*_j‖ ≤ θ̄ holds exactly.

Approximation errors (Remark ``rem:univ-approx``: ε̄ ≥ sup over the set of ‖F − Φ(θ*)‖):

* ``eps_sampled``: max over the training samples of ‖F(κ_s) − Φ(κ_s, θ*)‖;
* ``eps_heldout``: the same over independent held-out samples.

  Both are attained values, hence LOWER estimates of the supremum at the θ* found
  (labelled ``"sampled_max (lower estimate)"`` in :meth:`FitResult.to_dict`).
* ``eps_upper``: a certified UPPER bound of sup ‖F − Φ(κ, θ)‖ over the set, valid for
  every θ ∈ 𝕗 (hence for θ* whether or not the optimiser found it):
  sup‖F‖ + sup‖Φ‖, with sup‖F‖ supplied by the caller (``target_bound``; only the
  caller knows F) and sup‖Φ‖ from the linear output layer φ_i = W_i^(k)ᵀ φ_i^(k-1)
  (eqs. ``deep-gnn-architecture``, ``deep-gat-architecture``):
  ‖φ_i‖ ≤ ‖W_i^(k)‖_F ‖[σ(·); 1]‖ ≤ θ̄ √(d^(k-1) s̄² + 1) with s̄ = sup|σ| = 1 for tanh,
  and ‖Φ‖ ≤ √N times that. For k = 0, φ_i = W_i^(0)ᵀ κ̄_i and the factor is √(r² + 1).
  Every operation is rounded upward (:func:`lbgnn_sym.intervals.up`). Without
  ``target_bound``, or for an activation other than tanh, the field is ``None``
  with the reason.

The convexity of Assumption ``ass:convex-loss`` is tested locally by
:func:`convex_loss_check` (the Hessian at one θ) and along segments by
:func:`symmetry_convexity_check`. Swapping two hidden units of a layer at every node
(:func:`swap_units`) maps 𝕗 onto itself and leaves Φ, hence L, unchanged; so does
flipping, at every node, the signs of one unit's incoming weights and bias, its
outgoing weights and, for the GAT, its attention entries (tanh is odd). This symmetry
does not make the assumption false; it lets it hold only degenerately: a strictly
convex L has a single minimiser, which every swap and every flip must leave
unchanged, so all its hidden units are zero and Φ(θ*) is constant in κ (a convex L
has such a point among its minimisers). What refutes convexity is a measured gap
L((θ + Pθ)/2) > L(θ) = L(Pθ) on a segment with θ ≠ Pθ (Jensen's inequality), which
:func:`symmetry_convexity_check` looks for.

Seeds: ``np.random.SeedSequence(seed).spawn(3)`` gives the independent streams of
the training samples, the held-out samples and the starts (each through
``np.random.default_rng``); no global random state is used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Hashable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.fast_call import BufferedFunction
from lbgnn_sym.graph import GraphLike, hop_mask
from lbgnn_sym.intervals import up
from lbgnn_sym.networks import Network
from lbgnn_sym.validation import (
    as_float_array,
    check_int,
    check_memory,
    check_nonnegative,
    check_positive,
    format_bytes,
)
from lbgnn_sym.verdict import Check, Verdict, jsonable

__all__ = [
    "METHODS",
    "LOWER_KIND",
    "UPPER_KIND",
    "CONVEXITY_REASON",
    "IdealWeightsConfig",
    "CurvatureConfig",
    "MonteCarloLoss",
    "FitResult",
    "per_node",
    "ball_sampler",
    "closed_neighbourhood_mask",
    "make_losses",
    "output_bound",
    "eps_upper_bound",
    "fit_ideal_weights",
    "convex_loss_check",
    "swap_units",
    "symmetry_convexity_check",
]

METHODS = ("lm", "ipopt", "ipopt-lbfgs")
LOWER_KIND = "sampled_max (lower estimate)"
UPPER_KIND = "certified upper bound"
CONVEXITY_REASON = "positive curvature at θ* is necessary, not sufficient, for convexity on 𝕗"
_BALL_SLACK = 1e-9  # relative slack of the ball test of caller samples (rounding of their norms)

Sampler = Callable[[np.random.Generator, int], Any]
Target = Callable[[np.ndarray], Any]


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class IdealWeightsConfig:
    """Settings of :func:`fit_ideal_weights` and :func:`convex_loss_check` (frozen, validated here).

    Attributes
    ----------
    radius : float
        r > 0: every node column of κ lies in the ball ‖κ_i‖ ≤ r (the radius of
        eq. ``y1-i-1`` for Φ1, of 𝒴_{2,i} for Φ2; units of the inputs).
    theta_bar : float
        θ̄ > 0 of the search space ‖θ_j‖ ≤ θ̄ (eq. ``proj``).
    sigma : float
        σ ≥ 0 of eq. ``first-loss`` (the paper requires σ > 0; 0 fits without regularisation).
    n_samples, n_heldout : int
        Numbers S ≥ 1 of training and held-out samples drawn (not used for arrays the caller passes).
    seed : int
        Seed of every random draw (see the module docstring).
    n_starts : int
        Number of starts (≥ 1); the best is reported.
    method : str
        One of :data:`METHODS` (``"lm"``, ``"ipopt"``, ``"ipopt-lbfgs"``).
    max_iter : int
        Iteration limit per start (IPOPT iterations or accepted LM steps).
    tol : float
        IPOPT's ``tol``; for LM the relative decrease of L̂ and the relative step
        below which the iteration stops.
    init_scale : float
        Scale of the random starts (pre-activations of order ``init_scale``).
    target_bound : float or None
        An upper bound of sup ‖F(κ)‖ over the set (ensemble norm), needed for
        ``eps_upper``; checked against every sample.
    active_tol : float
        A node's constraint counts as active when ‖θ*_j‖ ≥ θ̄ (1 − active_tol).
    """

    radius: float
    theta_bar: float
    sigma: float = 1e-4
    n_samples: int = 200
    n_heldout: int = 200
    seed: int = 0
    n_starts: int = 1
    method: str = "lm"
    max_iter: int = 300
    tol: float = 1e-10
    init_scale: float = 1.0
    target_bound: float | None = None
    active_tol: float = 1e-6

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", check_positive(self.radius, "radius", maximum=1e150))
        object.__setattr__(self, "theta_bar", check_positive(self.theta_bar, "theta_bar", maximum=1e150))
        object.__setattr__(self, "sigma", check_nonnegative(self.sigma, "sigma", maximum=1e150))
        check_int(self.n_samples, "n_samples", minimum=1)
        check_int(self.n_heldout, "n_heldout", minimum=1)
        check_int(self.seed, "seed", minimum=0)
        check_int(self.n_starts, "n_starts", minimum=1)
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        check_int(self.max_iter, "max_iter", minimum=1)
        object.__setattr__(self, "tol", check_positive(self.tol, "tol", maximum=1.0))
        object.__setattr__(self, "init_scale", check_positive(self.init_scale, "init_scale", maximum=1e6))
        if self.target_bound is not None:
            bound = check_nonnegative(self.target_bound, "target_bound", maximum=1e300)
            object.__setattr__(self, "target_bound", bound)
        object.__setattr__(self, "active_tol", check_positive(self.active_tol, "active_tol", maximum=0.5))


@dataclass(frozen=True)
class CurvatureConfig:
    """Settings of :func:`convex_loss_check` (frozen, validated here).

    dense_max_params : the dense exact Hessian (pN x pN) is used when pN ≤ this, else Lanczos.
    lanczos_steps : Lanczos steps (Hessian-vector products, full reorthogonalisation).
    rel_tol : the smallest eigenvalue is "clearly negative" below −rel_tol · max|λ|.
    z_score : held-out confirmation: the mean held-out curvature along the eigenvector
        plus z_score standard errors must stay negative.
    seed : start vector of the Lanczos iteration.
    """

    dense_max_params: int = 2000
    lanczos_steps: int = 80
    rel_tol: float = 1e-8
    z_score: float = 4.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_int(self.dense_max_params, "dense_max_params", minimum=0)
        check_int(self.lanczos_steps, "lanczos_steps", minimum=2)
        object.__setattr__(self, "rel_tol", check_positive(self.rel_tol, "rel_tol", maximum=1.0))
        object.__setattr__(self, "z_score", check_nonnegative(self.z_score, "z_score", maximum=1e3))
        check_int(self.seed, "seed", minimum=0)


def _config(config: IdealWeightsConfig | None, settings: dict[str, Any]) -> IdealWeightsConfig:
    """``config`` with ``settings`` applied (or a config built from them); unknown names are rejected."""
    known = {f.name for f in fields(IdealWeightsConfig)}
    for name in settings:
        if name not in known:
            expected = ", ".join(sorted(known))
            raise ValueError(f"{name}: not a setting of IdealWeightsConfig (expected one of {expected})")
    if config is None:
        for name in ("radius", "theta_bar"):
            if name not in settings:
                raise ValueError(f"{name}: required (pass it or an IdealWeightsConfig)")
        return IdealWeightsConfig(**settings)
    if not isinstance(config, IdealWeightsConfig):
        raise ValueError(f"config: expected an IdealWeightsConfig, got {type(config).__name__}")
    return replace(config, **settings) if settings else config


# --------------------------------------------------------------------------- sampling
def per_node(f: Callable[[np.ndarray], Any]) -> Target:
    """The ensemble target κ ↦ [f(κ_1) … f(κ_N)] (``d_out x N``) of a node function f.

    ``f`` maps one node column (``(d_in,)``) to ``(d_out,)``: the target drift f for
    Φ1 (F of eq. ``first-loss``), the interaction h for Φ2 (H of eq. ``first-loss-2``).
    """
    if not callable(f):
        raise ValueError(f"f: expected a callable, got {f!r}")

    def target(kappa: np.ndarray) -> np.ndarray:
        return np.column_stack([np.asarray(f(kappa[:, i]), dtype=float).reshape(-1) for i in range(kappa.shape[1])])

    return target


def closed_neighbourhood_mask(graph: GraphLike, block_size: int) -> np.ndarray:
    """Rows of R_i that can be non-zero: ``(block_size·N, N)`` bool, column i true on the blocks m ∈ N̄_i.

    R_i = [1_{N̄_i}(m) Q_mᵀ]_{m∈V}ᵀ (Section ``sec:prob-form``), with blocks of ``block_size`` = 2n rows.
    """
    block_size = check_int(block_size, "block_size", minimum=1)
    closed = hop_mask(graph, 1)  # [i, m]: m ∈ N̄_i
    return np.repeat(closed.T, block_size, axis=0)


def ball_sampler(radius: float, mask: ArrayLike) -> Sampler:
    """Sampler ``(rng, n) -> (n, d_in, N)``, every node column uniform in a ball of radius ``radius``.

    Column i is uniform in the ball of the subspace of its true rows in ``mask``
    (``d_in x N`` bool) and zero elsewhere. An all-true mask gives the full product of balls (the default sampler of
    :func:`make_losses`); :func:`closed_neighbourhood_mask` gives Φ2's inputs R_i.
    """
    radius = check_positive(radius, "radius", maximum=1e150)
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool or not np.all(mask.any(axis=0)):
        raise ValueError("mask: expected a 2-d bool array with at least one true row per column")
    dims = mask.sum(axis=0)  # (N,)

    def sample(rng: np.random.Generator, n: int) -> np.ndarray:
        out = rng.standard_normal((n, *mask.shape)) * mask
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        out *= radius * rng.random((n, 1, mask.shape[1])) ** (1.0 / dims)
        return out

    return sample


def _check_samples(kappa: ArrayLike, name: str, net: Network, radius: float) -> np.ndarray:
    """Samples as ``(S, d_in, N)`` float array, every node column in the ball of ``radius``."""
    arr = as_float_array(kappa, name, (None, net.d_in, net.n_nodes))
    if arr.shape[0] < 1:
        raise ValueError(f"{name}: expected at least one sample, got none")
    norms = np.linalg.norm(arr, axis=1)
    if np.max(norms) > radius * (1 + _BALL_SLACK):
        s, i = np.unravel_index(int(np.argmax(norms)), norms.shape)
        raise ValueError(
            f"{name}: sample {s} has node column {i} of norm {norms[s, i]:.6g} outside the ball of radius {radius:g}"
        )
    return arr


def _target_values(target: Target, kappa: np.ndarray, net: Network) -> np.ndarray:
    """F(κ_s) for every sample, ``(S, d_out, N)``; a wrong shape or NaN raises ValueError naming ``target``."""
    if not callable(target):
        raise ValueError(f"target: expected a callable mapping kappa (d_in x N) to d_out x N, got {target!r}")
    out = np.empty((kappa.shape[0], net.d_out, net.n_nodes))
    for s in range(kappa.shape[0]):
        out[s] = as_float_array(target(kappa[s].copy()), "target", (net.d_out, net.n_nodes))
    return out


# --------------------------------------------------------------------------- the Monte Carlo loss
@dataclass(frozen=True, eq=False)
class MonteCarloLoss:
    """L̂(θ) = (1/S) Σ_s ‖F_s − Φ(κ_s, θ)‖² + σ‖θ‖² (eq. ``first-loss`` by Monte Carlo) and its derivatives.

    Attributes
    ----------
    net : Network
    kappa : (S, d_in, N) array
        The samples κ_s.
    values : (S, d_out, N) array
        The target values F(κ_s).
    sigma : float
        σ ≥ 0.

    All derivatives are exact (CasADi AD of the per-sample SX graph, mapped over the samples).
    """

    net: Network
    kappa: np.ndarray
    values: np.ndarray
    sigma: float
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.net, Network):
            raise ValueError(f"net: expected a lbgnn_sym Network, got {type(self.net).__name__}")
        kappa = as_float_array(self.kappa, "kappa", (None, self.net.d_in, self.net.n_nodes))
        values = as_float_array(self.values, "values", (kappa.shape[0], self.net.d_out, self.net.n_nodes))
        object.__setattr__(self, "kappa", kappa)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "sigma", check_nonnegative(self.sigma, "sigma"))

    @property
    def n_samples(self) -> int:
        return int(self.kappa.shape[0])

    @property
    def n_total(self) -> int:
        """pN, the number of weights."""
        return self.net.n_params * self.net.n_nodes

    def _stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """κ and F side by side, ``d x (S·N)``: columns s·N … s·N + N − 1 are sample s."""
        if "stacked" not in self._cache:
            S = self.n_samples
            K = self.kappa.transpose(1, 0, 2).reshape(self.net.d_in, S * self.net.n_nodes)
            F = self.values.transpose(1, 0, 2).reshape(self.net.d_out, S * self.net.n_nodes)
            self._cache["stacked"] = (K, F)
        return self._cache["stacked"]

    def _sample_functions(self) -> dict[str, ca.Function]:
        """Per-sample SX Functions: ℓ_s = ‖F_s − φ‖² and vᵀ∇²_θ(ℓ_s + σ‖θ‖²)v."""
        if "sample" not in self._cache:
            kappa, theta, phi = self.net.symbols
            F = ca.SX.sym("F", self.net.d_out, self.net.n_nodes)
            V = ca.SX.sym("v", self.net.n_params, self.net.n_nodes)
            ell = ca.sumsqr(F - phi)
            hv = ca.jtimes(ca.gradient(ell, ca.vec(theta)), ca.vec(theta), ca.vec(V))
            curv = ca.dot(ca.vec(V), hv) + 2 * self.sigma * ca.sumsqr(V)
            self._cache["sample"] = {
                "ell": ca.Function("ell", [kappa, F, theta], [ell]),
                "curv": ca.Function("curv", [kappa, F, theta, V], [curv]),
            }
        return self._cache["sample"]

    def _mapped(self, key: Hashable, fn: ca.Function, *args: np.ndarray) -> np.ndarray:
        """``fn`` mapped over the samples and evaluated on numpy ``args``: its (first) output.

        The map is built once and called through :class:`lbgnn_sym.fast_call.BufferedFunction`
        (no conversion of the large inputs and outputs to DM).
        """
        if ("map", key) not in self._cache:
            # per-sample inputs (S·N columns) are split over the samples, the others (θ, v) are shared
            syms = [ca.MX.sym(f"in{k}", *np.shape(a)) for k, a in enumerate(args)]
            wrapped = ca.Function(f"{fn.name()}_samples", syms, fn.map(self.n_samples).call(syms)[:1])
            self._cache[("map", key)] = BufferedFunction(wrapped)
        flat = [np.asarray(a, dtype=float).reshape(-1, order="F") for a in args]
        out = self._cache[("map", key)](*flat)[0]
        return out.reshape(1, -1) if out.ndim == 1 else out

    def _mx(self) -> tuple[ca.MX, ca.MX, ca.MX]:
        """(x = vec(θ) symbol, L̂ as an MX expression, its data-fit part)."""
        if "mx" not in self._cache:
            p, N, S = self.net.n_params, self.net.n_nodes, self.n_samples
            x = ca.MX.sym("theta", p * N)
            K, F = self._stacked()
            fit = ca.sum2(self._sample_functions()["ell"].map(S)(ca.DM(K), ca.DM(F), ca.reshape(x, p, N))) / S
            self._cache["mx"] = (x, fit + self.sigma * ca.sumsqr(x), fit)
        return self._cache["mx"]

    def _theta(self, theta: ArrayLike) -> np.ndarray:
        return self.net.check_theta(theta)

    def outputs(self, theta: ArrayLike) -> np.ndarray:
        """Φ(κ_s, θ) for every sample, ``(S, d_out, N)``."""
        K, _ = self._stacked()
        out = self._mapped("phi", self.net.function(), K, self._theta(theta))
        return out.reshape(self.net.d_out, self.n_samples, self.net.n_nodes).transpose(1, 0, 2)

    def residuals(self, theta: ArrayLike) -> np.ndarray:
        """F(κ_s) − Φ(κ_s, θ), ``(S, d_out, N)``."""
        return self.values - self.outputs(theta)

    def error_norms(self, theta: ArrayLike) -> np.ndarray:
        """‖F(κ_s) − Φ(κ_s, θ)‖ (ensemble Euclidean norm) per sample, ``(S,)``."""
        return np.sqrt(np.sum(self.residuals(theta) ** 2, axis=(1, 2)))

    def parts(self, theta: ArrayLike) -> tuple[float, float]:
        """(data fit (1/S) Σ_s ‖F_s − Φ_s‖², regularisation σ‖θ‖²)."""
        theta = self._theta(theta)
        return float(np.mean(np.sum(self.residuals(theta) ** 2, axis=(1, 2)))), self.sigma * float(np.sum(theta**2))

    def value(self, theta: ArrayLike) -> float:
        """L̂(θ)."""
        fit, reg = self.parts(theta)
        return fit + reg

    def nlp(self) -> dict[str, ca.MX]:
        """The NLP of eqs. ``theta-star-1``/``theta-star-2``: x = vec(θ), f = L̂, g_j = ‖θ_j‖² (≤ θ̄²)."""
        x, f, _ = self._mx()
        T = ca.reshape(x, self.net.n_params, self.net.n_nodes)
        return {"x": x, "f": f, "g": ca.vertcat(*[ca.sumsqr(T[:, j]) for j in range(self.net.n_nodes)])}

    def gradient(self, theta: ArrayLike) -> np.ndarray:
        """∇L̂(θ) as (p, N)."""
        if "grad" not in self._cache:
            x, f, _ = self._mx()
            self._cache["grad"] = ca.Function("loss_gradient", [x], [ca.gradient(f, x)])
        p, N = self.net.n_params, self.net.n_nodes
        return np.asarray(self._cache["grad"](_vec(self._theta(theta))), dtype=float).reshape(p, N, order="F")

    def hvp(self, theta: ArrayLike, v: ArrayLike) -> np.ndarray:
        """∇²L̂(θ) v for ``v`` of shape (p, N), returned as (p, N)."""
        if "hvp" not in self._cache:
            x, f, _ = self._mx()
            w = ca.MX.sym("v", x.shape[0])
            self._cache["hvp"] = ca.Function("hvp", [x, w], [ca.jtimes(ca.gradient(f, x), x, w)])
        p, N = self.net.n_params, self.net.n_nodes
        v = as_float_array(v, "v", (p, N))
        out = self._cache["hvp"](_vec(self._theta(theta)), _vec(v))
        return np.asarray(out, dtype=float).reshape(p, N, order="F")

    def hessian(self, theta: ArrayLike) -> np.ndarray:
        """The exact ∇²L̂(θ), ``(pN, pN)`` in the order of vec(θ) (column-major)."""
        check_memory(8.0 * 4 * self.n_total**2, "theta", f"the dense {self.n_total} x {self.n_total} Hessian")
        if "hess" not in self._cache:
            x, f, _ = self._mx()
            self._cache["hess"] = ca.Function("loss_hessian", [x], [ca.hessian(f, x)[0]])
        H = np.asarray(ca.DM(self._cache["hess"](_vec(self._theta(theta)))), dtype=float)
        return 0.5 * (H + H.T)

    def sample_curvatures(self, theta: ArrayLike, v: ArrayLike) -> np.ndarray:
        """vᵀ∇²_θ(‖F_s − Φ_s‖² + σ‖θ‖²)v for every sample, ``(S,)``; their mean is vᵀ∇²L̂ v."""
        v = as_float_array(v, "v", (self.net.n_params, self.net.n_nodes))
        K, F = self._stacked()
        return self._mapped("curv", self._sample_functions()["curv"], K, F, self._theta(theta), v).reshape(-1)

    def gauss_newton(self, theta: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(B, ∇L̂): B = (2/S) Σ_s JᵀJ + 2σI from the exact Jacobians, and the exact gradient.

        B is ``(N, p, p)`` (one block per node) when no φ_i depends on another node's
        weights (the DNN, k ≤ 1), else ``(pN, pN)``; both in the order of vec(θ).
        """
        theta = self._theta(theta)
        p, N, d, S = self.net.n_params, self.net.n_nodes, self.net.d_out, self.n_samples
        R = self.residuals(theta)
        decoupled = self._decoupled()
        B = np.zeros((N, p, p)) if decoupled else np.zeros((p * N, p * N))
        grad = 2 * self.sigma * _vec(theta)
        K, _ = self._stacked()
        for i, (members, jac) in enumerate(self._node_jacobians()):
            m = len(members) * p
            raw = self._mapped(("jac", i), jac, K, theta)  # d x (S·m), sample s at columns s·m …
            J = raw.reshape(d, S, m).transpose(1, 0, 2).reshape(S * d, m)  # row s·d + o
            idx = _weight_index(members, p)
            JtJ = (2.0 / S) * (J.T @ J)
            if decoupled:
                B[i] += JtJ
            else:
                B[(idx, idx) if isinstance(idx, slice) else np.ix_(idx, idx)] += JtJ
            grad[idx] -= (2.0 / S) * (J.T @ R[:, :, i].reshape(-1))
        diag = np.einsum("kii->ki", B) if decoupled else np.einsum("ii->i", B)
        diag += 2 * self.sigma
        return B, grad

    def _decoupled(self) -> bool:
        return all(self.net.weight_neighbourhood(i) == [i] for i in range(self.net.n_nodes))

    def _node_jacobians(self) -> list[tuple[list[int], ca.Function]]:
        """Per node i: (N̄_i^{k-1}, Function (κ, θ) -> ∂φ_i/∂vec(θ[:, N̄_i^{k-1}]), ``d_out x |N̄|p``)."""
        if "jac" not in self._cache:
            kappa, theta, phi = self.net.symbols
            out = []
            for i in range(self.net.n_nodes):
                members = self.net.weight_neighbourhood(i)
                jac = ca.densify(ca.jacobian(phi[:, i], ca.vec(theta[:, members])))
                out.append((members, ca.Function(f"jac_{i}", [kappa, theta], [jac])))
            self._cache["jac"] = out
        return self._cache["jac"]


def _weight_index(members: list[int], p: int) -> slice | np.ndarray:
    """Positions of θ_j, j ∈ ``members`` (sorted), in vec(θ): a slice when the nodes are consecutive."""
    if members == list(range(members[0], members[-1] + 1)):
        return slice(members[0] * p, (members[-1] + 1) * p)
    return np.concatenate([np.arange(j * p, (j + 1) * p) for j in members])


def _vec(theta: np.ndarray) -> np.ndarray:
    """vec(θ), column-major (node j occupies j·p … (j+1)·p − 1)."""
    return np.asarray(theta, dtype=float).reshape(-1, order="F")


def make_losses(
    net: Network,
    target: Target,
    config: IdealWeightsConfig,
    *,
    sampler: Sampler | None = None,
    samples: ArrayLike | None = None,
    heldout: ArrayLike | None = None,
) -> tuple[MonteCarloLoss, MonteCarloLoss]:
    """The training and held-out Monte Carlo losses of ``config`` (the same ones for the same seed).

    Parameters
    ----------
    net : Network
    target : callable
        κ (``d_in x N``) ↦ the ensemble target value (``d_out x N``).
    config : IdealWeightsConfig
    sampler : callable, optional
        ``(rng, n) -> (n, d_in, N)`` samples in the set (default: :func:`ball_sampler` of ``config.radius``).
    samples, heldout : array_like, optional
        Explicit ``(S, d_in, N)`` training / held-out samples (instead of drawing them).
    """
    if not isinstance(net, Network):
        raise ValueError(f"net: expected a lbgnn_sym Network, got {type(net).__name__}")
    if sampler is not None and (samples is not None or heldout is not None):
        raise ValueError("sampler: pass either a sampler or explicit samples, not both")
    if sampler is not None and not callable(sampler):
        raise ValueError(f"sampler: expected a callable (rng, n) -> (n, d_in, N), got {sampler!r}")
    draw = sampler if sampler is not None else ball_sampler(config.radius, np.ones((net.d_in, net.n_nodes), bool))
    train_seq, held_seq, _ = np.random.SeedSequence(config.seed).spawn(3)
    losses = []
    for given, seq, n, name in ((samples, train_seq, config.n_samples, "samples"),
                                (heldout, held_seq, config.n_heldout, "heldout")):  # fmt: skip
        raw = given if given is not None else draw(np.random.default_rng(seq), n)
        kappa = _check_samples(raw, name if given is not None else "sampler", net, config.radius)
        values = _target_values(target, kappa, net)
        losses.append(MonteCarloLoss(net, kappa, values, config.sigma))
    train, held = losses
    _check_target_bound(config, train, held)
    return train, held


def _check_target_bound(config: IdealWeightsConfig, *losses: MonteCarloLoss) -> None:
    if config.target_bound is None:
        return
    largest = max(float(np.max(np.sqrt(np.sum(loss.values**2, axis=(1, 2))))) for loss in losses)
    if largest > config.target_bound:
        raise ValueError(
            f"target_bound: {config.target_bound:g} is not an upper bound of ‖F‖ on the set "
            f"(a sample has ‖F(κ)‖ = {largest:.9g})"
        )


# --------------------------------------------------------------------------- the certified bound
def output_bound(net: Network, theta_bar: float, radius: float) -> tuple[float | None, str]:
    """A certified upper bound of sup ‖Φ(κ, θ)‖ over ‖κ_i‖ ≤ radius and ‖θ_j‖ ≤ θ̄, or (None, reason).

    ‖φ_i‖ = ‖W_i^(k)ᵀ φ_i^(k-1)‖ ≤ ‖W_i^(k)‖_F ‖φ_i^(k-1)‖ ≤ θ̄ √(d^(k-1) + 1) for tanh
    (|σ| ≤ 1 and the appended 1), θ̄ √(r² + 1) for k = 0 (φ_i^(-1) = κ̄_i); the
    ensemble norm is at most √N times the node bound. Rounded upward at every step.
    """
    theta_bar = check_positive(theta_bar, "theta_bar", maximum=1e150)
    radius = check_positive(radius, "radius", maximum=1e150)
    if net.depth == 0:
        feature, how = up(np.sqrt(up(up(radius * radius) + 1.0))), "θ̄ √N √(r² + 1) (k = 0: φ_i = W_iᵀ κ̄_i)"
    elif net.activation.fn is ca.tanh:
        feature = up(np.sqrt(float(net.hidden[-1] + 1)))  # an exact integer under the root
        how = "θ̄ √N √(d^(k-1) s̄² + 1), s̄ = sup|tanh| = 1"
    else:
        return None, (
            f"activation {net.activation.name!r} is not tanh: sup|σ| is not known here, "
            "so no bound of ‖[σ(·); 1]‖ is available"
        )
    node = up(theta_bar * feature)
    return float(up(up(np.sqrt(float(net.n_nodes))) * node)), how


def _set_radius(config: IdealWeightsConfig) -> float:
    """The radius the samples are checked against (r with the rounding slack), rounded up."""
    return float(up(config.radius * (1 + _BALL_SLACK)))


def eps_upper_bound(net: Network, config: IdealWeightsConfig) -> tuple[float | None, str]:
    """Certified upper bound of sup ‖F − Φ(θ)‖ over the set, for every θ ∈ 𝕗: target_bound + sup‖Φ‖.

    ``target_bound`` must bound ‖F‖ on the set (it is checked on every sample, which cannot prove it).
    """
    phi, why = output_bound(net, config.theta_bar, _set_radius(config))
    if phi is None:
        return None, why
    if config.target_bound is None:
        return None, "no target_bound given: an upper bound of sup‖F‖ on the set is known only to the caller"
    return float(up(config.target_bound + phi)), f"target_bound + sup‖Φ‖ ≤ {config.target_bound:g} + {phi:.17g}"


# --------------------------------------------------------------------------- minimisers
@dataclass(frozen=True)
class _Start:
    theta: np.ndarray
    loss: float
    status: str
    success: bool
    iterations: int
    multipliers: tuple[float, ...]
    time_s: float


def _project(theta: np.ndarray, theta_bar: float) -> np.ndarray:
    """Per-node projection onto ‖θ_j‖ ≤ θ̄; the factor is shrunk by 4 ulp so the result is never outside."""
    norms = np.linalg.norm(theta, axis=0)
    factor = np.where(norms > theta_bar, theta_bar / np.where(norms > 0, norms, 1.0) * (1 - 4 * np.finfo(float).eps), 1)
    return theta * factor


def _initial_theta(net: Network, config: IdealWeightsConfig, rng: np.random.Generator) -> np.ndarray:
    """A Gaussian start with pre-activations of order ``init_scale``, inside ‖θ_j‖ ≤ θ̄/2.

    W^(0)'s input rows have std init_scale / (a r) (a = max |N̄_i| for message
    passing, 1 for the DNN), the other rows of every W block std init_scale / (a √rows),
    the attention vectors std init_scale / √size. Every node draws its own weights.
    """
    agg = max(len(net.input_neighbourhood(i)) for i in range(net.n_nodes)) if net.uses_message_passing else 1
    theta = np.empty((net.n_params, net.n_nodes))
    for b in net.blocks:
        if b.kind == "a":
            std = np.full(b.shape, config.init_scale / math.sqrt(b.size))
        else:
            std = np.full(b.shape, config.init_scale / (agg * math.sqrt(b.shape[0])))
            if b.layer == 0:
                std[:-1, :] = config.init_scale / (agg * config.radius)
        theta[b.start : b.stop] = rng.standard_normal((b.size, net.n_nodes)) * std.reshape(-1, 1, order="F")
    return _project(theta, 0.5 * config.theta_bar)


def _ipopt_solver(loss: MonteCarloLoss, config: IdealWeightsConfig, hessian: str) -> ca.Function:
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": 0,
        "ipopt.sb": "yes",
        "ipopt.hessian_approximation": hessian,
        "ipopt.max_iter": config.max_iter,
        "ipopt.tol": config.tol,
        "error_on_fail": False,
    }
    return ca.nlpsol("ideal_weights", "ipopt", loss.nlp(), opts)


def _fit_ipopt(solver: ca.Function, loss: MonteCarloLoss, theta0: np.ndarray, config: IdealWeightsConfig) -> _Start:
    start = time.perf_counter()
    sol = solver(x0=_vec(theta0), lbg=-np.inf, ubg=config.theta_bar**2)
    stats = solver.stats()
    p, N = loss.net.n_params, loss.net.n_nodes
    theta = _project(np.asarray(sol["x"], dtype=float).reshape(p, N, order="F"), config.theta_bar)
    return _Start(
        theta=theta,
        loss=loss.value(theta),
        status=str(stats.get("return_status", "unknown")),
        success=bool(stats.get("success", False)),
        iterations=int(stats.get("iter_count", 0)),
        multipliers=tuple(float(m) for m in np.asarray(sol["lam_g"], dtype=float).reshape(-1)),
        time_s=time.perf_counter() - start,
    )


def _active_shift(theta: np.ndarray, grad: np.ndarray, theta_bar: float, active_tol: float) -> np.ndarray:
    """2μ_j per node: μ_j = max(0, −g_jᵀθ_j / (2‖θ_j‖²)) on nodes at the boundary, else 0 (KKT estimate).

    A node is active (shift > 0) when ‖θ_j‖ ≥ θ̄ (1 − active_tol) and −∇_{θ_j}L̂ points outward.
    """
    g = grad.reshape(theta.shape, order="F")
    norms2 = np.sum(theta**2, axis=0)
    on_boundary = np.sqrt(norms2) >= theta_bar * (1 - active_tol)
    mu = np.maximum(0.0, -np.sum(g * theta, axis=0) / (2 * np.where(norms2 > 0, norms2, 1.0)))
    return 2 * np.where(on_boundary, mu, 0.0)


def _lm_step(B: np.ndarray, grad: np.ndarray, lam: float, shift: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The damped Gauss–Newton step, tangent to the sphere ‖θ_j‖ = θ̄ on the active nodes (shift_j > 0).

    Minimises gᵀδ + ½ δᵀ(B + λ diag(B) + diag(shift ⊗ 1_p))δ subject to θ_jᵀδ_j = 0 for
    the active nodes (Marquardt's scaling, floored). A Euclidean projection of a
    scaled step need not be a descent direction; the tangent step is, and the
    projection that follows only changes it at second order.
    """
    p, N = theta.shape
    active = [int(j) for j in np.flatnonzero(shift > 0)]
    if B.ndim == 3:
        steps = []
        for j in range(N):
            M = _damped(B[j], lam * _floor(np.diag(B[j])) + shift[j])
            C = theta[:, j : j + 1] if shift[j] > 0 else None
            steps.append(_constrained_solve(M, grad[j * p : (j + 1) * p], C))
        return np.concatenate(steps)
    M = _damped(B, lam * _floor(np.diag(B)) + np.repeat(shift, p))
    C = np.zeros((p * N, len(active)))
    for c, j in enumerate(active):
        C[j * p : (j + 1) * p, c] = theta[:, j]
    return _constrained_solve(M, grad, C if active else None)


def _constrained_solve(M: np.ndarray, g: np.ndarray, C: np.ndarray | None) -> np.ndarray:
    """argmin_δ gᵀδ + ½ δᵀMδ subject to Cᵀδ = 0 (M positive definite), by one solve with |C| + 1 columns."""
    if C is None:
        return np.linalg.solve(M, -g)
    X = np.linalg.solve(M, np.column_stack([g, C]))
    Mg, MC = X[:, 0], X[:, 1:]
    nu = np.linalg.solve(C.T @ MC, -(C.T @ Mg))
    return -(Mg + MC @ nu)


def _damped(B: np.ndarray, add: np.ndarray) -> np.ndarray:
    """B + diag(add), without forming the diagonal matrix."""
    M = B.copy()
    M.flat[:: M.shape[0] + 1] += add
    return M


def _floor(diag: np.ndarray) -> np.ndarray:
    return np.maximum(diag, 1e-4 * max(float(np.max(diag)), 1e-300))


def _quadratic(B: np.ndarray, delta: np.ndarray, p: int) -> float:
    """δᵀBδ for a dense or per-node block B."""
    if B.ndim == 3:
        d = delta.reshape(B.shape[0], p)
        return float(np.einsum("ki,kij,kj->", d, B, d))
    return float(delta @ B @ delta)


def _lm_trial(
    loss: MonteCarloLoss,
    theta: np.ndarray,
    L: float,
    B: np.ndarray,
    grad: np.ndarray,
    shift: np.ndarray,
    lam: float,
    nu: float,
    theta_bar: float,
) -> tuple[np.ndarray, float, float, float, float] | None:
    """Raise the damping until a projected step decreases L̂ with a positive gain ratio.

    Returns (candidate, L̂ there, gain ratio, λ, ν), or None when λ exceeds 1e16 first.
    """
    p = loss.net.n_params
    while lam <= 1e16:
        cand = _project(theta + _lm_step(B, grad, lam, shift, theta).reshape(theta.shape, order="F"), theta_bar)
        delta = _vec(cand - theta)
        predicted = -(grad @ delta + 0.5 * _quadratic(B, delta, p))
        L_new = loss.value(cand)
        ratio = (L - L_new) / predicted if predicted > 0 else -np.inf
        if L_new < L and ratio > 0:
            return cand, L_new, ratio, lam, nu
        lam, nu = lam * nu, nu * 2
    return None


def _fit_lm(loss: MonteCarloLoss, theta0: np.ndarray, config: IdealWeightsConfig) -> _Start:
    """Projected Levenberg–Marquardt (see the module docstring) from ``theta0``.

    Stops when an accepted step decreases L̂ by at most ``tol`` relative, or moves θ
    by at most ``tol`` relative, or no damping up to 1e16 gives a decrease (stalled).
    """
    start = time.perf_counter()
    theta = _project(theta0, config.theta_bar)
    L, lam, nu = loss.value(theta), 1e-3, 2.0
    status, iterations = "max_iter", 0
    while iterations < config.max_iter:
        B, grad = loss.gauss_newton(theta)
        shift = _active_shift(theta, grad, config.theta_bar, config.active_tol)
        trial = _lm_trial(loss, theta, L, B, grad, shift, lam, nu, config.theta_bar)
        if trial is None:
            status = "stalled: no decrease up to the largest damping"
            break
        cand, L_new, ratio, lam, nu = trial
        iterations += 1
        lam, nu = lam * max(1 / 3, 1 - (2 * ratio - 1) ** 3), 2.0
        small_step = np.linalg.norm(cand - theta) <= config.tol * (np.linalg.norm(theta) + config.tol)
        small_decrease = L - L_new <= config.tol * L
        theta, L = cand, L_new
        if small_decrease or small_step:
            status = "converged: relative decrease" if small_decrease else "converged: relative step"
            break
    mu = _active_shift(theta, _vec(loss.gradient(theta)), config.theta_bar, config.active_tol) / 2
    return _Start(
        theta=theta,
        loss=L,
        status=status,
        success=status.startswith("converged"),
        iterations=iterations,
        multipliers=tuple(float(m) for m in mu),
        time_s=time.perf_counter() - start,
    )


# --------------------------------------------------------------------------- the fit
@dataclass(frozen=True)
class FitResult:
    """The best point found for eqs. ``theta-star-1``/``theta-star-2`` and the errors there.

    Attributes
    ----------
    theta : (p, N) array
        θ*, with ‖θ*_j‖ ≤ θ̄ for every node.
    loss, loss_fit, loss_reg : float
        L̂(θ*) = loss_fit + loss_reg: the Monte Carlo data fit (1/S) Σ‖F − Φ‖² and σ‖θ*‖².
    heldout_loss_fit : float
        The data fit on the held-out samples.
    node_norms : tuple of float
        ‖θ*_j‖ per node.
    constraint_active : tuple of bool
        ‖θ*_j‖ ≥ θ̄ (1 − active_tol).
    multipliers : tuple of float
        Multipliers of ‖θ_j‖² ≤ θ̄² (IPOPT's, or LM's KKT estimates).
    method, status, success, iterations : the solver of the best start and its outcome.
    starts : tuple of dict
        Per start: loss, status, iterations, time (s).
    best_start : int
    eps_sampled, eps_heldout : float
        Max over the training / held-out samples of ‖F − Φ(θ*)‖: LOWER estimates of sup.
    eps_upper : float or None
        Certified upper bound of sup ‖F − Φ(θ)‖ over the set for every θ ∈ 𝕗.
    eps_upper_reason : str
        How ``eps_upper`` was obtained, or why it is None.
    phi_bound : float or None
        The certified sup ‖Φ‖ used (:func:`output_bound`).
    n_samples, n_heldout : int
    config : IdealWeightsConfig
    time_s : float
        Wall time of the whole fit (s).
    """

    theta: np.ndarray
    loss: float
    loss_fit: float
    loss_reg: float
    heldout_loss_fit: float
    node_norms: tuple[float, ...]
    constraint_active: tuple[bool, ...]
    multipliers: tuple[float, ...]
    method: str
    status: str
    success: bool
    iterations: int
    starts: tuple[dict, ...]
    best_start: int
    eps_sampled: float
    eps_heldout: float
    eps_upper: float | None
    eps_upper_reason: str
    phi_bound: float | None
    n_samples: int
    n_heldout: int
    config: IdealWeightsConfig
    time_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary; the three ε fields are labelled with what they are."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if not f.name.startswith("eps_")}
        of = "sup over the set of ‖F − Φ(θ*)‖ (ensemble Euclidean norm)"
        out["eps_sampled"] = {"value": self.eps_sampled, "kind": LOWER_KIND, "of": of, "samples": "training"}
        out["eps_heldout"] = {"value": self.eps_heldout, "kind": LOWER_KIND, "of": of, "samples": "held-out"}
        out["eps_upper"] = {
            "value": self.eps_upper,
            "kind": UPPER_KIND,
            "of": "sup over the set of ‖F − Φ(θ)‖ for every θ with ‖θ_j‖ ≤ θ̄",
            "reason": self.eps_upper_reason,
        }
        out["config"] = asdict(self.config)
        return jsonable(out)


def _starts(net: Network, config: IdealWeightsConfig, theta0: ArrayLike | None) -> list[np.ndarray]:
    rng = np.random.default_rng(np.random.SeedSequence(config.seed).spawn(3)[2])
    draws = [_initial_theta(net, config, rng) for _ in range(config.n_starts)]
    if theta0 is not None:
        draws[0] = _project(as_float_array(theta0, "theta0", (net.n_params, net.n_nodes)), config.theta_bar)
    return draws


def _run_starts(
    loss: MonteCarloLoss, config: IdealWeightsConfig, starts: list[np.ndarray], method: str
) -> list[_Start]:
    if method == "lm":
        check_memory(
            8.0 * 3 * loss.n_total**2,
            "method",
            f"the Gauss–Newton matrix ({loss.n_total} x {loss.n_total})",
            hint="use method='ipopt-lbfgs'",
        )
        return [_fit_lm(loss, t0, config) for t0 in starts]
    if method == "ipopt":
        check_memory(
            8.0 * 4 * loss.n_total**2,
            "method",
            f"the exact Hessian ({format_bytes(8.0 * loss.n_total**2)} dense)",
            hint="use method='lm' or 'ipopt-lbfgs'",
        )
    solver = _ipopt_solver(loss, config, "exact" if method == "ipopt" else "limited-memory")
    return [_fit_ipopt(solver, loss, t0, config) for t0 in starts]


def fit_ideal_weights(
    net: Network,
    target: Target,
    config: IdealWeightsConfig | None = None,
    *,
    sampler: Sampler | None = None,
    samples: ArrayLike | None = None,
    heldout: ArrayLike | None = None,
    theta0: ArrayLike | None = None,
    **settings: Any,
) -> FitResult:
    """Minimise the Monte Carlo loss over ‖θ_j‖ ≤ θ̄ (eqs. ``first-loss``, ``theta-star-1``; ``theta-star-2``).

    Parameters
    ----------
    net : Network
        Φ1 or Φ2.
    target : callable
        κ (``d_in x N`` array) ↦ the ensemble target (``d_out x N``): F for Φ1, H for Φ2
        (:func:`per_node` builds it from a node function).
    config : IdealWeightsConfig, optional
        The settings; ``**settings`` (its field names: ``radius``, ``theta_bar``,
        ``sigma``, ``n_samples``, ``n_heldout``, ``seed``, …) build it or override it.
    sampler, samples, heldout
        Alternatives to the uniform ball sampler, see :func:`make_losses`.
    theta0 : (p, N) array, optional
        The first start (projected onto 𝕗) instead of a random draw.

    Returns
    -------
    FitResult
    """
    begin = time.perf_counter()
    config = _config(config, settings)
    train, held = make_losses(net, target, config, sampler=sampler, samples=samples, heldout=heldout)
    results = _run_starts(train, config, _starts(net, config, theta0), config.method)
    best = min(range(len(results)), key=lambda r: results[r].loss)
    sol = results[best]
    fit, reg = train.parts(sol.theta)
    norms = np.linalg.norm(sol.theta, axis=0)
    eps_upper, why = eps_upper_bound(net, config)
    return FitResult(
        theta=sol.theta,
        loss=fit + reg,
        loss_fit=fit,
        loss_reg=reg,
        heldout_loss_fit=held.parts(sol.theta)[0],
        node_norms=tuple(float(n) for n in norms),
        constraint_active=tuple(bool(n >= config.theta_bar * (1 - config.active_tol)) for n in norms),
        multipliers=sol.multipliers,
        method=config.method,
        status=sol.status,
        success=sol.success,
        iterations=sol.iterations,
        starts=tuple(
            {"loss": r.loss, "status": r.status, "iterations": r.iterations, "time_s": r.time_s} for r in results
        ),
        best_start=best,
        eps_sampled=float(np.max(train.error_norms(sol.theta))),
        eps_heldout=float(np.max(held.error_norms(sol.theta))),
        eps_upper=eps_upper,
        eps_upper_reason=why,
        phi_bound=output_bound(net, config.theta_bar, _set_radius(config))[0],
        n_samples=train.n_samples,
        n_heldout=held.n_samples,
        config=config,
        time_s=time.perf_counter() - begin,
    )


# --------------------------------------------------------------------------- convexity (ass:convex-loss)
def _lanczos(
    matvec: Callable[[np.ndarray], np.ndarray], n: int, steps: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, float]:
    """Extreme Ritz pairs of a symmetric operator: (θ_min, unit y_min, θ_max), full reorthogonalisation.

    Ritz values lie in the spectrum's hull: θ_min ≥ λ_min (an upper estimate of it) and
    θ_max ≤ λ_max; y_min's Rayleigh quotient is θ_min.
    """
    m = min(steps, n)
    Q = np.zeros((n, m))
    alpha: list[float] = []
    beta: list[float] = []
    q = rng.standard_normal(n)
    q /= np.linalg.norm(q)
    for j in range(m):
        Q[:, j] = q
        w = matvec(q)
        alpha.append(float(q @ w))
        for _ in range(2):
            w -= Q[:, : j + 1] @ (Q[:, : j + 1].T @ w)
        b = float(np.linalg.norm(w))
        if j == m - 1 or b <= 1e-12 * max(abs(a) for a in alpha) or b == 0:
            break
        beta.append(b)
        q = w / b
    k = len(alpha)
    T = np.diag(alpha) + np.diag(beta[: k - 1], 1) + np.diag(beta[: k - 1], -1)
    vals, vecs = np.linalg.eigh(T)
    y = Q[:, :k] @ vecs[:, 0]
    return float(vals[0]), y / np.linalg.norm(y), float(vals[-1])


def _extreme_curvature(
    loss: MonteCarloLoss, theta: np.ndarray, curvature: CurvatureConfig
) -> tuple[float, np.ndarray, float, str]:
    """(λ_min or its Lanczos upper estimate, unit eigenvector (p, N), λ_max estimate, method)."""
    p, N = loss.net.n_params, loss.net.n_nodes
    if loss.n_total <= curvature.dense_max_params:
        vals, vecs = np.linalg.eigh(loss.hessian(theta))
        return float(vals[0]), vecs[:, 0].reshape(p, N, order="F"), float(vals[-1]), "dense exact Hessian (eigh)"

    def matvec(v: np.ndarray) -> np.ndarray:
        return _vec(loss.hvp(theta, v.reshape(p, N, order="F")))

    rng = np.random.default_rng(curvature.seed)
    lo, y, hi = _lanczos(matvec, loss.n_total, curvature.lanczos_steps, rng)
    method = f"Lanczos, {curvature.lanczos_steps} exact Hessian-vector products, full reorthogonalisation"
    return lo, y.reshape(p, N, order="F"), hi, method


def _second_difference(loss: MonteCarloLoss, theta: np.ndarray, v: np.ndarray) -> float:
    """(L̂(θ + hv) − 2L̂(θ) + L̂(θ − hv)) / h², an AD-free estimate of vᵀ∇²L̂ v."""
    h = 1e-4 * max(1.0, float(np.linalg.norm(theta)))
    return (loss.value(theta + h * v) - 2 * loss.value(theta) + loss.value(theta - h * v)) / h**2


def convex_loss_check(
    net: Network,
    target: Target,
    theta: ArrayLike,
    config: IdealWeightsConfig | None = None,
    *,
    curvature: CurvatureConfig | None = None,
    sampler: Sampler | None = None,
    samples: ArrayLike | None = None,
    heldout: ArrayLike | None = None,
    **settings: Any,
) -> Check:
    """Assumption ``ass:convex-loss`` tested at θ: the spectrum of the Monte Carlo loss Hessian ∇²L̂(θ).

    ``violated`` when the smallest eigenvalue is clearly negative (below
    −rel_tol·max|λ|) and the held-out samples confirm the negative curvature along its
    eigenvector v (mean of vᵀ∇²(‖F − Φ‖² + σ‖θ‖²)v + z·SE < 0): a convex function has
    a positive semi-definite Hessian at every point of a convex set with interior.
    Otherwise ``inconclusive``: positive curvature at one point cannot show convexity
    on 𝕗, so this test never returns ``holds``. ``theta`` must lie in 𝕗 (normally θ*
    from :func:`fit_ideal_weights` with the same ``config``, which regenerates its samples).

    The evidence holds ``sigma_local``: the σ above which the sampled Hessian at this θ
    (θ held fixed) is positive definite, σ > −λ_min(∇²fit)/2 — a local figure only.

    Parameters
    ----------
    net, target, config, sampler, samples, heldout, **settings
        As for :func:`fit_ideal_weights` (the same seed gives the same samples).
    theta : (p, N) array
        The point of 𝕗 to test.
    curvature : CurvatureConfig, optional
        Dense Hessian or Lanczos, tolerances, held-out z-score.

    Returns
    -------
    Check
        Named ``"ass:convex-loss"``; the evidence holds λ_min, λ_max, the Rayleigh
        quotient of the eigenvector, the method and ``sigma_local``.
    """
    config = _config(config, settings)
    curvature = CurvatureConfig() if curvature is None else curvature
    if not isinstance(curvature, CurvatureConfig):
        raise ValueError(f"curvature: expected a CurvatureConfig, got {type(curvature).__name__}")
    if not isinstance(net, Network):
        raise ValueError(f"net: expected a lbgnn_sym Network, got {type(net).__name__}")
    theta = _in_search_space(net, theta, config.theta_bar)
    train, held = make_losses(net, target, config, sampler=sampler, samples=samples, heldout=heldout)
    lo, v, hi, method = _extreme_curvature(train, theta, curvature)
    rayleigh = float(np.sum(v * train.hvp(theta, v)))
    scale = max(abs(lo), abs(hi), 2 * config.sigma, 1e-300)
    lam_fit = lo - 2 * config.sigma
    evidence = {
        "lambda_min": lo,
        "lambda_max": hi,
        "rayleigh_quotient": rayleigh,
        "method": method,
        "n_weights": train.n_total,
        "sigma": config.sigma,
        "sigma_local": {
            "value": max(0.0, -lam_fit / 2),
            "kind": "local: the sampled Hessian at this θ (held fixed) is positive definite for σ above it; "
            "not a σ that makes the loss convex on 𝕗",
            "lambda_min_fit": lam_fit,
        },
    }
    if rayleigh >= -curvature.rel_tol * scale:
        note = "" if method.startswith("dense") else "; the Lanczos value is an upper estimate of λ_min"
        reason = f"{CONVEXITY_REASON} (λ_min ≈ {lo:.6g}{note})"
        return Check("ass:convex-loss", Verdict.INCONCLUSIVE, evidence, reason=reason)
    return _negative_curvature(train, held, theta, v, config, curvature, evidence)


def _negative_curvature(
    train: MonteCarloLoss,
    held: MonteCarloLoss,
    theta: np.ndarray,
    v: np.ndarray,
    config: IdealWeightsConfig,
    curvature: CurvatureConfig,
    evidence: dict[str, Any],
) -> Check:
    """The verdict when the training Hessian has a clearly negative eigenvalue: confirm it on held-out samples."""
    q = held.sample_curvatures(theta, v)
    mean = float(np.mean(q))
    se = float(np.std(q, ddof=1) / math.sqrt(q.size)) if q.size > 1 else math.inf
    evidence = {**evidence, "heldout_curvature_mean": mean, "heldout_curvature_se": se, "z_score": curvature.z_score}
    lam = evidence["lambda_min"]
    if not mean + curvature.z_score * se < 0:
        reason = (
            f"the sampled Hessian at θ has the eigenvalue {lam:.6g} < 0, but the held-out curvature along its "
            f"eigenvector, {mean:.6g} ± {curvature.z_score:g}·{se:.3g}, does not confirm it for the loss integral"
        )
        return Check("ass:convex-loss", Verdict.INCONCLUSIVE, evidence, reason=reason)
    counterexample = {
        "theta": theta,
        "direction": v,
        "eigenvalue": lam,
        "eigenvector_norm": float(np.linalg.norm(v)),
        "direction_node_norms": np.linalg.norm(v, axis=0),
        "rayleigh_quotient": evidence["rayleigh_quotient"],
        "second_difference": _second_difference(train, theta, v),
        "heldout_curvature_mean": mean,
        "config": asdict(config),
        "replay": "convex_loss_check(net, target, theta, IdealWeightsConfig(**config))",
    }
    reason = (
        f"∇²L̂(θ) has the eigenvalue {lam:.6g} < 0 (held-out curvature along its eigenvector "
        f"{mean:.6g}, standard error {se:.3g}): L̂ is not convex near θ ∈ 𝕗"
    )
    return Check("ass:convex-loss", Verdict.VIOLATED, evidence, reason=reason, counterexample=counterexample)


# --------------------------------------------------------------------------- hidden-unit symmetry
def swap_units(net: Network, theta: ArrayLike, layer: int, u: int, v: int) -> np.ndarray:
    """Pθ: hidden units u and v of hidden layer ``layer`` exchanged at every node, ``(p, N)``.

    Columns u, v of W_j^(ℓ), rows u, v of W_j^(ℓ+1) and, for the GAT, entries u, v of
    both halves of a_j^(ℓ) are exchanged (the same exchange at every node, since the
    message passing adds unit u of one node to unit u of its neighbours). Then
    Φ(κ, Pθ) = Φ(κ, θ) for every κ and ‖(Pθ)_j‖ = ‖θ_j‖: P maps 𝕗 onto itself and
    leaves the loss of eq. ``first-loss`` unchanged.
    """
    theta = net.check_theta(theta)
    if net.depth == 0:
        raise ValueError("layer: the network has no hidden layer (hidden=()), so there are no units to swap")
    layer = check_int(layer, "layer", minimum=0, maximum=net.depth - 1)
    width = net.hidden[layer]
    u = check_int(u, "u", minimum=0, maximum=width - 1)
    v = check_int(v, "v", minimum=0, maximum=width - 1)
    out = theta.copy()
    for b in net.blocks:
        if b.kind == "W" and b.layer in (layer, layer + 1):
            W = theta[b.start : b.stop].reshape(*b.shape, net.n_nodes, order="F")
            Wp = W.copy()
            if b.layer == layer:
                Wp[:, [u, v]] = W[:, [v, u]]
            else:
                Wp[[u, v], :] = W[[v, u], :]
            out[b.start : b.stop] = Wp.reshape(b.size, net.n_nodes, order="F")
        elif b.kind == "a" and b.layer == layer:
            a = theta[b.start : b.stop]
            for off in (0, width):
                out[b.start + off + u], out[b.start + off + v] = a[off + v].copy(), a[off + u].copy()
    return out


def _unit_pairs(net: Network, theta: np.ndarray, max_pairs: int) -> list[tuple[float, int, int, int]]:
    """(‖θ − Pθ‖, layer, u, v) for pairs of hidden units, the most different first, at most ``max_pairs``."""
    pairs = []
    for layer, width in enumerate(net.hidden):
        for u in range(width):
            for v in range(u + 1, width):
                pairs.append((float(np.linalg.norm(theta - swap_units(net, theta, layer, u, v))), layer, u, v))
    pairs.sort(key=lambda t: -t[0])
    return pairs[:max_pairs]


def symmetry_convexity_check(
    net: Network,
    target: Target,
    theta: ArrayLike,
    config: IdealWeightsConfig | None = None,
    *,
    max_pairs: int = 64,
    z_score: float = 4.0,
    sampler: Sampler | None = None,
    samples: ArrayLike | None = None,
    heldout: ArrayLike | None = None,
    **settings: Any,
) -> Check:
    """Assumption ``ass:convex-loss`` tested on the segments from θ to its unit swaps Pθ (Jensen's inequality).

    L(Pθ) = L(θ) exactly and (θ + Pθ)/2 ∈ 𝕗, so a convex L has L((θ + Pθ)/2) ≤ L(θ).
    ``violated`` when the Monte Carlo gap L̂(mid) − L̂(θ) is positive beyond rounding
    and the held-out samples confirm it for the integral (mean − z·SE of the per-sample
    gap > 0). The pairs tried are the ``max_pairs`` most different ones (‖θ − Pθ‖).
    A θ that no swap changes, or no positive gap, is ``inconclusive``. The symmetry
    alone never gives ``violated``: with it, convexity can still hold, degenerately
    (all hidden units of the minimiser zero, Φ(θ*) constant; module docstring).

    Parameters
    ----------
    net, target, config, sampler, samples, heldout, **settings
        As for :func:`fit_ideal_weights`.
    theta : (p, N) array
        A point of 𝕗, normally the θ* found (under strict convexity the minimiser is
        unique, so it has no two different units of a layer; a θ with two different
        units gives a segment θ → Pθ to test, and only a positive gap on it refutes
        convexity).
    max_pairs : int
        Number of unit pairs (over all hidden layers) whose segments are tested.
    z_score : float
        Held-out confirmation threshold.

    Returns
    -------
    Check
        Named ``"ass:convex-loss (unit symmetry)"``; a violation carries θ, Pθ and the gaps.
    """
    config = _config(config, settings)
    check_int(max_pairs, "max_pairs", minimum=1)
    z_score = check_nonnegative(z_score, "z_score", maximum=1e3)
    if not isinstance(net, Network):
        raise ValueError(f"net: expected a lbgnn_sym Network, got {type(net).__name__}")
    theta = _in_search_space(net, theta, config.theta_bar)
    pairs = [t for t in _unit_pairs(net, theta, max_pairs) if t[0] > 0]
    if not pairs:
        reason = "no swap of two hidden units changes θ (all units of each layer are equal), so no segment to test"
        return Check("ass:convex-loss (unit symmetry)", Verdict.INCONCLUSIVE, {"n_pairs": 0}, reason=reason)
    train, held = make_losses(net, target, config, sampler=sampler, samples=samples, heldout=heldout)
    base = train.value(theta)
    gaps = []
    for dist, layer, u, v in pairs:
        swapped = swap_units(net, theta, layer, u, v)
        gap = train.value(0.5 * (theta + swapped)) - max(base, train.value(swapped))  # L̂(Pθ) = L̂(θ) up to rounding
        gaps.append((gap, layer, u, v, dist))
    gap, layer, u, v, dist = max(gaps)
    return _symmetry_verdict(net, train, held, theta, (layer, u, v), gap, dist, len(pairs), z_score, config)


def _in_search_space(net: Network, theta: ArrayLike, theta_bar: float) -> np.ndarray:
    theta = net.check_theta(theta)
    norms = np.linalg.norm(theta, axis=0)
    if np.max(norms) > theta_bar:
        j = int(np.argmax(norms))
        raise ValueError(f"theta: node {j} has ‖θ_j‖ = {norms[j]:.9g} > θ̄ = {theta_bar:g}, outside 𝕗")
    return theta


def _symmetry_verdict(
    net: Network,
    train: MonteCarloLoss,
    held: MonteCarloLoss,
    theta: np.ndarray,
    pair: tuple[int, int, int],
    gap: float,
    dist: float,
    n_pairs: int,
    z_score: float,
    config: IdealWeightsConfig,
) -> Check:
    layer, u, v = pair
    swapped = swap_units(net, theta, layer, u, v)
    mid = 0.5 * (theta + swapped)
    reg = config.sigma * (np.sum(mid**2) - 0.5 * (np.sum(theta**2) + np.sum(swapped**2)))
    err = [np.sum(held.residuals(t) ** 2, axis=(1, 2)) for t in (mid, theta, swapped)]
    d = err[0] - 0.5 * (err[1] + err[2]) + reg  # per held-out sample: its term of L(mid) − L(θ)
    mean, se = float(np.mean(d)), float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.inf
    margin = 1e-12 * (1 + abs(train.value(theta)))
    evidence = {
        "pair": {"layer": layer, "u": u, "v": v},
        "swap_distance": dist,
        "n_pairs": n_pairs,
        "jensen_gap": gap,
        "margin": margin,
        "heldout_gap_mean": mean,
        "heldout_gap_se": se,
        "z_score": z_score,
    }
    name = "ass:convex-loss (unit symmetry)"
    if gap <= margin:
        reason = f"L̂((θ + Pθ)/2) ≤ L̂(θ) on all {n_pairs} swaps tried (largest gap {gap:.3g}): no violation found"
        return Check(name, Verdict.INCONCLUSIVE, evidence, reason=reason)
    if not mean - z_score * se > 0:
        reason = (
            f"L̂((θ + Pθ)/2) − L̂(θ) = {gap:.6g} > 0 on the training samples, but the held-out gap "
            f"{mean:.6g} ± {z_score:g}·{se:.3g} does not confirm it for the loss integral"
        )
        return Check(name, Verdict.INCONCLUSIVE, evidence, reason=reason)
    counterexample = {"theta": theta, "swapped": swapped, "midpoint_gap": gap, "config": asdict(config), **evidence}
    reason = (
        f"L((θ + Pθ)/2) exceeds L(θ) = L(Pθ) (gap {gap:.6g}; held-out {mean:.6g}, standard error {se:.3g}) "
        f"for the swap of units {u}, {v} of hidden layer {layer}: Jensen's inequality fails on this segment, "
        "so the loss is not convex on 𝕗 (the unit symmetry alone would not refute convexity: it lets the "
        "assumption hold only degenerately, with every hidden unit of the minimiser zero and Φ(θ*) constant)"
    )
    return Check(name, Verdict.VIOLATED, evidence, reason=reason, counterexample=counterexample)
