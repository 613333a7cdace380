"""Smoke test of the benchmark harness (python -m benchmarks) at a minimal size; the real runs are not tests."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # benchmarks/ is not an installed package

from benchmarks import __main__ as bench  # noqa: E402
from benchmarks.formulations import pernode_functions  # noqa: E402
from benchmarks.kernels import KernelCase, agreement, run_kernels  # noqa: E402
from benchmarks.scaling import active_work, connected_geometric_graph, run_scaling  # noqa: E402


def test_kernel_rows_agree_and_time():
    tiny = (
        KernelCase("tiny-gat", "gat", 2, n_agents=3, hidden=(3,)),
        KernelCase("tiny-gnn", "gnn", 2, n_agents=3, hidden=(3,)),
    )
    rows = run_kernels(
        tiny, ("phi", "svjp", "sjvp"), ("sx-vm", "mx-map-vm", "mx-map-thread"), budget_s=0.01, log=lambda _: None
    )
    assert len(rows) == 18
    for r in rows:
        assert "skipped" not in r, r
        assert r["median_s"] > 0 and r["calls"] >= 5
        if r["formulation"] != "sx-vm":
            assert r["max_rel_err"] <= 1e-10
    assert all(r["speedup_vs_sx_vm"] == 1.0 for r in rows if r["formulation"] == "sx-vm")
    assert "tiny-gat" in bench.kernel_table(rows)


def test_agreement_detects_a_wrong_candidate():
    net = KernelCase("t", "gnn", 2, n_agents=3, hidden=(3, 3)).network()  # k = 2: θ_j of neighbours matter
    ref = net.summed_vjp_function()
    good = pernode_functions(net)["svjp"]
    assert agreement(ref, good, "svjp", net) <= 1e-12
    wrong = pernode_functions(net)["vjp"]  # the plain VJP is not the summed one on a graph
    assert agreement(ref, wrong, "svjp", net) > 1e-3


def test_scaling_rows_and_graphs():
    A = connected_geometric_graph(15, seed=3)
    assert A.shape == (15, 15) and np.allclose(A, A.T)
    ring = np.roll(np.eye(5), 1, axis=1) + np.roll(np.eye(5), -1, axis=1)
    # ring of 5: every agent's 2-hop closed neighbourhood is all 5 agents
    assert active_work(ring) == 5 * (24 * (6 * 5 + 1) + 25 * 24 + 25 * 3)
    rows = run_scaling((3, 4), ("ring",), budget_s=0.01, log=lambda _: None)
    assert [r["n_agents"] for r in rows] == [3, 4] and rows[1]["weights_growth"] > 1
    assert "ring" in bench.scaling_table(rows)


def test_quick_plan_and_json(tmp_path, monkeypatch):
    cfg = bench.plan(bench.parse_args(["--quick"]))
    assert "sx-gcc" not in cfg["formulations"] and max(cfg["sizes"]) <= 12
    out = tmp_path / "b.json"
    code = bench.main(
        ["--sections", "scaling", "--sizes", "3", "--budget", "0.01", "--rhs-compile-up-to", "0", "--json", str(out)]
    )
    data = json.loads(out.read_text())
    assert code == 0 and data["machine"]["cpu_count"] >= 1 and data["scaling"][0]["graph"] == "ring"
    rhs = data["rhs_scaling"][0]
    assert rhs["n_agents"] == 3 and rhs["local_max_rel_err"] <= 1e-10 and rhs["local_vm_median_s"] > 0


def test_rhs_rows_check_before_timing_and_render():
    from benchmarks.rhs import run_rhs

    rows = run_rhs((("gnn", "gnn"),), budget_s=0.01, local=False, jax=False, log=lambda _: None)
    ref = rows[0]["formulations"][0]
    assert ref["max_rel_err"] == 0.0 and ref["speedup_vs_reference"] == 1.0 and rows[0]["n_states"] == 14514
    assert "reference: monolithic SX, VM" in bench.rhs_table(rows)
    with pytest.raises(SystemExit):
        bench.plan(bench.parse_args(["--cases", "nope"]))


@pytest.mark.parametrize("arch", ["gat", "gnn"])
def test_local_kernel_terms_match_network_terms(arch):
    from benchmarks.local_kernel import local_terms_function, reference_terms_function

    net = KernelCase("t", arch, 2, n_agents=4, hidden=(3, 2)).network()
    assert agreement(reference_terms_function(net), local_terms_function(net), "terms", net) <= 1e-12
    assert agreement(reference_terms_function(net), local_terms_function(net, symbolic="MX"), "terms", net) <= 1e-12


def test_local_rhs_matches_the_simulator():
    from benchmarks.rhs import _perturbed_state
    from sims.backends import make_backend
    from sims.model.closed_loop import ClosedLoop
    from sims.model.config import SimConfig

    loop = ClosedLoop(SimConfig(n_agents=4, hidden_gnn=(3, 2), phi1="gat", phi2="gnn"))
    x = _perturbed_state(loop, 5)
    ref = np.asarray(make_backend("monolithic", loop).rhs_function(x)).ravel()
    got = np.asarray(make_backend("local", loop).rhs_function(x)).ravel()
    assert np.max(np.abs(got - ref)) <= 1e-12 * max(1.0, np.abs(ref).max())


def test_agreement_never_lets_a_nan_pass():
    """A candidate that is NaN on one input must not pass because another input agreed (max() drops NaN)."""
    from benchmarks.harness import TOLERANCE, relative_error

    net = KernelCase("t", "gnn", 2, n_agents=3, hidden=(3, 3)).network()
    ref = net.summed_vjp_function()
    calls = {"n": 0}

    def nan_on_second_seed(*args):
        calls["n"] += 1
        out = np.asarray(ref(*args), dtype=float)
        return out * np.nan if calls["n"] == 2 else out

    err = agreement(ref, nan_on_second_seed, "svjp", net)
    assert np.isnan(err) and not err <= TOLERANCE
    assert np.isnan(relative_error([1.0, np.inf], [1.0, 2.0])) and relative_error([3.0], [2.0]) == 0.5
