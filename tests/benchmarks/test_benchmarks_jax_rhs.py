"""The JAX closed-loop right-hand side (benchmarks.jax_rhs) against the monolithic SX reference.

The reference is ``make_backend("monolithic", loop).rhs_function`` (CasADi SX, written independently
of the JAX code); agreement is checked on random states where the projection
is active and where it is not, and a planted error (a wrong k4) must be found.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("jax")

from benchmarks.jax_rhs import (  # noqa: E402
    TOLERANCE,
    check_jax_rhs,
    jax_rhs_function,
    random_states,
    time_jax_rhs,
)
from sims.backends import make_backend  # noqa: E402
from sims.model.closed_loop import ClosedLoop  # noqa: E402
from sims.model.config import Gains, SimConfig  # noqa: E402

SMALL = dict(n_agents=4, hidden_gnn=(4, 3))


def _active_flags(loop, seed=0):
    X = random_states(loop, 3, seed)
    signals = make_backend("monolithic", loop).signals(X)  # from the monolithic signals Function
    return signals["projection_active"]  # (K, N, 2)


@pytest.mark.parametrize(
    ("phi1", "theta_bar", "formulation"),
    [
        ("gat", 2.0, "local"),
        ("gat", 50.0, "replicas"),
        ("gnn", 50.0, "local"),
        ("gnn", 2.0, "replicas"),
    ],
)
def test_agrees_with_monolithic_rhs(phi1, theta_bar, formulation):
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2="gnn", theta_bar=theta_bar, **SMALL))
    active = _active_flags(loop)
    if theta_bar == 2.0:  # random weights (std 0.3) lie outside the ball of radius 2: projection on for both
        assert active[..., 0].any() and active[..., 1].any()
    else:
        assert not active.any()
    err = check_jax_rhs(loop, n_states=3, seed=0, formulation=formulation)
    assert err <= TOLERANCE


def test_agrees_on_the_paper_interaction_and_a_star_and_is_timed():
    # star: the centre's closed neighbourhood is every agent (M = N), the leaves' is 2 (padding exercised)
    loop = ClosedLoop(
        SimConfig(phi1="gnn", phi2="gnn", topology="star", interaction="paper", n_agents=5, hidden_gnn=(4, 3))
    )
    f = jax_rhs_function(loop)
    assert check_jax_rhs(loop, n_states=2, seed=3, fn=f) <= TOLERANCE
    out = time_jax_rhs(loop, budget_s=0.05, fn=f)
    assert out["compile_s"] > 0 and out["median_s"] > 0 and out["calls"] >= 5
    assert out["evals_per_s"] == pytest.approx(1 / out["median_s"])
    assert out["n_states"] == loop.layout.size


def test_local_terms_skip_the_masked_rows_of_phi2_input():
    # on a path of 8 agents, agent 0's layer-0 input can be nonzero only in the blocks of agents 0, 1, 2
    from benchmarks.jax_rhs import _support_rows

    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", n_agents=8, hidden_gnn=(4, 3)))
    support = np.repeat(loop.net2.adjacency_self.T, 6, axis=0) > 0
    rows, mask = _support_rows(loop.net2, support)
    assert rows[0][mask[0] > 0].tolist() == list(range(18)) + [48]
    assert mask.sum(axis=1).tolist() == [19, 25, 31, 31, 31, 31, 25, 19]


def test_agrees_at_paper_size_gnn_gnn():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn"))
    assert loop.layout.size == 72 + 6 + 6 * (loop.layout.p1 + loop.layout.p2)
    assert check_jax_rhs(loop, n_states=1, seed=0) <= TOLERANCE


def test_planted_wrong_k4_is_detected():
    config = SimConfig(phi1="gnn", phi2="gnn", **SMALL)
    loop = ClosedLoop(config)
    wrong = ClosedLoop(replace(config, gains=replace(Gains(), k4=Gains().k4 * 1.01)))
    f_wrong = jax_rhs_function(wrong)
    err = check_jax_rhs(loop, n_states=2, seed=0, fn=f_wrong)
    assert err > 1e-6
    # the size of the planted error: γ2 Δk4 |θ2 (L_G + I)| on the weight rows
    x = random_states(loop, 1, 0)[0]
    ref = np.asarray(make_backend("monolithic", loop).rhs_function(x)).reshape(-1)
    got = np.asarray(f_wrong(x))
    L = loop.layout
    th2 = x[L.theta2].reshape(config.n_agents, L.p2).T
    A = loop.adjacency
    leak = th2 @ (np.diag(A.sum(1)) - A.T + np.eye(config.n_agents))
    # away from the projection (θ̄ = 50) the difference is exactly −γ2 Δk4 θ2 (L_G + I)
    expected = -Gains().gamma2 * (Gains().k4 * 0.01) * leak.T.reshape(-1)
    np.testing.assert_allclose(got[L.theta2] - ref[L.theta2], expected, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(got[: L.theta2.start], ref[: L.theta2.start], rtol=0, atol=1e-12)


def test_nan_is_never_a_pass():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL))
    err = check_jax_rhs(
        loop, n_states=1, seed=0, fn=lambda x: np.asarray(make_backend("monolithic", loop).rhs_function(x)) * np.nan
    )
    assert math.isnan(err) and not err <= TOLERANCE


def test_bad_input():
    with pytest.raises(ValueError, match="loop"):
        jax_rhs_function("not a loop")
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL))
    with pytest.raises(ValueError, match="budget_s"):
        time_jax_rhs(loop, budget_s=0.0)
    with pytest.raises(ValueError, match="x"):
        jax_rhs_function(loop)(np.zeros(loop.layout.size + 1))
    with pytest.raises(ValueError, match="formulation"):
        jax_rhs_function(loop, "dense")
    with pytest.raises(ValueError, match="n_states"):
        random_states(loop, 0)
