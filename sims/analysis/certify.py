"""Certificates: how far one closed-loop run can be trusted, item by item.

Every item is a :class:`lbgnn_sym.verdict.Check` with the verdict ``holds``,
``violated`` (with a replayable counterexample: the time, agent or state) or
``inconclusive`` (with the reason) and the numbers behind it. The items:

``run-completed``
    The integration reached ``t_final`` (a stopped run is ``violated``).
``numerical-convergence``
    The run repeated with ``rtol`` and ``atol`` ``tighten`` = 10× smaller;
    every Table III metric (caption quantity) may move by at most
    ``metric_rtol`` = 1 % relative (with an absolute floor ``metric_atol``
    for metrics near 0), and the final state (every array of the state at
    the last sample, the weights included: every run stores the last
    sample's weights) by at most ``state_rtol`` = 1 % of max(1, its size).
    ``rerun=False``: ``inconclusive`` ("not run").
``finite-states``
    Every stored array is finite at every time it is stored at: the states,
    signals and weight norms ‖θ̂_{y,i}‖ at every output time, the weights at
    their own sample times ``t_weights``.
``projection-bound``
    ‖θ̂_{y,i}(t)‖ ≤ θ̄ for y = 1, 2, every agent and output time (eq.
    ``proj`` keeps the weights in the ball), from the stored norms
    ``theta_norm`` (kept at every output time whatever weights are stored),
    with a slack of ``1e-6·θ̄`` for integration error; when the projection
    was active is reported.
``singularity-distance``
    min over neighbouring pairs and output times of |y_i − y_j|, the
    distance to the singularity of the paper's h_x. With the literal model
    (``interaction="paper"``) it must stay positive and the term finite; the
    regularised model has no singularity (the item reports the distance and
    what the literal term would have reached).
``target-bound`` / ``target-growth`` (Assumption ``ass:target-bound``)
    The rules of :mod:`verification.theorem.assumptions` (shared with the
    audit). With q̄0, q̄̇0 known the item is ``target-bound``: every sample
    within the bounds (``holds``), the first sample beyond one (``violated``),
    or one bound missing (``inconclusive``). A run with the oscillator target
    (``config.target = "oscillator"``, :mod:`lbgnn_sym.targets`) is held, when
    no bounds are given, to the bounds its energy invariant proves
    (:func:`target_constants`), with a slack of ``state_rtol`` for the
    integration error. With no bound known (the paper's target) the item is
    ``target-growth``: never ``holds``; ``violated`` when ‖q0‖ grows by more
    than 10× and still increases at every sample of the last 20 % of the run
    (no bound of the setting's size in sight: a finite run cannot prove
    unboundedness), else ``inconclusive``.
``lipschitz`` (Assumption ``ass:lipschitz``)
    The rule of :mod:`verification.theorem.assumptions` on probes of the
    run's f over the visited set {Q0(t)} ∪ {Q̂0,i(t)}: the largest
    ‖∂f/∂Q‖₂ at sampled visited states and along the target (exact AD) and
    the largest difference quotient over sampled pairs — lower bounds of the
    true constant on that set. Above the L used (beyond a 10⁻⁹ L rounding
    margin): ``violated``. At or below it: ``holds`` only when L is proven
    (the oscillator's ω², used when none is given), else ``inconclusive`` (a
    lower estimate cannot show an upper bound); no L (the paper gives none):
    ``inconclusive``.
``input-sets``
    The GNN input sets 𝒴1,i (eq. ``y1-i-1``: ‖Q̂0,i‖ ≤ 2(q̄0 + q̄̇0) +
    c_ζ(2 + α1)) and 𝒴2,i (‖R_i‖ ≤ N(q̄0 + q̄̇0 + c_ζ(3 + α1 + α2))), the rule
    of :mod:`verification.theorem.assumptions`:
    observed maxima and the smallest c_ζ consistent with them; c_ζ is a
    constant of the analysis the paper never evaluates → ``inconclusive``
    unless c_ζ, q̄0 and q̄̇0 are given.
``gain-conditions``
    The theorem's gain conditions via :mod:`verification.theorem.gains`, decentralised and for the run's actual
    graph and pinning, at the given L (or the target's proven one).

The overall verdict is ``holds`` only if every item holds ("certified").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lbgnn_sym.paper.dynamics import INTERACTION_GAIN
from lbgnn_sym.targets import PaperTarget
from lbgnn_sym.verdict import Check, Verdict, combine, compare, jsonable, markdown_cell
from sims.analysis.metrics import compute_metrics, run_drift
from verification.theorem import GainInputs, verify_gains
from verification.theorem import check_input_sets as input_sets_rule
from verification.theorem import check_lipschitz as lipschitz_rule
from verification.theorem import check_target_bound as target_bound
from verification.theorem import check_target_growth as target_growth

__all__ = [
    "CertifyOptions",
    "Certificate",
    "certify",
    "target_constants",
    "CERTIFIED_MEANS",
    "ITEM_NAMES",
    "TARGET_GROWTH",
]

#: The items in order; the target's item is ``target-bound`` when q̄0 or q̄̇0 is known, else :data:`TARGET_GROWTH`.
ITEM_NAMES = (
    "run-completed",
    "numerical-convergence",
    "finite-states",
    "projection-bound",
    "singularity-distance",
    "target-bound",
    "lipschitz",
    "input-sets",
    "gain-conditions",
)
#: The name of the target's item when no bound is known (a different rule: see the module docstring).
TARGET_GROWTH = "target-growth"

CERTIFIED_MEANS = (
    "A run is certified (overall verdict 'holds') only if every item holds: it reached its horizon; its Table III "
    "metrics and final state are stable (within the stated fractions) under 10x tighter integrator tolerances; all "
    "states are finite and the weights stay in the projection ball at every output time; the interaction is away "
    "from its singularity; the paper's assumptions (target bound, Lipschitz constant, input sets) hold along the "
    "trajectory with the constants supplied; and the theorem's gain conditions hold. Checks are made at the output "
    "samples only, so 'holds' is evidence along this trajectory, not a proof for all time; the Lipschitz numbers "
    "are sampled lower bounds, so that item holds only with a proven L."
)

_STATE_ARRAYS = ("q", "qd", "qhat0", "qhat0d", "q0", "q0d", "theta1", "theta2")
#: Arrays stored at the weight sample times ``t_weights`` (every other array: at every output time ``t``).
_WEIGHT_ARRAYS = ("theta1", "theta2")
_ALL_ARRAYS = _STATE_ARRAYS + ("u", "phi1", "phi2", "theta_norm")


@dataclass(frozen=True)
class CertifyOptions:
    """Thresholds and the constants the paper leaves open (``None`` = not given).

    metric_rtol, metric_atol : convergence threshold on every Table III
        metric: |m_tight − m| ≤ metric_rtol · max(|m|, metric_atol / metric_rtol).
    state_rtol : convergence threshold on each final-state array,
        max |x_tight − x| ≤ state_rtol · max(1, max |x|).
    tighten : factor by which rtol and atol are reduced for the rerun.
    q0_bar, q0d_bar : q̄0 (m), q̄̇0 (m/s) of Assumption target-bound.
    L : Lipschitz bound of f used in the gain check (m/s² per unit of ‖Q0‖, Q0 mixing m and m/s).
    c_zeta : c_ζ of the input sets 𝒴1, 𝒴2.
    lipschitz_points, lipschitz_pairs, seed : sampling of the Lipschitz estimate.
    projection_slack : allowed ‖θ‖ − θ̄ as a fraction of θ̄ (integration error).
    """

    metric_rtol: float = 0.01
    metric_atol: float = 1e-6
    state_rtol: float = 0.01
    tighten: float = 10.0
    q0_bar: float | None = None
    q0d_bar: float | None = None
    L: float | None = None
    c_zeta: float | None = None
    lipschitz_points: int = 3000
    lipschitz_pairs: int = 4000
    seed: int = 0
    projection_slack: float = 1e-6

    def __post_init__(self):
        from lbgnn_sym.validation import check_int, check_positive

        for name in ("metric_rtol", "metric_atol", "state_rtol", "projection_slack"):
            check_positive(getattr(self, name), name)
        if not self.tighten > 1:
            raise ValueError(f"tighten: expected a factor > 1, got {self.tighten}")
        for name in ("q0_bar", "q0d_bar", "L", "c_zeta"):
            v = getattr(self, name)
            if v is not None:
                check_positive(v, name)
        for name in ("lipschitz_points", "lipschitz_pairs", "seed"):
            check_int(getattr(self, name), name, minimum=0)


@dataclass(frozen=True)
class Certificate:
    """The items of a run's certificate and their combination."""

    items: tuple
    verdict: Verdict
    run: dict
    options: dict
    meaning: str = CERTIFIED_MEANS

    @property
    def certified(self) -> bool:
        return self.verdict is Verdict.HOLDS

    def item(self, name: str) -> Check:
        for c in self.items:
            if c.name == name:
                return c
        raise ValueError(f"name: expected one of {', '.join(c.name for c in self.items)}, got {name!r}")

    def to_dict(self) -> dict:
        return jsonable(
            {
                "verdict": self.verdict.value,
                "certified": self.certified,
                "meaning": self.meaning,
                "run": self.run,
                "options": self.options,
                "items": [c.to_dict() for c in self.items],
            }
        )

    def summary(self) -> str:
        lines = [f"certificate: {self.verdict.value}"]
        for c in self.items:
            lines.append(f"  {c.name:<22} {c.verdict.value:<12} {c.reason}")
        return "\n".join(lines)

    def markdown(self) -> str:
        lines = [
            "## Certificate",
            "",
            f"**Overall verdict: `{self.verdict.value}`**" + (" (certified)" if self.certified else " (not certified)"),
            "",
            self.meaning,
            "",
            "| item | verdict | reason |",
            "|---|---|---|",
        ]
        for c in self.items:
            lines.append(f"| {c.name} | `{c.verdict.value}` | {markdown_cell(c.reason)} |")
        return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- helpers
