"""Short closed-loop runs: completion, the literal interaction's documented stop, bad input."""

import numpy as np
import pytest

from lbgnn_sym.cli import EXIT_BAD_INPUT, main
from sims.cli.simulate import SIMULATE
from sims.model.closed_loop import ClosedLoop
from sims.model.config import Gains, SimConfig
from sims.solve.integrate import output_grid, simulate

SMALL = dict(n_agents=4, hidden_gnn=(3, 3), hidden_dnn=(3, 3))


@pytest.fixture(scope="module")
def short_run():
    return simulate(SimConfig(t_final=0.5, dt_out=0.05, chunk_time=0.2, **SMALL), progress=False)


def test_short_run_completes_with_finite_states(short_run):
    r = short_run
    assert r.status == "completed", r.message
    assert np.allclose(r.t, np.arange(11) * 0.05)
    for name in ("q", "qd", "qhat0", "qhat0d", "u", "q0", "q0d", "theta1", "theta2", "phi1", "phi2"):
        assert np.all(np.isfinite(getattr(r, name))), name
    st = r.stats
    assert st["n_steps"] > 0 and st["n_rhs"] >= st["n_steps"] and st["t_stop"] == pytest.approx(0.5)
    assert st["integrator_calls"] == 3  # chunks 0.2 + 0.2 + 0.1 s
    # the run moved: the agents accelerate towards the estimates, the target follows f
    assert np.linalg.norm(r.qd[-1]) > 0 and not np.allclose(r.q0[-1], r.q0[0])
    assert st["max_theta1_norm"] < r.config.theta_bar and st["max_theta2_norm"] < r.config.theta_bar
    # the target integrates as q̈0 = f(Q0): compare with an explicit RK4 of f alone
    from lbgnn_sym.paper.dynamics import target_drift

    def f(Q):
        return np.concatenate([Q[3:], target_drift(Q)])

    Q = np.concatenate([r.q0[0], r.q0d[0]])
    h = 0.001
    for _ in range(500):
        k1 = f(Q)
        k2 = f(Q + h / 2 * k1)
        k3 = f(Q + h / 2 * k2)
        k4 = f(Q + h * k3)
        Q = Q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(Q[:3], r.q0[-1], atol=1e-5)


def _stepper(config):
    from sims.solve.adapter import ChunkStepper
    from sims.solve.integrate import default_backend

    backend = default_backend(config)
    per_chunk = max(1, int(round(config.chunk_time / config.dt_out)))
    return ChunkStepper.for_backend(backend, config, per_chunk), backend.model.initial_state()


def test_stepper_hands_every_sample_over_once_in_order():
    cfg = SimConfig(t_final=0.5, dt_out=0.05, chunk_time=0.2, save_weights="all", **SMALL)
    stepper, x0 = _stepper(cfg)
    blocks, progress = [], []
    outcome = stepper.run(x0, 10, lambda first, block: blocks.append((first, block.copy())), progress.append)
    assert outcome.done == 10 and outcome.failure is None and not outcome.interrupted
    assert [(f, b.shape[0]) for f, b in blocks] == [(1, 4), (5, 4), (9, 2)] and progress == [4, 8, 10]
    X = np.concatenate([x0[None]] + [b for _, b in blocks])
    ref = simulate(cfg, progress=False)  # the same samples as the run stores them
    np.testing.assert_array_equal(outcome.last, X[-1])
    parts = ClosedLoop(cfg).layout.split(X)
    for name in ("q", "qd", "q0", "theta1", "theta2"):
        np.testing.assert_array_equal(parts[name], getattr(ref, name), err_msg=name)


def test_stepper_replays_a_failed_chunk_interval_by_interval():
    cfg = SimConfig(t_final=0.5, dt_out=0.05, chunk_time=0.2, **SMALL)
    stepper, x0 = _stepper(cfg)
    advance, failed = stepper._advance, []

    def flaky(m, x):  # the second chunk fails once, as a CVODES error would
        if m > 1 and len(failed) == 1 and not failed[0]:
            failed[0] = True
            return None, "CV_PLANTED"
        if m > 1 and not failed:
            failed.append(False)
        return advance(m, x)

    stepper._advance = flaky
    firsts = []
    outcome = stepper.run(x0, 10, lambda first, block: firsts.append((first, block.shape[0])), lambda done: None)
    assert failed == [True] and outcome.done == 10 and outcome.failure is None  # the replay went through
    assert firsts == [(1, 4), (5, 1), (6, 1), (7, 1), (8, 1), (9, 2)]

    calls = []

    def broken(m, x):  # a failure the replay cannot get past: every sample before it is kept
        calls.append(m)
        return advance(m, x) if len(calls) == 1 else (None, "CV_PLANTED")

    stepper._advance = broken
    firsts.clear()
    outcome = stepper.run(x0, 10, lambda first, block: firsts.append((first, block.shape[0])), lambda done: None)
    assert outcome.failure == "CV_PLANTED" and outcome.done == 4 and firsts == [(1, 4)] and calls == [4, 4, 1]


