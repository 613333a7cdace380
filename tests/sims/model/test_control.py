"""The projection (eq. proj, Lavretsky–Gibson form) and the feedback terms of sims.model.control."""

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.graph import named_graph
from sims.model.control import observer_feedback, projection, projection_boundary

THETA_BAR, EPS = 5.0, 0.1


def test_projection_is_identity_inside_the_inner_ball():
    rng = np.random.default_rng(0)
    theta = rng.standard_normal((7, 4))
    theta *= (THETA_BAR / np.sqrt(1 + EPS)) * 0.999 / np.linalg.norm(theta, axis=0)  # just inside
    y = rng.standard_normal((7, 4)) * 10
    out, active = projection(theta, y, THETA_BAR, EPS)
    assert np.array_equal(out, y) and not active.any()


def test_projection_on_the_sphere_is_tangent_and_inward_directions_pass():
    rng = np.random.default_rng(1)
    theta = rng.standard_normal((7, 6))
    theta *= THETA_BAR / np.linalg.norm(theta, axis=0)  # on the sphere: f = 1
    assert np.allclose(projection_boundary(np.sum(theta**2, axis=0), THETA_BAR, EPS), 1.0)
    y = rng.standard_normal((7, 6))
    y[:, :3] = theta[:, :3] + 0.1 * y[:, :3]  # outward
    y[:, 3:] = -theta[:, 3:] + 0.1 * y[:, 3:]  # inward
    out, active = projection(theta, y, THETA_BAR, EPS)
    assert active.tolist() == [[1, 1, 1, 0, 0, 0]]
    assert np.allclose(np.sum(theta[:, :3] * out[:, :3], axis=0), 0.0, atol=1e-12)  # tangent
    assert np.array_equal(out[:, 3:], y[:, 3:])
    # in the boundary layer the outward component is scaled by (1 - f)
    th = theta[:, :1] * 0.98
    f = projection_boundary(np.sum(th**2), THETA_BAR, EPS)
    assert 0 < f < 1
    o, _ = projection(th, y[:, :1], THETA_BAR, EPS)

    def radial(v):
        return float(th[:, 0] @ v[:, 0])

    assert radial(o) == pytest.approx((1 - f) * radial(y[:, :1]), rel=1e-12)


def test_projection_keeps_the_ball_invariant_under_an_outward_push():
    """θ̇ = Proj(θ, c) with a constant outward c, integrated by CVODES: ‖θ‖ stays ≤ θ̄."""
    p = 5
    th = ca.SX.sym("th", p, 1)
    c = np.array([3.0, -1.0, 2.0, 0.5, 4.0])
    ode, _ = projection(th, ca.DM(c), THETA_BAR, EPS)
    grid = np.linspace(0.05, 20, 400)
    F = ca.integrator("F", "cvodes", {"x": th, "ode": ode}, 0, grid, {"abstol": 1e-10, "reltol": 1e-10})
    xs = np.asarray(F(x0=np.zeros(p))["xf"])
    norms = np.linalg.norm(xs, axis=0)
    assert norms.max() <= THETA_BAR * (1 + 1e-7)
    assert norms[-1] > THETA_BAR / np.sqrt(1 + EPS)  # it did reach the boundary layer
    # without the projection the weights would leave the ball by t = 20
    assert np.linalg.norm(20 * c) > THETA_BAR


def test_symbolic_and_numpy_projection_agree():
    rng = np.random.default_rng(2)
    theta = rng.standard_normal((6, 5)) * 2.45
    y = rng.standard_normal((6, 5))
    T, Y = ca.SX.sym("t", 6, 5), ca.SX.sym("y", 6, 5)
    out, act = projection(T, Y, THETA_BAR, EPS)
    fn = ca.Function("p", [T, Y], [out, act])
    o, a = fn(theta, y)
    ref_o, ref_a = projection(theta, y, THETA_BAR, EPS)
    assert np.allclose(np.asarray(o), ref_o, rtol=1e-14, atol=1e-14)
    assert np.array_equal(np.asarray(a), ref_a)


def test_observer_feedback_by_hand():
    A = named_graph("path", 3)
    b = np.array([1.0, 0.0, 0.0])
    rng = np.random.default_rng(4)
    qh, qhd = rng.standard_normal((3, 3)), rng.standard_normal((3, 3))  # columns = agents
    q0, q0d = rng.standard_normal(3), rng.standard_normal(3)
    a1 = 0.85
    s1 = observer_feedback(qh, qhd, q0, q0d, A, b, a1)
    want0 = (q0d - qhd[:, 0]) + (qhd[:, 1] - qhd[:, 0]) + a1 * (qh[:, 1] - qh[:, 0]) + a1 * (q0 - qh[:, 0])
    want1 = (qhd[:, 0] - qhd[:, 1]) + (qhd[:, 2] - qhd[:, 1]) + a1 * ((qh[:, 0] - qh[:, 1]) + (qh[:, 2] - qh[:, 1]))
    assert np.allclose(s1[:, 0], want0) and np.allclose(s1[:, 1], want1)


def test_observer_feedback_is_H_times_r1():
    """s1 = ℋ r1 with ℋ = (L_G + B) ⊗ I_3 and r1,i = q̃̇_i + α1 q̃_i.

    Eqs. aux-state-est-error, graph-interaction-matrix.
    """
    from lbgnn_sym.graph import interaction_matrix

    A = named_graph("tree", 5)
    b = np.array([0.0, 1.0, 0.0, 1.0, 0.0])
    rng = np.random.default_rng(7)
    qh, qhd = rng.standard_normal((3, 5)), rng.standard_normal((3, 5))
    q0, q0d = rng.standard_normal(3), rng.standard_normal(3)
    r1 = (q0d[:, None] - qhd) + 0.85 * (q0[:, None] - qh)  # columns = agents
    want = interaction_matrix(A, b, 3) @ r1.T.reshape(-1)
    got = observer_feedback(qh, qhd, q0, q0d, A, b, 0.85)
    assert np.allclose(got.T.reshape(-1), want, rtol=1e-13, atol=1e-13)