def _arr(result, name):
    return np.asarray(getattr(result, name), dtype=float)


def _fmt(x) -> str:
    return f"{x:.4g}" if isinstance(x, (int, float, np.floating)) else str(x)


def _time_at(t, k):
    return float(t[k]) if 0 <= k < len(t) else math.nan


# --------------------------------------------------------------------------- items
def check_run_completed(result) -> Check:
    t = _arr(result, "t")
    t_final = float(result.config.t_final)
    reached = float(t[-1]) if t.size else math.nan
    ev = {"status": result.status, "t_reached": reached, "t_final": t_final, "message": getattr(result, "message", "")}
    if result.status == "completed" and math.isfinite(reached) and reached >= t_final - 1e-9 * max(1.0, t_final):
        return Check("run-completed", Verdict.HOLDS, ev, reason=f"integrated to t = {reached:g} s")
    return Check(
        "run-completed",
        Verdict.VIOLATED,
        ev,
        reason=f"run {result.status} at t = {reached:g} s of {t_final:g} s: {ev['message']}",
        counterexample={"t_stop": reached, "message": ev["message"]},
    )


def _sample_times(result, name: str) -> np.ndarray:
    """The times (s) of the rows of array ``name``: ``t_weights`` for the weights, else ``t``."""
    if name in _WEIGHT_ARRAYS:
        tw = getattr(result, "t_weights", None)
        if tw is not None:
            return np.asarray(tw, dtype=float)
    return _arr(result, "t")


