"""Weight storage (``SimConfig.save_weights``): which samples keep θ̂, old files, memory, the invariant in between."""

from __future__ import annotations

import argparse
import json
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import synthetic  # noqa: E402

from sims.model.config import SimConfig, parse_save_weights
from sims.solve.integrate import simulate, weight_grid
from sims.solve.result import ARRAY_FIELDS, WEIGHT_FIELDS, SimResult

SMALL = dict(n_agents=4, hidden_gnn=(3, 3), hidden_dnn=(3, 3), t_final=0.5, dt_out=0.05, chunk_time=0.2)
_EVERY_SAMPLE = ("q", "qd", "qhat0", "qhat0d", "u", "q0", "q0d", "phi1", "phi2", "projection_active", "theta_norm")


@pytest.fixture(scope="module")
def runs():
    """The same small run stored with every option (the trajectories are the same: storage only)."""
    base = SimConfig(**SMALL)
    return {spec: simulate(base.with_(save_weights=spec), progress=False) for spec in ("all", "every:0.2", "none")}


def test_every_keeps_the_multiples_and_the_final_weights(runs):
    full, every = runs["all"], runs["every:0.2"]
    assert full.completed and every.completed
    assert full.t_weights.shape == (11,) and np.array_equal(full.t_weights, full.t)
    # multiples of 0.2 s on the 0.05-s grid are samples 0, 4, 8; the final sample 10 (0.5 s) is added
    np.testing.assert_allclose(every.t_weights, [0.0, 0.2, 0.4, 0.5], atol=1e-12)
    assert every.theta1.shape == (4, 4, full.theta1.shape[2]) and every.theta2.shape[0] == 4
    np.testing.assert_array_equal(every.weight_index, [0, 4, 8, 10])
    np.testing.assert_array_equal(every.theta1, full.theta1[[0, 4, 8, 10]])
    np.testing.assert_array_equal(every.theta2, full.theta2[[0, 4, 8, 10]])
    for name in _EVERY_SAMPLE:  # the rest is stored at every sample, whatever the option
        np.testing.assert_array_equal(getattr(every, name), getattr(full, name), err_msg=name)
    assert every.stats["n_weight_samples"] == 4 and every.stats["save_weights"] == "every:0.2"
    assert every.stats["max_theta1_norm"] == full.stats["max_theta1_norm"]


def test_none_and_final_keep_only_the_last_weights(runs):
    full, none = runs["all"], runs["none"]
    np.testing.assert_array_equal(none.t_weights, [full.t[-1]])
    np.testing.assert_array_equal(none.theta1, full.theta1[-1:])
    np.testing.assert_array_equal(none.theta2, full.theta2[-1:])
    np.testing.assert_array_equal(none.theta_norm, full.theta_norm)
    assert parse_save_weights("none") == parse_save_weights("final") == ("final", None)
    final = SimConfig(**SMALL, save_weights="final")
    assert np.array_equal(weight_grid(final, 11), weight_grid(none.config, 11)) and weight_grid(final, 11).size == 0


def test_theta_norm_is_the_norm_of_the_stored_weights(runs):
    full = runs["all"]
    expect = np.stack([np.linalg.norm(full.theta1, axis=2), np.linalg.norm(full.theta2, axis=2)], axis=-1)
    np.testing.assert_array_equal(full.theta_norm, expect)
    assert full.theta_norm.shape == (11, 4, 2)


def test_weight_grid_on_and_off_the_output_grid():
    cfg = SimConfig(t_final=3.0, dt_out=0.03, save_weights="every:1")  # 1 s is not a multiple of 0.03 s
    idx = weight_grid(cfg, 101)
    np.testing.assert_array_equal(idx, [0, 33, 67, 100])  # the samples nearest 0, 1, 2, 3 s
    assert np.array_equal(weight_grid(cfg.with_(save_weights="every:0.001"), 5), np.arange(5))  # S < dt_out
    assert np.array_equal(weight_grid(cfg.with_(save_weights="every:1e-12"), 5), np.arange(5))  # no 1e10 multiples
    assert np.array_equal(weight_grid(cfg.with_(save_weights="all"), 7), np.arange(7))
    assert weight_grid(SimConfig(t_final=60.0), 6001).size == 61  # the default every:1


