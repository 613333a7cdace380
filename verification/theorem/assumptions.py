"""Theorem 1's assumptions judged on sampled arrays: one implementation, one rule per check name.

Theorem ``thm:stability-result`` assumes Assumption ``ass:target-bound`` (‖q0(t)‖ ≤ q̄0,
‖q̇0(t)‖ ≤ q̄̇0 for all t ≥ t0, with q̄0, q̄̇0 known), Assumption ``ass:lipschitz``
(f of eq. ``target-dynamics`` Lipschitz on 𝒴1,i of eq. ``y1-i-1`` with a known upper
bound L) and, in eq. ``agent-dynamics``, a continuous interaction h(R_i) whose inputs
R_i lie in 𝒴2,i (eq. ``omega-2-1``). The audit (:mod:`verification.assumptions`) and
the run certificate (``sims.analysis.certify``) judge these with the functions below;
each name means one rule wherever it appears.

A finite run cannot prove that a trajectory is bounded for all t, nor that it is
unbounded, and sampled Lipschitz quotients are lower bounds of the constant. So:

``target-bound`` (Assumption ``ass:target-bound``, bounds known: given or proven)
    Every sample ‖q0(t_k)‖ ≤ q̄0 (1 + slack) and ‖q̇0(t_k)‖ ≤ q̄̇0 (1 + slack);
    ``slack`` is the caller's allowance for integration error in the samples (0 for
    bounds taken as exact). ``violated``: the first sample beyond a bound (its time and
    index are the counterexample) — a crossing is a counterexample to the assumption
    with these bounds. ``holds``: both bounds hold at every sample (evidence along the
    run on [t0, t_end], not a proof for t > t_end). ``inconclusive``: a non-finite
    sample, no samples, or a bound not known (the assumption needs both).
``target-growth`` (Assumption ``ass:target-bound``, no bounds known)
    Without q̄0, q̄̇0 the assumption cannot be confirmed: this check never ``holds``.
    ``violated`` when ‖q0‖ grows by more than :attr:`GrowthRule.factor` = 10 (an order of
    magnitude, from max(‖q0(t0)‖, :attr:`GrowthRule.floor_m` = 1 m)) within the window
    and still increases at every sample of the last :attr:`GrowthRule.tail_fraction`
    = 20 % of the run: then any q̄0 must exceed the observed maximum and the run gives
    no sign of settling — the verdict says no bound of the setting's size is in sight,
    not that a proof of unboundedness exists. An order of magnitude (rather than, say,
    a doubling) keeps a target that overshoots once and settles, or oscillates with a
    growing envelope that a short run happens to catch rising, from being called
    violated; strict monotone growth in the tail (rather than a positive fitted slope)
    asks for the same. Otherwise ``inconclusive``.
``lipschitz`` (Assumption ``ass:lipschitz``)
    The largest local constant among the probes: spectral norms ‖∂f/∂Q0(x)‖₂ at sample
    points and difference quotients ‖f(a) − f(b)‖/‖a − b‖ over sample pairs — lower
    bounds of f's Lipschitz constant on any set containing them. ``violated`` when this
    estimate exceeds L by more than a rounding margin 10⁻⁹ L (the probe is the
    counterexample). At or below L the samples cannot show that L bounds the constant
    on 𝒴1,i (a lower estimate never supports an upper bound): ``holds`` only when L is
    proven (e.g. the oscillator's global ω²; the samples then only check the
    evaluation), else ``inconclusive``; also ``inconclusive`` with no L or a non-finite
    probe.
``input-sets`` (eq. ``y1-i-1`` of Assumption ``ass:lipschitz``; 𝒴2,i of eq. ``omega-2-1``)
    max over samples and agents of ‖Q̂0,i‖ against 2(q̄0 + q̄̇0) + c_ζ(2 + α1) and of
    ‖R_i‖ against N(q̄0 + q̄̇0 + c_ζ(3 + α1 + α2)). ``violated`` at the sample beyond a
    radius; ``holds`` within both at every sample; ``inconclusive`` when c_ζ, q̄0 or q̄̇0
    is not known or a state is non-finite (the smallest c_ζ the samples allow is
    reported, from the observed target maxima when the bounds are not known).
``h-continuous`` (eq. ``agent-dynamics``: h continuous)
    h evaluated at given configurations: a non-finite h(R_i) at finite inputs is a
    point where h is not continuous (``violated``, the configuration and agent are the
    counterexample). Finite values at finitely many points cannot show continuity:
    ``inconclusive``; non-finite inputs: ``inconclusive``.

Shapes and units: times ``t`` (K,) in s; target positions ``q0`` (K, n) in m and
velocities ``q0d`` (K, n) in m/s; agent and estimate arrays (K, N, n) in the same
units; Lipschitz probe points (M, 2n) = [q0, q̇0] stacked (m, m/s), Jacobian norms and
quotients in 1/s² (Q0 mixing m and m/s, as in the paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lbgnn_sym.paper.dynamics import interaction
from lbgnn_sym.verdict import Check, Verdict

__all__ = [
    "GrowthRule",
    "GROWTH_RULE",
    "LIPSCHITZ_ROUNDING",
    "target_evidence",
    "check_target_bound",
    "check_target_growth",
    "check_lipschitz",
    "input_set_radii",
    "interaction_input_norms",
    "check_input_sets",
    "check_interaction_finite",
]


@dataclass(frozen=True)
class GrowthRule:
    """The constants of the ``target-growth`` rule (module docstring): one instance, :data:`GROWTH_RULE`.

    factor : growth of ‖q0‖ within the window, relative to max(‖q0(t0)‖, floor_m), beyond which
        no bound of the setting's size is in sight.
    tail_fraction : the last fraction of the run's time span in which ‖q0‖ must increase at every sample.
    floor_m : the reference norm (m) for a target starting at (or near) the origin.
    """

    factor: float = 10.0
    tail_fraction: float = 0.2
    floor_m: float = 1.0


#: The rule behind the name ``target-growth``.
GROWTH_RULE = GrowthRule()
#: Relative rounding margin of the ``lipschitz`` rule: an estimate above L (1 + this) is a violation.
LIPSCHITZ_ROUNDING = 1e-9


# ------------------------------------------------------------------ target bound and growth
def _target_norms(t: ArrayLike, q0: ArrayLike, q0d: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t (K,), ‖q0‖ (K,), ‖q̇0‖ (K,)), or None when a sample is non-finite or there is none."""
    t = np.asarray(t, dtype=float)
    nq = np.linalg.norm(np.asarray(q0, dtype=float).reshape(t.size, -1), axis=1)
    nv = np.linalg.norm(np.asarray(q0d, dtype=float).reshape(t.size, -1), axis=1)
    if t.size == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(nq)) and np.all(np.isfinite(nv))):
        return None
    return t, nq, nv


