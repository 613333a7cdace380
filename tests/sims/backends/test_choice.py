"""sims.backends.choice and ``rhs="auto"``: which backend runs, why, and the fall-back when compiling fails."""

from __future__ import annotations

import shutil

import casadi as ca
import numpy as np
import pytest
from helpers import SMALL_LOOP

import sims.backends.choice as choice_module
from sims.backends import make_backend
from sims.backends.batched import BatchedBackend
from sims.backends.choice import AUTO_BATCHED_MAX_AGENTS, AUTO_COMPILE_MIN_SECONDS, choose_rhs
from sims.backends.compiled import CompiledBackend
from sims.backends.local import LocalBackend
from sims.model.closed_loop import ClosedLoop
from sims.model.config import SimConfig
from sims.solve.integrate import simulate

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


def test_auto_is_the_default_and_an_explicit_name_is_kept():
    assert SimConfig().rhs == "auto" and "rhs" not in SimConfig().to_dict()
    for name in ("monolithic", "local", "batched-compiled"):
        c = choose_rhs(SimConfig(rhs=name), compiler_found=False)
        assert (c.name, c.requested, c.reason) == (name, name, "requested")


RING13 = dict(topology="ring", n_agents=13)
#: A small loop above AUTO_BATCHED_MAX_AGENTS, where "auto" takes the local kernels (compiled in a few seconds).
LOCAL_LOOP = dict(topology="ring", n_agents=13, phi1="gnn", phi2="gnn", hidden_gnn=(2, 2))


@pytest.mark.parametrize(
    "changes, found, name, words",
    [
        ({}, True, "batched", ["N = 6 ≤ 12 agents", "in the VM, since compiling it was not consistently faster"]),
        ({}, False, "batched", ["N = 6 ≤ 12 agents"]),
        ({"topology": "ring", "n_agents": 12}, True, "batched", ["N = 12 ≤ 12 agents"]),
        (RING13, True, "local-compiled", ["N = 13 > 12 agents", "gcc found", "t_final = 60 s ≥ 20 s"]),
        (RING13, False, "local", ["N = 13 > 12 agents", "no gcc on PATH"]),
        ({**RING13, "t_final": 19.99}, True, "local", ["t_final = 19.99 s < 20 s, too short"]),
        ({**RING13, "t_final": 20.0}, True, "local-compiled", ["t_final = 20 s ≥ 20 s"]),
        ({"phi1": "gnn", "hidden_gnn": (4, 4, 4)}, True, "monolithic", ["phi1 is a GNN with 3 hidden layers"]),
        ({"phi1": "dnn", "hidden_gnn": (4,)}, True, "monolithic", ["phi2 is a GNN with 1 hidden layer,"]),
        ({"phi1": "dnn", "phi2": "dnn", "hidden_dnn": (3, 4, 2)}, True, "batched", ["N = 6"]),
    ],
)
def test_auto_picks_by_networks_size_horizon_and_compiler(changes, found, name, words):
    c = choose_rhs(SimConfig(**changes), compiler_found=found)
    assert c.name == name and c.requested == "auto"
    for w in words:
        assert w in c.reason, (w, c.reason)
    assert AUTO_BATCHED_MAX_AGENTS == 12 and AUTO_COMPILE_MIN_SECONDS == 20.0  # the constants the words name


def test_auto_looks_up_the_compiler_on_path(monkeypatch):
    monkeypatch.setattr(choice_module.shutil, "which", lambda name: None)
    assert choose_rhs(SimConfig(**RING13)).name == "local"
    monkeypatch.setattr(choice_module.shutil, "which", lambda name: "/usr/bin/gcc" if name == "gcc" else None)
    assert choose_rhs(SimConfig(**RING13)).name == "local-compiled"


def test_make_backend_auto_gives_the_vm_backend_and_drops_compiler_options(monkeypatch):
    backend = make_backend("auto", ClosedLoop(SimConfig(**SMALL_LOOP)), cache_dir="/nonexistent", optimization="-O1")
    assert type(backend) is BatchedBackend and backend.choice.name == "batched"
    monkeypatch.setattr(choice_module.shutil, "which", lambda name: None)
    local = make_backend("auto", ClosedLoop(SimConfig(**LOCAL_LOOP)), cache_dir="/nonexistent")
    assert type(local) is LocalBackend and local.choice.reason.endswith("no gcc on PATH, so not compiled")
    assert make_backend("batched", ClosedLoop(SimConfig(**SMALL_LOOP))).choice.reason == "requested"
    with pytest.raises(ValueError, match="rhs: expected one of monolithic, .*auto, got 'fast'"):
        make_backend("fast", ClosedLoop(SimConfig(**SMALL_LOOP)))


@needs_gcc
def test_make_backend_auto_compiles_and_falls_back_when_compiling_fails(tmp_path):
    loop = ClosedLoop(SimConfig(**LOCAL_LOOP))
    compiled = make_backend("auto", loop, cache_dir=tmp_path)
    assert type(compiled) is CompiledBackend and compiled.ode_function.compile_info.mode == "compiled"
    # a cache directory that is a file cannot hold the library: the uncompiled backend runs, and says why
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    fallback = make_backend("auto", ClosedLoop(loop.config), cache_dir=blocker)
    assert type(fallback) is LocalBackend and fallback.choice.name == "local"
    assert "compiling failed (cache_dir" in fallback.choice.reason and fallback.choice.reason.endswith("local runs")
    x = loop.initial_state()
    np.testing.assert_array_equal(fallback.rhs(x), compiled.rhs(x))  # the same operations


