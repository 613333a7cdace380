"""The bracket [attained value, certified upper bound] of sup‖∇²_{θ_z}φ_i‖ per input radius, and ρ(r).

For each r (‖κ‖ ≤ r, the ``d_in x N`` ensemble input; weights in the projection set
𝕗 of eq. ``proj``, per node or per block):

* the attained value: :func:`verification.remainder.maximise_norms` (random draws,
  continuation from the previous radius, the GAT attention family, IPOPT for small
  p) — a value at a feasible maximiser, so a LOWER bound of the supremum;
* the certified upper bounds of :mod:`~verification.remainder_bounds.analytic` and
  :mod:`~verification.remainder_bounds.interval`, each labelled ``upper_bound`` with
  its method; the smaller sound one is reported;
* the ratio upper / lower (how much the bracket leaves open);
* ρ(r) = Σ_j c_j r^j, an explicit polynomial ≥ the analytic bound for every r ≥ 0
  (eq. ``poly-rules``), with its degree against the lemma's (2 for the GNN,
  Lemma ``lagrange-remainder-gnn``; 2k for the GAT, Lemma ``lagrange-remainder-gat``).

ρ bounds ‖T_{y,z}‖ ≤ ½ ρ(‖κ‖)‖θ̃_z‖² (eq. ``lagrange-bound-here`` with the mean-value
form), the quantity of the condition λ3 > λ4 + ρ(·) of Theorem ``stability-result``
on the domain of eq. ``compact-domain``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import ClassVar

import numpy as np

from lbgnn_sym.networks import Network
from lbgnn_sym.validation import check_int, check_positive
from lbgnn_sym.verdict import Check, Verdict, combine, jsonable

from .analytic import analytic_bounds, analytic_polynomial
from .interval import IntervalSettings, interval_bounds
from .results import QUANTITIES, RhoPolynomial, UpperBounds
from .setting import MAX_SCALE, SQUARED_REASON, NetworkSetting, check_ball
from .softmax_points import two_pole_points

__all__ = [
    "BracketConfig",
    "BracketResult",
    "compute_bracket",
    "lower_values",
    "scaled_family_points",
    "aligned_points",
    "upper_bracket_configs",
    "upper_bracket_checks",
    "upper_bracket_section",
]


@dataclass(frozen=True)
class BracketConfig(NetworkSetting):
    """Settings of :func:`compute_bracket` (frozen; validated on construction).

    The network, weight set and nodes are those of :class:`~.setting.NetworkSetting`
    (validated there; arch "gnn", "gat" or "dnn").
    radii : the input radii r (‖κ‖ ≤ r), increasing, in (0, MAX_SCALE].
    n_samples, n_starts, ipopt_max_iter : budget of the attained values (per radius).
    interval : run the interval method; max_boxes its budget per radius.
    split_tol, split_cells : relative gap and box budget of the analytic split search.
    seed : every random draw derives from it.
    """

    TASK: ClassVar[str] = "the upper bracket"

    radii: tuple[float, ...] = (0.1, 1.0, 10.0, 100.0)
    n_samples: int = 24
    n_starts: int = 3
    ipopt_max_iter: int = 150
    interval: bool = True
    max_boxes: int = 2000
    split_tol: float = 0.01
    split_cells: int = 8192
    seed: int = 0

    def __post_init__(self):
        super().__post_init__()
        try:
            radii = tuple(check_positive(r, "radii", maximum=MAX_SCALE, why=SQUARED_REASON) for r in self.radii)
        except TypeError as exc:
            raise ValueError(f"radii: expected a sequence of positive numbers, got {self.radii!r}") from exc
        if not radii or list(radii) != sorted(set(radii)):
            raise ValueError(f"radii: expected increasing distinct radii, got {self.radii!r}")
        object.__setattr__(self, "radii", radii)
        check_int(self.n_samples, "n_samples", minimum=1)
        check_int(self.n_starts, "n_starts", minimum=0)
        check_int(self.ipopt_max_iter, "ipopt_max_iter", minimum=1)
        check_int(self.max_boxes, "max_boxes", minimum=1)
        check_positive(self.split_tol, "split_tol", maximum=1.0)
        check_int(self.split_cells, "split_cells", minimum=1)
        check_int(self.seed, "seed", minimum=0)

    def claimed_degree(self) -> int | None:
        """The lemma's degree of ρ: 2 (GNN), 2k (GAT); None for the DNN (no lemma)."""
        if self.arch == "dnn":
            return None
        return 2 if self.arch == "gnn" else 2 * len(self.hidden)