def check_finite(result) -> Check:
    t = _arr(result, "t")
    first: dict[str, Any] | None = None
    counts = {}
    for name in _ALL_ARRAYS:
        a = _arr(result, name)
        bad = ~np.isfinite(a.reshape(a.shape[0], -1)) if a.size else np.zeros((0, 0), bool)
        n_bad = int(bad.sum())
        counts[name] = n_bad
        if n_bad:
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            when = float(_sample_times(result, name)[row])
            k = int(np.searchsorted(t, when))  # the output sample at that time
            if first is None or k < first["index"]:
                first = {"array": name, "index": k, "t": when}
    n_w = int(_sample_times(result, "theta1").size)
    ev = {"non_finite_entries": counts, "n_samples": int(t.size), "n_weight_samples": n_w}
    if first is None:
        return Check(
            "finite-states",
            Verdict.HOLDS,
            ev,
            reason=(
                f"all {len(_ALL_ARRAYS)} arrays finite at all {t.size} output times "
                f"(the weights at the {n_w} times they are stored at)"
            ),
        )
    return Check(
        "finite-states",
        Verdict.VIOLATED,
        ev,
        reason=f"{first['array']} is non-finite from t = {first['t']:g} s (sample {first['index']})",
        counterexample=first,
    )


def check_projection(result, slack: float = 1e-6) -> Check:
    """``projection-bound``: max over output times and agents of the stored ‖θ̂_{y,i}‖ against θ̄ (+ slack·θ̄)."""
    t = _arr(result, "t")
    theta_bar = float(result.config.theta_bar)
    ev: dict[str, Any] = {"theta_bar": theta_bar, "slack": slack * theta_bar}
    worst: dict[str, Any] | None = None
    all_norms = _arr(result, "theta_norm")  # (K, N, 2), every output time
    for y in (1, 2):
        norms = all_norms[..., y - 1]  # (K, N)
        if not np.all(np.isfinite(norms)):
            k_bad = int(np.flatnonzero(~np.isfinite(norms).all(axis=1))[0])
            return Check(
                "projection-bound",
                Verdict.INCONCLUSIVE,
                ev,
                reason=f"‖θ̂{y}‖ is non-finite at t = {_time_at(t, k_bad):g} s: the bound cannot be checked",
            )
        k, i = np.unravel_index(int(np.argmax(norms)), norms.shape)
        ev[f"max_norm_theta{y}"] = float(norms[k, i])
        ev[f"max_norm_theta{y}_at"] = {"t": _time_at(t, int(k)), "agent": int(i)}
        ev[f"initial_norm_theta{y}"] = float(norms[0].max())
        if worst is None or norms[k, i] > worst["norm"]:
            worst = {
                "network": y,
                "norm": float(norms[k, i]),
                "t": _time_at(t, int(k)),
                "agent": int(i),
                "index": int(k),
            }
    active = getattr(result, "projection_active", None)
    if active is not None:
        act = np.asarray(active, bool)
        if act.size:
            ev["projection_active_fraction"] = [float(act[..., c].mean()) for c in range(act.shape[-1])]
            hits = np.flatnonzero(act.reshape(act.shape[0], -1).any(axis=1))
            ev["projection_first_active_t"] = _time_at(t, int(hits[0])) if hits.size else None
    assert worst is not None  # set by the first network's pass of the loop
    check = compare(
        "projection-bound", worst["norm"], "<=", theta_bar, margin=slack * theta_bar, evidence=ev, counterexample=worst
    )
    if check.holds:
        active_txt = (
            "never active"
            if ev.get("projection_first_active_t") is None
            else f"active from t = {ev['projection_first_active_t']:g} s"
        )
        return replace(check, reason=f"max ‖θ̂‖ = {worst['norm']:.4g} ≤ θ̄ = {theta_bar:g} (projection {active_txt})")
    return replace(
        check,
        reason=(
            f"‖θ̂{worst['network']},{worst['agent']}‖ = {worst['norm']:.6g} > θ̄ = {theta_bar:g} at t = {worst['t']:g} s"
        ),
    )


