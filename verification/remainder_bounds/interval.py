"""Interval upper bounds of sup‖∇²_{θ_z}φ_i‖ and sup‖∇_{θ_z}φ_i‖ by branch and bound on boxes.

The exact Hessian and Jacobian (CasADi AD, SX) of φ_i with respect to θ_z are
evaluated in outward-rounded interval arithmetic
(:class:`lbgnn_sym.intervals.IntervalFunction`) over boxes of the variables φ_i
depends on (κ_m, m ∈ N̄_i^k, and θ_j, j ∈ N̄_i^{k−1}). The start box encloses the
input set (‖κ‖ ≤ r or |κ| ≤ K) and the weight set (every |θ_{j,c}| ≤ θ̄); boxes that
miss the sets (the smallest norm over the box exceeds the radius) are dropped, the
box with the largest bound is bisected along its widest coordinate, a batch at a
time (eq. ``bnb`` of ``docs/remainder-bounds.md``). At every stage the maximum over
the remaining boxes is an upper bound: the boxes cover the feasible set.

The GAT is evaluated in the softmax form β_{m,n} = 1 / Σ_{n'} exp(c_{m,n'} − c_{m,n}):
the same function as the network's exp(c − max c)/Σ exp(c − max c), without the
max (whose derivative, a ratio of comparisons, has no useful enclosure). A box
whose enclosure has a NaN (an overflowing exp, a division by an interval holding
0) is bisected first; if one remains at the end the result is ``inconclusive``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from lbgnn_sym.intervals import IntervalError, IntervalFunction, frobenius_upper, perron_upper
from lbgnn_sym.networks import GAT, Network
from lbgnn_sym.validation import check_int

from .results import QUANTITIES, UpperBounds
from .setting import check_ball

__all__ = ["IntervalSettings", "SoftmaxGAT", "interval_problem", "interval_bounds"]


@dataclass(frozen=True)
class IntervalSettings:
    """Budget of :func:`interval_bounds` (frozen; validated).

    max_boxes : boxes evaluated in all (per region); batch : boxes bisected per round;
    max_variables, max_instructions : above these the method is not run (``not_applicable``).
    """

    max_boxes: int = 4000
    batch: int = 64
    max_variables: int = 64
    max_instructions: int = 200_000

    def __post_init__(self):
        check_int(self.max_boxes, "max_boxes", minimum=1)
        check_int(self.batch, "batch", minimum=1)
        check_int(self.max_variables, "max_variables", minimum=1)
        check_int(self.max_instructions, "max_instructions", minimum=1)


class SoftmaxGAT(GAT):
    """The GAT with β_{m,n} = 1/Σ_{n'} exp(c_{m,n'} − c_{m,n}) (the same function, no max shift)."""

    def attention(self, layer: int, i: int, prev: list, W, a):
        members = self.members[i]
        d = W.shape[1]
        own = ca.mtimes(a[:d].T, ca.mtimes(W.T, prev[i]))
        c = [own + ca.mtimes(a[d:].T, ca.mtimes(W.T, prev[m])) for m in members]
        beta = [1 / sum((ca.exp(cm - cr) for cm in c), ca.SX(0)) for cr in c]
        return members, ca.vertcat(*beta)


@dataclass
class _Problem:
    fn: IntervalFunction
    kappa_index: list[tuple[int, int]]  # (row, node) of each κ variable
    theta_index: list[tuple[int, int]]  # (row, node) of each θ variable
    p: int
    d_out: int


def interval_problem(net: Network, i: int, z: int) -> _Problem:
    """The SX Function x ↦ [dense ∇²_{θ_z}φ_{i,o} for every o; ∇_{θ_z}φ_i] over the variables φ_i depends on."""
    if net.uses_attention:
        net = SoftmaxGAT(net.adjacency, net.d_in, net.d_out, net.hidden, net.activation)
    kappa = ca.SX.zeros(net.d_in, net.n_nodes)
    theta = ca.SX.zeros(net.n_params, net.n_nodes)
    kvars, tvars, kidx, tidx = [], [], [], []
    for m in net.input_neighbourhood(i):
        s = ca.SX.sym(f"kappa_{m}", net.d_in)
        kappa[:, m] = s
        kvars.append(s)
        kidx += [(a, m) for a in range(net.d_in)]
    for j in net.weight_neighbourhood(i):
        s = ca.SX.sym(f"theta_{j}", net.n_params)
        theta[:, j] = s
        tvars.append(s)
        tidx += [(c, j) for c in range(net.n_params)]
    phi = net.expression(kappa, theta)[:, i]
    tz = tvars[net.weight_neighbourhood(i).index(z)] if z in net.weight_neighbourhood(i) else None
    if tz is None:
        hess, jac = ca.SX.zeros(net.d_out * net.n_params, net.n_params), ca.SX.zeros(net.d_out, net.n_params)
    else:
        hess = ca.vertcat(*[ca.densify(ca.hessian(phi[o], tz)[0]) for o in range(net.d_out)])
        jac = ca.densify(ca.jacobian(phi, tz))
    x = ca.vertcat(*kvars, *tvars)
    fn = ca.Function("hess_jac", [x], [ca.densify(hess), jac])
    return _Problem(IntervalFunction(fn), kidx, tidx, net.n_params, net.d_out)


def _groups(net: Network, prob: _Problem, theta_bar: float, ball: str, radius: float | None):
    """(variable indices, radius²) of every norm constraint: the κ ball and the weight balls."""
    nk = len(prob.kappa_index)
    out = []
    if radius is not None:
        out.append((np.arange(nk), radius * radius))
    nodes = sorted({j for _, j in prob.theta_index})
    for q in range(len(nodes)):
        base = nk + q * net.n_params
        slices = [(0, net.n_params)] if ball == "node" else [(b.start, b.stop) for b in net.blocks]
        out += [(base + np.arange(s, e), theta_bar * theta_bar) for s, e in slices]
    return out


def _feasible(lo: np.ndarray, hi: np.ndarray, groups) -> np.ndarray:
    """False for boxes (rows) that certainly miss a constraint: min over the box of ‖x_g‖² > radius²."""
    gap = np.maximum(0.0, np.maximum(lo, -hi))
    ok = np.ones(lo.shape[0], dtype=bool)
    for idx, rad2 in groups:
        ok &= np.sum(gap[:, idx] ** 2, axis=1) * (1 - 1e-12) <= rad2
    return ok


def _box_bounds(prob: _Problem, lo: np.ndarray, hi: np.ndarray, spectral: bool) -> dict:
    """Upper bounds of the four QUANTITIES on every box (rows of lo, hi); NaN where no enclosure."""
    with np.errstate(over="ignore", invalid="ignore"):  # overflow → inf/NaN → inconclusive
        return _box_bounds_raw(prob, lo, hi, spectral)


def _box_bounds_raw(prob: _Problem, lo: np.ndarray, hi: np.ndarray, spectral: bool) -> dict:
    (hlo, hhi), (jlo, jhi) = prob.fn([lo.T], [hi.T])
    out = {"hessian_fro": frobenius_upper(hlo, hhi, axis=0), "gradient_fro": frobenius_upper(jlo, jhi, axis=0)}
    if spectral:
        p, d = prob.p, prob.d_out
        # dense (d p) x p, column-major nonzeros: entry [c (d p) + o p + r] is row o p + r, column c
        mag = np.fmax(np.abs(hlo), np.abs(hhi)).reshape(p, d, p, -1).transpose(3, 1, 2, 0)  # (B, o, r, c)
        rho = perron_upper(np.maximum(mag, np.swapaxes(mag, -1, -2)))  # (B, d)
        out["hessian_spec"] = np.sqrt(np.sum(rho * rho, axis=1)) * (1 + 4 * np.finfo(float).eps * (d + 2))
        out["gradient_spec"] = out["gradient_fro"]
    return out


def _start_box(net: Network, prob: _Problem, theta_bar: float, radius: float | None, kappa_box):
    half = [float(kappa_box[a, m]) if kappa_box is not None else float(radius or 0.0) for a, m in prob.kappa_index]
    lo_k = -np.abs(np.array(half, dtype=float))
    lo = np.concatenate([lo_k, np.full(len(prob.theta_index), -float(theta_bar))])
    return lo[None, :], -lo[None, :]


def interval_bounds(
    net: Network,
    i: int,
    z: int,
    theta_bar: float,
    ball: str,
    radii=None,
    kappa_box: np.ndarray | None = None,
    settings: IntervalSettings = IntervalSettings(),
    spectral: bool = True,
) -> UpperBounds:
    """Interval branch-and-bound upper bounds of the QUANTITIES, per input radius (or for one box).

    Parameters are those of :func:`~verification.remainder_bounds.analytic.analytic_bounds`;
    ``settings`` is the budget.

    Returns
    -------
    UpperBounds
        ``method="interval"``, ``status``: "upper_bound", "inconclusive" (a NaN enclosure
        remained) or "not_applicable" (too many variables or instructions, or an instruction
        without an interval rule), ``reason``, per quantity an array over the regions, and
        ``n_boxes`` (boxes evaluated) and ``n_live`` (boxes in the final cover) per region.

    Raises
    ------
    ValueError
        If ``ball`` is not "node" or "layer".
    """
    check_ball(ball)
    regions = [None] if kappa_box is not None else [float(r) for r in np.atleast_1d(radii)]
    nan = np.full(len(regions), np.nan)
    n_var = net.d_in * len(net.input_neighbourhood(i)) + net.n_params * len(net.weight_neighbourhood(i))
    if n_var > settings.max_variables:
        return _not_run(f"{n_var} variables > max_variables = {settings.max_variables}", nan)
    try:
        prob = interval_problem(net, i, z)
    except IntervalError as exc:
        return _not_run(str(exc), nan)
    if prob.fn.n_instructions > settings.max_instructions:
        return _not_run(f"{prob.fn.n_instructions} instructions > max_instructions", nan)
    values = {q: nan.copy() for q in QUANTITIES}
    n_boxes, n_live = [], []
    status, reason = "upper_bound", ""
    for k, radius in enumerate(regions):
        res = _branch_and_bound(net, prob, theta_bar, ball, radius, kappa_box, settings, spectral)
        for q in QUANTITIES:
            values[q][k] = res.get(q, np.nan)
        n_boxes.append(res["n_boxes"])
        n_live.append(res["n_live"])
        if res["nan"]:
            status, reason = "inconclusive", "a NaN or infinite enclosure remained after the budget"
    if status != "upper_bound":
        values = {q: nan.copy() for q in QUANTITIES}
    return UpperBounds(
        "interval",
        status,
        reason,
        values["hessian_fro"],
        values["hessian_spec"],
        values["gradient_fro"],
        values["gradient_spec"],
        n_boxes=tuple(n_boxes),
        n_live=tuple(n_live),
    )


def _not_run(reason: str, nan: np.ndarray) -> UpperBounds:
    return UpperBounds.unavailable("interval", "not_applicable", reason, len(nan))


def _branch_and_bound(net, prob, theta_bar, ball, radius, kappa_box, settings, spectral) -> dict:
    """Best-first bisection (eq. ``bnb``) for one input region; the maximum over the live boxes bounds the supremum."""
    groups = _groups(net, prob, theta_bar, ball, radius)
    lo, hi = _start_box(net, prob, theta_bar, radius, kappa_box)
    vals = _box_bounds(prob, lo, hi, spectral)
    n_boxes = 1
    scale = hi[0] - lo[0]
    scale[scale == 0] = 1.0
    while n_boxes < settings.max_boxes:
        key = np.where(np.isnan(vals["hessian_fro"]), np.inf, vals["hessian_fro"])
        take = np.argsort(-key)[: min(settings.batch, (settings.max_boxes - n_boxes + 1) // 2, len(key))]
        if take.size == 0:
            break
        dim = np.argmax((hi[take] - lo[take]) / scale, axis=1)
        rows = np.arange(take.size)
        mid = 0.5 * (lo[take, dim] + hi[take, dim])
        lo_a, hi_a, lo_b, hi_b = lo[take].copy(), hi[take].copy(), lo[take].copy(), hi[take].copy()
        hi_a[rows, dim], lo_b[rows, dim] = mid, mid
        kid_lo, kid_hi = np.concatenate([lo_a, lo_b]), np.concatenate([hi_a, hi_b])
        ok = _feasible(kid_lo, kid_hi, groups)
        kid_lo, kid_hi = kid_lo[ok], kid_hi[ok]
        keep = np.ones(len(lo), dtype=bool)
        keep[take] = False
        kid_vals = _box_bounds(prob, kid_lo, kid_hi, spectral) if len(kid_lo) else {q: np.zeros(0) for q in vals}
        lo, hi = np.concatenate([lo[keep], kid_lo]), np.concatenate([hi[keep], kid_hi])
        vals = {q: np.concatenate([vals[q][keep], kid_vals[q]]) for q in vals}
        n_boxes += 2 * take.size
    has_nan = bool(any(np.any(~np.isfinite(v)) for v in vals.values()))  # NaN, or an overflow to ±inf
    res = {q: float(np.max(v)) if v.size else 0.0 for q, v in vals.items()}
    return {**res, "n_boxes": n_boxes, "n_live": int(len(lo)), "nan": has_nan}
