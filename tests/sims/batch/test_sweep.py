"""lbgnn sweep (sims.batch.sweep): spec expansion and validation, a two-worker LocalCluster sweep equal to the
sequential one bit for bit, a planted run-time failure recorded, restart skipping, summary statistics.

The engine under it (resume rule, executors, one run) is tested in test_batch_engine.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lbgnn_sym.paper.table3 import METRICS
from sims.batch.sweep import _stats, expand_spec, run_name, run_sweep, summarize, summary_markdown, t_quantile

TINY = {"t_final": 0.3, "dt_out": 0.05, "hidden_gnn": [3, 3], "hidden_dnn": [3]}


def test_expand_cartesian_pair_gains_and_extra_runs():
    spec = {
        "base": TINY,
        "grid": {"pair": ["dnn+dnn", "gat+gnn"], "seed": [0, 1, 2], "gains.k1": [6.5, 7.0]},
        "runs": [{"topology": "ring", "pair": "gnn+gnn"}],
    }
    runs = expand_spec(spec)
    assert len(runs) == 2 * 3 * 2 + 1
    r = runs[0]
    assert (r.config.phi1, r.config.phi2, r.config.seed, r.config.gains.k1) == ("dnn", "dnn", 0, 6.5)
    assert runs[1].config.gains.k1 == 7.0 and runs[1].config.gains.k2 == 3.85
    assert runs[-1].config.topology == "ring" and (runs[-1].config.phi1, runs[-1].config.phi2) == ("gnn", "gnn")
    assert runs[-1].config.t_final == 0.3
    names = [r.name for r in runs]
    assert len(set(names)) == len(names)
    assert names == [r.name for r in expand_spec(spec)]  # stable
    assert names[0].startswith("path-dnn-dnn-s0-") and names[0] == run_name(runs[0].config)
    # seeds share a family, pairs do not
    assert runs[0].family == runs[2].family != runs[6].family


def test_duplicates_removed_and_empty_grid_is_base_run():
    runs = expand_spec({"base": TINY, "grid": {"seed": [0, 0]}})
    assert len(runs) == 1
    assert len(expand_spec({"base": TINY})) == 1


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"grid": {"sede": [0]}}, "sede"),
        ({"grid": {"gains.k9": [1.0]}}, "gains.k9"),
        ({"base": {"t_finall": 1.0}}, "t_finall"),
        ({"grid": {"seed": 0}}, "non-empty list"),
        ({"grid": {"seed": []}}, "non-empty list"),
        ({"gird": {}}, "gird"),
        ({"grid": {"pair": ["gat+gat"]}}, "pair"),
        ({"grid": {"pair": ["gat+gnn"], "phi1": ["dnn"]}}, "not both"),
        ({"grid": {"t_final": [-1.0]}}, "t_final"),
        ({"runs": [{"bogus": 1}]}, "bogus"),
    ],
)
def test_validation_names_the_key(spec, match):
    with pytest.raises(ValueError, match=match):
        expand_spec(spec)


def test_t_quantile_and_stats_reference_values():
    assert t_quantile(1) == pytest.approx(12.706, abs=1e-3)
    assert t_quantile(4) == pytest.approx(2.776, abs=1e-3)
    s = _stats([1.0, 2.0, 3.0, 4.0, 5.0])
    assert s["mean"] == 3.0 and s["std"] == pytest.approx(math.sqrt(2.5))
    half = 2.7764451 * math.sqrt(2.5) / math.sqrt(5)
    assert s["ci95"] == pytest.approx([3 - half, 3 + half], rel=1e-6)
    assert _stats([1.0, math.nan])["n"] == 1 and math.isnan(_stats([1.0])["ci95"][0])


def test_summary_pairs_improvement_by_seed():
    runs = expand_spec({"base": TINY, "grid": {"pair": ["dnn+dnn", "gat+gnn"], "seed": [0, 1, 2]}})
    e = {0: (0.46, 0.28), 1: (0.50, 0.30), 2: (0.40, 0.25)}
    rows = []
    for r in runs:
        D, X = e[r.config.seed]
        val = D if r.config.phi1 == "dnn" else X
        rows.append(
            {
                "name": r.name,
                "state": "done",
                **{k: val for k in ("e", "edot", "phi1_0_10", "phi1_10_60", "phi2_0_10", "phi2_10_60", "u")},
            }
        )
    summ = summarize(runs, rows)
    gat = [c for c in summ["configurations"] if c["pair"] == "gat+gnn"][0]
    imp = gat["improvement_e_over_dnn"]
    rel = [100 * (D - X) / D for D, X in e.values()]
    pap = [100 * (D - X) / ((D + X) / 2) for D, X in e.values()]
    assert imp["relative_pct"] == pytest.approx(rel) and imp["paper_formula_pct"] == pytest.approx(pap)
    assert imp["paper_formula"]["mean"] == pytest.approx(np.mean(pap))
    lo, hi = imp["paper_formula"]["ci95"]
    assert ("inside" in imp["finding"]) == (lo <= 48.1 <= hi)
    # a spec with DNN+DNN: its improvements are listed, and only the short horizon limits the comparison
    assert len(summ["warnings"]) == 1 and "runs end at t = 0.3 s" in summ["warnings"][0]
    md = summary_markdown(summ)
    assert "Not computed" not in md and f"- {gat['label']}: " in md


def _planted_rows(runs, failed=()):
    """Rows as a short run leaves them: the [10:60] windows empty (NaN); ``failed`` runs without any metric."""
    rows = []
    for k, r in enumerate(runs):
        value = math.nan if r.name in failed else 0.5 + 0.1 * k
        metrics = {m: (math.nan if m.endswith("10_60") else value) for m in METRICS}
        rows.append({"name": r.name, "state": "failed" if r.name in failed else "done", **metrics})
    return rows


def test_short_spec_without_dnn_warns_and_its_summary_has_no_empty_columns():
    from sims.cli.sweep import _summary_lines

    runs = expand_spec({"base": TINY, "grid": {"pair": ["gnn+gnn", "gat+gnn"], "seed": [0, 1]}})
    summ = summarize(runs, _planted_rows(runs, failed={runs[-1].name}))
    assert summ["short_horizon"] and summ["horizons_s"] == [0.3]
    short, no_dnn = summ["warnings"]
    assert short.startswith("runs end at t = 0.3 s, the paper's at 60 s") and "not comparable" in short
    assert no_dnn.startswith("this spec has no DNN+DNN runs") and "20.8 %" in no_dnn and "48.1 %" in no_dnn
    assert summ["empty_metrics"] == ["phi1_10_60", "phi2_10_60"]
    md = summary_markdown(summ)
    header = next(line for line in md.splitlines() if line.startswith("| configuration"))
    assert "Φ̃1,RMS[10:60]" not in header and "Φ̃1,RMS[0:10]" in header and "e_RMS" in header
    assert "n=0" not in md and "— ±" not in md and "[—" not in md
    assert "(n=1)" in md  # the configuration with a failed seed
    assert "**Warning: runs end at t = 0.3 s" in md and "**Warning: this spec has no DNN+DNN runs" in md
    assert "Not computed: this spec has no DNN+DNN runs" in md and "paired by seed" not in md
    assert "## Failed runs" in md and runs[-1].name in md
    lines = _summary_lines({"summary": summ, "rows": [], "files": {}}, plots=False)
    assert lines[:2] == [f"warning: {short}", f"warning: {no_dnn}"]
    assert not any("nan" in line for line in lines) and any("(n=1)" in line for line in lines)


def test_only_dnn_or_unpaired_configurations_say_why_there_is_no_improvement():
    from sims.batch.sweep import summary_warnings

    only = expand_spec({"base": {**TINY, "t_final": 60.0}, "grid": {"pair": ["dnn+dnn"], "seed": [0, 1]}})
    summ = summarize(only, _planted_rows(only))
    assert summ["warnings"] == ["this spec has only DNN+DNN runs: there is no improvement over DNN+DNN to compute"]
    assert not summ["short_horizon"] and "Not computed: this spec pairs no run" in summary_markdown(summ)
    configs = [
        {"label": "pair=dnn+dnn", "pair": "dnn+dnn"},
        {"label": "topology=ring, pair=gat+gnn", "pair": "gat+gnn"},
    ]
    assert summary_warnings(configs, [60.0]) == [
        "no DNN+DNN run with the same other settings, so no improvement, for: topology=ring, pair=gat+gnn"
    ]


SPEC = {
    "base": TINY,
    "grid": {"pair": ["dnn+dnn", "gat+gnn"], "seed": [0, 1]},
    # fails inside simulate (the local kernel covers two hidden layers only; SimConfig cannot see that)
    "runs": [{"pair": "gnn+gnn", "rhs": "local", "hidden_gnn": [3, 3, 3]}],
}


def _final_states(out, rows):
    from sims.solve.result import SimResult

    got = {}
    for r in rows:
        if r["state"] != "failed":
            res = SimResult.load(out / r["name"])
            got[r["name"]] = (res.q[-1].copy(), res.theta1[-1].copy(), res.theta2[-1].copy())
    return got


def test_sequential_sweep_records_failure_and_restart_skips(tmp_path, capsys):
    seq = run_sweep(SPEC, tmp_path, use_dask=False)
    assert seq["counts"] == {"done": 4, "skipped": 0, "failed": 1, "interrupted": 0, "cancelled": 0}
    failed = [r for r in seq["rows"] if r["state"] == "failed"][0]
    assert "two hidden layers" in failed["error"]
    assert json.loads((tmp_path / failed["name"] / "error.json").read_text())["ok"] is False
    for r in seq["rows"]:
        if r["state"] == "done":
            assert all(math.isfinite(r[k]) for k in ("e", "edot", "u")) and r["status"] == "completed"
            assert r["verdict"] in ("holds", "violated", "inconclusive")
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 5
    assert (tmp_path / "results.csv").read_text().count("\n") == 6
    assert (tmp_path / "summary.md").exists() and json.loads((tmp_path / "summary.json").read_text())["configurations"]
    again = run_sweep(SPEC, tmp_path, use_dask=False)
    assert again["counts"] == {
        "done": 0,
        "skipped": 4,
        "failed": 1,
        "interrupted": 0,
        "cancelled": 0,
    }  # the failed run is retried (and fails again)
    assert [r["e"] for r in again["rows"][:4]] == [r["e"] for r in seq["rows"][:4]]


def test_finished_run_with_other_config_is_an_error(tmp_path):
    from sims.model.config import SimConfig

    spec = {"base": TINY, "grid": {"seed": [0]}}
    res = run_sweep(spec, tmp_path, use_dask=False)
    name = res["rows"][0]["name"]
    # plant a different stored configuration under the same name
    from sims.analysis.outputs import write_run_outputs
    from sims.solve.integrate import simulate

    other = simulate(SimConfig.from_dict({**TINY, "seed": 5}), progress=False)
    write_run_outputs(other, tmp_path / name, certify=False, plots=False)  # a whole, finished run of another config
    with pytest.raises(ValueError, match="different configuration"):
        run_sweep(spec, tmp_path, use_dask=False)


def test_a_folder_whose_files_were_partly_overwritten_is_run_again(tmp_path):
    """An interrupted overwrite leaves a new result.npz next to old files: the manifest no longer matches."""
    from sims.analysis.outputs import run_is_complete
    from sims.model.config import SimConfig
    from sims.solve.integrate import simulate

    spec = {"base": TINY, "grid": {"seed": [0]}}
    res = run_sweep(spec, tmp_path, use_dask=False)
    d = tmp_path / res["rows"][0]["name"]
    assert run_is_complete(d)
    simulate(SimConfig.from_dict({**TINY, "t_final": 0.1}), progress=False).save(d)  # the new run's first file
    assert not run_is_complete(d)
    again = run_sweep(spec, tmp_path, use_dask=False)
    assert again["counts"]["done"] == 1 and run_is_complete(d)


def test_two_worker_local_cluster_equals_sequential_bit_for_bit(tmp_path):
    pytest.importorskip("dask.distributed")
    seq_dir, dask_dir = tmp_path / "seq", tmp_path / "dask"
    seq = run_sweep(SPEC, seq_dir, use_dask=False)
    par = run_sweep(SPEC, dask_dir, workers=2)
    assert par["executor"] == "dask LocalCluster(2 workers)"
    assert par["counts"] == {"done": 4, "skipped": 0, "failed": 1, "interrupted": 0, "cancelled": 0}
    for a, b in zip(seq["rows"], par["rows"], strict=True):
        assert a["name"] == b["name"] and a["state"] == b["state"] and a["verdict"] == b["verdict"]
        for k in ("e", "edot", "phi1_0_10", "phi2_0_10", "u"):
            assert (a[k] == b[k]) or (math.isnan(a[k]) and math.isnan(b[k])), (a["name"], k)
    fs, fp = _final_states(seq_dir, seq["rows"]), _final_states(dask_dir, par["rows"])
    assert fs.keys() == fp.keys() and len(fs) == 4
    for name in fs:
        for x, y in zip(fs[name], fp[name], strict=True):
            np.testing.assert_array_equal(x, y)
    again = run_sweep(SPEC, dask_dir, workers=2)
    assert again["counts"] == {"done": 0, "skipped": 4, "failed": 1, "interrupted": 0, "cancelled": 0}


def test_cli_sweep_json(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "s.toml"
    spec.write_text("[base]\nt_final = 0.3\ndt_out = 0.05\nhidden_gnn = [3, 3]\nhidden_dnn = [3]\n[grid]\nseed = [0]\n")
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "sweep", "--spec", str(spec), "--out", str(tmp_path / "o")]
    cmd += ["--sequential", "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    data = json.loads(p.stdout)
    counts = {"done": 1, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
    assert data["counts"] == counts and data["executor"] == "sequential"
    # one exit-status rule: the run completed, but its certificate is not "holds", so the sweep exits 1
    assert data["completed"] is True and data["verdict"] in ("violated", "inconclusive")
    assert p.returncode == 1, p.stderr
    # a 0.3 s spec without DNN+DNN: --json carries both limits of a comparison with the paper
    assert data["summary"]["short_horizon"] is True and data["warnings"] == data["summary"]["warnings"]
    assert [w.split(":")[0] for w in data["warnings"]] == [
        "runs end at t = 0.3 s, the paper's at 60 s",
        "this spec has no DNN+DNN runs",
    ]
    again = subprocess.run(cmd[:-1], capture_output=True, text=True, timeout=120)  # the run is complete: skipped
    text = again.stdout.rstrip().splitlines()
    assert text[-1] == f"overall verdict: {data['verdict']} (certificates of every run)" and again.returncode == 1
    assert [line for line in text if line.startswith("warning: ")] == [f"warning: {w}" for w in data["warnings"]]
    bad = tmp_path / "b.toml"
    bad.write_text("[grid]\nsede = [0]\n")
    p = subprocess.run(
        [sys.executable, "-m", "lbgnn_sym.cli", "sweep", "--spec", str(bad), "--out", str(tmp_path / "o2")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "sede" in p.stderr


def test_without_dask_runs_sequentially_and_says_so(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if dask were not installed: the import fails
    res = run_sweep({"base": TINY}, tmp_path, workers=2)
    assert res["executor"] == "sequential" and res["counts"]["done"] == 1
    assert "dask.distributed is not installed" in capsys.readouterr().err


def test_loop_cache_reuses_graph_across_seeds_and_gives_identical_results(tmp_path):
    from sims.batch.sweep import LoopCache, execute_run, loop_key, worker_loop_cache
    from sims.model.config import SimConfig
    from sims.solve.integrate import simulate
    from sims.solve.result import SimResult

    c0 = SimConfig.from_dict({**TINY, "phi1": "gnn", "seed": 3})
    c1 = c0.with_(seed=4, t_final=0.25)
    assert loop_key(c0) == loop_key(c1) != loop_key(c0.with_(phi2="dnn")) != loop_key(c0.with_(gains={"k1": 7.0}))
    cache = LoopCache()
    a, _ = cache.make(c0), cache.make(c1)
    _ = a.rhs_function
    b2 = cache.make(c1)
    assert (cache.built, cache.reused) == (1, 2) and b2.rhs_function is a.rhs_function and b2.model.config.seed == 4
    before = worker_loop_cache().reused
    infos = [execute_run(run_name(c), c.to_dict(), str(tmp_path)) for c in (c0, c1)]
    assert all(i["ok"] for i in infos) and worker_loop_cache().reused > before and infos[1]["loops_reused"] >= 1
    ref = simulate(c1, progress=False)  # built from scratch
    got = SimResult.load(tmp_path / run_name(c1))
    np.testing.assert_array_equal(ref.q, got.q)
    np.testing.assert_array_equal(ref.theta2, got.theta2)
    assert got.stats["n_rhs"] == ref.stats["n_rhs"]  # the call counter is per run, not shared


def test_unreachable_scheduler_is_a_value_error(tmp_path):
    pytest.importorskip("dask.distributed")
    with pytest.raises(ValueError, match="scheduler"):
        run_sweep({"base": TINY}, tmp_path, scheduler="tcp://127.0.0.1:9", scheduler_timeout_s=1.0)