def singularity_series(q, adjacency) -> tuple[np.ndarray, list]:
    """|y_i − y_j| for every neighbouring pair (i < j) and sample: (K, E) and the pair list."""
    A = np.asarray(adjacency, float)
    pairs = [(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(A, 1)), strict=True)]
    q = np.asarray(q, float)
    if not pairs:
        return np.full((q.shape[0], 0), np.inf), pairs
    d = np.stack([np.abs(q[:, i, 1] - q[:, j, 1]) for i, j in pairs], axis=1)
    return d, pairs


def check_singularity(result) -> Check:
    t = _arr(result, "t")
    d, pairs = singularity_series(_arr(result, "q"), result.adjacency)
    mode = result.config.interaction
    ev = {"interaction": mode, "n_pairs": len(pairs)}
    if not pairs:
        return Check(
            "singularity-distance", Verdict.HOLDS, ev, reason="no neighbouring pairs: h_x has no singular term"
        )
    finite = np.isfinite(d)
    if not finite.all():
        k_bad = int(np.flatnonzero(~finite.all(axis=1))[0])
        ev["first_non_finite_t"] = _time_at(t, k_bad)
        return Check(
            "singularity-distance",
            Verdict.INCONCLUSIVE,
            ev,
            reason=f"positions non-finite from t = {_time_at(t, k_bad):g} s",
        )
    k, e = np.unravel_index(int(np.argmin(d)), d.shape)
    dmin = float(d[k, e])
    literal_term = math.inf if dmin == 0 else 1.0 / (INTERACTION_GAIN * dmin * dmin)
    where = {"t": _time_at(t, int(k)), "pair": list(pairs[e]), "distance_m": dmin, "index": int(k)}
    ev.update(
        {
            "min_distance_m": dmin,
            "at": where,
            "literal_term_at_min_m_s2": literal_term,
            "initial_min_distance_m": float(d[0].min()),
        }
    )
    if mode == "regularized":
        return Check(
            "singularity-distance",
            Verdict.HOLDS,
            ev,
            reason=(
                f"regularized h has no singularity (term ≤ 1 per neighbour); min |y_i − y_j| = {dmin:.3g} m for agents "
                f"{pairs[e]} at t = {where['t']:g} s, where the literal term would be {literal_term:.3g} m/s²"
            ),
        )
    if dmin > 0 and result.status == "completed":
        return Check(
            "singularity-distance",
            Verdict.HOLDS,
            ev,
            reason=(
                f"min |y_i − y_j| = {dmin:.3g} m > 0 (agents {pairs[e]}, t = {where['t']:g} s); "
                f"h_x ≤ {literal_term:.3g} m/s² at the samples"
            ),
        )
    return Check(
        "singularity-distance",
        Verdict.VIOLATED,
        ev,
        reason=(
            f"literal h_x reaches the singularity: min |y_i − y_j| = {dmin:.3g} m for agents {pairs[e]} at t = "
            f"{where['t']:g} s (term {literal_term:.3g} m/s²), run {result.status}"
        ),
        counterexample=where,
    )


def check_target_bound(result, q0_bar=None, q0d_bar=None, *, slack: float = 0.0, source: str = "given") -> Check:
    """The run's target item: ``target-bound`` against q̄0 (m), q̄̇0 (m/s) when either is known, else ``target-growth``.

    The rules are those of :func:`verification.theorem.check_target_bound` and
    :func:`verification.theorem.check_target_growth` (see the module docstring).
    ``slack`` (a fraction of each bound) allows for integration error when the
    bounds hold for the exact solution; ``source`` says where they come from
    (e.g. the oscillator's energy, :func:`target_constants`).
    """
    t, q0, q0d = _arr(result, "t"), _arr(result, "q0"), _arr(result, "q0d")
    if q0_bar is None and q0d_bar is None:
        chk = target_growth(t, q0, q0d)
    else:
        chk = target_bound(t, q0, q0d, q0_bar, q0d_bar, slack=slack, source=source)
    context = {"target": result.config.target, "bounds_source": source, "slack": slack}
    return replace(chk, evidence=chk.evidence | context)


def drift_jacobian_norms(points, target=None) -> np.ndarray:
    """Spectral norms of ∂f/∂Q0 at the rows of ``points`` (M, 6) -> (M,) (1/s²).

    From ``target.drift_jacobian`` (:mod:`lbgnn_sym.targets`; default the
    paper's target, whose Jacobian is exact AD).
    """
    target = target if target is not None else PaperTarget()
    return np.linalg.norm(target.drift_jacobian(np.asarray(points, float)), ord=2, axis=(1, 2))


