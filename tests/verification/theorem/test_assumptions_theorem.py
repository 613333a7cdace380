"""Theorem 1's assumption checks (verification.theorem.assumptions) on planted arrays: one rule per name."""

from __future__ import annotations

import numpy as np
import pytest

from lbgnn_sym.verdict import Verdict
from verification.theorem import __all__ as PUBLIC
from verification.theorem import (
    check_input_sets,
    check_interaction_finite,
    check_lipschitz,
    check_target_bound,
    check_target_growth,
    input_set_radii,
    interaction_input_norms,
)

T = np.linspace(0.0, 10.0, 101)  # s


def _circle(radius: float = 2.0, omega: float = 1.0):
    """q0 on a circle of ``radius`` m at ``omega`` rad/s: ‖q0‖ = radius, ‖q̇0‖ = radius·omega."""
    q0 = radius * np.stack([np.cos(omega * T), np.sin(omega * T), np.zeros_like(T)], axis=1)
    q0d = radius * omega * np.stack([-np.sin(omega * T), np.cos(omega * T), np.zeros_like(T)], axis=1)
    return q0, q0d


def test_the_checks_are_public_names_of_verification_theorem():
    for name in ("check_target_bound", "check_target_growth", "check_lipschitz", "check_input_sets"):
        assert name in PUBLIC


# ------------------------------------------------------------------ target-bound
def test_bounded_trajectory_holds_with_given_bounds():
    q0, q0d = _circle()
    chk = check_target_bound(T, q0, q0d, q0_bar=2.0 + 1e-12, q0d_bar=2.0 + 1e-12)
    assert chk.name == "target-bound" and chk.verdict is Verdict.HOLDS
    assert chk.evidence["max_norm_q0"] == pytest.approx(2.0) and chk.evidence["max_norm_q0d"] == pytest.approx(2.0)


def test_planted_crossing_is_violated_at_its_sample():
    q0, q0d = _circle()
    q0[37] *= 1.5  # 3 m > q̄0 = 2.5 m at t = 3.7 s, the only crossing
    q0[80] *= 1.2  # 2.4 m: within the bound
    chk = check_target_bound(T, q0, q0d, q0_bar=2.5, q0d_bar=3.0)
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["index"] == 37 and chk.counterexample["t"] == pytest.approx(3.7)
    assert chk.counterexample["norm_q0"] == pytest.approx(3.0)
    # the first crossing is the counterexample, not the largest value
    q0[60] *= 2.0
    assert check_target_bound(T, q0, q0d, q0_bar=2.5, q0d_bar=3.0).counterexample["index"] == 37
    # a velocity crossing is reported with the velocity's numbers
    vel = check_target_bound(T, *_circle(), q0_bar=3.0, q0d_bar=1.0)
    assert vel.verdict is Verdict.VIOLATED and vel.counterexample["index"] == 0 and "q0d_bar" in vel.counterexample


def test_slack_is_the_integration_allowance():
    q0, q0d = _circle()
    assert check_target_bound(T, q0, q0d, 1.99, 2.5).verdict is Verdict.VIOLATED
    assert check_target_bound(T, q0, q0d, 1.99, 2.5, slack=0.01).holds  # 2 ≤ 1.99 · 1.01


def test_missing_bound_or_nan_is_inconclusive():
    q0, q0d = _circle()
    assert check_target_bound(T, q0, q0d, q0_bar=3.0).verdict is Verdict.INCONCLUSIVE  # q̄̇0 not known
    assert check_target_bound(T, q0, q0d).verdict is Verdict.INCONCLUSIVE
    q0[5, 1] = np.nan
    for chk in (check_target_bound(T, q0, q0d, 3.0, 3.0), check_target_growth(T, q0, q0d)):
        assert chk.verdict is Verdict.INCONCLUSIVE and "non-finite" in chk.reason


# ------------------------------------------------------------------ target-growth
def test_exponential_growth_is_violated_and_never_holds_without_bounds():
    q0 = np.outer(np.exp(0.5 * T), [1.0, 1.0, 0.0])  # e^5 ≈ 148x over 10 s, increasing to the end
    q0d = 0.5 * q0
    chk = check_target_growth(T, q0, q0d)
    assert chk.name == "target-growth" and chk.verdict is Verdict.VIOLATED
    assert chk.evidence["growth_in_window"] == pytest.approx(np.exp(5.0))
    assert chk.counterexample["t"] == pytest.approx(10.0) and chk.counterexample["index"] == 100
    # the same growth within a window of 4 s is e^2 ≈ 7.4x < 10x: not enough
    assert check_target_growth(T, q0, q0d, horizon=4.0).verdict is Verdict.INCONCLUSIVE
    # a bounded trajectory without bounds: never holds
    assert check_target_growth(T, *_circle()).verdict is Verdict.INCONCLUSIVE


