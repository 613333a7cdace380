"""Theorem 1's conclusion checked at every output sample of a run.

ζ = [q̃; ê; r1; r2; θ̃1; θ̃2] (layout in ``docs/theorem.md``): q̃_i = q0 − q̂0,i,
ê_i = q̂0,i − q_i, r1 = q̃̇ + α1 q̃, r2 = ê̇ + α2 ê come from the state; θ̃ = θ* − θ̂
needs the ideal weights θ*, which are only known up to their search space
(‖θ*_j‖ ≤ θ̄*, the projection's inner ball). So the bound of eq. ``norm-zeta``,

    ‖ζ(t)‖² ≤ (λ2/λ1)(υ/λ4 + e^{−λ4 t/λ2}(‖ζ(t0)‖² − υ/λ4)),

is decided for **every** θ* at once: with d_j = ‖θ*_j − θ̂_j(t0)‖ ∈ [0, D_j],
D_j = θ̄* + ‖θ̂_j(t0)‖ (θ̄* the search space's per-node radius), and
δ_j(t) = ‖θ̂_j(t) − θ̂_j(t0)‖, the triangle inequality gives
max(|d_j − δ_j|, ‖θ̂_j(t)‖ − θ̄*) ≤ ‖θ̃_j(t)‖ ≤ min(d_j + δ_j, θ̄* + ‖θ̂_j(t)‖). With K(t) the known part of ‖ζ(t)‖ and
c(t) = (λ2/λ1)e^{−λ4 t/λ2}, the bound holds for every θ* when

    K(t)² + Σ_j max_{d ∈ [0, D_j]} (u_j(d)² − c d²) ≤ (λ2/λ1)(υ/λ4)(1 − e^{−λ4 t/λ2}) + c K(t0)²,

u_j, l_j the upper and lower bounds above, and fails for every θ* when
K(t)² + Σ_j min_d (l_j(d)² − c d²) exceeds the same right side (extrema of piecewise
quadratics on an interval: ends, breakpoints, stationary points). This is decided at the
output samples only. Integration error enters through ``slack``: twice the largest change
of these margins between the run and a rerun at tighter tolerances — an estimate of the
error, not a bound — required as margin; the other items get the same kind of allowance.
The other items: ζ(t) ∈ 𝒟 (eq. ``compact-domain``), the networks' inputs inside the
radii the synthesis used for ε̄ (eqs. ``y1-i-1``, 𝒴2), the weights inside the projection
ball; with a fitted θ* (a local minimiser of the sampled loss, not the paper's argmin),
‖ζ(t)‖, the bound and V(t) of eq. ``lyap`` against eq. ``lyap-almost-there`` as well.

The margins follow from K(t), ‖θ̂_j(t)‖, δ_j(t) and the constants alone (:func:`bound_margins`);
``theorem_arrays.npz`` stores them (names and units: :data:`THEOREM_ARRAYS`) and
:func:`verdict_from_arrays` recomputes eq. ``norm-zeta``'s verdict from that file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from lbgnn_sym.graph import interaction_matrix
from lbgnn_sym.verdict import Check, Verdict
from sims.solve.result import SimResult
from verification.theorem import Candidate

__all__ = [
    "TheoremTrace",
    "known_parts",
    "bound_margins",
    "theorem_trace",
    "check_run",
    "integration_slack",
    "runs_completed",
    "lyapunov_values",
    "LyapunovValues",
    "THEOREM_ARRAYS",
    "VERDICT_INPUTS",
    "verdict_from_arrays",
]


def known_parts(result: SimResult, alpha1: float, alpha2: float) -> dict:
    """Per sample: K(t) = ‖(q̃, ê, r1, r2)‖, max_i ‖Q̂0,i‖ (Φ1's inputs), max_m ‖Q_m‖ (agents), r1 (K, N, n)."""
    qt = result.q0[:, None, :] - result.qhat0
    qt_dot = result.q0d[:, None, :] - result.qhat0d
    eh = result.qhat0 - result.q
    eh_dot = result.qhat0d - result.qd
    r1, r2 = qt_dot + alpha1 * qt, eh_dot + alpha2 * eh
    known = np.sqrt(sum(np.sum(a * a, axis=(1, 2)) for a in (qt, eh, r1, r2)))
    phi1_in = np.linalg.norm(np.concatenate([result.qhat0, result.qhat0d], axis=2), axis=2).max(axis=1)
    agents = np.linalg.norm(np.concatenate([result.q, result.qd], axis=2), axis=2).max(axis=1)
    return {"known": known, "phi1_input": phi1_in, "agent_state": agents, "r1": r1, "r2": r2, "qtilde": qt, "ehat": eh}


def _weights(result: SimResult) -> np.ndarray:
    """θ̂ of both networks per sample and node, (K, 2N, p_max) zero-padded; needs weights at every sample."""
    tw = result.t_weights
    if tw is None or len(tw) != len(result.t) or not np.allclose(tw, result.t):
        raise ValueError("save_weights: the theorem check needs the weights at every sample (save_weights='all')")
    p = max(result.theta1.shape[2], result.theta2.shape[2])
    pad = [np.pad(th, ((0, 0), (0, 0), (0, p - th.shape[2]))) for th in (result.theta1, result.theta2)]
    return np.concatenate(pad, axis=1)


def _extremes(delta, D, c, top, floor) -> tuple[np.ndarray, np.ndarray]:
    """Per sample Σ_j max and Σ_j min over d ∈ [0, D_j] of the two sides' θ̃_j-terms.

    Upper: min(d + δ, top)² − c d²; lower: max(|d − δ|, floor)² − c d², with ``top`` =
    θ̄* + ‖θ̂_j(t)‖ ≥ ‖θ̃_j(t)‖ ≥ ``floor`` = max(0, ‖θ̂_j(t)‖ − θ̄*). Both are piecewise
    quadratics in d; their extrema lie at the interval's ends, the breakpoints and the
    stationary points δ/(c − 1) (upper, c > 1) and δ/(1 − c) (lower, c < 1), all evaluated.
    """
    cc = c[:, None]
    Dm = np.broadcast_to(D, delta.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        up_c = [np.zeros_like(delta), Dm, np.clip(top - delta, 0, Dm)]
        up_c.append(np.where(cc > 1, np.clip(delta / (cc - 1), 0, Dm), 0.0))
        lo_c = [np.zeros_like(delta), Dm] + [np.clip(delta + k * floor, 0, Dm) for k in (-1, 0, 1)]
        lo_c.append(np.where(cc < 1, np.clip(delta / (1 - cc), 0, Dm), 0.0))
    hi = np.max([np.minimum(d + delta, top) ** 2 - cc * d * d for d in up_c], axis=0)
    lo = np.min([np.maximum(np.abs(d - delta), floor) ** 2 - cc * d * d for d in lo_c], axis=0)
    return hi.sum(axis=1), lo.sum(axis=1)


@dataclass(frozen=True)
class TheoremTrace:
    """The per-sample quantities of the check (arrays (K,) unless noted, SI units of ζ).

    ``known`` K(t); ``zeta_upper`` ‖ζ(t)‖ maximised over θ*; ``rhs`` the bound of eq.
    ``norm-zeta`` minimised over θ* (θ̃(t0) = 0); ``hold_margin``, ``fail_margin`` (ζ²
    units) the two sides of the module docstring. ``zeta_lower`` ‖ζ(t)‖ minimised over θ*;
    ``theta_norm`` ‖θ̂_j(t)‖ and ``theta_drift`` δ_j(t), (K, 2N) (Φ1's N nodes, then Φ2's);
    ``constants``: ``theta_star_bar``, ``lambda1``, ``lambda2``, ``lambda4``, ``upsilon``.
    The margins follow from ``t``, ``known``, ``theta_norm``, ``theta_drift`` and
    ``constants`` alone (:func:`bound_margins`).
    """

    t: np.ndarray
    known: np.ndarray
    zeta_upper: np.ndarray
    rhs: np.ndarray
    hold_margin: np.ndarray
    fail_margin: np.ndarray
    phi1_input: np.ndarray
    agent_state: np.ndarray
    theta_norm_max: np.ndarray
    fitted: dict = field(default_factory=dict)
    zeta_lower: np.ndarray | None = None
    theta_norm: np.ndarray | None = None
    theta_drift: np.ndarray | None = None
    constants: dict = field(default_factory=dict)


def bound_margins(
    t: np.ndarray,
    known: np.ndarray,
    theta_norm: np.ndarray,
    theta_drift: np.ndarray,
    *,
    theta_star_bar: float,
    lambda1: float,
    lambda2: float,
    lambda4: float,
    upsilon: float,
) -> dict[str, np.ndarray]:
    """The quantities of eq. ``norm-zeta``'s check from K(t), ‖θ̂_j(t)‖ and δ_j(t) (module docstring).

    ``t``, ``known``: (K,), s and ζ units; ``theta_norm``, ``theta_drift``: (K, 2N). Returns
    (K,) arrays: ``zeta_upper``, ``zeta_lower`` (‖ζ(t)‖ maximised and minimised over θ*),
    ``rhs`` (the bound minimised over θ*), ``hold_margin``, ``fail_margin`` (ζ² units).
    """
    D = theta_star_bar + theta_norm[0]
    top = theta_star_bar + theta_norm
    floor = np.maximum(0.0, theta_norm - theta_star_bar)
    decay = np.exp(-lambda4 * (t - t[0]) / lambda2)
    c = lambda2 / lambda1 * decay
    rhs_sq = lambda2 / lambda1 * upsilon / lambda4 * (1 - decay) + c * known[0] ** 2
    hi, lo = _extremes(theta_drift, D, c, top, floor)
    known_sq = known**2
    upper_sq = known_sq + np.sum(np.minimum(D + theta_drift, top) ** 2, axis=1)
    lower_sq = known_sq + np.sum(np.maximum(np.maximum(theta_drift - D, 0.0), floor) ** 2, axis=1)
    return {
        "zeta_upper": np.sqrt(upper_sq),
        "zeta_lower": np.sqrt(lower_sq),
        "rhs": np.sqrt(np.maximum(rhs_sq, 0.0)),
        "hold_margin": rhs_sq - (known_sq + hi),
        "fail_margin": known_sq + lo - rhs_sq,
    }


def _trace(
    t: np.ndarray,
    known: np.ndarray,
    norms: np.ndarray,
    delta: np.ndarray,
    constants: dict[str, float],
    *,
    phi1_input: np.ndarray,
    agent_state: np.ndarray,
) -> TheoremTrace:
    """The :class:`TheoremTrace` of K(t), ‖θ̂_j(t)‖ and δ_j(t) with its margins from :func:`bound_margins`."""
    m = bound_margins(t, known, norms, delta, **constants)
    return TheoremTrace(
        t=t,
        known=known,
        zeta_upper=m["zeta_upper"],
        rhs=m["rhs"],
        hold_margin=m["hold_margin"],
        fail_margin=m["fail_margin"],
        phi1_input=phi1_input,
        agent_state=agent_state,
        theta_norm_max=norms.max(axis=1),
        zeta_lower=m["zeta_lower"],
        theta_norm=norms,
        theta_drift=delta,
        constants=constants,
    )


def theorem_trace(result: SimResult, candidate: Candidate) -> TheoremTrace:
    """The quantities of the module docstring along ``result`` for the gains and constants of ``candidate``."""
    g, const = candidate.inputs, candidate.constants
    constants = {
        "theta_star_bar": float(candidate.theta_star_bar),
        "lambda1": float(const.lambda1),
        "lambda2": float(const.lambda2),
        "lambda4": float(const.lambda4),
        "upsilon": float(const.upsilon),
    }
    parts = known_parts(result, g.alpha1, g.alpha2)
    th = _weights(result)
    norms = np.linalg.norm(th, axis=2)  # (K, 2N)
    delta = np.linalg.norm(th - th[0][None], axis=2)
    return _trace(
        result.t,
        parts["known"],
        norms,
        delta,
        constants,
        phi1_input=parts["phi1_input"],
        agent_state=parts["agent_state"],
    )


_BOUND_CHECK = "norm-zeta: ||zeta(t)|| below the bound at every output sample, for every theta* (up to the slack)"


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _bound_check(trace: TheoremTrace, slack: float, replay: str) -> Check:
    """eq. norm-zeta at every sample, for every θ* in the search space, with ``slack`` (in ζ² units) as margin."""
    ev = {
        "samples": int(trace.t.size),
        "smallest_hold_margin": float(trace.hold_margin.min()),
        "largest_fail_margin": float(trace.fail_margin.max()),
        "slack": slack,
    }
    bad = _first(trace.fail_margin > slack)
    if bad is not None:
        ce = {
            "t": float(trace.t[bad]),
            "known_norm": float(trace.known[bad]),
            "bound": float(trace.rhs[bad]),
            "fail_margin": float(trace.fail_margin[bad]),
            "replay": replay,
        }
        return Check(
            _BOUND_CHECK,
            Verdict.VIOLATED,
            ev,
            reason=(
                f"above the bound for every theta* at t = {trace.t[bad]:g} s: ||zeta||^2 - bound^2 >= "
                f"{trace.fail_margin[bad]:.4g} > slack {slack:.2g}"
            ),
            counterexample=ce,
        )
    if np.all(trace.hold_margin > slack):
        reason = (
            f"at all {trace.t.size} samples even the worst theta* leaves bound^2 - ||zeta||^2 >= "
            f"{trace.hold_margin.min():.4g}, above the estimated integration error {slack:.2g}"
        )
        return Check(_BOUND_CHECK, Verdict.HOLDS, ev, reason=reason)
    k = int(np.argmin(trace.hold_margin))
    return Check(
        _BOUND_CHECK,
        Verdict.INCONCLUSIVE,
        ev,
        reason=f"at t = {trace.t[k]:g} s the bound holds for some theta* but not all (or within the slack)",
    )


#: The arrays of ``theorem_arrays.npz`` (:func:`sims.theorem.report.write_arrays`): name → unit and meaning.
#: K is the number of output samples, N the number of agents; ζ units are those of ζ's stacked
#: components (m, m/s and the networks' weights, mixed), ζ² units their squares.
THEOREM_ARRAYS: dict[str, str] = {
    "t": "(K,) s: the output samples",
    "zeta_known": "(K,) zeta units: K(t) = ||(q_tilde, e_hat, r1, r2)||, the part of ||zeta(t)|| without theta_tilde",
    "zeta_worst": "(K,) zeta units: ||zeta(t)|| maximised over theta* (an upper value, the worst case)",
    "zeta_best": "(K,) zeta units: ||zeta(t)|| minimised over theta* (a lower value, the best case)",
    "bound_best": "(K,) zeta units: the bound of eq. norm-zeta minimised over theta* (theta_tilde(t0) = 0)",
    "hold_margin": (
        "(K,) zeta^2 units: a lower value over theta* of bound^2 - ||zeta||^2; "
        "the bound holds for every theta* at a sample where it exceeds slack"
    ),
    "fail_margin": (
        "(K,) zeta^2 units: a lower value over theta* of ||zeta||^2 - bound^2; "
        "the bound fails for every theta* at a sample where it exceeds slack"
    ),
    "slack": "() zeta^2 units: the slack used, 2 max |margin(run) - margin(rerun)| over both margins",
    "hold_margin_rerun": "(K,) zeta^2 units: hold_margin along the rerun at tightened tolerances",
    "fail_margin_rerun": "(K,) zeta^2 units: fail_margin along the rerun at tightened tolerances",
    "theta_hat_norm": "(K, 2N) weight units: ||theta_hat_j(t)||, Phi1's N nodes then Phi2's",
    "theta_hat_drift": "(K, 2N) weight units: delta_j(t) = ||theta_hat_j(t) - theta_hat_j(t0)||",
    "theta_star_bar": "() weight units: the radius per node of the search space of theta*",
    "lambda1": "() dimensionless: lambda1 ||zeta||^2 <= V (eq. rayleigh-ritz)",
    "lambda2": "() dimensionless: V <= lambda2 ||zeta||^2 (eq. rayleigh-ritz)",
    "lambda4": "() 1/s: V-dot <= -(lambda4 / lambda2) V + upsilon (eq. lyap-dot-small)",
    "upsilon": "() zeta^2 units per s: upsilon of eq. lyap-dot-small",
    "zeta_fitted": "(K,) zeta units: ||zeta(t)|| with the fitted theta* (a local minimiser of the sampled loss)",
    "bound_fitted": "(K,) zeta units: the bound of eq. norm-zeta with the fitted theta*",
    "V_fitted": "(K,) zeta^2 units: V(t) of eq. lyap with the fitted theta*",
    "V_bound_fitted": "(K,) zeta^2 units: V's bound (eq. lyap-almost-there) with the fitted theta*",
    "radius_U": "() zeta units: the radius of the final set U, sqrt(lambda2 upsilon / (lambda1 lambda4))",
    "replay": "() text: the command that recomputes the run",
}

#: The arrays :func:`verdict_from_arrays` decides from (the margins are recomputed from them).
VERDICT_INPUTS = (
    "t",
    "zeta_known",
    "theta_hat_norm",
    "theta_hat_drift",
    "slack",
    "theta_star_bar",
    "lambda1",
    "lambda2",
    "lambda4",
    "upsilon",
)
_CONSTANTS = ("theta_star_bar", "lambda1", "lambda2", "lambda4", "upsilon")
_MARGINS = ("hold_margin", "fail_margin")


def verdict_from_arrays(path: str | Path) -> Check:
    """Eq. ``norm-zeta``'s check of a run recomputed from its ``theorem_arrays.npz`` alone.

    The margins are recomputed (:func:`bound_margins`) from ``t``, ``zeta_known``,
    ``theta_hat_norm``, ``theta_hat_drift`` and the constants, then decided with the
    stored ``slack`` as the run decides them: ``violated`` at the first sample whose
    ``fail_margin`` exceeds the slack (the counterexample names it), ``holds`` when every
    ``hold_margin`` exceeds it, else ``inconclusive``. A non-finite value in those arrays
    or in the stored margins gives ``inconclusive`` naming the array and sample. The
    evidence adds the file, the largest difference between the stored margins and the
    recomputed ones (0 for a file as written) and, with the rerun's margins in the file,
    the slack they give (``slack_from_rerun_margins``, equal to ``slack`` as written); a
    counterexample adds its ``sample`` index. ``ValueError`` for a file without these arrays
    or with shapes that disagree; ``OSError`` when it cannot be read.
    """
    path = Path(path)
    with np.load(path, allow_pickle=False) as data:
        missing = [n for n in (*VERDICT_INPUTS, *_MARGINS) if n not in data.files]
        if missing:
            raise ValueError(f"{path}: not a theorem arrays file, missing {', '.join(missing)}")
        a = {n: np.asarray(data[n], dtype=float) for n in (*VERDICT_INPUTS, *_MARGINS)}
        replay = str(data["replay"]) if "replay" in data.files else f"the run recorded in {path}"
        rerun = [np.asarray(data[f"{n}_rerun"], dtype=float) for n in _MARGINS if f"{n}_rerun" in data.files]
    k = a["t"].shape
    if len(k) != 1 or k[0] == 0 or any(a[n].shape != k for n in ("zeta_known", *_MARGINS)):
        raise ValueError(f"{path}: t, zeta_known and the margins must be (K,) with K >= 1")
    if a["theta_hat_norm"].ndim != 2 or a["theta_hat_norm"].shape[0] != k[0]:
        raise ValueError(f"{path}: theta_hat_norm must be (K, 2N), got {a['theta_hat_norm'].shape}")
    if a["theta_hat_drift"].shape != a["theta_hat_norm"].shape:
        raise ValueError(f"{path}: theta_hat_drift {a['theta_hat_drift'].shape} != theta_hat_norm's shape")
    if any(a[n].shape != () for n in ("slack", *_CONSTANTS)):
        raise ValueError(f"{path}: slack and the constants must be scalars")
    for n in (*VERDICT_INPUTS, *_MARGINS):
        bad = np.flatnonzero(~np.isfinite(a[n]).reshape(k[0] if a[n].ndim else 1, -1).all(axis=1))
        if bad.size:
            at = f" at sample {int(bad[0])} (t = {a['t'].flat[int(bad[0])]:g} s)" if a[n].ndim else ""
            where = {"file": str(path), "non_finite": n, "sample": int(bad[0]) if a[n].ndim else None}
            return Check(_BOUND_CHECK, Verdict.INCONCLUSIVE, where, reason=f"{path.name}: {n} is not finite{at}")
    constants = {n: float(a[n]) for n in _CONSTANTS}
    trace = _trace(
        a["t"],
        a["zeta_known"],
        a["theta_hat_norm"],
        a["theta_hat_drift"],
        constants,
        phi1_input=np.zeros(k),
        agent_state=np.zeros(k),
    )
    check = _bound_check(trace, float(a["slack"]), replay)
    diff = max(float(np.max(np.abs(getattr(trace, n) - a[n]))) for n in _MARGINS)
    ev: dict = {"file": str(path), "stored_margins_max_difference": diff}
    if len(rerun) == 2 and all(r.shape == k for r in rerun):  # the slack as the run computed it
        pairs = zip(_MARGINS, rerun, strict=True)
        ev["slack_from_rerun_margins"] = max(float(2.0 * np.max(np.abs(a[n] - r))) for n, r in pairs)
    if check.counterexample is not None:  # the sample _bound_check reports (its first fail_margin above slack)
        sample = _first(trace.fail_margin > float(a["slack"]))
        check = replace(check, counterexample={**check.counterexample, "sample": sample})
    return replace(check, evidence={**check.evidence, **ev})


def _max_check(name: str, values: np.ndarray, allowance: float, limit: float, t: np.ndarray, replay: str) -> Check:
    """max_t values + allowance ≤ limit (``allowance``: the estimated integration error of ``values``)."""
    worst = int(np.argmax(values))
    top = float(values[worst]) + allowance
    ev = {"largest": float(values[worst]), "allowance": allowance, "limit": float(limit), "at_t": float(t[worst])}
    if top <= limit:
        return Check(name, Verdict.HOLDS, ev, reason=f"largest {values[worst]:.6g} (+ {allowance:.2g}) <= {limit:.6g}")
    if values[worst] - allowance <= limit:
        return Check(
            name, Verdict.INCONCLUSIVE, ev, reason=f"{values[worst]:.6g} is within {allowance:.2g} of {limit:.6g}"
        )
    ce = {"t": float(t[worst]), "value": float(values[worst]), "replay": replay}
    reason = f"{values[worst]:.6g} > {limit:.6g} at t = {t[worst]:g} s"
    return Check(name, Verdict.VIOLATED, ev, reason=reason, counterexample=ce)


def _allowance(a: TheoremTrace, b: TheoremTrace | None, name: str) -> float:
    """Twice the largest change of ``name`` between the run and its rerun (0 without a rerun)."""
    if b is None:
        return 0.0
    return float(2.0 * np.max(np.abs(getattr(a, name) - getattr(b, name))))


def integration_slack(trace: TheoremTrace, rerun: TheoremTrace) -> float:
    """The slack of the bound check (ζ² units): the larger allowance of its two margins."""
    return max(_allowance(trace, rerun, "hold_margin"), _allowance(trace, rerun, "fail_margin"))


def check_run(
    trace: TheoremTrace, candidate: Candidate, *, slack: float, replay: str, rerun: TheoremTrace | None = None
) -> tuple[Check, ...]:
    """Every item of the module docstring as a :class:`~lbgnn_sym.verdict.Check` (``rerun``: for the allowances)."""
    t = trace.t
    # the radius of the domain the candidate uses: the given cap c, or c_ζ (a bisection value) a little lowered
    domain = candidate.domain_radius if candidate.capped else candidate.domain_radius / (1 + 1e-11)
    items = (
        ("compact-domain: ||zeta(t)|| <= c, the domain radius (every theta*)", "zeta_upper", domain),
        ("y1-i-1: Phi1 inputs inside eps_bar1's radius", "phi1_input", candidate.input_radius1),
        ("Y2: agent states inside eps_bar2's radius", "agent_state", candidate.input_radius2),
        ("proj: ||theta_hat_j(t)|| <= theta_bar", "theta_norm_max", candidate.theta_bar),
    )
    checks = [_bound_check(trace, slack, replay)]
    for name, field_name, limit in items:
        values = getattr(trace, field_name)
        checks.append(_max_check(name, values, _allowance(trace, rerun, field_name), limit, t, replay))
    return tuple(checks)


def runs_completed(result: SimResult | None, rerun: SimResult | None) -> Check:
    """Both the run and its tighter rerun reached the final time (else nothing below was checked)."""
    status = [getattr(r, "status", "not run") for r in (result, rerun)]
    ev = {"run": status[0], "rerun": status[1]}
    name = "run and tight rerun completed"
    if status == ["completed", "completed"]:
        return Check(name, Verdict.HOLDS, ev, reason="both reached the final time")
    return Check(
        name, Verdict.INCONCLUSIVE, ev, reason=f"run {status[0]}, rerun {status[1]}: the bound was not checked"
    )


@dataclass(frozen=True)
class LyapunovValues:
    """Along a run with fitted θ*: ‖ζ(t)‖ and the bound of eq. ``norm-zeta``, V(t) (eq. ``lyap``) and its bound.

    ``zeta``, ``bound``, ``V``, ``V_bound``: (K,) at the output samples (ζ units, ζ² units for V);
    ``radius_U`` the radius of 𝒰, √(λ2 υ/(λ1 λ4)) (eq. ``final-set``).
    """

    zeta: np.ndarray
    bound: np.ndarray
    V: np.ndarray
    V_bound: np.ndarray
    radius_U: float


def lyapunov_values(
    result: SimResult, candidate: Candidate, theta1_star: np.ndarray, theta2_star: np.ndarray
) -> LyapunovValues:
    """With fitted θ* (p × N each): ‖ζ(t)‖, the bound, V(t) (eq. ``lyap``) and its bound (eq. ``lyap-almost-there``)."""
    g, const = candidate.inputs, candidate.constants
    lam1, lam2, ups, lam4 = const.lambda1, const.lambda2, const.upsilon, const.lambda4
    parts = known_parts(result, g.alpha1, g.alpha2)
    tt1 = theta1_star.T[None] - result.theta1
    tt2 = theta2_star.T[None] - result.theta2
    n = result.q.shape[2]
    H = interaction_matrix(result.adjacency, result.b, n)
    r1 = parts["r1"].reshape(len(result.t), -1)
    quad = np.einsum("ki,ij,kj->k", r1, H, r1)
    sq = lambda a: np.sum(a * a, axis=tuple(range(1, a.ndim)))  # noqa: E731
    V = 0.5 * (
        sq(parts["qtilde"]) + sq(parts["ehat"]) + quad + sq(parts["r2"]) + sq(tt1) / g.gamma1 + sq(tt2) / g.gamma2
    )
    zeta = np.sqrt(parts["known"] ** 2 + sq(tt1) + sq(tt2))
    decay = np.exp(-lam4 * (result.t - result.t[0]) / lam2)
    bound = np.sqrt(lam2 / lam1 * (ups / lam4 + decay * (zeta[0] ** 2 - ups / lam4)))
    V_bound = V[0] * decay + lam2 * ups / lam4 * (1 - decay)
    return LyapunovValues(zeta, bound, V, V_bound, math.sqrt(lam2 * ups / (lam1 * lam4)))