def _final_slope(t: np.ndarray, nq: np.ndarray) -> float:
    """d‖q0‖/dt (m/s) at the end: a line fitted to the last 10 % of the run, or the last difference."""
    if t.size < 2:
        return math.nan
    tail = t >= t[0] + 0.9 * (t[-1] - t[0])
    if tail.sum() >= 2:
        return float(np.polyfit(t[tail], nq[tail], 1)[0])
    return float((nq[-1] - nq[-2]) / (t[-1] - t[-2]))


def target_evidence(
    t: np.ndarray, nq: np.ndarray, nv: np.ndarray, q0_bar: float | None = None, q0d_bar: float | None = None
) -> dict[str, Any]:
    """‖q0‖ (m) and ‖q̇0‖ (m/s) at their maxima and at the end, for samples ``t`` (K,), ``nq``, ``nv`` (K,)."""
    kq, kv = int(np.argmax(nq)), int(np.argmax(nv))
    return {
        "q0_bar": q0_bar,
        "q0d_bar": q0d_bar,
        "initial_norm_q0": float(nq[0]),
        "max_norm_q0": float(nq[kq]),
        "max_norm_q0_t": float(t[kq]),
        "final_norm_q0": float(nq[-1]),
        "max_norm_q0d": float(nv[kv]),
        "max_norm_q0d_t": float(t[kv]),
        "final_norm_q0d": float(nv[-1]),
        "growth_factor_q0": float(nq[kq] / nq[0]) if nq[0] > 0 else math.inf,
        "final_slope_norm_q0_m_per_s": _final_slope(t, nq),
        "horizon_s": float(t[-1] - t[0]),
        "norm_q0_every_10pct": [float(nq[int(round(f * (len(nq) - 1)))]) for f in np.linspace(0, 1, 11)],
    }