def test_a_run_records_the_backend_auto_chose_and_why():
    from sims.cli.simulate import _rhs_label

    res = simulate(SimConfig(t_final=0.05, dt_out=0.05, **SMALL_LOOP), progress=False)
    why = "N = 5 ≤ 12 agents; in the VM, since compiling it was not consistently faster"
    assert res.stats["rhs"] == "batched" and res.stats["rhs_requested"] == "auto" and res.stats["rhs_reason"] == why
    assert _rhs_label(res.stats, res.config) == f"batched (auto: {why})"
    assert _rhs_label({"rhs": "local", "rhs_requested": "local"}, res.config) == "local"


def test_the_loop_cache_keeps_backends_of_different_choices_apart(monkeypatch):
    from sims.batch.engine import LoopCache

    monkeypatch.setattr(choice_module.shutil, "which", lambda name: None)
    cache = LoopCache()
    short = cache.make(SimConfig(t_final=1.0, **LOCAL_LOOP))
    long_ = cache.make(SimConfig(t_final=30.0, **LOCAL_LOOP))  # no compiler: the same choice, so reused
    assert type(short) is type(long_) is LocalBackend and (cache.built, cache.reused) == (1, 1)
    assert long_.choice.reason.endswith("no gcc on PATH, so not compiled")
    monkeypatch.setattr(choice_module.shutil, "which", lambda name: "/usr/bin/gcc")
    monkeypatch.setattr(CompiledBackend, "library", property(lambda self: (None, None)))  # no compiler runs here
    compiled = cache.make(SimConfig(t_final=30.0, **LOCAL_LOOP))
    assert type(compiled) is CompiledBackend and cache.built == 2  # not the LocalBackend's template


@needs_gcc
def test_the_loop_cache_reuses_a_compiled_library_and_does_not_retry_a_failed_compile(tmp_path, monkeypatch):
    import sims.backends.compiled as compiled_module
    from sims.batch.engine import LoopCache

    calls = []
    real = compiled_module.compile_functions
    monkeypatch.setattr(compiled_module, "compile_functions", lambda *a, **k: calls.append(1) or real(*a, **k))
    cache = LoopCache()
    first = cache.make(SimConfig(t_final=30.0, **LOCAL_LOOP))
    again = cache.make(SimConfig(t_final=40.0, seed=3, **LOCAL_LOOP))
    assert type(first) is type(again) is CompiledBackend and (cache.built, cache.reused) == (1, 1)
    assert again.__dict__["library"] is first.__dict__["library"] and len(calls) == 1  # loaded once, not rebuilt
    assert "t_final = 40 s" in again.choice.reason
    # a cache directory that is a file: the first run falls back, the next ones reuse the fall-back, no retry
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("LBGNN_CACHE_DIR", str(blocker))
    failed = LoopCache()
    one = failed.make(SimConfig(t_final=30.0, **LOCAL_LOOP))
    two = failed.make(SimConfig(t_final=30.0, seed=1, **LOCAL_LOOP))
    assert type(one) is type(two) is LocalBackend and (failed.built, failed.reused) == (1, 1)
    assert len(calls) == 2 and "compiling failed" in two.choice.reason


def test_an_explicit_compiled_backend_without_compiler_names_rhs(monkeypatch):
    import sims.backends.compiled as compiled_module

    monkeypatch.setattr(compiled_module.shutil, "which", lambda name: None)
    backend = make_backend("batched-compiled", ClosedLoop(SimConfig(**SMALL_LOOP)))
    with pytest.raises(ValueError, match="rhs: 'batched-compiled' needs the C compiler gcc, which is not on PATH"):
        backend.ode_function  # noqa: B018 - building the library is what fails


def test_the_gat_own_attention_half_has_an_exactly_zero_product():
    """a1 adds one constant to all of an agent's logits, so the softmax cancels it (eq. attention-coeff)."""
    from sims.backends.batched import batched_terms_function
    from sims.model.control import network_terms

    loop = ClosedLoop(SimConfig(phi1="gat", phi2="gnn", **SMALL_LOOP))
    net = loop.net1
    rng = np.random.default_rng(4)
    kappa = rng.standard_normal((net.d_in, net.n_nodes))
    theta = 0.5 * rng.standard_normal((net.n_params, net.n_nodes))
    w = rng.standard_normal((net.d_out, net.n_nodes))
    got = np.asarray(batched_terms_function(net)(kappa, theta, w)[2])
    ref = np.asarray(ca_evaluate(network_terms, net, kappa, theta, w)[2])
    own = [r for b in net.blocks if b.kind == "a" for r in range(b.start, b.start + (b.stop - b.start) // 2)]
    assert own and np.all(got[own, :] == 0.0)
    assert np.max(np.abs(ref[own, :])) <= 1e-15 * max(1.0, np.max(np.abs(ref)))


def ca_evaluate(terms, net, kappa, theta, w):
    """``terms(net, K, T, W)`` on MX symbols, evaluated at numpy values (the reference triple)."""
    K, T, W = (ca.SX.sym(n, *v.shape) for n, v in (("k", kappa), ("t", theta), ("w", w)))
    return ca.Function("ref", [K, T, W], list(terms(net, K, T, W)))(kappa, theta, w)
