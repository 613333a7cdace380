"""The batch engine (sims.batch.engine) under lbgnn reproduce and lbgnn sweep: expanding parameter points, the
resume rule, one run that never raises, a failing run among others (sequential and on a process pool), and
Table III expressed as a sweep of 15 runs."""

from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import replace

import pytest

from lbgnn_sym.paper.table3 import PAIR_ARCHS, PAIRS, TOPOLOGIES
from sims.batch.engine import (
    SKIP_REASON,
    Executor,
    RunSettings,
    collect_row,
    expand,
    plan_runs,
    run_batch,
    same_config,
)
from sims.model.config import SimConfig

TINY = {"t_final": 0.3, "dt_out": 0.05, "hidden_gnn": [3, 3], "hidden_dnn": [3]}
# fails inside simulate (the local kernel covers two hidden layers only; SimConfig cannot see that)
FAILING = {"pair": "gnn+gnn", "rhs": "local", "hidden_gnn": [3, 3, 3]}


def _name(config: SimConfig) -> str:
    """Readable and configuration-dependent (horizon in the name), like a sweep's hashed names."""
    return f"{config.topology}-{config.phi1}-{config.phi2}-s{config.seed}-t{config.t_final:g}-{config.rhs}"


def _counting_simulate(calls: list):
    """The real simulate, recording the configurations it is called with (the certificate's rerun too)."""
    from sims.solve.integrate import simulate

    def counted(config, progress=None):
        calls.append(config)
        return simulate(config, progress=progress)

    return counted


def test_expand_applies_pair_and_gains_and_drops_repeated_names():
    runs = expand(TINY, [{"pair": "gat+gnn", "gains.k1": 7.0}, {"seed": 1}, {"seed": 1}], _name)
    assert [r.name for r in runs] == ["path-gat-gnn-s0-t0.3-auto", "path-gat-gnn-s1-t0.3-auto"]
    assert (runs[0].config.phi1, runs[0].config.phi2, runs[0].config.gains.k1) == ("gat", "gnn", 7.0)
    assert runs[0].params == {"pair": "gat+gnn", "gains.k1": 7.0}
    assert runs[1].config.gains.k1 == SimConfig().gains.k1
    with pytest.raises(ValueError, match="pair"):
        expand(TINY, [{"pair": "gat+gat"}], _name)
    with pytest.raises(ValueError, match="not both"):
        expand(TINY, [{"pair": "gat+gnn", "phi1": "dnn"}], _name)