def _non_finite(name: str, t: ArrayLike) -> Check:
    n = int(np.asarray(t).size)
    return Check(name, Verdict.INCONCLUSIVE, {"n_samples": n}, reason="target state non-finite or no samples")


def _first_crossing(t: np.ndarray, norms: np.ndarray, bar: float, slack: float, what: str) -> Check | None:
    """The ``violated`` check at the first sample with ``norms`` > bar (1 + slack), or None (``what``: q0 or q0d)."""
    over = np.flatnonzero(norms > bar * (1.0 + slack))
    if not over.size:
        return None
    k = int(over[0])
    ce = {"t": float(t[k]), "index": k, f"norm_{what}": float(norms[k]), f"{what}_bar": bar, "slack": slack}
    norm, symbol, unit = ("‖q0‖", "q̄0", "m") if what == "q0" else ("‖q̇0‖", "q̄̇0", "m/s")
    reason = (
        f"on the run: {norm} = {norms[k]:.6g} {unit} > {symbol} = {bar:.6g} {unit}"
        f"{f' (1 + {slack:g})' if slack else ''} at t = {t[k]:g} s (sample {k})"
    )
    return Check("target-bound", Verdict.VIOLATED, {}, reason=reason, counterexample=ce)


def check_target_bound(
    t: ArrayLike,
    q0: ArrayLike,
    q0d: ArrayLike,
    q0_bar: float | None = None,
    q0d_bar: float | None = None,
    *,
    slack: float = 0.0,
    source: str = "given",
) -> Check:
    """``target-bound`` (module docstring): samples ``q0`` (K, n) m, ``q0d`` (K, n) m/s at ``t`` (K,) s vs q̄0, q̄̇0.

    ``slack``: allowed excess as a fraction of each bound (integration error);
    ``source``: where the bounds come from (``"given"``, or a proof such as an
    energy invariant), reported in the evidence.
    """
    norms = _target_norms(t, q0, q0d)
    if norms is None:
        return _non_finite("target-bound", t)
    t, nq, nv = norms
    ev = target_evidence(t, nq, nv, q0_bar, q0d_bar) | {"bounds_source": source, "slack": slack}
    shown = f"max ‖q0‖ = {nq.max():.4g} m, max ‖q̇0‖ = {nv.max():.4g} m/s"
    for bar, values, what in ((q0_bar, nq, "q0"), (q0d_bar, nv, "q0d")):
        bad = None if bar is None else _first_crossing(t, values, float(bar), slack, what)
        if bad is not None:
            return Check(bad.name, bad.verdict, ev, reason=f"{bad.reason} ({shown})", counterexample=bad.counterexample)
    if q0_bar is None or q0d_bar is None:
        missing = " and ".join(n for n, b in (("q̄0", q0_bar), ("q̄̇0", q0d_bar)) if b is None)
        return Check(
            "target-bound",
            Verdict.INCONCLUSIVE,
            ev,
            reason=f"{missing} not known: Assumption target-bound needs both ({shown} on [{t[0]:g}, {t[-1]:g}] s)",
        )
    return Check(
        "target-bound",
        Verdict.HOLDS,
        ev,
        reason=(
            f"{shown} within the bounds at every sample of [{t[0]:g}, {t[-1]:g}] s "
            f"(q̄0 = {float(q0_bar):.6g} m, q̄̇0 = {float(q0d_bar):.6g} m/s, {source})"
        ),
    )