def test_stepper_stops_at_the_next_chunk_when_asked():
    from lbgnn_sym.interrupts import StopFlag

    cfg = SimConfig(t_final=0.5, dt_out=0.05, chunk_time=0.2, **SMALL)
    stepper, x0 = _stepper(cfg)
    stepper.stop = StopFlag()
    seen = []

    def consume(first, block):
        seen.append((first, block.shape[0]))
        stepper.stop.request()  # a signal arrives while the first chunk is being stored

    outcome = stepper.run(x0, 10, consume, lambda done: None)
    assert outcome.interrupted and outcome.failure is None and outcome.done == 4 and seen == [(1, 4)]


def test_rk4_converges_to_the_cvodes_solution():
    ref = simulate(SimConfig(t_final=0.5, dt_out=0.05, rtol=1e-10, atol=1e-12, **SMALL), progress=False)
    errs = []
    for sub in (10, 40):
        r = simulate(SimConfig(t_final=0.5, dt_out=0.05, method="rk4", rk_substeps=sub, **SMALL), progress=False)
        assert r.status == "completed" and r.stats["n_rhs"] == 4 * r.stats["n_steps"]
        errs.append(np.abs(r.theta1 - ref.theta1).max())
    assert errs[1] < errs[0] / 8  # fixed-step RK4 approaches the adaptive reference as h shrinks


def test_literal_interaction_stops_with_the_documented_message():
    # phase 0 puts agents 1 and 2 (neighbours on the path) level at y = 10 sin 60°
    cfg = SimConfig(
        n_agents=6,
        hidden_gnn=(3, 3),
        hexagon_phase_deg=0.0,
        interaction="paper",
        t_final=0.3,
        dt_out=0.05,
        max_num_steps=300,
    )
    r = simulate(cfg, progress=False)
    assert r.status == "stopped"
    assert "agents 1 and 2" in r.message or "agents 4 and 5" in r.message
    assert "|y_" in r.message and "stopped after t =" in r.message
    assert len(r.t) >= 1 and np.all(np.isfinite(r.q))  # what was computed is kept
    # the regularized model runs through the same start
    ok = simulate(cfg.with_(interaction="regularized"), progress=False)
    assert ok.status == "completed"


