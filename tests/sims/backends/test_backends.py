"""sims.backends (local and compiled): the local-kernel right-hand side against the monolithic SX one.

The reference is ``_backend(ClosedLoop, "monolithic").rhs_function`` (one SX Function built from
``sims.model.control.network_terms`` with whole-graph ``jtimes``), a formulation
written independently of the per-agent kernels under test.
"""

from __future__ import annotations

import functools
import shutil

import casadi as ca
import numpy as np
import pytest
from helpers import SMALL_LOOP, random_states

from sims.backends import make_backend
from sims.backends.compiled import CompiledBackend
from sims.backends.kernels import check_supported
from sims.model.closed_loop import ClosedLoop
from sims.model.config import RHS_DEFAULT, SimConfig
from sims.solve.adapter import VectorField
from sims.solve.integrate import simulate
from sims.solve.methods import method_for


def _backend(loop, name=None):
    """The backend ``name`` (default ``loop.config.rhs``) of ``loop``, built once per loop and name."""
    return _built_backend(loop, name or loop.config.rhs)


@functools.cache
def _built_backend(loop, name):
    return make_backend(name, loop)


def _max_rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


@pytest.mark.parametrize(
    "phi1, phi2, topology",
    [
        ("gat", "gnn", "path"),
        ("gnn", "gnn", "path"),
        ("dnn", "dnn", "path"),
        ("gat", "gnn", "star"),
        ("gnn", "gat", "ring"),
    ],
)
def test_local_rhs_equals_the_monolithic_rhs(phi1, phi2, topology):
    loop = ClosedLoop(SimConfig(phi1=phi1, phi2=phi2, topology=topology, rhs="local", **SMALL_LOOP))
    ref, fast = _backend(loop, "monolithic").rhs_function, _backend(loop).ode_function
    assert fast is _backend(loop, "local").rhs_function
    for x in random_states(loop, seed=7):
        a = np.asarray(fast(x), dtype=float).ravel()
        b = np.asarray(ref(x), dtype=float).ravel()
        assert np.all(np.isfinite(b)) and np.max(np.abs(b)) > 1e-3  # a non-trivial comparison
        # the weight block is exercised too (not only the small state)
        wb = slice(loop.layout.theta1.start, None)
        assert np.max(np.abs(b[wb])) > 1e-4
        assert _max_rel(a, b) < 1e-12


def test_depth_other_than_two_is_refused_for_message_passing():
    loop = ClosedLoop(SimConfig(hidden_gnn=(3, 3, 3), rhs="local", n_agents=3))
    with pytest.raises(ValueError, match="covers GNN/GAT with two hidden layers"):
        _ = _backend(loop).ode_function
    check_supported(ClosedLoop(SimConfig(phi1="dnn", phi2="dnn", hidden_dnn=(2, 2, 2), n_agents=3)).net1)


def test_short_run_local_matches_monolithic():
    base = SimConfig(phi1="gat", phi2="gnn", t_final=0.3, dt_out=0.05, chunk_time=0.3, rhs="monolithic", **SMALL_LOOP)
    mono = simulate(base, progress=False)
    local = simulate(base.with_(rhs="local"), progress=False)
    assert mono.completed and local.completed
    assert local.stats["rhs"] == "local" and mono.stats["rhs"] == "monolithic"
    for name in ("q", "qd", "qhat0", "qhat0d", "theta1", "theta2", "u"):
        a, b = getattr(local, name), getattr(mono, name)
        assert np.max(np.abs(a - b)) <= 1e-8 * max(1.0, np.max(np.abs(b))), name
    assert abs(local.stats["n_steps"] - mono.stats["n_steps"]) <= 2


