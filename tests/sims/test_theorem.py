"""sims.theorem and ``lbgnn certify-theorem``: a real run that holds, a planted crossing, the extrema, the command."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess

import numpy as np
import pytest
from helpers import lbgnn_argv

from lbgnn_sym.verdict import Verdict
from sims.solve.integrate import simulate
from sims.theorem import check
from sims.theorem.setup import config_with_gains, scenario_config, theorem_problem
from verification.theorem.synthesis import synthesize


@pytest.fixture(scope="module")
def bounded_run():
    config = scenario_config("bounded", t_final=1.0)
    best = synthesize(theorem_problem(config)).best
    assert best is not None
    run = config_with_gains(config, best).with_(method="cvodes-bdf-gmres", max_num_steps=100000)
    return simulate(run, progress=False), best


def test_the_bounded_run_meets_the_bound_for_every_theta_star(bounded_run):
    result, best = bounded_run
    trace = check.theorem_trace(result, best)
    checks = check.check_run(trace, best, slack=1e-9, replay="lbgnn certify-theorem")
    assert [c.verdict for c in checks] == [Verdict.HOLDS] * len(checks)
    assert trace.hold_margin.min() > 0 and trace.fail_margin.max() < 0


def test_a_planted_crossing_is_a_violation_with_its_time_and_replay(bounded_run):
    result, best = bounded_run
    q = result.q.copy()
    late = result.t >= 0.5
    q[late] += 5.0  # every agent jumps 5 m away from the target: ê and r2 far above the bound
    planted = dataclasses.replace(result, q=q)
    trace = check.theorem_trace(planted, best)
    bound = check.check_run(trace, best, slack=1e-9, replay="lbgnn certify-theorem --scenario bounded")[0]
    assert bound.verdict is Verdict.VIOLATED
    assert bound.counterexample["t"] == pytest.approx(result.t[late][0])
    assert bound.counterexample["replay"].startswith("lbgnn certify-theorem")


def test_extremes_match_a_dense_grid():
    rng = np.random.default_rng(0)
    delta, D = rng.uniform(0, 2, (6, 4)), rng.uniform(0.1, 3, 4)
    top = D + rng.uniform(-0.5, 1.5, (6, 4)).clip(-D + 0.05)
    floor = rng.uniform(0, 1, (6, 4))
    c = np.array([0.2, 0.9, 1.0, 1.1, 3.0, 10.0])
    hi, lo = check._extremes(delta, D, c, top, floor)
    grid = np.linspace(0, 1, 20001)[None, None, :] * D[None, :, None]
    cg = c[:, None, None] * grid**2
    g_hi = (np.minimum(grid + delta[..., None], top[..., None]) ** 2 - cg).max(axis=2).sum(axis=1)
    g_lo = (np.maximum(np.abs(grid - delta[..., None]), floor[..., None]) ** 2 - cg).min(axis=2).sum(axis=1)
    assert np.allclose(hi, g_hi, atol=1e-3) and np.all(hi >= g_hi - 1e-12)  # the grid misses kinks by ~1e-4
    assert np.allclose(lo, g_lo, atol=1e-3) and np.all(lo <= g_lo + 1e-12)


def _cli(command: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "LBGNN_PROGRESS": "0"}
    return subprocess.run(lbgnn_argv(command), capture_output=True, text=True, env=env, timeout=600)


def test_the_command_and_its_printed_replay(tmp_path):
    out = tmp_path / "th"
    proc = _cli(f"lbgnn certify-theorem --scenario bounded --t-final 0.5 --out {out} --no-plots --json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["verdict"] == "holds" and (out / "theorem.md").exists()
    replay = _cli(data["replay"])  # the command the report prints, run as printed (with the figure)
    assert replay.returncode == 0, replay.stderr
    assert "overall verdict: holds" in replay.stdout
    assert (out / "theorem_zeta.png").stat().st_size > 0 and (out / "theorem_zeta.pdf").exists()


def test_paper_size_is_refused_for_any_gains_and_exits_1(tmp_path):
    proc = _cli(f"lbgnn certify-theorem --scenario paper-size --out {tmp_path / 'p'} --json")
    assert proc.returncode == 1, proc.stderr
    data = json.loads(proc.stdout)
    check0 = data["synthesis"]["checks"][0]
    assert check0["verdict"] == "violated" and "with any lambda3 > 0" in check0["name"]
    assert "run" not in data


def test_bad_horizon_exits_2_naming_it(tmp_path):
    proc = _cli(f"lbgnn certify-theorem --t-final -1 --out {tmp_path / 'b'}")
    assert proc.returncode == 2
    assert "t_final" in proc.stderr and "Traceback" not in proc.stderr


def test_interaction_target_matches_the_closed_loop_interaction():
    """H read from the masked R equals lbgnn_sym.paper.dynamics.interaction on the same agent states."""
    from lbgnn_sym.graph import named_graph
    from lbgnn_sym.paper.dynamics import interaction
    from sims.theorem.setup import interaction_target

    A = named_graph("star", 4)
    rng = np.random.default_rng(1)
    q, qd = rng.standard_normal((4, 3)), rng.standard_normal((4, 3))
    R = np.zeros((24, 4))
    for i in range(4):
        for m in range(4):
            if m == i or A[i, m]:
                R[6 * m : 6 * m + 6, i] = np.concatenate([q[m], qd[m]])
    assert np.allclose(interaction_target(A)(R), interaction(q, qd, A).T, rtol=1e-14, atol=1e-14)


def test_a_stopped_run_is_inconclusive_not_holds(tmp_path, monkeypatch):
    """If the run (or its rerun) does not complete, nothing is checked: exit 1 and the report says why."""
    import argparse
    import types

    from sims.cli import certify_theorem as ct
    from sims.theorem import pipeline

    stopped = types.SimpleNamespace(status="stopped", message="integrator failure at t = 0.1 s", stats={})
    monkeypatch.setattr(pipeline, "_runs", lambda run_cfg, stop: (stopped, None))
    args = argparse.Namespace(
        scenario="bounded", out=str(tmp_path / "s"), t_final=0.2, theta_bar=None, weight_std=None,
        frontier=False, no_plots=True, stop=None,
    )  # fmt: skip
    report = ct._run(args)
    assert report.exit_code == 1 and report.data["verdict"] == "inconclusive"
    assert report.data["run"]["status"] == "stopped" and report.data["run"]["rerun_status"] is None
    assert "run stopped, rerun not run" in (tmp_path / "s" / "theorem.md").read_text()


def test_frontier_brackets_the_radius_the_synthesis_found(tmp_path):
    out = tmp_path / "f"
    proc = _cli(f"lbgnn certify-theorem --t-final 0.2 --frontier --no-plots --json --out {out}")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    front, gains = data["frontier"], data["synthesis"]["gains"]
    assert gains["radius_S"] <= front["largest_radius_S_upper"]
    assert 0 < front["largest_radius_S_attained"] <= front["largest_radius_S_upper"]
    assert front["rho_relaxation"] is None  # gains were found: nothing to relax
    # the same bracket with rho_T alone: the projection only widens it
    plain_upper = front["largest_radius_S_upper_without_projection"]
    assert 0 < front["largest_radius_S_attained_without_projection"] <= plain_upper <= front["largest_radius_S_upper"]
    assert front["largest_radius_S_attained"] > plain_upper  # the projection's 𝒮 exceeds any without it
    assert 0 < gains["radius_S without the projection"] <= gains["radius_S"]
    md = (out / "theorem.md").read_text()
    assert "radius(S) with and without the projection-aware rho" in md and "| kept gains |" in md


RESULT_KEYS = [
    "scenario", "replay", "config", "synthesis", "run", "conservatism", "fitted", "files", "arrays", "checks",
    "verdict", "command_wall_time_s",
]  # fmt: skip


def test_certify_theorem_builds_each_thing_once(tmp_path, monkeypatch):
    """Per call: one loop (the run's shares its graph and networks), one backend, θ̄* once."""
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop
    from sims.theorem import pipeline, setup
    from sims.theorem.result import TheoremResult

    loops, derived, backends, stars = [], [], [], []
    init, derive, star = ClosedLoop.__init__, ClosedLoop.with_config, setup.theta_star_radius

    loops_net1 = []

    def counted_init(self, config):
        loops.append(config)
        init(self, config)
        loops_net1.append(self.net1)

    def counted_derive(self, config):
        derived.append(derive(self, config))
        return derived[-1]

    monkeypatch.setattr(ClosedLoop, "__init__", counted_init)
    monkeypatch.setattr(ClosedLoop, "with_config", counted_derive)
    monkeypatch.setattr(pipeline, "make_backend", lambda name, loop: backends.append(loop) or make_backend(name, loop))
    monkeypatch.setattr(setup, "theta_star_radius", lambda config: stars.append(config) or star(config))
    result = pipeline.certify_theorem("bounded", t_final=0.5, out=tmp_path, plots=False)
    assert isinstance(result, TheoremResult) and result.verdict is Verdict.HOLDS and result.completed
    assert len(loops) == 1 and len(derived) == 1 and derived[0].config.gains != loops[0].gains
    assert len(backends) == 1 and backends[0] is derived[0]
    assert derived[0].net1 is loops_net1[0]  # the networks are the synthesis loop's
    assert len(stars) == 1 and result.synthesis.problem.theta_star_bar == star(loops[0])
    data = result.to_dict()
    assert list(data) == RESULT_KEYS
    assert list(data["run"]) == ["status", "message", "stats", "rerun_status", "slack", "config"]
    assert data["run"]["rerun_status"] == "completed" and data["run"]["slack"] == result.run.slack > 0
    assert [c["verdict"] for c in data["checks"]] == ["holds"] * 6
    ev = data["synthesis"]["checks"][0]["evidence"]  # both radii, for the kept gains and the widest S found
    assert ev["rho_form"] == "min(rho_T, rho_P)"
    assert 0 < ev["radius_S_without_projection"] <= ev["radius_S"] == data["synthesis"]["gains"]["radius_S"]
    assert ev["domain_radius"] <= ev["c_zeta"] and ev["zeta0_upper"] < ev["radius_S"]
    assert ev["widest_radius_S_without_projection"] < ev["widest_radius_S"]
    assert set(data["files"]) == {"theorem_arrays", "theorem_json", "theorem_md", "manifest"}
    assert data["replay"] == f"lbgnn certify-theorem --scenario bounded --out {tmp_path} --t-final 0.5"
    on_disk = json.loads((tmp_path / "theorem.json").read_text())
    assert on_disk["files"] == {"theorem_arrays": str(tmp_path / "theorem_arrays.npz")}  # written before itself
    assert on_disk["verdict"] == "holds"
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.completed = False  # type: ignore[misc]


def test_a_refused_scenario_has_no_run_and_typed_tails(tmp_path):
    from sims.theorem import pipeline
    from verification.theorem import TailBounds

    result = pipeline.certify_theorem("paper-size", out=tmp_path, frontier=True)
    assert result.verdict is Verdict.VIOLATED and result.run is None and result.run_checks == ()
    assert isinstance(result.synthesis.tails, TailBounds)
    assert result.frontier is not None and result.frontier.rho_relaxation == result.synthesis.tails.rho_relaxation
    data = result.to_dict()
    assert list(data) == [
        "scenario",
        "replay",
        "config",
        "synthesis",
        "frontier",
        "verdict",
        "command_wall_time_s",
        "files",
    ]
    assert "gains" not in data["synthesis"] and set(data["files"]) == {"theorem_json", "theorem_md", "manifest"}