def _growth_numbers(t: np.ndarray, nq: np.ndarray, horizon: float | None) -> dict[str, Any]:
    """The numbers of the ``target-growth`` rule: growth within the window and monotone growth in the tail."""
    rule = GROWTH_RULE
    window = np.ones(t.size, bool) if horizon is None else t <= t[0] + horizon + 1e-9
    k = int(np.argmax(np.where(window, nq, -np.inf)))
    reference = max(float(nq[0]), rule.floor_m)
    tail = t >= t[0] + (1.0 - rule.tail_fraction) * (t[-1] - t[0])
    growing = bool(tail.sum() >= 2 and np.all(np.diff(nq[tail]) > 0))
    return {
        "growth_rule": {"factor": rule.factor, "tail_fraction": rule.tail_fraction, "floor_m": rule.floor_m},
        "growth_window_s": float(t[window][-1] - t[0]),
        "max_norm_q0_in_window": float(nq[k]),
        "max_norm_q0_in_window_t": float(t[k]),
        "growth_reference_m": reference,
        "growth_in_window": float(nq[k]) / reference,
        "tail_from_s": float(t[tail][0]),
        "monotone_growth_tail": growing,
        "_index": k,
    }


def check_target_growth(t: ArrayLike, q0: ArrayLike, q0d: ArrayLike, *, horizon: float | None = None) -> Check:
    """``target-growth`` (module docstring): no q̄0, q̄̇0 known; never ``holds``.

    ``t`` (K,) s, ``q0`` (K, n) m, ``q0d`` (K, n) m/s; ``horizon`` (s after
    t[0]): the window the growth is measured in (default the whole run); the
    tail in which ‖q0‖ must still increase is always the end of the samples.
    """
    norms = _target_norms(t, q0, q0d)
    if norms is None:
        return _non_finite("target-growth", t)
    t, nq, nv = norms
    g = _growth_numbers(t, nq, horizon)
    k = g.pop("_index")
    ev = target_evidence(t, nq, nv) | g
    window = f"within {g['growth_window_s']:g} s"
    if g["growth_in_window"] > GROWTH_RULE.factor and g["monotone_growth_tail"]:
        return Check(
            "target-growth",
            Verdict.VIOLATED,
            ev,
            reason=(
                f"‖q0‖ grows from {nq[0]:.4g} m to {nq[k]:.4g} m {window} ({g['growth_in_window']:.3g}× > "
                f"{GROWTH_RULE.factor:g}×) and still increases at every sample from {g['tail_from_s']:g} s to "
                f"{t[-1]:g} s (max ‖q̇0‖ on the run: {nv.max():.4g} m/s): no bound of this size is in sight. "
                "A finite run cannot prove unboundedness, but any q̄0 must exceed the observed maximum, "
                "and 𝒴1, 𝒴2 and L grow with it"
            ),
            counterexample={
                "t": float(t[k]),
                "index": k,
                "norm_q0": float(nq[k]),
                "initial_norm_q0": float(nq[0]),
                "growth": g["growth_in_window"],
            },
        )
    return Check(
        "target-growth",
        Verdict.INCONCLUSIVE,
        ev,
        reason=(
            f"no q̄0, q̄̇0 known; max ‖q0‖ {window} is {g['growth_in_window']:.3g}× the reference "
            f"{g['growth_reference_m']:.4g} m (violated only beyond {GROWTH_RULE.factor:g}× with growth to the end); "
            f"max ‖q0‖ = {nq.max():.4g} m, max ‖q̇0‖ = {nv.max():.4g} m/s on [{t[0]:g}, {t[-1]:g}] s "
            "(a finite run cannot establish a bound for all t)"
        ),
    )