def _spectral_at(net: Network, i: int, z: int, kappa: np.ndarray, theta: np.ndarray) -> tuple[float, float]:
    """(max_o ‖∇²_{θ_z}φ_{i,o}‖₂, ‖∇_{θ_z}φ_i‖₂) at one point: attained values of the operator norms."""
    H = net.hessian(kappa, theta, i, z)
    J = net.jacobian(kappa, theta, i, z)
    return float(max(np.linalg.norm(H[o], 2) for o in range(net.d_out))), float(np.linalg.norm(J, 2))


#: scalings (of W^(0), of a^(0)) applied to the attention family: large W^(0) with small a^(0) keeps the
#: softmax unsaturated while ∂c/∂a grows with ‖W^(0)‖ (the family itself has both at 1)
FAMILY_SCALINGS = ((1.0, 1.0), (10.0, 0.1), (30.0, 0.03), (10.0, 0.01), (3.0, 0.3))


def scaled_family_points(net: Network, r: float, theta_bar: float, ball: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The GAT attention family (:func:`verification.remainder.attention_family_point`) with W^(0) and a^(0)
    scaled by FAMILY_SCALINGS, each point projected into the weight set; empty for a network without attention."""
    from verification.remainder import attention_family_point, project_to_ball

    base = attention_family_point(net, r, theta_bar, ball)
    if base is None:
        return []
    kappa, theta = base
    w0 = next(b for b in net.blocks if b.kind == "W" and b.layer == 0)
    a0 = next(b for b in net.blocks if b.kind == "a" and b.layer == 0)
    points = []
    for sw, sa in FAMILY_SCALINGS:
        th = theta.copy()
        th[w0.start : w0.stop] *= sw
        th[a0.start : a0.stop] *= sa
        points.append((kappa, project_to_ball(net, th, theta_bar, ball)))
    return points


def lower_values(net: Network, config: BracketConfig) -> list[dict]:
    """Attained values of the four QUANTITIES at every radius, with their maximisers.

    :func:`verification.remainder.maximise_norms` on ‖κ‖ = r (the sphere lies in the
    ball), warm-started from the previous radius's maximisers (``rescale_point``), the GAT
    attention family scaled (:func:`scaled_family_points`), the rank-one points of
    :func:`aligned_points` and the GAT's two-pole points
    (:func:`~verification.remainder_bounds.softmax_points.two_pole_points`); the spectral values
    are those at the Frobenius maximisers.
    Each value is attained at a feasible point: a lower bound of the supremum.
    """
    from verification.remainder import NormEvaluator, ipopt_solvers, maximise_norms, rescale_point

    i, z = config.node_i, config.z
    evaluator = NormEvaluator(net, i, z)
    solvers = (
        ipopt_solvers(net, evaluator, config.ball, config.ipopt_max_iter)
        if (evaluator.symbolic and config.n_starts > 0)
        else None
    )
    rows: list[dict] = []
    for li, r in enumerate(config.radii):
        extra = []
        if rows:
            prev = rows[-1]
            for kind in ("hessian", "gradient"):
                arg = prev["argmax"][kind]
                if arg is not None:
                    extra.append(rescale_point(net, arg["kappa"], arg["theta"], r / prev["r"]))
        extra += scaled_family_points(net, r, config.theta_bar, config.ball)
        extra += aligned_points(net, i, r, config.theta_bar, config.ball)
        extra += two_pole_points(net, i, z, r, config.theta_bar, config.ball)
        rng = np.random.default_rng([config.seed, 7, li])
        res = maximise_norms(net, evaluator, r, config, rng, solvers, extra)
        row: dict = {"r": r, "argmax": {}, "method": {}}
        for kind in ("hessian", "gradient"):
            row[f"{kind}_fro"] = res[kind]["sup_lower_estimate"]
            row["argmax"][kind] = res[kind].get("argmax")
            row["method"][kind] = res[kind]["method"]
        for kind, idx in (("hessian", 0), ("gradient", 1)):
            arg = row["argmax"][kind]
            row[f"{kind}_spec"] = _spectral_at(net, i, z, arg["kappa"], arg["theta"])[idx] if arg else float("nan")
        rows.append(row)
    return rows


@dataclass
class BracketResult:
    """Outcome of :func:`compute_bracket`: per radius the attained and certified values, ρ, checks.

    ``bounds`` maps each method run ("analytic", "interval") to its :class:`UpperBounds`;
    ``rho`` is the certified polynomial. :attr:`methods` and :attr:`polynomial` are their
    JSON records (as in :meth:`to_dict`).
    """

    config: BracketConfig
    rows: list[dict]
    bounds: dict[str, UpperBounds]
    rho: RhoPolynomial
    checks: list[Check]
    timings: dict = field(default_factory=dict)

    @property
    def verdict(self) -> Verdict:
        return combine(self.checks)

    @property
    def methods(self) -> dict[str, dict]:
        """Per method, the JSON record of its bounds (:meth:`UpperBounds.to_dict`)."""
        return {m: b.to_dict() for m, b in self.bounds.items()}

    @property
    def polynomial(self) -> dict:
        """The JSON record of ρ (:meth:`RhoPolynomial.to_dict`) with the lemma's ``claimed_degree``."""
        return {**self.rho.to_dict(), "claimed_degree": self.config.claimed_degree()}

    def to_dict(self) -> dict:
        rows = []
        for row in self.rows:
            out = {k: v for k, v in row.items() if k != "argmax"}
            out["argmax"] = {
                k: ({"kappa": a["kappa"], "theta": a["theta"]} if a is not None else None)
                for k, a in row["argmax"].items()
            }
            rows.append(out)
        return jsonable(
            {
                "config": asdict(self.config),
                "verdict": self.verdict,
                "rows": rows,
                "methods": self.methods,
                "polynomial": self.polynomial,
                "checks": [c.to_dict() for c in self.checks],
                "timings_s": self.timings,
            }
        )

    def summary(self) -> str:
        c = self.config
        lines = [
            f"Upper bracket of sup‖∇²_θz φ_i‖ ({c.arch.upper()} N={c.n_nodes} {c.graph}, d_in={c.d_in}, "
            f"hidden={c.hidden}, d_out={c.d_out}, θ̄={c.theta_bar:g} ({c.ball} ball), ‖κ‖ ≤ r, i={c.node_i}, z={c.z})",
            f"{'r':>9} {'attained ≤':>12} {'sup‖∇²φ‖_F':^5} {'≤ upper':>12} {'method':>9} {'ratio':>9} "
            f"{'ρ(r)':>11} | {'‖∇²φ‖₂: att.':>13} {'upper':>11} | {'‖∇φ‖_F: att.':>13} {'upper':>11}",
        ]
        for row in self.rows:
            lines.append(
                f"{row['r']:>9.4g} {row['lower']['hessian_fro']:>12.5g} {'':5} {row['upper']['hessian_fro']:>12.5g} "
                f"{row['upper_method']['hessian_fro']:>9} {row['ratio']['hessian_fro']:>9.3g} {row['rho']:>11.5g} | "
                f"{row['lower']['hessian_spec']:>13.5g} {row['upper']['hessian_spec']:>11.5g} | "
                f"{row['lower']['gradient_fro']:>13.5g} {row['upper']['gradient_fro']:>11.5g}"
            )
        rho = self.rho
        if rho.coefficients:
            terms = " + ".join(f"{cf:.4g}·r^{j}" for j, cf in enumerate(rho.coefficients))
            lines.append(f"certified ρ(r) = {terms} (degree {rho.degree}; lemma: {self.config.claimed_degree()})")
        for m, b in self.bounds.items():
            if not b.certified:
                lines.append(f"  {m}: {b.status} ({b.reason})")
        lines.append("(attained values are lower bounds of the suprema; upper bounds are certified)")
        for chk in self.checks:
            lines.append(f"  [{chk.verdict.value:>12}] {chk.name}: {chk.reason}")
        return "\n".join(lines)


def _best(bounds: dict[str, UpperBounds], quantity: str, k: int) -> tuple[float, str]:
    """The smallest sound upper bound of ``quantity`` at region k and its method (NaN if none)."""
    best, name = float("nan"), "none"
    for m, b in bounds.items():
        if b.certified:
            v = float(b.value(quantity)[k])
            if np.isfinite(v) and not (v >= best):
                best, name = v, m
    return best, name


def compute_bracket(
    config: BracketConfig = BracketConfig(), *, lower: bool = True, attained: list[dict] | None = None
) -> BracketResult:
    """Attained values, certified upper bounds, their ratio and ρ(r) at every radius of ``config``.

    ``lower=False`` skips the attained values (the bounds alone; the soundness check is then inconclusive).
    ``attained`` gives them instead (one dict per radius with the four QUANTITIES, as an earlier run's
    ``rows[k]["lower"]``; their maximisers are then not known).
    """
    if not isinstance(config, BracketConfig):
        raise ValueError(f"config: expected a BracketConfig, got {type(config).__name__}")
    net = config.network()
    i, z, timings = config.node_i, config.z, {}
    t0 = time.perf_counter()
    bounds = {
        "analytic": analytic_bounds(
            net, i, z, config.theta_bar, config.ball, config.radii, tol=config.split_tol, max_cells=config.split_cells
        )
    }
    timings["analytic"] = time.perf_counter() - t0
    if config.interval:
        t0 = time.perf_counter()
        settings = IntervalSettings(max_boxes=config.max_boxes)
        bounds["interval"] = interval_bounds(net, i, z, config.theta_bar, config.ball, config.radii, settings=settings)
        timings["interval"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rho = analytic_polynomial(net, i, z, config.theta_bar, config.ball, "hessian_fro", corners=bounds["analytic"].cover)
    timings["polynomial"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    lows: list[dict | None]
    if attained is not None:
        if len(attained) != len(config.radii):
            raise ValueError(f"attained: expected {len(config.radii)} radii, got {len(attained)}")
        lows = [
            {
                **{q: float(a[q]) for q in QUANTITIES},
                "argmax": {"hessian": None, "gradient": None},
                "method": {"hessian": "given", "gradient": "given"},
            }
            for a in attained
        ]
    else:
        lows = list(lower_values(net, config)) if lower else [None] * len(config.radii)
    lower = lower or attained is not None
    timings["lower"] = time.perf_counter() - t0
    rows = [_row(config, bounds, rho, lows[k], k) for k in range(len(config.radii))]
    checks = [_soundness_check(config, rows, lower), _degree_check(config, rho)]
    return BracketResult(config, rows, bounds, rho, checks, timings)


def _row(config: BracketConfig, bounds: dict[str, UpperBounds], rho: RhoPolynomial, low: dict | None, k: int) -> dict:
    r = config.radii[k]
    row: dict = {"r": r, "lower": {}, "upper": {}, "upper_method": {}, "ratio": {}}
    for q in QUANTITIES:
        row["upper"][q], row["upper_method"][q] = _best(bounds, q, k)
        row["lower"][q] = float(low[q]) if low is not None else float("nan")
        row["ratio"][q] = row["upper"][q] / row["lower"][q] if row["lower"][q] > 0 else float("nan")
    row["rho"] = rho(r) * (1 + 1e-12) if rho.coefficients else float("nan")
    if np.isfinite(row["rho"]) and not (row["rho"] >= row["upper"]["hessian_fro"]):
        row["upper"]["hessian_fro"], row["upper_method"]["hessian_fro"] = row["rho"], "ρ(r)"
        row["ratio"]["hessian_fro"] = (
            row["rho"] / row["lower"]["hessian_fro"] if row["lower"]["hessian_fro"] > 0 else float("nan")
        )
    row["argmax"] = low["argmax"] if low is not None else {"hessian": None, "gradient": None}
    row["lower_method"] = low["method"] if low is not None else {}
    return row


def _soundness_check(config: BracketConfig, rows: list[dict], lower: bool) -> Check:
    """``remainder-upper-bound``: every certified bound is ≥ the value attained at a feasible point."""
    name = f"remainder-upper-bound ({config.arch}, k={len(config.hidden)}): certified ≥ attained"
    ev = {
        "radii": [r["r"] for r in rows],
        "upper": [r["upper"] for r in rows],
        "upper_method": [r["upper_method"] for r in rows],
        "lower": [r["lower"] for r in rows],
        "ratio": [r["ratio"] for r in rows],
        "rho": [r["rho"] for r in rows],
    }
    uppers = [r["upper"][q] for r in rows for q in QUANTITIES]
    if not all(np.isfinite(uppers)):
        return Check(
            name, Verdict.INCONCLUSIVE, ev, reason="no sound finite upper bound for some radius (NaN/overflow)"
        )
    if not lower:
        return Check(name, Verdict.INCONCLUSIVE, ev, reason="attained values not computed; nothing to compare")
    bad = [
        (r, q)
        for r in rows
        for q in QUANTITIES
        if np.isfinite(r["lower"][q]) and r["lower"][q] > r["upper"][q] * (1 + 1e-9)
    ]
    bad += [(r, "rho") for r in rows if np.isfinite(r["rho"]) and r["lower"]["hessian_fro"] > r["rho"] * (1 + 1e-9)]
    if bad:
        r, q = bad[0]
        arg = r["argmax"]["hessian" if q in ("hessian_fro", "hessian_spec", "rho") else "gradient"]
        return Check(
            name,
            Verdict.VIOLATED,
            ev,
            reason=f"attained {q} exceeds its certified upper bound at r = {r['r']:g}: the bound is wrong",
            counterexample={"r": r["r"], "quantity": q, "lower": r["lower"], "upper": r["upper"], "argmax": arg},
        )
    worst = max(r["ratio"]["hessian_fro"] for r in rows)
    return Check(
        name,
        Verdict.HOLDS,
        ev,
        reason=(
            f"attained ≤ certified for all 4 norms at {len(rows)} radii; sup‖∇²φ‖_F bracket ratio up to {worst:.3g} "
            "(the true supremum lies in the bracket)"
        ),
    )


def _degree_check(config: BracketConfig, rho: RhoPolynomial) -> Check:
    """The certified ρ's degree against the lemma's: ``holds`` certifies the lemma's degree for this network."""
    name = f"remainder-upper-bound ({config.arch}, k={len(config.hidden)}): degree of the certified ρ"
    claimed = config.claimed_degree()
    poly = {**rho.to_dict(), "claimed_degree": claimed}
    ev = {k: poly[k] for k in ("coefficients", "degree", "claimed_degree", "status", "reason")}
    if rho.status != "upper_bound":
        return Check(name, Verdict.INCONCLUSIVE, ev, reason=f"no polynomial bound: {rho.reason}")
    if claimed is None:
        return Check(name, Verdict.HOLDS, ev, reason=f"certified ρ of degree {rho.degree} (no lemma for the DNN)")
    if rho.degree is not None and rho.degree <= claimed:
        return Check(
            name,
            Verdict.HOLDS,
            ev,
            reason=(
                f"sup‖∇²φ‖_F ≤ ρ(‖κ‖) with ρ of degree {rho.degree} ≤ claimed {claimed}, "
                "certified for every ‖κ‖ ≥ 0 on this network and weight set"
            ),
        )
    return Check(
        name,
        Verdict.INCONCLUSIVE,
        ev,
        reason=(
            f"the certified ρ has degree {rho.degree} > claimed {claimed}: an upper bound of higher degree neither "
            "proves nor refutes the claim (the attained-degree check of lbgnn remainder decides refutations)"
        ),
    )


# --------------------------------------------------------------------------- audit
def upper_bracket_configs(quick: bool) -> list[BracketConfig]:
    """The audit's settings: GNN k=2, GAT k=2, GAT k=1 on the complete graph (N=3, d_in=2, width 3, θ̄=5)."""
    base = BracketConfig(radii=(0.1, 1.0, 10.0, 100.0))
    if quick:
        base = replace(
            base,
            radii=(1.0, 10.0, 100.0),
            n_samples=8,
            n_starts=1,
            ipopt_max_iter=60,
            max_boxes=400,
            split_tol=0.05,
            split_cells=1024,
        )
    return [replace(base, arch="gnn"), replace(base, arch="gat"), replace(base, arch="gat", hidden=(3,))]


def upper_bracket_section(quick: bool = False) -> tuple[list[Check], str]:
    """The checks and the printed text of the audit's upper-bracket section (see :func:`upper_bracket_configs`)."""
    checks, parts = [], []
    for config in upper_bracket_configs(quick):
        res = compute_bracket(config)
        checks += res.checks
        parts.append(res.summary())
    return checks, "\n\n".join(parts)


def upper_bracket_checks(quick: bool = False) -> list[Check]:
    """The checks of :func:`upper_bracket_section` alone."""
    return upper_bracket_section(quick)[0]


#: σ'' of tanh is extreme at tanh x = 1/√3: x = atanh(1/√3)
_X_SIGMA2 = float(np.arctanh(1 / np.sqrt(3)))


def aligned_points(net: Network, i: int, r: float, theta_bar: float, ball: str, n_split: int = 5) -> list:
    """Rank-one points where the norm products of the analytic bound are nearly attained (sum aggregation).

    Node i's inputs and weights only (every other node's weights are 0, the κ_n of N̄_i equal and of norm
    r/√|N̄_i|): every column of W_i^(0) is the unit aggregate times x*/‖z̄‖, so all first pre-activations
    sit at x* = atanh(1/√3) where |tanh''| is largest; each later W_i^(ℓ) = t_ℓ a_ℓ e_1ᵀ with a_ℓ = [e_1; c]
    normalised, c putting the active pre-activation at 0 (σ' = 1) or at x* (σ'' largest); W_i^(k) = t_k e_1 e_1ᵀ.
    The radii t_1 … t_k are spread over ``n_split`` splits of what the ball leaves. Empty for the GAT and for
    k = 0. Each point is feasible, so its value is a lower bound of the supremum.
    """
    check_ball(ball)
    if net.uses_attention or net.depth == 0:
        return []
    members = net.members[i] if net.uses_message_passing else (i,)
    kappa = np.zeros((net.d_in, net.n_nodes))
    for n in members:
        kappa[0, n] = r / np.sqrt(len(members))
    zbar = np.zeros(net.d_in + 1)
    zbar[0], zbar[-1] = r * np.sqrt(len(members)), len(members)
    k = net.depth
    angles = np.linspace(0.15, 0.85, n_split) * (np.pi / 2)
    out = []
    for angle in angles if k >= 2 else [0.0]:
        w = np.array([np.cos(angle)] + [np.sin(angle) / np.sqrt(max(k - 1, 1))] * (k - 1))
        for target in (0.0, _X_SIGMA2):
            out.append(_aligned_point(net, i, kappa, zbar, theta_bar, ball, w, target, len(members)))
    return out


def _aligned_point(net, i, kappa, zbar, theta_bar, ball, w, target, n_members):
    """One point of :func:`aligned_points`: radii ∝ w for W^(1) … W^(k) (last entry W^(k)), hidden targets."""
    W = [np.zeros((b.shape[0], b.shape[1])) for b in net.blocks if b.kind == "W"]
    W[0][:, :] = (zbar / np.linalg.norm(zbar) * (_X_SIGMA2 / np.linalg.norm(zbar)))[:, None]
    room = np.sqrt(max(theta_bar**2 - np.sum(W[0] ** 2), 0.0)) if ball == "node" else theta_bar
    t = room * (w[::-1] / np.linalg.norm(w)) if ball == "node" else np.full(len(w), theta_bar)
    feat = np.tanh(W[0].T @ zbar)
    for layer in range(1, net.depth):
        a = np.zeros(W[layer].shape[0])
        a[0] = 1.0
        a[-1] = (target / t[layer - 1] - feat[0]) / n_members
        a /= np.linalg.norm(a)
        W[layer][:, 0] = t[layer - 1] * a
        x = W[layer].T @ np.concatenate([feat, [n_members]])
        feat = np.tanh(x)
        n_members = n_members if net.uses_message_passing else 1
    W[net.depth][0, 0] = t[-1]
    col = net.pack(W, [])
    theta = np.zeros((net.n_params, net.n_nodes))
    theta[:, i] = col
    return kappa, theta