def test_local_jacobian_vector_products_drive_bdf_gmres():
    """BDF-GMRES uses the callback's forward mode: the local run must match the monolithic one."""
    base = SimConfig(
        phi1="gnn",
        phi2="gnn",
        t_final=0.1,
        dt_out=0.05,
        chunk_time=0.1,
        method="cvodes-bdf-gmres",
        n_agents=3,
        hidden_gnn=(3, 2),
        rhs="monolithic",
    )
    mono = simulate(base, progress=False)
    local = simulate(base.with_(rhs="local"), progress=False)
    assert mono.completed and local.completed
    assert np.max(np.abs(local.theta2 - mono.theta2)) < 1e-8
    loop = ClosedLoop(base.with_(rhs="local"))
    x = random_states(loop, seed=3, count=1)[0]
    v = np.random.default_rng(4).normal(size=x.size)
    fwd = VectorField(_backend(loop), method_for("cvodes-bdf-gmres")).callback.get_forward(1, "", [], [], {})
    jv = np.asarray(fwd(x, _backend(loop).ode_function(x), v), dtype=float).ravel()
    h = 1e-6
    fd = (
        np.asarray(_backend(loop).ode_function(x + h * v)) - np.asarray(_backend(loop).ode_function(x - h * v))
    ).ravel() / (2 * h)
    assert np.max(np.abs(jv - fd)) < 1e-5 * max(1.0, np.max(np.abs(fd)))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_compiled_variant_agrees_and_hits_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(tmp_path))
    cfg = SimConfig(phi1="gat", phi2="gnn", rhs="local-compiled", n_agents=3, hidden_gnn=(3, 2))
    cold_loop = ClosedLoop(cfg)
    cold = _backend(cold_loop).ode_function
    assert cold.compile_info.cached is False and cold.compile_info.compile_time_s > 0
    assert str(tmp_path) in cold.compile_info.library
    warm = _backend(ClosedLoop(cfg)).ode_function
    assert warm.compile_info.cached is True and warm.compile_info.compile_time_s == 0.0
    for x in random_states(cold_loop, seed=11, count=2):
        ref = np.asarray(_backend(cold_loop, "monolithic").rhs_function(x), dtype=float).ravel()
        assert _max_rel(np.asarray(warm(x), dtype=float).ravel(), ref) < 1e-12
    # the same through the library entry point and through simulate
    assert make_backend("local-compiled", cold_loop, cache_dir=tmp_path).ode_function.compile_info.cached is True
    res = simulate(cfg.with_(t_final=0.1, dt_out=0.05, chunk_time=0.1), progress=False)
    assert res.completed and res.stats["rhs_compile"]["cached"] is True


def test_config_field_validation_and_backward_compatible_dict():
    with pytest.raises(ValueError, match="rhs: expected one of monolithic, local, local-compiled"):
        SimConfig(rhs="jax")
    assert "rhs" not in SimConfig().to_dict()  # stored pre-field configurations still compare equal
    d = SimConfig(rhs="local").to_dict()
    assert d["rhs"] == "local" and SimConfig.from_dict(d).rhs == "local"
    assert SimConfig.from_dict(SimConfig().to_dict()).rhs == RHS_DEFAULT == "auto"
    assert SimConfig(rhs="monolithic").to_dict()["rhs"] == "monolithic"


def test_cli_accepts_rhs(tmp_path, capsys):
    import argparse

    from sims.cli.simulate import add_run_arguments, config_from_args

    p = argparse.ArgumentParser()
    add_run_arguments(p)
    assert config_from_args(p.parse_args(["--rhs", "local-compiled"])).rhs == "local-compiled"
    with pytest.raises(ValueError, match="rhs"):
        config_from_args(p.parse_args(["--rhs", "fast"]))


def test_local_signals_match_the_monolithic_ones_with_the_projection_on():
    from sims.model.closed_loop import SIGNAL_NAMES

    # θ̄ = 2 puts the random weights (norm ≈ 2.5–3.7) outside the ball, so the flags switch on where θᵀℵ > 0
    cfg = SimConfig(phi1="gat", phi2="gnn", rhs="local", theta_bar=2.0, **SMALL_LOOP)
    loop, mono = ClosedLoop(cfg), ClosedLoop(cfg.with_(rhs="monolithic"))
    X = np.stack(random_states(loop, seed=21, count=4))
    got, ref = _backend(loop).signals(X), _backend(mono).signals(X)
    for k in ("u", "phi1", "phi2", "qhat0dd", "h"):
        assert got[k].shape == (4, cfg.n_agents, 3) and _max_rel(got[k], ref[k]) < 1e-12, k
    np.testing.assert_array_equal(got["projection_active"], ref["projection_active"])
    assert got["projection_active"].any() and not got["projection_active"].all()
    assert _backend(loop).signals_function.name_out() == list(SIGNAL_NAMES)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_library_called_from_c_equals_the_callback_path(tmp_path, monkeypatch):
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(tmp_path))
    cfg = SimConfig(
        phi1="gnn", phi2="gnn", rhs="local-compiled", t_final=0.2, dt_out=0.05, chunk_time=0.1, **SMALL_LOOP
    )
    direct = simulate(cfg, progress=False)
    assert direct.stats["rhs_called_from"] == "C" and direct.stats["n_rhs"] >= direct.stats["n_steps"] > 0
    # the same library through the Python callback (forced), same arithmetic -> identical trajectory
    loop = ClosedLoop(cfg)
    assert VectorField(_backend(loop), method_for("rk4")).from_c is True  # RK4 never differentiates either
    monkeypatch.setattr(CompiledBackend, "callable_from_c", property(lambda self: False))
    via_callback = simulate(cfg, progress=False, backend_factory=lambda c: _backend(loop))
    assert via_callback.stats["rhs_called_from"] == "Python callback"
    np.testing.assert_array_equal(direct.theta2, via_callback.theta2)
    np.testing.assert_array_equal(direct.u, via_callback.u)
    assert direct.stats["n_rhs"] == via_callback.stats["n_rhs"]
    # and BDF-GMRES (needs Jacobian-vector products) stays on the callback
    assert VectorField(_backend(ClosedLoop(cfg)), method_for("cvodes-bdf-gmres")).from_c is False