# ------------------------------------------------------------------ Lipschitz constant
def _lipschitz_probes(
    points: ArrayLike,
    jacobian_norms: ArrayLike,
    times: ArrayLike | None,
    pairs: ArrayLike | None,
    pair_quotients: ArrayLike | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arrays of the probes as floats: points (M, d), norms (M,), times (M,), pairs (P, 2, d), quotients (P,)."""
    jn = np.asarray(jacobian_norms, dtype=float).reshape(-1)
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(jn.size, pts.shape[-1] if pts.ndim else 0)
    tm = np.full(jn.size, np.nan) if times is None else np.asarray(times, dtype=float).reshape(-1)
    pq = np.zeros(0) if pair_quotients is None else np.asarray(pair_quotients, dtype=float).reshape(-1)
    pp = (
        np.zeros((0, 2, pts.shape[1]))
        if pairs is None
        else np.asarray(pairs, dtype=float).reshape(pq.size, 2, pts.shape[1])
    )
    return pts, jn, tm, pp, pq


def check_lipschitz(
    points: ArrayLike,
    jacobian_norms: ArrayLike,
    L: float | None = None,
    *,
    times: ArrayLike | None = None,
    pairs: ArrayLike | None = None,
    pair_quotients: ArrayLike | None = None,
    L_proven: bool = False,
    L_source: str = "given",
    where: str = "at the sampled states",
) -> Check:
    """``lipschitz`` (module docstring) from the probes of f.

    ``points`` (M, 2n) states (m, m/s) with ``jacobian_norms`` (M,) = ‖∂f/∂Q0‖₂
    there (1/s²) and optional ``times`` (M,) s; optional ``pairs`` (P, 2, 2n)
    with ``pair_quotients`` (P,) = ‖f(a) − f(b)‖/‖a − b‖. ``L_proven``: L is a
    proven upper bound (then, and only then, ``holds`` is possible);
    ``L_source`` says where it comes from; ``where`` names the probed set in
    the reason.
    """
    pts, jn, tm, pp, pq = _lipschitz_probes(points, jacobian_norms, times, pairs, pair_quotients)
    ev: dict[str, Any] = {"L_given": L, "L_source": L_source if L is not None else "not given", "L_proven": L_proven}
    ev |= {"n_jacobian_points": int(jn.size), "n_pairs": int(pq.size)}
    if jn.size == 0 or not (np.all(np.isfinite(jn)) and np.all(np.isfinite(pq))):
        return Check("lipschitz", Verdict.INCONCLUSIVE, ev, reason="no probes, or a non-finite Jacobian or quotient")
    kj = int(np.argmax(jn))
    worst: dict[str, Any] = {"state": pts[kj].tolist(), "jacobian_norm": float(jn[kj]), "t": float(tm[kj])}
    ev |= {"max_jacobian_norm": float(jn[kj]), "max_jacobian_at": worst}
    ev["max_pair_quotient"] = float(pq.max()) if pq.size else math.nan
    estimate = float(max(jn[kj], pq.max() if pq.size else -math.inf))
    ev["estimate"] = estimate
    seen = f"max ‖∂f/∂Q0‖₂ = {jn[kj]:.4g}" + (f" at t = {tm[kj]:g} s" if math.isfinite(tm[kj]) else "")
    if L is None:
        reason = f"no L given; {where} f's Lipschitz constant is at least {estimate:.4g} ({seen})"
        return Check("lipschitz", Verdict.INCONCLUSIVE, ev, reason=reason)
    L = float(L)
    margin = LIPSCHITZ_ROUNDING * L
    ev["rounding_margin"] = margin
    if estimate > L + margin:
        if pq.size and pq.max() > jn[kj]:
            kp = int(np.argmax(pq))
            ce = {"pair": pp[kp].tolist(), "quotient": float(pq[kp]), "L": L}
        else:
            ce = worst | {"L": L}
        return Check(
            "lipschitz",
            Verdict.VIOLATED,
            ev,
            reason=f"{where} f's Lipschitz constant is at least {estimate:.4g} > L = {L:g} ({seen})",
            counterexample=ce,
        )
    if L_proven:
        return Check(
            "lipschitz",
            Verdict.HOLDS,
            ev,
            reason=f"L = {L:g} {L_source}; the sampled estimate {estimate:.4g} ≤ L only checks the evaluation",
        )
    return Check(
        "lipschitz",
        Verdict.INCONCLUSIVE,
        ev,
        reason=(
            f"sampled estimate {estimate:.4g} ≤ L = {L:g} {where}: consistent, but a sampled lower bound "
            "cannot show that L bounds f's Lipschitz constant on 𝒴1,i"
        ),
    )


# ------------------------------------------------------------------ interaction: input sets and continuity
def input_set_radii(
    q0_bar: float, q0d_bar: float, c_zeta: float, alpha1: float, alpha2: float, n_agents: int
) -> tuple[float, float]:
    """Radii of 𝒴1,i (eq. ``y1-i-1``) and 𝒴2,i (eq. ``omega-2-1``), in the units of ‖[q, q̇]‖.

    Returns (2(q̄0 + q̄̇0) + c_ζ(2 + α1), N(q̄0 + q̄̇0 + c_ζ(3 + α1 + α2))).
    """
    s = float(q0_bar) + float(q0d_bar)
    return 2 * s + c_zeta * (2 + alpha1), n_agents * (s + c_zeta * (3 + alpha1 + alpha2))


def interaction_input_norms(q: ArrayLike, qd: ArrayLike, adjacency: ArrayLike) -> np.ndarray:
    """‖R_i(t)‖ (K, N): R_i stacks Q_m = [q_m, q̇_m] for m in the closed neighbourhood N̄_i; q, qd (K, N, n)."""
    Q = np.concatenate([np.asarray(q, dtype=float), np.asarray(qd, dtype=float)], axis=2)
    A = np.asarray(adjacency, dtype=float)
    closed = ((A + np.eye(A.shape[0])) > 0).astype(float)
    return np.sqrt(np.sum(Q * Q, axis=2) @ closed.T)


def _input_set_evidence(
    t: np.ndarray,
    nQ: np.ndarray,
    nR: np.ndarray,
    qb: float,
    qdb: float,
    observed: bool,
    c_zeta: float | None,
    a1: float,
    a2: float,
) -> dict[str, Any]:
    """Maxima of ‖Q̂0,i‖ and ‖R_i‖, where they occur, and the smallest c_ζ each radius allows."""
    N = nR.shape[1]
    k1, i1 = np.unravel_index(int(np.argmax(nQ)), nQ.shape)
    k2, i2 = np.unravel_index(int(np.argmax(nR)), nR.shape)
    max1, max2 = float(nQ[k1, i1]), float(nR[k2, i2])
    return {
        "max_norm_Qhat0": max1,
        "max_norm_Qhat0_at": {"t": float(t[k1]), "agent": int(i1)},
        "max_norm_R": max2,
        "max_norm_R_at": {"t": float(t[k2]), "agent": int(i2)},
        "q0_bar_used": qb,
        "q0d_bar_used": qdb,
        "bounds_observed": observed,
        "c_zeta": c_zeta,
        "c_zeta_min_Y1": max(0.0, (max1 - 2 * (qb + qdb)) / (2 + a1)),
        "c_zeta_min_Y1_proof_form": max(0.0, (max1 - (qb + qdb)) / (2 + a1)),
        "c_zeta_min_Y2": max(0.0, (max2 / N - (qb + qdb)) / (3 + a1 + a2)),
        "note": "eq. y1-i-1 has 2(q̄0 + q̄̇0) + c_ζ(2 + α1) while the proof of thm:stability-result bounds ‖Q̂0,i‖ by "
        "(α1 + 2)c_ζ + q̄0 + q̄̇0 (no factor 2); both implied minima are reported",
    }


def check_input_sets(
    t: ArrayLike,
    q0: ArrayLike,
    q0d: ArrayLike,
    qhat0: ArrayLike,
    qhat0d: ArrayLike,
    q: ArrayLike,
    qd: ArrayLike,
    adjacency: ArrayLike,
    *,
    alpha1: float,
    alpha2: float,
    q0_bar: float | None = None,
    q0d_bar: float | None = None,
    c_zeta: float | None = None,
) -> Check:
    """``input-sets`` (module docstring): ‖Q̂0,i‖ in 𝒴1,i and ‖R_i‖ in 𝒴2,i at every sample.

    ``t`` (K,) s; ``q0``, ``q0d`` (K, n) target; ``qhat0``, ``qhat0d`` (K, N, n)
    the agents' estimates of it; ``q``, ``qd`` (K, N, n) the agents; ``adjacency``
    (N, N). Unknown q̄0, q̄̇0 are replaced by the observed maxima in the implied
    c_ζ minima only (the verdict is then ``inconclusive``).
    """
    t = np.asarray(t, dtype=float)
    nQ = np.linalg.norm(np.concatenate([np.asarray(qhat0, float), np.asarray(qhat0d, float)], axis=2), axis=2)
    nR = interaction_input_norms(q, qd, adjacency)
    if not (np.all(np.isfinite(nR)) and np.all(np.isfinite(nQ))):
        return Check(
            "input-sets", Verdict.INCONCLUSIVE, {}, reason="non-finite states: the input sets cannot be checked"
        )
    qb = float(np.linalg.norm(np.asarray(q0, float), axis=1).max()) if q0_bar is None else float(q0_bar)
    qdb = float(np.linalg.norm(np.asarray(q0d, float), axis=1).max()) if q0d_bar is None else float(q0d_bar)
    observed = q0_bar is None or q0d_bar is None
    ev = _input_set_evidence(t, nQ, nR, qb, qdb, observed, c_zeta, alpha1, alpha2)
    max1, max2 = ev["max_norm_Qhat0"], ev["max_norm_R"]
    if c_zeta is None or observed:
        missing = " (and q̄0, q̄̇0)" if observed else ""
        return Check(
            "input-sets",
            Verdict.INCONCLUSIVE,
            ev,
            reason=(
                f"c_ζ{missing} not given — the paper never evaluates c_ζ; observed max ‖Q̂0,i‖ = {max1:.4g}, "
                f"max ‖R_i‖ = {max2:.4g}; they fit 𝒴1, 𝒴2 for c_ζ ≥ {ev['c_zeta_min_Y1']:.3g}, "
                f"{ev['c_zeta_min_Y2']:.3g}"
            ),
        )
    r1, r2 = input_set_radii(qb, qdb, c_zeta, alpha1, alpha2, nR.shape[1])
    ev.update({"radius_Y1": r1, "radius_Y2": r2})
    for value, radius, at, label, kind in (
        (max1, r1, "max_norm_Qhat0_at", "Q̂0,", "𝒴1,i"),
        (max2, r2, "max_norm_R_at", "R_", "𝒴2,i"),
    ):
        if value > radius:
            where = ev[at]
            when = where["t"]
            return Check(
                "input-sets",
                Verdict.VIOLATED,
                ev,
                reason=f"‖{label}{where['agent']}‖ = {value:.4g} > radius of {kind} = {radius:.4g} at t = {when:g} s",
                counterexample=where | {"norm": value, "radius": radius},
            )
    return Check(
        "input-sets", Verdict.HOLDS, ev, reason=f"max ‖Q̂0,i‖ = {max1:.4g} ≤ {r1:.4g}, max ‖R_i‖ = {max2:.4g} ≤ {r2:.4g}"
    )


def check_interaction_finite(q: ArrayLike, qd: ArrayLike, adjacency: ArrayLike, *, mode: str = "paper") -> Check:
    """``h-continuous`` (module docstring): h(R_i) of eq. ``agent-dynamics`` at M configurations.

    ``q``, ``qd`` (M, N, 3) agent positions (m) and velocities (m/s);
    ``adjacency`` (N, N); ``mode`` the interaction model of
    :func:`lbgnn_sym.paper.dynamics.interaction` (``"paper"``: the printed h).
    """
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    ev: dict[str, Any] = {"mode": mode, "n_configurations": int(q.shape[0])}
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        return Check("h-continuous", Verdict.INCONCLUSIVE, ev, reason="non-finite agent states: h cannot be evaluated")
    for k in range(q.shape[0]):
        with np.errstate(divide="ignore", invalid="ignore"):
            h = interaction(q[k], qd[k], adjacency, mode=mode)
        bad = np.flatnonzero(~np.all(np.isfinite(h), axis=1))
        if bad.size:
            i = int(bad[0])
            ev["h_at_counterexample"] = h[i].tolist()
            ce = {"index": k, "agent": i, "q": q[k].tolist(), "qd": qd[k].tolist()}
            ce["adjacency"] = np.asarray(adjacency, float).tolist()
            return Check(
                "h-continuous",
                Verdict.VIOLATED,
                ev,
                reason=(
                    f"h(R_{i}) = {h[i].tolist()} is not finite at finite states (configuration {k}): h is not "
                    "continuous there (eq. agent-dynamics assumes it is)"
                ),
                counterexample=ce,
            )
    return Check(
        "h-continuous",
        Verdict.INCONCLUSIVE,
        ev,
        reason=f"h finite at all {q.shape[0]} configurations; finitely many values cannot show continuity",
    )