def test_growth_that_settles_at_the_end_is_inconclusive():
    q0 = np.outer(np.minimum(np.exp(0.5 * T), np.exp(4.5)), [1.0, 0.0, 0.0])  # 90x, flat over the last 1 s
    chk = check_target_growth(T, q0, np.zeros_like(q0))
    assert chk.verdict is Verdict.INCONCLUSIVE and not chk.evidence["monotone_growth_tail"]


def test_growth_from_the_origin_is_measured_against_one_metre():
    q0 = np.outer(T / 10 * 5e-3, [1.0, 0.0, 0.0])  # 0 → 5 mm, still growing: not a divergence
    assert check_target_growth(T, q0, np.zeros_like(q0)).verdict is Verdict.INCONCLUSIVE


# ------------------------------------------------------------------ lipschitz
def _linear_probes(slope: float = 2.0, n: int = 50):
    """f(Q) = slope·Q[:3]: ‖∂f/∂Q‖₂ = slope everywhere."""
    pts = np.random.default_rng(0).standard_normal((n, 6))
    return pts, np.full(n, slope)


def test_lipschitz_planted_pair_exceeding_L_is_violated():
    pts, jn = _linear_probes(2.0)
    pair = np.array([[[0.0] * 6, [1e-3] + [0.0] * 5]])
    chk = check_lipschitz(pts, jn, 3.0, times=np.arange(50.0), pairs=pair, pair_quotients=[7.0])
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["quotient"] == 7.0 and chk.counterexample["pair"] == pair[0].tolist()
    assert chk.evidence["estimate"] == 7.0


def test_lipschitz_planted_point_exceeding_L_is_violated_at_its_time():
    pts, jn = _linear_probes(2.0)
    jn[17] = 5.0
    chk = check_lipschitz(pts, jn, 3.0, times=np.arange(50.0) / 10)
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["t"] == pytest.approx(1.7) and chk.counterexample["state"] == pts[17].tolist()


def test_lipschitz_lower_estimate_never_holds_unless_L_is_proven():
    pts, jn = _linear_probes(2.0)
    assert check_lipschitz(pts, jn, 2.5).verdict is Verdict.INCONCLUSIVE  # a given L: not proven by samples
    assert check_lipschitz(pts, jn, 2.0, L_proven=True, L_source="proven").holds  # attained, within rounding
    assert check_lipschitz(pts, jn, 2.0 * (1 - 1e-6), L_proven=True).verdict is Verdict.VIOLATED
    assert check_lipschitz(pts, jn).verdict is Verdict.INCONCLUSIVE  # no L
    jn[3] = np.nan
    assert check_lipschitz(pts, jn, 10.0, L_proven=True).verdict is Verdict.INCONCLUSIVE
    assert check_lipschitz(pts[:0], jn[:0], 10.0, L_proven=True).verdict is Verdict.INCONCLUSIVE


# ------------------------------------------------------------------ input sets and h
def test_input_sets_radii_and_a_planted_agent_beyond_Y2():
    r1, r2 = input_set_radii(1.0, 1.0, 1.0, 0.85, 2.45, 2)
    assert (r1, r2) == pytest.approx((6.85, 2 * (2 + 6.3)))
    K, N = 5, 2
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    q, qd = np.zeros((K, N, 3)), np.zeros((K, N, 3))
    q[3, 1] = [9.0, 0.0, 0.0]  # ‖R_i‖ = 9 for both agents at sample 3, within r2 = 16.6
    target = np.zeros((K, 3))
    args = (np.arange(K), target, target, np.zeros((K, N, 3)), np.zeros((K, N, 3)), q, qd, A)
    kw = dict(alpha1=0.85, alpha2=2.45, q0_bar=1.0, q0d_bar=1.0, c_zeta=1.0)
    assert interaction_input_norms(q, qd, A)[3] == pytest.approx([9.0, 9.0])
    assert check_input_sets(*args, **kw).holds
    q[3, 1] = [20.0, 0.0, 0.0]
    chk = check_input_sets(*args, **kw)
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["t"] == 3.0 and chk.counterexample["norm"] == 20.0
    assert check_input_sets(*args, **(kw | {"c_zeta": None})).verdict is Verdict.INCONCLUSIVE
    q[2, 0, 0] = np.nan
    assert check_input_sets(*args, **kw).verdict is Verdict.INCONCLUSIVE


def test_interaction_finite_violated_at_a_level_pair_never_holds_otherwise():
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    q = np.array([[[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]], [[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]])  # level at 1
    chk = check_interaction_finite(q, np.zeros_like(q), A, mode="paper")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["index"] == 1
    assert check_interaction_finite(q[:1], np.zeros_like(q[:1]), A).verdict is Verdict.INCONCLUSIVE
    assert check_interaction_finite(q, np.zeros_like(q), A, mode="regularized").verdict is Verdict.INCONCLUSIVE
    q[0, 0, 0] = np.nan
    assert check_interaction_finite(q, np.zeros_like(q), A).verdict is Verdict.INCONCLUSIVE
