"""The bounded oscillator target (lbgnn_sym.targets): invariant, closed form, proven bounds, Lipschitz constant."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.paper.dynamics import CASADI, drift_jacobian, target_drift
from lbgnn_sym.paper.setting import Q0_INITIAL, Q0D_INITIAL
from lbgnn_sym.targets import TARGETS, OscillatorTarget, PaperTarget, make_target

PAPER_START = np.array([*Q0_INITIAL, *Q0D_INITIAL])
#: A default oscillator and an off-centre, faster one.
OSCILLATORS = [OscillatorTarget(), OscillatorTarget(omega=1.7, centre=(2.0, -1.0, 0.5))]


def _rk4(target, Q, dt, steps):
    """Classical RK4 of Q̇ = [q̇0; f(Q0)], every state kept: (steps + 1, 6)."""

    def rhs(x):
        return np.concatenate([x[3:], target.drift(x)])

    out = [Q]
    for _ in range(steps):
        k1 = rhs(Q)
        k2 = rhs(Q + 0.5 * dt * k1)
        k3 = rhs(Q + 0.5 * dt * k2)
        k4 = rhs(Q + dt * k3)
        Q = Q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(Q)
    return np.array(out)


@pytest.mark.parametrize("osc", OSCILLATORS)
def test_energy_is_invariant_along_the_exact_solution_and_rk4(osc):
    period = 2 * np.pi / osc.omega
    t = np.linspace(0.0, 3 * period, 3001)
    E0 = osc.energy(PAPER_START)
    assert np.max(np.abs(osc.energy(osc.exact_solution(PAPER_START, t)) - E0)) / E0 < 1e-12
    dt = period / 2000  # ω dt ≈ 3e-3: RK4's energy error ~ (ω dt)⁴ per period
    traj = _rk4(osc, PAPER_START, dt, 4000)
    assert np.max(np.abs(osc.energy(traj) - E0)) / E0 < 1e-8
    assert np.max(np.abs(traj - osc.exact_solution(PAPER_START, dt * np.arange(4001)))) < 1e-7


@pytest.mark.parametrize("osc", OSCILLATORS)
def test_the_exact_solution_satisfies_the_ode_by_finite_differences(osc):
    t = np.linspace(0.0, 10.0, 41)
    h = 1e-4
    X = osc.exact_solution(PAPER_START, t)
    Xp, Xm = osc.exact_solution(PAPER_START, t + h), osc.exact_solution(PAPER_START, t - h)
    qdd = (Xp[:, :3] - 2 * X[:, :3] + Xm[:, :3]) / h**2
    assert np.max(np.abs(qdd - osc.drift(X))) < 1e-5 * max(1.0, osc.omega**2 * 20)
    assert np.max(np.abs((Xp[:, :3] - Xm[:, :3]) / (2 * h) - X[:, 3:])) < 1e-6  # q̇0 is the derivative of q0
    assert np.array_equal(osc.exact_solution(PAPER_START, 0.0), PAPER_START)
    assert osc.exact_solution(PAPER_START, 1.0).shape == (6,)


@pytest.mark.parametrize("osc", OSCILLATORS)
def test_the_proven_bounds_hold_on_a_dense_sample_and_match_the_exact_extent(osc):
    t = np.linspace(0.0, 4 * 2 * np.pi / osc.omega, 40001)
    X = osc.exact_solution(PAPER_START, t)
    pos, speed = np.linalg.norm(X[:, :3], axis=1), np.linalg.norm(X[:, 3:], axis=1)
    q_bar, qd_bar = osc.proven_bounds(PAPER_START)
    assert (q_bar, qd_bar) == (osc.position_bound(PAPER_START), osc.speed_bound(PAPER_START))
    assert pos.max() <= q_bar and speed.max() <= qd_bar
    radius, top_speed = osc.orbit_extent(PAPER_START)  # the exact suprema, below the energy bounds here
    assert np.linalg.norm(X[:, :3] - osc.centre, axis=1).max() == pytest.approx(radius, rel=1e-6)
    assert speed.max() == pytest.approx(top_speed, rel=1e-6)
    assert radius <= qd_bar / osc.omega and top_speed <= qd_bar


@pytest.mark.parametrize("osc", OSCILLATORS)
def test_the_bounds_are_attained_when_the_orbit_is_a_segment_through_the_centre(osc):
    # q̇0(0) parallel to q0(0) − c: the orbit passes through c, where the speed is sqrt(E), and c = 0 or
    # parallel to the segment makes ‖q0‖ reach ‖c‖ + sqrt(E)/ω
    c = np.asarray(osc.centre)
    d = np.array([1.0, -2.0, 2.0]) if not c.any() else c / np.linalg.norm(c)
    start = np.concatenate([c + 3.0 * d, -0.8 * d])
    t = np.linspace(0.0, 3 * 2 * np.pi / osc.omega, 60001)
    X = osc.exact_solution(start, t)
    q_bar, qd_bar = osc.proven_bounds(start)
    speed, pos = np.linalg.norm(X[:, 3:], axis=1), np.linalg.norm(X[:, :3], axis=1)
    assert speed.max() <= qd_bar and pos.max() <= q_bar * (1 + 1e-12)
    assert speed.max() >= qd_bar * (1 - 1e-3) and pos.max() >= q_bar * (1 - 1e-3)
    assert osc.orbit_extent(start) == pytest.approx((qd_bar / osc.omega, qd_bar), rel=1e-12)


@pytest.mark.parametrize("osc", OSCILLATORS)
def test_the_lipschitz_ratio_never_exceeds_omega_squared_and_reaches_it(osc):
    rng = np.random.default_rng(0)
    Q, P = 10 * rng.normal(size=(2000, 6)), 10 * rng.normal(size=(2000, 6))
    L = osc.lipschitz_constant()
    assert L == osc.omega**2 == osc.proven_lipschitz()

    def ratio(A, B):
        return np.linalg.norm(osc.drift(A) - osc.drift(B), axis=1) / np.linalg.norm(A - B, axis=1)

    assert ratio(Q, P).max() <= L * (1 + 1e-12)
    P[:, 3:] = Q[:, 3:]  # equal velocities: the ratio is ω² exactly
    assert np.allclose(ratio(Q, P), L, rtol=1e-12, atol=0)
    assert np.allclose(np.linalg.norm(osc.drift_jacobian(Q[:50]), ord=2, axis=(1, 2)), L, rtol=1e-14)


@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
@pytest.mark.parametrize("osc", OSCILLATORS)
def test_casadi_and_numpy_drifts_agree(osc, symbol):
    x = symbol.sym("Q0", 6)
    F = ca.Function("f", [x], [osc.drift_expression(x)])
    G = ca.Function("g", [x], [ca.vertcat(*osc.drift_terms(*[x[k] for k in range(6)], ops=CASADI))])
    J = ca.Function("J", [x], [ca.jacobian(osc.drift_expression(x), x)])
    rng = np.random.default_rng(1)
    for Q in 20 * rng.normal(size=(20, 6)):
        assert np.max(np.abs(np.asarray(F(Q)).ravel() - osc.drift(Q))) <= 1e-14 * max(1.0, np.abs(Q).max())
        assert np.array_equal(np.asarray(F(Q)), np.asarray(G(Q)))
        assert np.allclose(np.asarray(J(Q)), osc.drift_jacobian(Q[None])[0], rtol=0, atol=1e-15)


def test_numpy_shapes_and_bad_input():
    osc = OscillatorTarget()
    assert osc.drift(PAPER_START).shape == (3,) and osc.drift(np.tile(PAPER_START, (4, 1))).shape == (4, 3)
    assert isinstance(osc.energy(PAPER_START), float) and osc.energy(np.zeros((5, 6))).shape == (5,)
    assert osc.energy(PAPER_START) == pytest.approx(5.0 + 0.25 * 113.0)  # ‖q̇0‖² + ω²‖q0‖²
    for bad, name in ((np.zeros(5), "Q0"), (np.zeros((2, 3, 6)), "Q0"), ([np.nan] * 6, "Q0"), ("abc", "Q0")):
        with pytest.raises(ValueError, match=name):
            osc.drift(bad)
    with pytest.raises(ValueError, match="Q0_initial"):
        osc.position_bound(np.zeros(3))
    with pytest.raises(ValueError, match="t"):
        osc.exact_solution(PAPER_START, np.zeros((2, 2)))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"omega": -1.0}, "omega"),
        ({"omega": 0.0}, "omega"),
        ({"omega": float("nan")}, "omega"),
        ({"omega": "fast"}, "omega"),
        ({"centre": (1.0, 2.0)}, "centre"),
        ({"centre": "abc"}, "centre"),
        ({"centre": (0.0, float("inf"), 0.0)}, "centre"),
        ({"centre": 3.0}, "centre"),
    ],
)
def test_bad_fields_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        OscillatorTarget(**kwargs)


def test_the_paper_target_delegates_and_proves_nothing():
    paper = make_target("paper")
    assert isinstance(paper, PaperTarget) and paper.name == TARGETS[0] == "paper"
    Q = np.random.default_rng(2).normal(size=(6, 6))
    assert np.array_equal(paper.drift(Q), target_drift(Q))
    assert np.array_equal(paper.drift_jacobian(Q), drift_jacobian(Q))
    assert paper.proven_bounds(PAPER_START) is None and paper.proven_lipschitz() is None
    osc = make_target("oscillator", omega=0.8)
    assert isinstance(osc, OscillatorTarget) and osc.omega == 0.8 and osc.centre == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="^target: "):
        make_target("foo")


def test_drift_norm_bound_covers_the_ball_and_is_attained():
    """sup ‖f‖ over ‖Q0‖ ≤ R is ω²(R + ‖c‖), reached at q0 = −R c/‖c‖, q̇0 = 0."""
    target = OscillatorTarget(omega=0.7, centre=(1.0, -2.0, 0.5))
    c = np.array(target.centre)
    R = 3.0
    rng = np.random.default_rng(4)
    Q = rng.standard_normal((2000, 6))
    Q *= R * rng.uniform(0, 1, (2000, 1)) ** (1 / 6) / np.linalg.norm(Q, axis=1, keepdims=True)
    bound = target.drift_norm_bound(R)
    assert np.linalg.norm(target.drift(Q), axis=1).max() <= bound
    worst = np.concatenate([-R * c / np.linalg.norm(c), np.zeros(3)])
    assert np.linalg.norm(target.drift(worst)) == pytest.approx(bound, rel=1e-14)
    assert PaperTarget().drift_norm_bound(R) is None