def _visited_set(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The finite visited states {Q0(t)} ∪ {Q̂0,i(t)}: ``Q0`` (K, 6), points (M, 6) and labels (M, 2).

    A label is (sample index, agent), agent −1 for the target's own state.
    """
    Q0 = np.concatenate([_arr(result, "q0"), _arr(result, "q0d")], axis=1)  # (K, 6)
    Qhat = np.concatenate([_arr(result, "qhat0"), _arr(result, "qhat0d")], axis=2)  # (K, N, 6)
    K, N = Qhat.shape[:2]
    pts = np.concatenate([Q0, Qhat.reshape(K * N, 6)], axis=0)
    labels = np.concatenate(
        [
            np.stack([np.arange(K), -np.ones(K, int)], 1),
            np.stack([np.repeat(np.arange(K), N), np.tile(np.arange(N), K)], 1),
        ]
    )
    ok = np.all(np.isfinite(pts), axis=1)
    return Q0, pts[ok], labels[ok]


#: What the Lipschitz item says about the structure of each target's ∂f/∂Q0.
_LIPSCHITZ_NOTES = {
    "paper": "∂z̈0/∂ẋ0 = −ż0 and ∂z̈0/∂ż0 = −ẋ0: the local Lipschitz constant of f grows with the "
    "target velocity; both numbers are sampled lower bounds of the constant on the visited set",
    "oscillator": "f = −ω² (q0 − c) is linear, ∂f/∂Q0 = [−ω² I, 0] everywhere: its Lipschitz constant is ω² on "
    "R^6 (attained for equal velocities); the sampled numbers only check the evaluation",
}


def _lipschitz_probes(
    result, visited: tuple[np.ndarray, np.ndarray, np.ndarray], n_points: int, n_pairs: int, seed: int, target
) -> dict[str, Any]:
    """Probes of the run's f: Jacobian norms at ``n_points`` visited states and along the target, ``n_pairs`` quotients.

    ``visited``: the run's :func:`_visited_set` (computed once by the caller). Returns the arrays
    of :func:`verification.theorem.check_lipschitz` (points
    (M, 6), jacobian_norms (M,), times (M,), pairs (P, 2, 6), pair_quotients
    (P,)), the agent of each point (−1: the target) and the target's norms.
    """
    drift = run_drift(result.config)
    t = _arr(result, "t")
    Q0, pts, labels = visited
    rng = np.random.default_rng(seed)
    sel = rng.choice(pts.shape[0], size=min(n_points, pts.shape[0]), replace=False)
    a = rng.integers(0, pts.shape[0], size=n_pairs)
    b = rng.integers(0, pts.shape[0], size=n_pairs)
    keep = np.linalg.norm(pts[a] - pts[b], axis=1) > 1e-9
    a, b = a[keep], b[keep]
    quotients = np.linalg.norm(drift(pts[a]) - drift(pts[b]), axis=1) / np.linalg.norm(pts[a] - pts[b], axis=1)
    # the Jacobian norm along the target's own trajectory (grows with the velocity through −ż0, −ẋ0)
    finite = np.all(np.isfinite(Q0), axis=1)
    jn_target = drift_jacobian_norms(Q0[finite], target)
    k_target = np.flatnonzero(finite)
    return {
        "points": np.concatenate([pts[sel], Q0[finite]]),
        "jacobian_norms": np.concatenate([drift_jacobian_norms(pts[sel], target), jn_target]),
        "times": np.concatenate([t[labels[sel][:, 0]], t[k_target]]),
        "agents": np.concatenate([labels[sel][:, 1], -np.ones(k_target.size, int)]),
        "pairs": np.stack([pts[a], pts[b]], axis=1),
        "pair_quotients": quotients,
        "target_norms": jn_target,
    }


def check_lipschitz(result, L=None, *, n_points=3000, n_pairs=4000, seed=0, source: str = "given") -> Check:
    """Assumption ``lipschitz`` on the visited set: the rule of :func:`verification.theorem.check_lipschitz`.

    f is the run's target's (``result.config.target``). ``source`` says where
    ``L`` comes from; any ``source`` but ``"given"`` is a proof (the
    oscillator's ω²), the only case in which the item can hold.
    """
    target = result.config.target_model()
    visited = _visited_set(result)
    pts = visited[1]
    if pts.shape[0] < 2:
        ev = {"L_given": L, "n_visited": int(pts.shape[0])}
        return Check("lipschitz", Verdict.INCONCLUSIVE, ev, reason="fewer than 2 finite visited states")
    p = _lipschitz_probes(result, visited, n_points, n_pairs, seed, target)
    chk = lipschitz_rule(
        p["points"],
        p["jacobian_norms"],
        L,
        times=p["times"],
        pairs=p["pairs"],
        pair_quotients=p["pair_quotients"],
        L_proven=L is not None and source != "given",
        L_source=source,
        where="over the visited set {Q0(t)} ∪ {Q̂0,i(t)}",
    )
    jn_target = p["target_norms"]
    ev = dict(chk.evidence) | {"n_visited": int(pts.shape[0]), "note": _LIPSCHITZ_NOTES[target.name]}
    ev |= {"target": target.name}
    for key, pick in (("initial", 0), ("max", None), ("final", -1)):
        value = (jn_target.max() if pick is None else jn_target[pick]) if jn_target.size else math.nan
        ev[f"target_jacobian_norm_{key}"] = float(value)
    ce = chk.counterexample
    if "max_jacobian_at" in ev:  # the same argmax as the rule's: which agent's estimate (None: the target)
        agent = int(p["agents"][int(np.argmax(p["jacobian_norms"]))])
        ev["max_jacobian_at"] = ev["max_jacobian_at"] | {"agent_estimate": agent if agent >= 0 else None}
        if ce is not None and "state" in ce:
            ce = ce | {"agent_estimate": ev["max_jacobian_at"]["agent_estimate"]}
    return replace(chk, evidence=ev, counterexample=ce)


def check_input_sets(result, q0_bar=None, q0d_bar=None, c_zeta=None) -> Check:
    """𝒴1,i and 𝒴2,i along the run: the rule of :func:`verification.theorem.check_input_sets`."""
    g = result.config.gains
    return input_sets_rule(
        _arr(result, "t"),
        _arr(result, "q0"),
        _arr(result, "q0d"),
        _arr(result, "qhat0"),
        _arr(result, "qhat0d"),
        _arr(result, "q"),
        _arr(result, "qd"),
        result.adjacency,
        alpha1=g.alpha1,
        alpha2=g.alpha2,
        q0_bar=q0_bar,
        q0d_bar=q0d_bar,
        c_zeta=c_zeta,
    )


def check_gain_conditions(config, L=None, L_estimate=None, *, L_source: str = "given") -> Check:
    """The theorem's sufficient gain conditions via :mod:`verification.theorem.gains`.

    Evaluated decentralised (Lemma ``lambda-bounds``, N only) and for the
    run's graph and pinned set. With ``L`` given the verdict is that of the
    conditions. Without it (the paper gives none) they are evaluated at
    ``L_estimate`` (the sampled Lipschitz estimate, a lower bound of any valid
    L; 0 when there is none): a violated "exists ε" condition is then
    violated for every admissible L — inf k1 increases with L and inf k2 does
    not depend on L (:mod:`verification.theorem.gains`) — otherwise ``inconclusive``.
    The Theorem-1 constants (υ, radii) need inputs the paper does not give;
    they are in the evidence, not in the verdict. ``L_source`` says where a
    given ``L`` comes from (e.g. proven by the run's target, :func:`target_constants`).
    """
    g = config.gains
    given = L is not None
    L_used = float(L) if given else (float(L_estimate) if L_estimate is not None and math.isfinite(L_estimate) else 0.0)
    try:
        inputs = GainInputs(
            N=config.n_agents,
            n=config.n_dim,
            L=L_used,
            alpha1=g.alpha1,
            alpha2=g.alpha2,
            k1=g.k1,
            k2=g.k2,
            k3=g.k3,
            k4=g.k4,
            gamma1=g.gamma1,
            gamma2=g.gamma2,
            theta_bar=config.theta_bar,
        )
        reports = {
            "decentralised": verify_gains(inputs),
            "actual_graph": verify_gains(
                inputs, graph=config.adjacency(), pinned=list(config.pinned_agents), graph_spec=config.topology
            ),
        }
    except ValueError as exc:  # e.g. a graph setting the gain checks do not accept
        return Check(
            "gain-conditions",
            Verdict.INCONCLUSIVE,
            {"error": str(exc)},
            reason=f"the gain conditions cannot be evaluated: {exc}",
        )
    ev = {"L_given": L, "L_used": L_used, "L_source": L_source if given else "sampled Lipschitz estimate (lower bound)"}
    failed = {}
    for mode, rep in reports.items():
        ev[mode] = rep.to_dict()
        ev[f"{mode}_L_tolerable"] = rep.L_tolerable
        failed[mode] = [c.name for c in rep.conditions if c.verdict is Verdict.VIOLATED]
    v = combine([c for rep in reports.values() for c in rep.conditions])
    text = "; ".join(
        f"{mode}: " + ("all conditions hold" if not f else "violated " + ", ".join(f)) for mode, f in failed.items()
    )

    def tol(rep):
        return "none (k1 fails even at L = 0)" if rep.L_tolerable is None else f"< {rep.L_tolerable:.4g}"

    text += (
        f" (L = {L_used:.4g}, {ev['L_source']}; L for which k1 can hold: "
        f"decentralised {tol(reports['decentralised'])}, this graph {tol(reports['actual_graph'])})"
    )
    cex = {"L": L_used, "gains": jsonable(g), "failed": failed}
    if given:
        if v is Verdict.VIOLATED:
            return Check("gain-conditions", v, ev, reason=text, counterexample=cex)
        return Check("gain-conditions", v, ev, reason=text if v is Verdict.HOLDS else text + " (see evidence)")
    monotone = {m: [n for n in f if "exists eps" in n] for m, f in failed.items()}
    if any(monotone.values()):
        return Check(
            "gain-conditions",
            Verdict.VIOLATED,
            ev,
            counterexample=cex | {"monotone_failures": monotone},
            reason=text + " — fails for every L ≥ this lower bound, so for any valid L",
        )
    return Check("gain-conditions", Verdict.INCONCLUSIVE, ev, reason="no L given; " + text)


def _num_or_nan(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _relative_change(a: float, b: float, floor: float) -> float:
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.nan
    return abs(b - a) / max(abs(a), floor)


def check_convergence(result, *, rerun=True, simulate=None, metrics=None, options=None) -> tuple[Check, object | None]:
    """Repeat the run at ``tighten``× smaller rtol and atol and compare metrics and final state.

    Returns the check and the tighter run (None when it was not run or failed).
    """
    opt = options or CertifyOptions()
    cfg = result.config
    ev: dict[str, Any] = {
        "rtol": cfg.rtol,
        "atol": cfg.atol,
        "rtol_tight": cfg.rtol / opt.tighten,
        "atol_tight": cfg.atol / opt.tighten,
        "metric_rtol": opt.metric_rtol,
        "metric_atol": opt.metric_atol,
        "state_rtol": opt.state_rtol,
    }
    if not rerun:
        return Check("numerical-convergence", Verdict.INCONCLUSIVE, ev, reason="not run (rerun disabled)"), None
    if simulate is None:
        from sims.solve.integrate import simulate
    try:
        tight = simulate(cfg.with_(rtol=cfg.rtol / opt.tighten, atol=cfg.atol / opt.tighten))
    except Exception as exc:
        ev["error"] = repr(exc)
        return Check("numerical-convergence", Verdict.INCONCLUSIVE, ev, reason=f"the tighter rerun failed: {exc}"), None
    if tight.status == "interrupted":
        ev["tight_t_reached"] = float(np.asarray(tight.t)[-1])
        reason = f"the tighter rerun was interrupted ({tight.message})"
        return Check("numerical-convergence", Verdict.INCONCLUSIVE, ev, reason=reason), None
    m0 = metrics if metrics is not None else compute_metrics(result)
    changes, both_nan = _metric_changes(m0, compute_metrics(tight), opt.metric_atol / opt.metric_rtol)
    ev["not_measured"] = both_nan  # e.g. windows beyond a short horizon: NaN in both runs
    ev["metrics"] = changes
    ev["tight_status"] = tight.status
    ev["tight_t_reached"] = float(np.asarray(tight.t)[-1])
    ev["tight_stats"] = getattr(tight, "stats", {})
    state = _final_state_changes(result, tight)
    ev["final_state"] = state
    return _convergence_verdict(ev, changes, state, result, tight, opt), tight


def _metric_changes(m0, m1, floor: float) -> tuple[dict[str, dict], list[str]]:
    """Each Table III metric of both runs and its relative change; the metrics NaN in both runs are listed apart."""
    changes = {
        k: {
            "run": m0.caption[k],
            "tight": m1.caption[k],
            "relative_change": _relative_change(m0.caption[k], m1.caption[k], floor),
        }
        for k in m0.caption
    }
    both_nan = [
        k for k, c in changes.items() if math.isnan(_num_or_nan(c["run"])) and math.isnan(_num_or_nan(c["tight"]))
    ]
    return {k: c for k, c in changes.items() if k not in both_nan}, both_nan


def _final_state_changes(result, tight) -> dict[str, dict]:
    """Largest change of each state array at the last sample, relative to max(1, its size); {} if the runs end apart."""
    t0, t1 = np.asarray(result.t, float), np.asarray(tight.t, float)
    state = {}
    if t0.size and t1.size and math.isclose(t0[-1], t1[-1], rel_tol=0, abs_tol=1e-9):
        for name in _STATE_ARRAYS:
            x0, x1 = _arr(result, name)[-1], _arr(tight, name)[-1]
            scale = max(1.0, float(np.max(np.abs(x0)))) if np.all(np.isfinite(x0)) else math.nan
            diff = float(np.max(np.abs(x1 - x0))) if x0.size else 0.0
            state[name] = {"max_abs_change": diff, "scale": scale, "relative_change": diff / scale}
    return state


def _convergence_verdict(ev: dict[str, Any], changes: dict, state: dict, result, tight, opt: CertifyOptions) -> Check:
    """The verdict on the metric and final-state changes against ``metric_rtol`` and ``state_rtol``."""
    rel = [c["relative_change"] for c in changes.values()] + [s["relative_change"] for s in state.values()]
    if not changes:
        return Check("numerical-convergence", Verdict.INCONCLUSIVE, ev, reason="no metric measured in either run")
    if not state:
        t0, t1 = np.asarray(result.t, float), np.asarray(tight.t, float)
        return Check(
            "numerical-convergence",
            Verdict.INCONCLUSIVE,
            ev,
            reason=f"the runs end at different times ({t0[-1]:g} s vs {t1[-1]:g} s with tighter tolerances)",
        )
    if any(not math.isfinite(r) for r in rel):
        return Check(
            "numerical-convergence",
            Verdict.INCONCLUSIVE,
            ev,
            reason="a metric or final state is non-finite in one of the runs",
        )
    worst_m = max(changes, key=lambda k: changes[k]["relative_change"])
    worst_s = max(state, key=lambda k: state[k]["relative_change"])
    ev["max_metric_relative_change"] = changes[worst_m]["relative_change"]
    ev["max_state_relative_change"] = state[worst_s]["relative_change"]
    text = (
        f"at 10x tighter tolerances the metrics move by ≤ {100 * changes[worst_m]['relative_change']:.3g} % "
        f"({worst_m}) and the final state by ≤ {100 * state[worst_s]['relative_change']:.3g} % ({worst_s})"
    )
    for key, name, change, limit in (
        ("metric", worst_m, changes[worst_m], opt.metric_rtol),
        ("array", worst_s, state[worst_s], opt.state_rtol),
    ):
        if change["relative_change"] > limit:
            tolerances = {"rtol_tight": ev["rtol_tight"], "atol_tight": ev["atol_tight"]}
            return Check(
                "numerical-convergence",
                Verdict.VIOLATED,
                ev,
                reason=text + f" > {100 * limit:g} %",
                counterexample={key: name, **change, **tolerances},
            )
    return Check("numerical-convergence", Verdict.HOLDS, ev, reason=text)


def certify(result, *, rerun=True, options: CertifyOptions | None = None, metrics=None, simulate=None) -> Certificate:
    """The certificate of ``result`` (a :class:`sims.solve.result.SimResult`).

    ``rerun=False`` skips the tighter-tolerance rerun (that item is then
    ``inconclusive``, "not run"). ``metrics`` (a :class:`sims.analysis.metrics.Metrics`
    of ``result``) avoids recomputing them; ``simulate`` replaces
    :func:`sims.solve.integrate.simulate` for the rerun (tests).
    """
    opt = options or CertifyOptions()
    k = target_constants(result.config, opt)
    conv, _ = check_convergence(result, rerun=rerun, simulate=simulate, metrics=metrics, options=opt)
    lip = check_lipschitz(
        result, k["L"], n_points=opt.lipschitz_points, n_pairs=opt.lipschitz_pairs, seed=opt.seed, source=k["L_source"]
    )
    proven_bounds = k["q0_bar"] is not None and k["bounds_source"] != "given"
    items = (
        check_run_completed(result),
        conv,
        check_finite(result),
        check_projection(result, opt.projection_slack),
        check_singularity(result),
        check_target_bound(
            result,
            k["q0_bar"],
            k["q0d_bar"],
            slack=opt.state_rtol if proven_bounds else 0.0,
            source=k["bounds_source"],
        ),
        lip,
        check_input_sets(result, k["q0_bar"], k["q0d_bar"], opt.c_zeta),
        check_gain_conditions(result.config, k["L"], lip.evidence.get("estimate"), L_source=k["L_source"]),
    )
    cfg = result.config
    run = {
        "topology": cfg.topology,
        "phi1": cfg.phi1,
        "phi2": cfg.phi2,
        "seed": cfg.seed,
        "t_final": cfg.t_final,
        "interaction": cfg.interaction,
        "status": result.status,
        "target": cfg.target,
    }
    if cfg.target != "paper":
        run["target_omega"] = cfg.target_omega
    return Certificate(items, combine(items), run, jsonable(opt))


def target_constants(config, options: CertifyOptions | None = None) -> dict[str, Any]:
    """q̄0 (m), q̄̇0 (m/s) and L (1/s²) the certificate holds the run to, and where each comes from.

    A constant given in ``options`` is used as given (``"given"``). One that is
    not given is taken from the run's target when the target proves it
    (:mod:`lbgnn_sym.targets`): the oscillator's energy bounds from
    ``config.q0``, ``config.q0d`` (Assumption ``target-bound``) and its global
    Lipschitz constant ω² (Assumption ``lipschitz``). The paper's target proves
    none, so they stay ``None`` ("not given"). Returns ``{"q0_bar", "q0d_bar",
    "L", "bounds_source", "L_source"}``; ``bounds_source`` is ``"given"`` when
    either bound is given (the other is then not replaced).
    """
    opt = options or CertifyOptions()
    target = config.target_model()
    out: dict[str, Any] = {"q0_bar": opt.q0_bar, "q0d_bar": opt.q0d_bar, "L": opt.L}
    out["bounds_source"] = "given" if opt.q0_bar is not None or opt.q0d_bar is not None else "not given"
    out["L_source"] = "given" if opt.L is not None else "not given"
    proven = target.proven_bounds(np.concatenate([config.q0, config.q0d]))
    if out["bounds_source"] == "not given" and proven is not None:
        out["q0_bar"], out["q0d_bar"] = proven
        out["bounds_source"] = f"proven by the {target.name} target's energy invariant from q0(0), q̇0(0)"
    L_proven = target.proven_lipschitz()
    if opt.L is None and L_proven is not None:
        out["L"] = L_proven
        out["L_source"] = f"proven: the {target.name} target's global Lipschitz constant"
    return out
