"""lbgnn_sym.fast_call: numpy-buffer calls equal ordinary calls, and bad input is refused."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from lbgnn_sym.fast_call import BufferedFunction


def _function():
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 2)
    sparse = ca.SX(3, 2)
    sparse[0, 1] = x[0] * y[1, 0]
    sparse[2, 0] = ca.exp(x[2])
    return ca.Function("fc", [x, y], [ca.sin(x) + ca.sum1(ca.vec(y)), y @ y.T, sparse], ["x", "y"], ["a", "b", "c"])


def test_values_equal_an_ordinary_call():
    f = _function()
    call = BufferedFunction(f)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x, y = rng.standard_normal(3), rng.standard_normal((2, 2))
        a, b, c = call(x, y.ravel(order="F"))
        ra, rb, rc = (np.asarray(ca.DM(v).full()) for v in f(x, y))
        assert a.shape == (3,) and b.shape == (2, 2) and c.shape == (3, 2)
        np.testing.assert_array_equal(a, ra.ravel())
        np.testing.assert_array_equal(b, rb)
        np.testing.assert_array_equal(c, rc)  # sparse output densified


def test_outputs_are_copies_and_subsets_work():
    f = _function()
    call = BufferedFunction(f, outputs=[1])
    first = call(np.zeros(3), np.eye(2).ravel())[0]
    call(np.zeros(3), 2 * np.eye(2).ravel())
    np.testing.assert_array_equal(first, np.eye(2))


def test_bad_input_is_refused():
    f = _function()
    call = BufferedFunction(f)
    with pytest.raises(ValueError, match="expects 2 arrays"):
        call(np.zeros(3))
    with pytest.raises(ValueError, match="input 'y' of 'fc' needs 4 values, got 3"):
        call(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="outputs: indices \\[5\\] out of range"):
        BufferedFunction(f, outputs=[5])
    with pytest.raises(ValueError, match="f: expected a casadi.Function"):
        BufferedFunction(np.sin)


def test_integrator_statistics_and_failures_are_reported():
    x = ca.MX.sym("x", 2)
    F = ca.integrator("I", "cvodes", {"x": x, "ode": -x}, 0.0, [0.5, 1.0])
    call = BufferedFunction(F, inputs=[F.index_in("x0")], outputs=[F.index_out("xf")])
    xf = call(np.ones(2))[0]
    np.testing.assert_allclose(xf[:, 1], np.exp(-1.0), rtol=1e-5)
    assert call.stats()["nsteps"] > 0
    G = ca.integrator("G", "cvodes", {"x": x, "ode": x**2}, 0.0, [2.0], {"max_num_steps": 50})
    with pytest.raises(RuntimeError, match="CV_"):
        BufferedFunction(G, inputs=[0], outputs=[0])(np.ones(2))