def test_stopped_run_keeps_its_last_weights():
    cfg = SimConfig(
        n_agents=6,
        hidden_gnn=(3, 3),
        hexagon_phase_deg=0.0,
        interaction="paper",
        t_final=0.3,
        dt_out=0.05,
        max_num_steps=300,
        save_weights="every:0.1",
    )
    r = simulate(cfg, progress=False)
    assert r.status == "stopped"
    assert r.t_weights[-1] == r.t[-1] and r.theta1.shape[0] == r.t_weights.size
    assert r.theta_norm.shape[0] == r.t.size


def test_config_option_cli_and_toml(tmp_path):
    from sims.cli.simulate import add_run_arguments, config_from_args

    assert SimConfig().save_weights == "every:1" and "save_weights" not in SimConfig().to_dict()
    assert "save_weights" not in SimConfig(save_weights="every:1.0").to_dict()  # normal form
    d = SimConfig(save_weights="ALL").to_dict()
    assert d["save_weights"] == "all" and SimConfig.from_dict(d).save_weights == "all"
    for bad in ("every:0", "every:-1", "every:x", "every:", "some", 3):
        with pytest.raises(ValueError, match="save_weights"):
            SimConfig(save_weights=bad)
    p = argparse.ArgumentParser()
    add_run_arguments(p)
    assert config_from_args(p.parse_args(["--save-weights", "every:0.5"])).save_weights == "every:0.5"
    with pytest.raises(ValueError, match="save_weights"):
        config_from_args(p.parse_args(["--save-weights", "sometimes"]))
    toml = tmp_path / "run.toml"
    toml.write_text('[run]\nsave_weights = "final"\n')
    assert config_from_args(p.parse_args(["--config", str(toml)])).save_weights == "final"


def _write_old_format(result: SimResult, path: Path) -> None:
    """result.npz as written before the storage option: no t_weights/theta_norm, weights at every sample."""
    arrays = {k: np.asarray(getattr(result, k)) for k in ARRAY_FIELDS if k not in WEIGHT_FIELDS}
    cfg = result.config.to_dict()
    cfg.pop("save_weights", None)
    cfg["versions"] = result.versions
    arrays["config"] = np.array(json.dumps(cfg))
    arrays["status"] = np.array(result.status)
    arrays["message"] = np.array(result.message)
    arrays["stats"] = np.array(json.dumps({"n_steps": 1}))
    np.savez(path, **arrays)  # type: ignore[arg-type]  # numpy's stub: a **dict might fill allow_pickle


def test_old_format_file_loads_with_weights_at_every_sample(runs, tmp_path):
    full = runs["all"]
    old = tmp_path / "old" / "result.npz"
    old.parent.mkdir()
    _write_old_format(full, old)
    assert "t_weights" not in np.load(old).files
    back = SimResult.load(old.parent)
    np.testing.assert_array_equal(back.t_weights, back.t)
    np.testing.assert_array_equal(back.theta1, full.theta1)
    np.testing.assert_array_equal(back.theta_norm, full.theta_norm)  # computed from the weights, same arithmetic
    # and saved again it is a new-format file
    again = SimResult.load(back.save(tmp_path / "new"))
    np.testing.assert_array_equal(again.t_weights, back.t)


def test_save_is_compressed_and_atomic(runs, tmp_path, monkeypatch):
    import sims.solve.result as result_mod

    r = runs["every:0.2"]
    path = r.save(tmp_path / "run")
    with zipfile.ZipFile(path) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    back = SimResult.load(path)
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    before = path.read_bytes()

    def broken(fh, **entries):
        fh.write(b"partial")
        raise KeyboardInterrupt  # an interrupt in the middle of the write

    monkeypatch.setattr(result_mod, "_SAVEZ", broken)
    with pytest.raises(KeyboardInterrupt):
        runs["all"].save(tmp_path / "run")
    assert path.read_bytes() == before  # the old file is untouched
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["result.npz"]  # no temporary left


