"""Analytic (norm-product) upper bounds of sup‖∇²_{θ_z}φ_i‖ and sup‖∇_{θ_z}φ_i‖.

For every node m and layer ℓ the recursion of Tables I/II (eqs.
``deep-gnn-architecture``, ``deep-gat-architecture``, ``attention-coeff``) is run on
*bounds* instead of values: ``v`` ≥ ‖features of φ_m^(ℓ)‖, and per pair of weight
blocks (b, c) of θ_z (W^(0) … W^(k), a^(0) … a^(k−1)) ``j[b]`` ≥ ‖∂φ_m^(ℓ)/∂θ_{z,b}‖ and
``h[b, c]`` ≥ ‖∂²φ_m^(ℓ)/∂θ_{z,b}∂θ_{z,c}‖, in the Frobenius norm or (``norm="spec"``)
the operator norm of the (bi)linear map. The rules (eqs. ``rule-matmul``,
``rule-sigma``, ``rule-sum``, ``rule-attention`` of ``docs/remainder-bounds.md``)
are the product and chain rules with the triangle inequality, ‖W‖₂ ≤ ‖W‖_F ≤ t,
|σ'| ≤ σ̄', |σ''| ≤ σ̄'', and for the softmax aggregate its covariance form:
∂(Σ_n β_n φ_n) = Σ_n β_n ∂φ_n + Cov_β(φ, ∂c), whose norms are bounded from the softmax's
structure (eq. ``rule-softmax``, :mod:`~verification.remainder_bounds.attention`: the own
attention half and the bias row cancel, Var_β φ ≤ ½ Σ_n ‖φ_n‖² and ≤ (M − 1)/(2M)·diam²).

The weight set enters through the block radii t_b ≥ ‖θ_{z,b}‖: for ``ball="layer"``
every t_b = θ̄; for ``ball="node"`` (‖θ_z‖ ≤ θ̄, eq. ``proj``) the bound is maximised
over the split Σ_b t_b² ≤ θ̄² by branch and bound on boxes of t (the bound is
non-decreasing in every t_b, so a box's upper corner bounds it). Other nodes'
blocks get t = θ̄. The input set is ‖κ‖ ≤ r (ensemble ball) or a box |κ| ≤ K.

Everything is certified up to floating point, handled by the factor of
:meth:`~verification.remainder_bounds.algebra.Numeric.safety`; NaN or overflow
makes the result ``inconclusive``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from lbgnn_sym.intervals import up
from lbgnn_sym.networks import Network

from .algebra import Numeric, Poly
from .attention import softmax_aggregate
from .results import QUANTITIES, RhoPolynomial, UpperBounds
from .setting import check_ball

__all__ = [
    "ActivationBounds",
    "KNOWN_ACTIVATIONS",
    "activation_bounds",
    "QUANTITIES",
    "propagate",
    "ball_inputs",
    "analytic_bounds",
    "analytic_polynomial",
    "split_cover",
]


@dataclass(frozen=True)
class ActivationBounds:
    """Certified bounds of an activation on ℝ: |σ| ≤ sup, |σ'| ≤ d1, |σ''| ≤ d2, |σ(0)| ≤ at_zero."""

    name: str
    sup: float
    d1: float
    d2: float
    at_zero: float

    def __post_init__(self):
        for key in ("sup", "d1", "d2", "at_zero"):
            value = getattr(self, key)
            if not (isinstance(value, float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{key}: expected a finite float >= 0, got {value!r}")


#: activations whose derivative bounds are known in closed form: tanh' = 1 − tanh² ≤ 1,
#: |tanh''| = 2|y|(1 − y²) ≤ 4/(3√3) at y = 1/√3 (rounded up)
KNOWN_ACTIVATIONS = {
    "tanh": ActivationBounds("tanh", 1.0, 1.0, float(up(up(4.0 / (3.0 * math.sqrt(3.0))))), 0.0),
}


def activation_bounds(net: Network, given: ActivationBounds | None = None) -> ActivationBounds | None:
    """The bounds of ``net.activation``: ``given`` if passed, else KNOWN_ACTIVATIONS' (None if unknown).

    An activation is known by its function, not its name: only ``casadi.tanh`` itself gets tanh's
    bounds (a custom function named "tanh" could exceed them).
    """
    if given is not None:
        if not isinstance(given, ActivationBounds):
            raise ValueError(f"activation: expected ActivationBounds, got {type(given).__name__}")
        return given
    return KNOWN_ACTIVATIONS["tanh"] if net.activation.fn is ca.tanh else None


@dataclass
class _Tri:
    """Bounds of one vector-valued node quantity: feature norm v, constant part, Jacobian and Hessian blocks."""

    v: np.ndarray
    ones: float
    j: np.ndarray
    h: np.ndarray
    #: bounds that the next matmul multiplies by t instead of j, h (the softmax aggregate's, rule-softmax-matmul)
    wj: np.ndarray | None = None
    wh: np.ndarray | None = None


def _per_norm(fro: float, spec: float, ndim: int) -> np.ndarray:
    """The pair (Frobenius constant, operator-norm constant) shaped to broadcast over an array of ndim axes."""
    return np.array([fro, spec]).reshape((2,) + (1,) * (ndim - 1))


def _matmul(A: Numeric, y: _Tri, t, d: int, block: int | None) -> _Tri:
    """x = Wᵀ ȳ with ‖W‖_F ≤ t, d outputs (eq. ``rule-matmul``); ``block`` is W's index in θ_z if W ∈ θ_z.

    The Frobenius Jacobian uses ‖WᵀJ‖_F ≤ min(‖W‖₂‖J‖_F, ‖W‖_F‖J‖₂) ≤ t·min(j_F, j₂).
    """
    yn = A.hyp([y.v, A.const(y.ones)])
    j, h = A.scale(y.j if y.wj is None else y.wj, t), A.scale(y.h if y.wh is None else y.wh, t)
    j = np.stack([A.min_of(j[0], j[1]), j[1]])  # ‖WᵀJ‖_F ≤ min(‖W‖₂‖J‖_F, ‖W‖_F‖J‖₂)
    if block is not None:
        c = math.sqrt(d)
        j, h = j.copy(), h.copy()
        target = j[:, block]
        j[:, block] = A.add(target, np.broadcast_to(yn, target.shape[1:])[None] * _per_norm(c, 1.0, target.ndim))
        cross = y.j * _per_norm(c, 1.0, y.j.ndim)
        h[:, block] = A.add(h[:, block], cross)
        h[:, :, block] = A.add(h[:, :, block], cross)
    return _Tri(A.scale(yn, t), 0.0, j, h)


def _sigma(A: Numeric, x: _Tri, d: int, act: ActivationBounds) -> _Tri:
    """y = σ(x) element-wise, d outputs (eq. ``rule-sigma``).

    The σ'' term per norm: operator norm σ̄''·j₂[b]·j₂[c]; Frobenius
    σ̄''·(Σ_k ‖J_k^b‖²‖J_k^c‖²)^{1/2} ≤ σ̄''·min(j_F[b] j_F[c], j₂[b] j_F[c], j_F[b] j₂[c])
    (a row norm ‖J_k‖ is at most the operator norm).
    """
    v = A.cap(A.add(A.scale(x.v, act.d1), A.const(math.sqrt(d) * act.at_zero)), math.sqrt(d) * act.sup)
    jf, js = x.j[0], x.j[1]
    ff, ss = A.mul(jf[:, None], jf[None, :]), A.mul(js[:, None], js[None, :])
    sf, fs = A.mul(js[:, None], jf[None, :]), A.mul(jf[:, None], js[None, :])
    second = np.stack([A.min_of(ff, sf, fs), ss])
    h = A.add(A.scale(x.h, act.d1), A.scale(second, act.d2))
    return _Tri(v, 1.0, A.scale(x.j, act.d1), h)


def _attention(A: Numeric, net: Network, prev: list[_Tri], m: int, layer: int, ctx: dict) -> _Tri:
    """z_m = Σ_n β_{m,n} φ̄_n (eq. ``rule-softmax``): β = softmax(a_2ᵀW_topᵀφ_n), bounded by
    :func:`~verification.remainder_bounds.attention.softmax_aggregate` (the own half a_1 and the bias row cancel)."""
    members = net.members[m]
    tw, bw = _own(ctx, m, layer)
    ta, ba = _own(ctx, m, net.depth + 1 + layer)
    parts = [prev[n] for n in members]
    diam = ctx["diam0"][m] if layer == 0 else A.scale(A.max([p.v for p in parts]), 2.0)
    sumsq = ctx["ssq0"][m] if layer == 0 and ctx["ssq0"] is not None else None
    own = (bw, ba) if bw is not None else None
    values = ([p.v for p in parts], [p.j for p in parts], [p.h for p in parts])
    v, j, h, wj, wh = softmax_aggregate(A, *values, diam, (tw, ta), own, net.hidden[layer], sumsq)
    return _Tri(v, 1.0, j, h, wj, wh)


def _aggregate(A: Numeric, net: Network, prev: list[_Tri], m: int, layer: int, ctx: dict) -> _Tri:
    """z_m^(ℓ): the sum over N̄_m (GNN, eq. ``rule-sum``), the attention aggregate (GAT), φ̄_m itself (DNN)."""
    if net.uses_attention:
        return _attention(A, net, prev, m, layer, ctx)
    members = net.members[m] if net.uses_message_passing else (m,)
    v, j, h = prev[members[0]].v, prev[members[0]].j, prev[members[0]].h
    for n in members[1:]:
        v, j, h = A.add(v, prev[n].v), A.add(j, prev[n].j), A.add(h, prev[n].h)
    if layer == 0:
        v = ctx["agg0"][m]
    return _Tri(v, float(len(members)) * prev[members[0]].ones, j, h)


def _own(ctx: dict, m: int, b: int) -> tuple:
    """(radius t, derivative block index or None) of block b of node m's weights."""
    offset = ctx["offsets"].get(m)
    if offset is None:
        return ctx["theta_bar"], None
    return ctx["tz"][b], offset + b


def propagate(A: Numeric, net: Network, i: int, z, act: ActivationBounds, tz, theta_bar, inputs) -> dict:
    """Bounds of the four QUANTITIES (‖∇²_{θ_z}φ_i‖, ‖∇_{θ_z}φ_i‖; Frobenius and operator norm).

    ``z`` is one node, or a sequence of nodes whose weights are differentiated
    jointly (the derivative blocks are node-major: block b of the k-th node of
    ``z`` has index k·nb + b, nb = ``len(net.blocks)``). ``tz`` (nb, ...) are the
    block radii of every differentiated node; ``inputs`` = (v0, agg0, diam0, ssq0) from
    :func:`ball_inputs` / :func:`_box_inputs` (``ssq0`` may be left out). The Frobenius and operator-norm bounds are
    carried together (axis 0 of every j, h: index 0 Frobenius, 1 operator norm) since the
    σ'' rule uses both. Shapes broadcast between the cells of ``tz`` and the radii; with
    :class:`Poly` the results are polynomial coefficient arrays.
    """
    v0, agg0, diam0, *ssq0 = inputs
    nodes = (int(z),) if np.ndim(z) == 0 else tuple(int(m) for m in z)
    nb = len(net.blocks)
    offsets = {m: k * nb for k, m in enumerate(nodes)}
    n_blocks = nb * len(nodes)
    shape = np.broadcast_shapes(np.shape(tz[0]), *(np.shape(v)[: np.ndim(v) - A.poly] for v in v0))
    ctx = {"offsets": offsets, "tz": tz, "theta_bar": theta_bar, "agg0": agg0, "diam0": diam0}
    ctx["ssq0"] = ssq0[0] if ssq0 else None
    zeros_j, zeros_h = (2, n_blocks, *shape), (2, n_blocks, n_blocks, *shape)
    prev = [_Tri(v0[n], 1.0, A.zeros(zeros_j), A.zeros(zeros_h)) for n in range(net.n_nodes)]
    for layer in range(net.depth):
        d = net.hidden[layer]
        cur = []
        for m in range(net.n_nodes):
            zagg = _aggregate(A, net, prev, m, layer, ctx)
            t, block = _own(ctx, m, layer)
            cur.append(_sigma(A, _matmul(A, zagg, t, d, block), d, act))
        prev = cur
    t, block = _own(ctx, i, net.depth)
    out = _matmul(A, prev[i], t, net.d_out, block)
    safety = A.safety()
    return {
        "hessian_fro": A.hyp(out.h[0].reshape((n_blocks * n_blocks, *out.h.shape[3:]))) * safety,
        "hessian_spec": A.block_norm(out.h[1]) * safety,
        "gradient_fro": A.hyp(out.j[0]) * safety,
        "gradient_spec": A.hyp(out.j[1]) * safety,
    }


def ball_inputs(A: Numeric, net: Network, r) -> tuple:
    """The ``inputs`` of :func:`propagate` when every node's input lies in the ball ‖κ‖ ≤ r.

    ``r``: a number or a polynomial of ``A``. Per-node bounds: ‖κ_n‖ ≤ r,
    ‖Σ_{n∈N̄_m} κ_n‖ ≤ √|N̄_m| r, ‖κ_n − κ_n'‖ ≤ √2 r, (Σ_{n∈N̄_m} ‖κ_n‖²)^{1/2} ≤ r.
    """
    sizes = [len(net.members[m]) if net.uses_message_passing else 1 for m in range(net.n_nodes)]
    v0 = [r] * net.n_nodes
    agg0 = [A.scale(r, math.sqrt(s)) for s in sizes]
    diam0 = [A.scale(r, math.sqrt(2.0) if s > 1 else 0.0) for s in sizes]
    return v0, agg0, diam0, [r] * net.n_nodes


def _box_inputs(A: Numeric, net: Network, box: np.ndarray) -> tuple:
    """Per-node bounds for |κ_{a,n}| ≤ K_{a,n}: ‖K_n‖, ‖Σ_{n∈N̄_m} K_n‖, max_{n≠n'} ‖K_n + K_n'‖, ‖K_{N̄_m}‖_F."""
    v0 = [A.const(np.linalg.norm(box[:, n])) for n in range(net.n_nodes)]
    agg0, diam0, ssq0 = [], [], []
    for m in range(net.n_nodes):
        members = net.members[m] if net.uses_message_passing else (m,)
        agg0.append(A.const(np.linalg.norm(box[:, list(members)].sum(axis=1))))
        pairs = [np.linalg.norm(box[:, a] + box[:, b]) for a in members for b in members if a != b]
        diam0.append(A.const(max(pairs, default=0.0)))
        ssq0.append(A.const(np.linalg.norm(box[:, list(members)])))
    return v0, agg0, diam0, ssq0


# --------------------------------------------------------------------------- the split of θ̄ between blocks
def _upper_corners(lo: np.ndarray, hi: np.ndarray, theta_bar: float) -> np.ndarray:
    """Largest t_b in each box [lo, hi] (rows) that the ball Σ t² ≤ θ̄² allows, rounded up."""
    sq = lo * lo
    rest = np.sum(sq, axis=1, keepdims=True) - sq
    room = np.sqrt(np.maximum(theta_bar * theta_bar - rest * (1 - 1e-12), 0.0)) * (1 + 1e-12)
    return np.minimum(hi, up(room))


def split_cover(evaluate, nb: int, theta_bar: float, tol: float = 0.01, max_cells: int = 8192, max_rounds: int = 400):
    """Branch and bound over the block radii t ∈ [0, θ̄]^nb with Σ t² ≤ θ̄² (``ball="node"``).

    ``evaluate(t)`` maps radii ``(nb, n_cells, 1)`` to bounds ``(n_cells, n_r)`` and is
    non-decreasing in every t_b. Boxes whose upper-corner value exceeds the best
    lower-corner value (a feasible t) by more than ``tol`` are bisected along their
    widest side, until none is or the budget is spent.

    Returns
    -------
    upper : array (n_r,)
        max over the cover of the upper-corner values: ≥ evaluate(t) for every feasible t.
    lower : array (n_r,)
        best lower-corner value (attained by the bound function at a feasible t).
    corners : array (n_cells, nb)
        upper corners of the final cover.
    """
    lo, hi = np.zeros((1, nb)), np.full((1, nb), float(theta_bar))
    upper = evaluate(_upper_corners(lo, hi, theta_bar).T[..., None])
    lower = evaluate(lo.T[..., None])
    for _ in range(max_rounds):
        best = np.max(lower, axis=0)
        need = np.any(upper > best * (1 + tol), axis=1)
        if not np.any(need) or len(lo) + int(need.sum()) > max_cells:
            break
        rows = np.flatnonzero(need)
        dim = np.argmax(hi[rows] - lo[rows], axis=1)
        mid = 0.5 * (lo[rows, dim] + hi[rows, dim])
        lo_a, hi_a, lo_b, hi_b = lo[rows].copy(), hi[rows].copy(), lo[rows].copy(), hi[rows].copy()
        hi_a[np.arange(rows.size), dim], lo_b[np.arange(rows.size), dim] = mid, mid
        kid_lo, kid_hi = np.concatenate([lo_a, lo_b]), np.concatenate([hi_a, hi_b])
        keep = np.sum(kid_lo * kid_lo, axis=1) <= theta_bar * theta_bar * (1 + 1e-12)
        kid_lo, kid_hi = kid_lo[keep], kid_hi[keep]
        kid_up = evaluate(_upper_corners(kid_lo, kid_hi, theta_bar).T[..., None])
        kid_low = evaluate(kid_lo.T[..., None])
        lo, hi = np.concatenate([lo[~need], kid_lo]), np.concatenate([hi[~need], kid_hi])
        upper, lower = np.concatenate([upper[~need], kid_up]), np.concatenate([lower[~need], kid_low])
    return np.max(upper, axis=0), np.max(lower, axis=0), _upper_corners(lo, hi, theta_bar)


def _layer_ball_radii(net: Network, theta_bar: float) -> np.ndarray:
    """Block radii (n_blocks, 1, 1) of the layer ball: every t_b = θ̄."""
    return np.full((len(net.blocks), 1, 1), float(theta_bar))


def analytic_bounds(
    net: Network,
    i: int,
    z: int,
    theta_bar: float,
    ball: str,
    radii=None,
    kappa_box: np.ndarray | None = None,
    activation: ActivationBounds | None = None,
    tol: float = 0.01,
    max_cells: int = 8192,
) -> UpperBounds:
    """Certified upper bounds of the four QUANTITIES over the weight set and the input set.

    Parameters
    ----------
    net : Network
    i, z : int
        Output node and perturbed node (∇_{θ_z}φ_i).
    theta_bar : float
        θ̄ of the projection set (eq. ``proj``).
    ball : "node" | "layer"
        ‖θ_j‖ ≤ θ̄ for every node j, or ‖W_j^(ℓ)‖_F, ‖a_j^(ℓ)‖ ≤ θ̄ per block.
    radii : array (n_r,), optional
        Input radii r (‖κ‖_F ≤ r, the ``d_in x N`` ensemble input); or
    kappa_box : array (d_in, N), optional
        Per-component bounds |κ_{a,n}| ≤ K_{a,n} (then ``radii`` is ignored; one region).
    activation : ActivationBounds, optional
        Overrides the registry (for an activation the toolkit does not know).
    tol, max_cells : float, int
        Relative gap at which the split branch and bound stops, and its budget of boxes (``ball="node"``).

    Returns
    -------
    UpperBounds
        ``method="analytic"``, ``status`` ("upper_bound" or "inconclusive"), ``reason``,
        per quantity an array over the regions, ``split_lower`` (the bound function's best
        value at a feasible split: how much the split search left open) and ``cover`` (``ball="node"``).

    Raises
    ------
    ValueError
        If ``ball`` is not "node" or "layer".
    """
    check_ball(ball)
    act = activation_bounds(net, activation)
    n_reg = 1 if kappa_box is not None else len(np.atleast_1d(radii))
    if act is None:
        return _inconclusive(
            f"no derivative bounds known for activation {net.activation.name!r} "
            "(pass ActivationBounds with certified sup|σ|, sup|σ'|, sup|σ''|)",
            n_reg,
        )
    A = Numeric()
    inputs = (
        _box_inputs(A, net, np.abs(kappa_box))
        if kappa_box is not None
        else ball_inputs(A, net, np.asarray(radii, float))
    )

    def evaluate(tz, q="hessian_fro"):
        with np.errstate(over="ignore", invalid="ignore"):  # overflow → inf/NaN → inconclusive below
            res = propagate(A, net, i, z, act, tz, theta_bar, inputs)
        return {k: v.reshape(tz.shape[1], -1) for k, v in res.items()} if q is None else res[q].reshape(tz.shape[1], -1)

    values: dict = {}
    split_lower: dict = {}
    cover = None
    if ball == "layer":
        for q, v in evaluate(_layer_ball_radii(net, theta_bar), None).items():
            values[q] = split_lower[q] = v[0]
    else:
        # the split is refined for sup‖∇²φ‖_F; its cover bounds every quantity (each is monotone in t)
        values["hessian_fro"], split_lower["hessian_fro"], cover = split_cover(
            evaluate, len(net.blocks), theta_bar, tol, max_cells
        )
        at_corners = evaluate(cover.T[..., None], None)
        for q in QUANTITIES[1:]:
            values[q] = np.max(at_corners[q], axis=0)
    if not all(np.all(np.isfinite(values[q])) for q in QUANTITIES):
        return _inconclusive("NaN or overflow in the analytic bound", n_reg)
    return UpperBounds(
        "analytic",
        "upper_bound",
        "",
        values["hessian_fro"],
        values["hessian_spec"],
        values["gradient_fro"],
        values["gradient_spec"],
        split_lower=split_lower,
        cover=cover,
    )


def _inconclusive(reason: str, n: int) -> UpperBounds:
    return UpperBounds.unavailable("analytic", "inconclusive", reason, n)


def analytic_polynomial(
    net: Network,
    i: int,
    z: int,
    theta_bar: float,
    ball: str,
    quantity: str = "hessian_fro",
    activation: ActivationBounds | None = None,
    corners: np.ndarray | None = None,
    max_cells: int = 4096,
) -> RhoPolynomial:
    """ρ(r) = Σ_j c_j r^j ≥ the analytic bound of ``quantity`` for every r ≥ 0 (‖κ‖ ≤ r).

    The recursion runs in the :class:`~verification.remainder_bounds.algebra.Poly`
    arithmetic; for ``ball="node"`` the coefficients are maxima over the upper
    corners of a cover of the split set {t ≥ 0, ‖t‖ ≤ θ̄} (each coefficient is
    non-decreasing in every t_b): ``corners`` (n_cells, nb), the cover that
    :func:`analytic_bounds` refined (its ``<quantity>_cover``), or else a uniform grid
    of at most ``max_cells`` boxes.

    Returns
    -------
    RhoPolynomial
        ``coefficients`` (c_0 … c_D, trailing zeros removed), ``degree`` D,
        ``status`` and ``reason``.

    Raises
    ------
    ValueError
        If ``ball`` is not "node" or "layer", or ``quantity`` not one of QUANTITIES.
    """
    check_ball(ball)
    act = activation_bounds(net, activation)
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity: expected one of {QUANTITIES}, got {quantity!r}")
    if act is None:
        return RhoPolynomial("inconclusive", f"no derivative bounds for {net.activation.name!r}")
    A = Poly()
    nb = len(net.blocks)
    if ball == "layer":
        tz = np.full((nb, 1), float(theta_bar))
    elif corners is not None:
        tz = np.asarray(corners, dtype=float).T
    else:
        grid = max(2, int(max_cells ** (1.0 / nb)))
        steps = np.arange(grid) * (theta_bar / grid)
        lo = np.stack(np.meshgrid(*[steps] * nb, indexing="ij"), axis=-1).reshape(-1, nb)
        lo = lo[np.sum(lo * lo, axis=1) <= theta_bar * theta_bar * (1 + 1e-12)]
        tz = _upper_corners(lo, np.minimum(lo + theta_bar / grid, theta_bar), theta_bar).T
    with np.errstate(over="ignore", invalid="ignore"):  # overflow → inf/NaN → inconclusive below
        coef = propagate(A, net, i, z, act, tz, theta_bar, ball_inputs(A, net, A.monomial(1)))[quantity]
    coef = np.max(coef.reshape(-1, coef.shape[-1]), axis=0)
    if not np.all(np.isfinite(coef)):
        return RhoPolynomial("inconclusive", "NaN or overflow in the polynomial bound")
    nz = np.flatnonzero(coef > 0)
    deg = int(nz[-1]) if nz.size else 0
    return RhoPolynomial("upper_bound", "", tuple(coef[: deg + 1].tolist()), deg)
