"""Outward-rounded interval evaluation of SX Functions (lbgnn_sym.intervals)."""

from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.intervals import (
    IntervalError,
    IntervalFunction,
    frobenius_upper,
    is_enclosure,
    perron_upper,
    sum_upper,
)


def _mixed_function() -> ca.Function:
    """Every instruction kind the network Hessians use, and a few more."""
    x = ca.SX.sym("x", 3)
    e = [
        ca.tanh(x[0] * x[1]) + x[2] ** 2,
        ca.exp(x[0] - x[1]) / (2 + x[2] * x[2]),
        ca.sqrt(1 + x[0] ** 2) - ca.log(3 + ca.tanh(x[1])),
        ca.fmax(x[0], x[1]) * ca.fmin(x[1], x[2]) - 2 * x[0],
        ca.fabs(x[0] - x[2]) + ca.atan(x[1]) + ca.if_else(x[0] <= x[1], x[2], 0.0),
        1 / (4 + x[0] * x[1]) - x[0] * x[0] * x[1],
        ca.sinh(x[2] / 3) + ca.asinh(x[0]),
    ]
    return ca.Function("mixed", [x], [ca.vertcat(*e)])


def test_true_values_lie_in_the_enclosure_at_many_random_points():
    fn = _mixed_function()
    F = IntervalFunction(fn)
    rng = np.random.default_rng(0)
    centre = rng.uniform(-1, 1, (3, 300))
    width = 10.0 ** rng.uniform(-12, -0.5, (1, 300))
    ((lo, hi),) = F([centre - width], [centre + width])
    assert is_enclosure(lo, hi)
    mapped = fn.map(300 * 20)
    pts = np.repeat(centre, 20, axis=1) + np.repeat(width, 20, axis=1) * rng.uniform(-1, 1, (3, 6000))
    pts[:, ::20] = np.repeat(centre - width, 1, axis=1)  # box corners too
    vals = np.asarray(mapped(pts))
    lo_r, hi_r = np.repeat(lo, 20, axis=1), np.repeat(hi, 20, axis=1)
    assert np.all(vals >= lo_r) and np.all(vals <= hi_r)


def test_network_hessian_enclosures_contain_the_exact_values():
    from lbgnn_sym.graph import named_graph
    from lbgnn_sym.networks import make_network

    for arch in ("gnn", "dnn"):
        net = make_network(arch, named_graph("path", 2), 1, 1, (2,))
        kappa, theta, phi = net.symbols
        fn = ca.Function("h", [kappa, theta], [ca.densify(ca.hessian(phi[0, 0], theta[:, 0])[0])])
        F = IntervalFunction(fn)
        rng = np.random.default_rng(1)
        k0, t0 = rng.standard_normal((kappa.numel(), 50)), rng.standard_normal((theta.numel(), 50))
        w = 1e-3
        ((lo, hi),) = F([k0 - w, t0 - w], [k0 + w, t0 + w])
        for b in range(50):
            for _ in range(4):
                kk = k0[:, b] + rng.uniform(-w, w, k0.shape[0])
                tt = t0[:, b] + rng.uniform(-w, w, t0.shape[0])
                v = np.array(
                    ca.DM(fn(kk.reshape(kappa.shape, order="F"), tt.reshape(theta.shape, order="F"))).nonzeros()
                )
                assert np.all(v >= lo[:, b]) and np.all(v <= hi[:, b])


def test_rounding_is_outward_on_planted_sums_and_products():
    x = ca.SX.sym("x", 2)
    F = IntervalFunction(ca.Function("f", [x], [ca.vertcat(x[0] + x[1], x[0] * x[1], x[0] / x[1])]))
    a, b = 0.1, 0.2
    ((lo, hi),) = F([np.array([[a], [b]])], [np.array([[a], [b]])])
    exact = [Fraction(a) + Fraction(b), Fraction(a) * Fraction(b), Fraction(a) / Fraction(b)]
    for k, e in enumerate(exact):
        assert Fraction(float(lo[k, 0])) <= e <= Fraction(float(hi[k, 0]))
        assert lo[k, 0] < hi[k, 0]  # a point interval widens: the float result is not trusted


def test_square_of_one_register_is_nonnegative_and_tight():
    x = ca.SX.sym("x")
    F = IntervalFunction(ca.Function("f", [x], [x * x]))
    ((lo, hi),) = F([np.array([[-1.0]])], [np.array([[2.0]])])
    assert lo[0, 0] == 0.0 and 4.0 <= hi[0, 0] < 4.0 + 1e-14


def test_transcendental_ranges_are_clipped():
    x = ca.SX.sym("x")
    F = IntervalFunction(ca.Function("f", [x], [ca.vertcat(ca.tanh(x), ca.exp(x))]))
    ((lo, hi),) = F([np.array([[-50.0]])], [np.array([[50.0]])])
    assert lo[0, 0] >= -1 and hi[0, 0] <= 1
    assert lo[1, 0] >= 0


def test_division_by_an_interval_holding_zero_is_nan_not_a_number():
    x = ca.SX.sym("x")
    F = IntervalFunction(ca.Function("f", [x], [1 / x, 3.0 / (x + 0.5)]))
    outs = F([np.array([[-1.0]])], [np.array([[1.0]])])
    for lo, hi in outs:
        assert np.isnan(lo).all() and np.isnan(hi).all()
        assert not is_enclosure(lo, hi)


def test_nan_is_not_hidden_by_a_comparison():
    x = ca.SX.sym("x")
    F = IntervalFunction(ca.Function("f", [x], [ca.if_else(1 / x <= 0.0, 1.0, 2.0)]))
    ((lo, hi),) = F([np.array([[-1.0]])], [np.array([[1.0]])])
    assert np.isnan(lo).all()


def test_unknown_instruction_is_refused():
    x = ca.SX.sym("x")
    with pytest.raises(IntervalError, match="OP_SIN"):
        IntervalFunction(ca.Function("f", [x], [ca.sin(x)]))


def test_bad_boxes_are_refused():
    x = ca.SX.sym("x", 2)
    F = IntervalFunction(ca.Function("f", [x], [x[0] + x[1]]))
    with pytest.raises(ValueError, match="lo"):
        F([np.array([[1.0], [0.0]])], [np.array([[0.0], [1.0]])])
    with pytest.raises(ValueError, match="finite"):
        F([np.array([[np.nan], [0.0]])], [np.array([[0.0], [1.0]])])


def test_rounded_reductions_are_upper_bounds():
    rng = np.random.default_rng(2)
    for _ in range(50):
        M = rng.random((6, 6))
        M = M + M.T
        assert perron_upper(M) >= np.max(np.linalg.eigvalsh(M))
        assert perron_upper(M) <= np.max(np.linalg.eigvalsh(M)) * (1 + 1e-6)
        v = rng.standard_normal(40)
        assert frobenius_upper(v - 1e-3, v + 1e-3) >= np.linalg.norm(v)
        assert sum_upper(np.abs(v)) >= float(sum(Fraction(float(a)) for a in np.abs(v)))
    assert np.isnan(perron_upper(np.array([[np.nan, 0.0], [0.0, 1.0]])))
