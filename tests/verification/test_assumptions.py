import numpy as np
import pytest

from lbgnn_sym.verdict import Verdict
from verification import assumptions as asm


@pytest.fixture(scope="module")
def traj():
    return asm.target_trajectory(t_final=120.0)


def test_target_grows_without_bound_on_the_papers_horizon(traj):
    chk = asm.check_target_bound(traj)
    assert chk.name == "target-growth"  # the paper gives no q̄0, q̄̇0: the rule for no known bounds
    assert chk.verdict is Verdict.VIOLATED
    assert chk.evidence["max_norm_q0_in_window"] > 500  # the paper's own target reaches about 1e3 m
    assert chk.evidence["growth_in_window"] > 10 and chk.evidence["monotone_growth_tail"]
    assert chk.counterexample["t"] == 60.0 and chk.counterexample["q0"] == [-3.0, 2.0, 10.0]


def test_the_drift_stays_bounded_while_the_state_grows(traj):
    """‖f(Q0)‖ is the acceleration: a second computation by finite differences of the stored velocity."""
    chk = asm.check_target_bound(traj)
    in_h = traj.t <= 60.0
    acc = np.diff(traj.Q0[in_h, 3:], axis=0) / np.diff(traj.t[in_h])[:, None]
    fd_max = float(np.linalg.norm(acc, axis=1).max())
    assert chk.evidence["max_f_norm_within_horizon"] == pytest.approx(fd_max, rel=0.02)
    assert chk.evidence["max_f_norm_within_horizon"] < 5 < float(np.linalg.norm(traj.Q0[in_h, 3:], axis=1).max())
    assert "sampled maximum" in chk.reason and "3.73 m/s²" in chk.reason


def test_bounded_target_is_not_called_violated():
    # a planted bounded trajectory (constant state) must not be reported violated — nor holds
    t = np.linspace(0, 120, 241)
    Q = np.tile([1.0, 2.0, 3.0, 0.0, 0.0, 0.0], (t.size, 1))
    chk = asm.check_target_bound(asm.TargetTrajectory(t, Q))
    assert chk.verdict is Verdict.INCONCLUSIVE


def test_nan_trajectory_is_inconclusive():
    t = np.linspace(0, 120, 11)
    Q = np.full((11, 6), np.nan)
    assert asm.check_target_bound(asm.TargetTrajectory(t, Q)).verdict is Verdict.INCONCLUSIVE


def test_drift_jacobian_matches_finite_differences():
    from lbgnn_sym.paper.dynamics import target_drift

    Q = np.random.default_rng(0).standard_normal((4, 6)) + 2.0
    J = asm.drift_jacobian(Q)
    eps = 1e-6
    for k in range(4):
        fd = np.stack(
            [(target_drift(Q[k] + eps * e) - target_drift(Q[k] - eps * e)) / (2 * eps) for e in np.eye(6)], axis=1
        )
        assert np.allclose(J[k], fd, atol=1e-7)
    # hand-computed entries: ∂z̈0/∂ẋ0 = −ż0, ∂z̈0/∂ż0 = −ẋ0, ∂ẍ0/∂ż0 = −2 sin(2 ż0)
    assert np.isclose(J[0][2, 3], -Q[0, 5]) and np.isclose(J[0][2, 5], -Q[0, 3])
    assert np.isclose(J[0][0, 5], -2 * np.sin(2 * Q[0, 5]))


def test_lipschitz_against_a_given_L(traj):
    est = asm.check_lipschitz_along_target(traj)
    assert est.verdict is Verdict.INCONCLUSIVE
    need = est.evidence["estimate"]
    assert need == est.evidence["max_jacobian_norm"] and est.evidence["max_jacobian_at"]["t"] == pytest.approx(17.05)
    low = asm.check_lipschitz_along_target(traj, L=1.0)  # the verify-gains example L
    assert low.verdict is Verdict.VIOLATED and low.counterexample["t"] == pytest.approx(17.05)
    # an L above the sampled lower bound is consistent, not proven: inconclusive (it was 'holds' before)
    above = asm.check_lipschitz_along_target(traj, L=need * 1.01)
    assert above.verdict is Verdict.INCONCLUSIVE and "cannot show" in above.reason


def test_interaction_is_not_continuous():
    chk = asm.check_interaction_continuity()
    assert chk.name == "h-continuous" and chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["agent"] == 0 and chk.counterexample["q"] == [[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]
    assert np.isfinite(chk.evidence["h_regularized_agent0"]).all()


def test_level_phases_and_initial_levels():
    phases = asm.level_phases(6)
    assert np.allclose(phases, [0.0, 30.0])  # multiples of 30° put two hexagon vertices level
    assert asm.check_initial_levels(phase_deg=0.0).verdict is Verdict.VIOLATED
    ok = asm.check_initial_levels(phase_deg=15.0)
    assert ok.verdict is Verdict.HOLDS and ok.evidence["min_abs_dy_m"] > 1.0