def test_output_grid():
    assert np.allclose(output_grid(SimConfig(t_final=1.0, dt_out=0.25)), [0, 0.25, 0.5, 0.75, 1.0])
    assert len(output_grid(SimConfig())) == 6001


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"topology": "wheel"}, "topology"),
        ({"phi1": "cnn"}, "phi1"),
        ({"pinned": ()}, "pinned"),
        ({"t_final": -1.0}, "t_final"),
        ({"dt_out": 0.0}, "dt_out"),
        ({"method": "euler"}, "method"),
        ({"interaction": "literal"}, "interaction"),
    ],
)
def test_bad_config_raises_before_integration(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimConfig(**kwargs)


def test_non_positive_gain_raises():
    with pytest.raises(ValueError, match="k2"):
        Gains(k2=0.0)


def test_cli_bad_input_exits_2_before_integration(tmp_path, capsys):
    bad_toml = tmp_path / "run.toml"
    bad_toml.write_text("[run\ntopology = 'path'\n")
    for argv in (
        ["simulate", "--topology", "wheel", "--out", str(tmp_path / "a")],
        ["simulate", "--pinned", "", "--out", str(tmp_path / "a")],
        ["simulate", "--t-final", "-2", "--out", str(tmp_path / "a")],
        ["simulate", "--config", str(bad_toml), "--out", str(tmp_path / "a")],
        ["simulate", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "a")],
    ):
        assert main(argv, commands=[SIMULATE]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "topology" in err and "pinned" in err and "t_final" in err and "config" in err
    assert not (tmp_path / "a").exists()


def test_cli_runs_from_toml_with_overrides(tmp_path, capsys):
    import json

    toml = tmp_path / "run.toml"
    toml.write_text("[run]\nn_agents = 3\nhidden_gnn = [2, 2]\nt_final = 0.1\ndt_out = 0.05\n")
    out = tmp_path / "run"
    code = main(
        ["simulate", "--config", str(toml), "--seed", "3", "--pinned", "1", "--no-rerun", "--out", str(out), "--json"],
        commands=[SIMULATE],
    )
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "completed" and code in (0, 1)  # 1 only if a certificate item does not hold
    assert data["config"]["seed"] == 3 and data["config"]["n_agents"] == 3 and data["config"]["pinned"] == [1]
    assert (out / "result.npz").exists()
    assert data["stats"]["n_rhs"] > 0 and data["projection"]["theta_bar"] == 50.0


@pytest.mark.slow
def test_default_60_s_run_completes():
    """The paper's GAT+GNN path run over its full 60 s horizon (slow): completes, finite, inside the ball."""
    r = simulate(SimConfig(), progress=False)
    assert r.status == "completed", r.message
    assert len(r.t) == 6001 and np.all(np.isfinite(r.theta1)) and np.all(np.isfinite(r.theta2))
    assert r.theta1.shape[0] == 61 and np.all(np.isfinite(r.theta_norm))  # the default every:1
    assert r.stats["max_theta1_norm"] <= r.config.theta_bar and r.stats["max_theta2_norm"] <= r.config.theta_bar
    assert r.stats["max_norm_q0"] > 500  # the printed f drives the target far away (Assumption target-bound fails)


def test_chunks_shrink_only_for_very_large_states():
    from sims.solve.integrate import MAX_CHUNK_BYTES, samples_per_chunk

    cfg = SimConfig()  # chunk_time 1 s, dt_out 0.01 s: 100 samples
    assert samples_per_chunk(cfg, 15_090) == 100  # the paper's size: unchanged
    assert samples_per_chunk(cfg, 1_605_006) == MAX_CHUNK_BYTES // (8 * 1_605_006) == 20  # ring N = 100
    assert samples_per_chunk(cfg, 10**9) == 1


def test_build_time_counts_graphs_built_inside_the_stepper_once(monkeypatch):
    """A backend graph built while the stepper is made adds its time once, not once per clock."""
    import time as _time

    from sims.solve import integrate as integ

    cfg = SimConfig(n_agents=3, hidden_gnn=(3, 3), phi1="gnn", phi2="gnn", t_final=0.05, dt_out=0.01)
    real = integ.ChunkStepper.for_backend

    def slow_for_backend(backend, *args, **kwargs):
        backend.model.timed(lambda: _time.sleep(0.5))  # a build of 0.5 s inside the window
        return real(backend, *args, **kwargs)

    plain = integ.simulate(cfg, progress=False).stats["build_time_s"]
    monkeypatch.setattr(integ.ChunkStepper, "for_backend", staticmethod(slow_for_backend))
    slowed = integ.simulate(cfg, progress=False).stats
    assert slowed["build_time_s"] - plain == pytest.approx(0.5, abs=0.2)  # counted twice it would be 1.0
    assert slowed["build_time_s"] <= slowed["wall_time_s"]


# ------------------------------------------------------------------ the oscillator target
def test_cli_oscillator_run_follows_the_exact_solution(tmp_path, capsys):
    """``--target oscillator``: the closed loop, the metrics and the certificate all use q̈0 = −ω² q0."""
    import json

    from sims.analysis.metrics import run_drift
    from sims.solve.result import SimResult

    out = tmp_path / "osc"
    argv = ["simulate", "--target", "oscillator", "--target-omega", "0.8", "--t-final", "0.5"]
    code = main([*argv, "--no-rerun", "--no-plots", "--out", str(out), "--json"], commands=[SIMULATE])
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "completed" and code == (0 if data["certificate"]["verdict"] == "holds" else 1)
    assert data["config"]["target"] == "oscillator" and data["config"]["target_omega"] == 0.8
    r = SimResult.load(out / "result.npz")
    target = r.config.target_model()
    exact = target.exact_solution(np.concatenate([r.config.q0, r.config.q0d]), r.t)
    assert np.max(np.abs(exact - np.concatenate([r.q0, r.q0d], axis=1))) < 1e-5
    assert np.array_equal(run_drift(r.config)(exact), target.drift(exact))
    items = {i["name"]: i for i in data["certificate"]["items"]}
    bound = items["target-bound"]
    assert bound["verdict"] == "holds" and "energy invariant" in bound["evidence"]["bounds_source"]
    assert bound["evidence"]["q0_bar"] == pytest.approx(target.position_bound(exact[0]))
    assert items["lipschitz"]["verdict"] == "holds" and items["lipschitz"]["evidence"]["estimate"] == pytest.approx(
        0.64, rel=1e-12
    )
    assert items["gain-conditions"]["evidence"]["L_used"] == pytest.approx(0.64)
    assert data["certificate"]["run"]["target"] == "oscillator"


def test_oscillator_run_measures_phi1_against_the_oscillator_drift():
    from sims.analysis.metrics import signals

    r = simulate(SimConfig(t_final=0.2, dt_out=0.05, target="oscillator", **SMALL), progress=False)
    Q0 = np.concatenate([r.q0, r.q0d], axis=1)
    want = r.phi1 - r.config.target_model().drift(Q0)[:, None, :]
    assert np.array_equal(signals(r)["phi1"], want)


def test_cli_bad_target_exits_2_naming_the_option(tmp_path, capsys):
    for argv, name in (
        (["--target-omega", "-1"], "target_omega"),
        (["--target-omega", "nan"], "target_omega"),
        (["--target", "foo"], "target"),
    ):
        assert main(["simulate", *argv, "--out", str(tmp_path / "a")], commands=[SIMULATE]) == EXIT_BAD_INPUT
        assert f"error: {name}: " in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