def test_bad_weight_arrays_raise(runs):
    r = runs["every:0.2"]
    fields = dict(r.__dict__)
    with pytest.raises(ValueError, match="theta_norm"):
        SimResult(**{**fields, "theta_norm": None})  # weights not at every sample: the norms must be given
    with pytest.raises(ValueError, match="t_weights"):
        SimResult(**{**fields, "t_weights": r.t_weights[:-1], "theta1": r.theta1[:-1], "theta2": r.theta2[:-1]})
    with pytest.raises(ValueError, match="theta1"):
        SimResult(**{**fields, "theta1": r.theta1[:-1]})


def test_projection_violation_between_weight_samples_is_found():
    """θ̂ stored at 0 and 60 s only; a norm above θ̄ at t = 40 s (sample 80) must still be violated."""
    from lbgnn_sym.verdict import Verdict
    from sims.analysis.certify import certify

    base = synthetic()  # 121 samples on [0, 60] s, N = 6, p = 4, weights zero
    norms = np.ones((121, 6, 2))
    norms[80, 3, 1] = 60.0  # ‖θ̂2,3(40 s)‖ = 60 > θ̄ = 50
    res = SimResult(
        **{
            **base.__dict__,
            "t_weights": base.t[[0, -1]],
            "theta1": base.theta1[[0, -1]],
            "theta2": base.theta2[[0, -1]],
            "theta_norm": norms,
        }
    )
    assert not np.isin(40.0, res.t_weights)
    cert = certify(res, rerun=False)
    chk = cert.item("projection-bound")
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["agent"] == 3 and chk.counterexample["network"] == 2
    assert chk.counterexample["t"] == pytest.approx(40.0) and chk.counterexample["norm"] == pytest.approx(60.0)
    assert cert.item("finite-states").holds
    nan = norms.copy()
    nan[30, 0, 0] = np.nan  # a non-finite norm between weight samples: finite-states fails at its time
    fin = certify(SimResult(**{**res.__dict__, "theta_norm": nan}), rerun=False).item("finite-states")
    assert fin.verdict is Verdict.VIOLATED and fin.counterexample == {"array": "theta_norm", "index": 30, "t": 15.0}


def _peak_bytes(config: SimConfig) -> tuple[int, SimResult]:
    """Peak of numpy's traced allocations during :func:`simulate` (bytes), and the run."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        r = simulate(config, progress=False)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    return peak, r


def test_weight_memory_does_not_grow_with_the_samples():
    """Five times the samples: with ``final`` the stored weights and the peak stay put, with ``all`` both grow."""
    base = SimConfig(n_agents=4, hidden_gnn=(6, 6), dt_out=0.005, chunk_time=0.05, t_final=0.1)
    simulate(base, progress=False)  # first-use allocations (caches, imports) outside the comparison
    sizes, peaks = {}, {}
    for spec in ("final", "all"):
        for t_final in (0.1, 0.5):
            peak, r = _peak_bytes(base.with_(t_final=t_final, save_weights=spec))
            assert r.completed
            sizes[spec, t_final] = r.theta1.nbytes + r.theta2.nbytes
            peaks[spec, t_final] = peak
    per_sample = sizes["all", 0.1] / 21  # bytes of θ̂1, θ̂2 per sample
    grown = 80 * per_sample  # what 80 more samples of weights take (K = 21 → 101)
    assert sizes["final", 0.1] == sizes["final", 0.5] == per_sample  # one sample's weights
    assert sizes["all", 0.5] == 101 * per_sample
    assert peaks["all", 0.5] - peaks["all", 0.1] > 0.8 * grown
    assert peaks["final", 0.5] - peaks["final", 0.1] < 0.3 * grown  # only the small arrays grow with K