def test_resume_skips_same_config_and_reruns_a_changed_one(tmp_path):
    runs = expand(TINY, [{"seed": 0}, {"seed": 1}], _name)
    calls: list = []
    first = run_batch(runs, tmp_path, settings=RunSettings(simulate=_counting_simulate(calls)))
    assert first.counts == {"done": 2, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
    assert first.executor == "sequential"
    assert [c.seed for c in calls] == [0, 1]
    assert same_config(runs[0].directory(tmp_path), runs[0].config) is True
    assert same_config(runs[0].directory(tmp_path), runs[1].config) is False
    assert same_config(tmp_path / "nowhere", runs[0].config) is None

    # run 1 changes its horizon: a new configuration (and name) is done, run 0 is skipped
    changed = expand(TINY, [{"seed": 0}, {"seed": 1, "t_final": 0.25}], _name)
    calls.clear()
    again = run_batch(changed, tmp_path, settings=RunSettings(simulate=_counting_simulate(calls)))
    assert [r["state"] for r in again.records] == ["skipped", "done"]
    assert again.records[0] == {"name": runs[0].name, "state": "skipped", "reason": SKIP_REASON}
    assert [(c.seed, c.t_final) for c in calls] == [(1, 0.25)]

    # an incomplete directory (no metrics.json) is done again
    (runs[0].directory(tmp_path) / "metrics.json").unlink()
    skipped, todo = plan_runs(runs, tmp_path)
    assert list(skipped) == [runs[1].name] and [r.name for r in todo] == [runs[0].name]

    # a finished run under the same name with another configuration is never silently overwritten
    other = expand(TINY, [{"seed": 1, "gains.k1": 7.0}], _name)
    assert other[0].name == runs[1].name
    with pytest.raises(ValueError, match="different configuration"):
        run_batch(other, tmp_path)


@pytest.mark.parametrize("executor", [Executor(), Executor("processes", workers=2)], ids=["sequential", "processes"])
def test_a_failing_run_writes_error_json_and_the_others_go_on(tmp_path, executor):
    runs = expand(TINY, [{"seed": 0}, FAILING, {"seed": 1}], _name)
    res = run_batch(runs, tmp_path, executor=executor)
    assert [r["name"] for r in res.records] == [r.name for r in runs]  # the order given, whatever finished first
    assert [r["state"] for r in res.records] == ["done", "failed", "done"]
    assert res.executor == ("sequential" if executor.kind == "sequential" else "process pool (2 workers)")
    err = json.loads((runs[1].directory(tmp_path) / "error.json").read_text())
    assert err["ok"] is False and "two hidden layers" in err["error"] and "Traceback" in err["traceback"]
    for r, rec in zip(runs, res.records, strict=True):
        if rec["state"] == "done":
            assert rec["status"] == "completed" and rec["verdict"] in ("holds", "violated", "inconclusive")
            assert not (r.directory(tmp_path) / "error.json").exists()
    row = collect_row(tmp_path, runs[1], "failed", None)
    assert row["status"] == "failed" and "two hidden layers" in row["error"] and math.isnan(row["e"])
    row = collect_row(tmp_path, runs[0], "done", res.records[0])
    assert math.isfinite(row["e"]) and row["verdict"] == res.records[0]["verdict"]
    # restart: the failed run is the only one tried again
    again = run_batch(runs, tmp_path, executor=executor)
    assert again.counts == {"done": 0, "skipped": 2, "failed": 1, "interrupted": 0, "cancelled": 0}


def test_executor_kind_is_checked():
    with pytest.raises(ValueError, match="executor"):
        Executor("threads")


def test_reproduce_run_list_is_the_15_table3_configurations():
    from sims.batch.reproduce import run_specs, table3_spec

    runs = run_specs()
    assert len(runs) == 15
    expected = [(t, p) for t in TOPOLOGIES for p in PAIRS]  # the paper's order, topology-major
    assert [(r.config.topology, f"{r.config.phi1}+{r.config.phi2}") for r in runs] == expected
    base = SimConfig()
    for r, (t, p) in zip(runs, expected, strict=True):
        p1, p2 = PAIR_ARCHS[p]
        assert r.name == f"{t}-{p1}-{p2}" and r.params == {"topology": t, "pair": p}
        assert r.config == SimConfig.from_dict(base.to_dict()).with_(topology=t, phi1=p1, phi2=p2)
    spec = table3_spec(base_config=base.with_(t_final=2.0))
    assert spec["grid"] == {"topology": list(TOPOLOGIES), "pair": list(PAIRS)} and spec["base"]["t_final"] == 2.0
    sub = run_specs(["star", "star"], ["gat+gnn"], base.with_(t_final=2.0, seed=3))
    assert [r.name for r in sub] == ["star-gat-gnn"] and (sub[0].config.t_final, sub[0].config.seed) == (2.0, 3)
    with pytest.raises(ValueError, match="base_config"):
        run_specs(base_config={"t_final": 1.0})


def test_reproduce_on_a_process_pool_writes_the_table(tmp_path):
    from sims.batch.reproduce import reproduce

    base = SimConfig.from_dict(TINY)
    kw = {"topologies": ["path"], "pairs": ["dnn+dnn", "gnn+gnn"], "base_config": base, "rerun": False, "plots": False}
    out = reproduce(tmp_path, jobs=2, **kw)
    assert out["counts"] == {"done": 2, "skipped": 0, "failed": 0, "interrupted": 0, "cancelled": 0}
    assert [r["name"] for r in out["runs"]] == ["path-dnn-dnn", "path-gnn-gnn"]
    assert os.getpid() not in {r["pid"] for r in out["runs"]}  # done in worker processes
    cell = out["table"]["cells"]["path"]["gnn+gnn"]
    assert cell["available"] and math.isfinite(cell["metrics"]["e"]["ours"])
    assert (tmp_path / "table3.md").exists() and json.loads((tmp_path / "table3.json").read_text())["cells"]
    again = reproduce(tmp_path, jobs=2, **kw)
    assert again["counts"] == {"done": 0, "skipped": 2, "failed": 0, "interrupted": 0, "cancelled": 0}
    assert again["table"]["cells"]["path"]["gnn+gnn"]["metrics"]["e"] == cell["metrics"]["e"]


def _synthetic_simulate(config, progress=None):
    """A run of ``config`` in no time: every agent at rest at the origin, the target fixed at [1, 2, 2]."""
    import numpy as np
    from helpers import synthetic

    K = int(round(config.t_final / config.dt_out)) + 1
    res = synthetic(t_final=config.t_final, dt=config.dt_out, q0=np.tile([1.0, 2.0, 2.0], (K, 1)))
    return replace(res, config=config)


@pytest.fixture
def planted_reproduce(monkeypatch):
    """``lbgnn reproduce`` on :func:`_synthetic_simulate` (the command's own code path otherwise)."""
    import sims.batch.reproduce as rep

    monkeypatch.setattr(rep, "reproduce", functools.partial(rep.reproduce, simulate=_synthetic_simulate))


def test_a_short_reproduce_without_dnn_is_flagged_in_the_terminal_json_and_table(tmp_path, capsys, planted_reproduce):
    from lbgnn_sym.cli import main

    argv = ["reproduce", "--t-final", "2", "--topologies", "path", "--pairs", "gnn+gnn,gat+gnn"]
    argv += ["--out", str(tmp_path), "--no-plots", "--no-rerun"]
    code = main(argv)
    text = capsys.readouterr().out
    assert code == 1  # certificates not "holds": the warnings do not change the status
    lines = text.splitlines()
    assert lines[1].startswith("warning: runs end at t = 2 s, the paper's at 60 s: these numbers are not comparable")
    assert lines[2].startswith("warning: no DNN+DNN run in this selection") and "20.8 %" in lines[2]
    assert lines[3] == "warning: this selection covers 2 of Table III's 15 cells"
    rows = [line for line in lines if "e_RMS ours" in line]
    assert len(rows) == 2 and all("ours 9 (ends at 2 s, not comparable; its 60-s e_RMS ≥ 0.3" in r for r in rows)
    assert lines[-2] == "figures: not written (--no-plots)"
    assert main([*argv, "--json"]) == 1  # the runs are complete: only the table is rewritten
    data = json.loads(capsys.readouterr().out)
    assert data["warnings"] == data["table"]["warnings"] == [line[len("warning: ") :] for line in lines[1:4]]
    assert data["table"]["short_horizon"] is True and data["table"]["horizons_s"] == [2.0]
    md = (tmp_path / "table3.md").read_text()
    assert "**Warning: runs end at t = 2 s" in md and "**Warning: no DNN+DNN run in this selection" in md
    assert "Not computed: this selection has no DNN+DNN run" in md and "| topology | pair |" not in md


def test_a_full_horizon_reproduce_with_dnn_has_no_horizon_warning(tmp_path):
    from sims.batch.reproduce import reproduce

    base = SimConfig(t_final=60.0, dt_out=0.5)
    out = reproduce(
        tmp_path,
        topologies=["path"],
        pairs=["dnn+dnn", "gat+gnn"],
        base_config=base,
        rerun=False,
        plots=False,
        simulate=_synthetic_simulate,
    )
    table = out["table"]
    assert table["warnings"] == ["this selection covers 2 of Table III's 15 cells"] and not table["short_horizon"]
    md = (tmp_path / "table3.md").read_text()
    assert "runs end at" not in md and "| path | gat+gnn |" in md and "Not computed" not in md


def test_the_loop_cache_makes_every_backend_through_the_registry(monkeypatch):
    """LoopCache.make calls make_backend once per run (with the key's template after the first) and
    constructs no backend itself; the later runs take the template's built graph."""
    from helpers import SMALL_LOOP

    from sims.backends import Backend, registry
    from sims.batch.engine import LoopCache

    calls, outside, inside = [], [], []
    real_make, real_init = registry.make_backend, Backend.__init__

    def counting_make(name, model, **kw):
        calls.append((name, model.config.seed, kw.get("template")))
        inside.append(True)
        try:
            return real_make(name, model, **kw)
        finally:
            inside.pop()

    def watched_init(self, model, **kw):
        if not inside:
            outside.append(type(self).__name__)
        real_init(self, model, **kw)

    monkeypatch.setattr(registry, "make_backend", counting_make)
    monkeypatch.setattr(Backend, "__init__", watched_init)
    cache = LoopCache()
    first = cache.make(SimConfig(t_final=1.0, **SMALL_LOOP))
    rhs = first.rhs_function
    second = cache.make(SimConfig(t_final=2.0, seed=5, **SMALL_LOOP))
    other = cache.make(SimConfig(t_final=1.0, rhs="local", **SMALL_LOOP))
    assert outside == [] and (cache.built, cache.reused) == (2, 1)
    assert calls == [("auto", 0, None), ("auto", 5, first), ("local", 0, None)]
    assert second.rhs_function is rhs and second.model is not first.model
    assert second.choice == first.choice and second.choice.requested == "auto"
    assert type(other).name == "local" and other.choice.reason == "requested"
