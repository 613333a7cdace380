"""The files in examples/, used verbatim: the run configuration and the README's seed-study spec."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def test_run_toml_spells_out_the_defaults():
    from sims.model.config import SimConfig

    assert SimConfig.from_toml(EXAMPLES / "run.toml").to_dict() == SimConfig().to_dict()


def test_run_toml_drives_lbgnn_simulate(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--config", str(EXAMPLES / "run.toml")]
    done = subprocess.run(
        [*cmd, "--t-final", "0.3", "--no-plots", "--no-rerun", "--out", str(out), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    data = json.loads(done.stdout)
    assert data["status"] == "completed" and data["config"]["phi1"] == "gat" and data["config"]["topology"] == "path"
    assert done.returncode == 1  # the certificate of the paper's setting is not "holds" (see README)


def test_seed_study_spec_expands_to_the_readme_study():
    from sims.batch.sweep import expand_spec, load_spec

    runs = expand_spec(load_spec(EXAMPLES / "seed-study.toml"))
    pairs = {(r.config.phi1, r.config.phi2) for r in runs}
    assert len(runs) == 15 and pairs == {("dnn", "dnn"), ("gnn", "gnn"), ("gat", "gnn")}
    assert sorted({r.config.seed for r in runs}) == [0, 1, 2, 3, 4]
    assert all(r.config.topology == "path" and r.config.t_final == 60.0 for r in runs)
    assert all(r.config.rhs == "local-compiled" for r in runs)


@pytest.mark.slow
def test_seed_study_runs_verbatim(tmp_path):
    """The whole study as the README prints it (15 runs of 60 s; needs gcc)."""
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "sweep", "--spec", str(EXAMPLES / "seed-study.toml")]
    done = subprocess.run([*cmd, "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=7200)
    assert "15 run, 0 already complete, 0 failed" in done.stdout, done.stderr[-2000:]
