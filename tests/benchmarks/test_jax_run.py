"""The JAX + diffrax peer run (benchmarks.jax_run) against our simulator, sims.solve.integrate.simulate.

Two different integrators at the same tolerances (diffrax Tsit5 with a PID
controller, CVODES Adams; rtol 1e-6, atol 1e-8) agree over a short horizon to
about the error they allow: the positions, |q| ≈ 10 m on the paper's hexagon,
to a few rtol·|q|.
"""

import json
import math

import numpy as np
import pytest

pytest.importorskip("jax")
pytest.importorskip("diffrax")

from benchmarks.jax_run import (  # noqa: E402
    SOLVERS,
    compare_with_simulate,
    main,
    metric_changes,
    q_deviation,
    run_diffrax,
)
from sims.model.closed_loop import ClosedLoop  # noqa: E402
from sims.model.config import SimConfig  # noqa: E402
from sims.solve.integrate import simulate  # noqa: E402

SMALL = dict(n_agents=4, hidden_gnn=(4, 3), rhs="batched")
#: max |q_diffrax − q_simulate| (m) over 0.2 s on the paper's path: 2 rtol |q| with |q| ≈ 10 m (measured 2.1e-6).
Q_TOLERANCE = 2e-5


def _is_count(value, minimum: int = 1) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= minimum


def test_agrees_with_simulate_on_the_paper_path():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", rhs="batched"))
    cmp = compare_with_simulate(loop, 0.2, reference_tolerances=None)
    dev, run = cmp["vs_ours"], cmp["diffrax"]
    assert dev["n_samples"] == 21 and dev["q_scale"] == pytest.approx(10.0, rel=0.05)
    assert dev["max_abs_dq"] <= Q_TOLERANCE
    assert run["status"] == "completed" and run["n_states"] == loop.layout.size
    for key in ("steps", "attempted", "rhs_evals", "chunks"):
        assert _is_count(run[key]), key
    assert _is_count(run["rejected"], minimum=0)
    assert run["attempted"] == run["steps"] + run["rejected"]
    assert run["rhs_evals"] == (SOLVERS["tsit5"] - 1) * run["attempted"] + run["chunks"]
    assert run["compile_s"] > 0 and run["integrate_s"] > 0
    assert cmp["ours"]["n_steps"] > 0 and "reference" not in cmp


@pytest.mark.parametrize(("solver", "controller"), [("tsit5", "pi"), ("dopri8", "pid")])
def test_rhs_evals_formula_against_a_count(solver, controller):
    # each rejected first step of a chunk evaluates its first stage once more: the formula is a lower bound within those
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL))
    run = run_diffrax(loop, 0.3, solver=solver, controller=controller, chunk_s=0.1, count_rhs=True)
    assert run["chunks"] == 3 and run["t"].shape == (31,) and run["q"].shape == (31, 4, 3)
    assert 0 <= run["rhs_evals_counted"] - run["rhs_evals"] <= run["rejected"]


def test_chunks_signals_and_final_state():
    loop = ClosedLoop(SimConfig(phi1="gat", phi2="gnn", **SMALL))
    whole = run_diffrax(loop, 0.3, signals=True)
    chunked = run_diffrax(loop, 0.3, chunk_s=0.1, signals=True)
    L = loop.layout
    np.testing.assert_array_equal(whole["final_state"][L.q].reshape(4, 3), whole["q"][-1])
    assert q_deviation(chunked, whole)["max_abs_dq"] <= 1e-6  # restarts change the steps, not the solution
    res = whole["result"]
    ours = simulate(loop.config.with_(t_final=0.3), progress=False)
    np.testing.assert_allclose(res.q, whole["q"], rtol=0, atol=0)
    np.testing.assert_allclose(res.phi1, ours.phi1, rtol=0, atol=1e-4)
    changes = metric_changes(res, ours)
    assert set(changes) >= {"e", "edot", "u"} and all(v is None or v < 1e-3 for v in changes.values())
    assert whole["signals_s"] > 0 and res.status == "completed"


def test_a_run_out_of_steps_stops_and_keeps_its_samples():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL))
    few = run_diffrax(loop, 0.3, chunk_s=0.1, max_steps=2)  # the first chunk needs more than two steps
    assert few["status"] == "stopped" and "max_steps = 2" in few["message"] and few["chunks"] == 1
    K = len(few["t"])
    assert 1 <= K < 11 and few["q"].shape == (K, 4, 3) and np.all(np.isfinite(few["q"]))
    np.testing.assert_array_equal(few["final_state"][loop.layout.q].reshape(4, 3), few["q"][-1])


def test_bad_input():
    loop = ClosedLoop(SimConfig(phi1="gnn", phi2="gnn", **SMALL))
    for kwargs, name in (
        ({"solver": "rk4"}, "solver"),
        ({"controller": "p"}, "controller"),
        ({"rtol": 0.0}, "rtol"),
        ({"max_steps": 0}, "max_steps"),
        ({"dt_out": -1.0}, "dt_out"),
    ):
        with pytest.raises(ValueError, match=name):
            run_diffrax(loop, 0.1, **kwargs)
    with pytest.raises(ValueError, match="t_final"):
        run_diffrax(loop, math.nan)
    with pytest.raises(ValueError, match="loop"):
        run_diffrax("not a loop", 0.1)


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--pairs", "gat+xyz"], "--pairs"),
        (["--solvers", "rk4"], "--solvers"),
        (["--controllers", "pid,q"], "--controllers"),
        (["--t-final", "0"], "--t-final"),
        (["--compare-seconds", "90"], "--compare-seconds"),
        (["--rhs", "fast"], "--rhs"),
    ],
)
def test_command_bad_arguments_exit_2(argv, name, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and name in capsys.readouterr().err


def test_command_writes_json(tmp_path, capsys):
    path = tmp_path / "run.json"
    argv = ["--pairs", "gnn+gnn", "--t-final", "0.05", "--controllers", "pid", "--compare-seconds", "0.05"]
    assert main([*argv, "--json", str(path)]) == 0
    out = json.loads(path.read_text())
    (pair,) = out["pairs"]
    (run,) = pair["runs"]
    assert run["solver"] == "tsit5" and run["steps"] > 0 and "metric_rel_change_vs_ours" in run
    assert pair["short"][0]["vs_ours"]["max_abs_dq"] <= Q_TOLERANCE
    printed = capsys.readouterr().out
    assert "compile" in printed and "RHS evals" in printed and "max|Δq|" in printed


def test_the_benchmark_runs_the_peer_beside_ours():
    from benchmarks.rhs import _full_runs

    cfg = SimConfig(phi1="gnn", phi2="gnn", **SMALL)
    rows = _full_runs(cfg, 0.1, ("batched",), lambda msg: None)
    assert [r["run"] for r in rows] == [
        "reference (monolithic SX, VM, Python callback)",
        "batched, no compiler",
        "JAX + diffrax peer (Tsit5, PID)",
    ]
    peer = rows[-1]
    assert peer["rhs"] == "jax+diffrax" and peer["status"] == "completed" and peer["t_stop"] == pytest.approx(0.1)
    assert peer["n_rhs"] >= peer["n_steps"] > 0 and peer["wall_s"] >= peer["build_s"] > 0
    assert all(v is None or v < 1e-3 for v in peer["metric_rel_change_vs_reference"].values())
    assert _full_runs(cfg, 0.1, (), lambda msg: None, jax=False)[-1]["run"].startswith("reference")