@pytest.mark.parametrize("topology, n_agents, phi1", [("path", 11, "gat"), ("ring", 12, "gnn")])
def test_gnn_kernel_on_masked_rows_matches_the_monolithic_rhs(topology, n_agents, phi1):
    """Φ2's layer 0 sees only the rows of N̄_j² (≤ 5 agents of 11 or 12): the reduced kernel must be exact."""
    from sims.backends.kernels import structural_rows

    cfg = SimConfig(topology=topology, n_agents=n_agents, phi1=phi1, phi2="gnn", rhs="local", hidden_gnn=(4, 3))
    loop = ClosedLoop(cfg)
    e = _backend(loop, "local").expressions
    assert "gnn_rows_local_terms" in str(e["ode"])  # the reduced kernel is the one in the graph
    assert "gnn_rows_local_terms" not in str(
        _backend(ClosedLoop(cfg.with_(n_agents=6)), "local").expressions["ode"]
    )  # 31/37 rows: full
    R = ca.vertcat(
        loop.controller_input(ca.SX.sym("q", 3, n_agents), ca.SX.sym("qd", 3, n_agents)), ca.SX.ones(1, n_agents)
    )
    Z = ca.mtimes(R, ca.sparsify(ca.DM(loop.net2.adjacency_self.astype(float))))
    rows = structural_rows(Z.sparsity())
    assert max(len(r) for r in rows) == 6 * 5 + 1 < 6 * n_agents + 1  # 2-hop closed neighbourhood of 5 agents + bias
    for x in random_states(loop, seed=31, count=2):
        ref = np.asarray(_backend(loop, "monolithic").rhs_function(x), dtype=float).ravel()
        got = np.asarray(_backend(loop, "local").rhs_function(x), dtype=float).ravel()
        assert _max_rel(got, ref) < 1e-12
    sig, ref_sig = _backend(loop).signals(x), _backend(ClosedLoop(cfg.with_(rhs="monolithic"))).signals(x)
    assert _max_rel(sig["u"], ref_sig["u"]) < 1e-12


def test_projection_as_mx_loops_equals_the_sx_kernel(monkeypatch):
    """Large p switch the projection to MX matrix operations; both must equal the monolithic RHS, flags included."""
    import sims.backends.kernels as kernels

    monkeypatch.setattr(kernels, "SX_PROJECTION_MAX_WEIGHTS", 10)  # every network here has more weights
    cfg = SimConfig(phi1="gat", phi2="gnn", rhs="local", theta_bar=2.0, **SMALL_LOOP)
    loop, mono = ClosedLoop(cfg), ClosedLoop(cfg.with_(rhs="monolithic"))
    assert "lbgnn_proj_" not in str(_backend(loop, "local").expressions["ode"])  # no SX projection kernel in the graph
    X = np.stack(random_states(loop, seed=41, count=3))
    for x in X:
        assert (
            _max_rel(
                np.asarray(_backend(loop, "local").rhs_function(x)).ravel(),
                np.asarray(_backend(mono, "monolithic").rhs_function(x)).ravel(),
            )
            < 1e-12
        )
    got, ref = _backend(loop).signals(X), _backend(mono).signals(X)
    np.testing.assert_array_equal(got["projection_active"], ref["projection_active"])
    assert got["projection_active"].any()
