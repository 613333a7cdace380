"""SimResult: result.npz round trip and shape validation."""

import json

import numpy as np
import pytest

from sims.model.config import SimConfig
from sims.solve.integrate import simulate
from sims.solve.result import ARRAY_FIELDS, SimResult


@pytest.fixture(scope="module")
def tiny_run():
    return simulate(SimConfig(n_agents=3, hidden_gnn=(2, 2), t_final=0.1, dt_out=0.05, pinned=(1,)), progress=False)


def test_npz_round_trip(tiny_run, tmp_path):
    path = tiny_run.save(tmp_path / "run")
    assert path.name == "result.npz"
    back = SimResult.load(tmp_path / "run")
    for name in ARRAY_FIELDS:
        a, b = getattr(tiny_run, name), getattr(back, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert back.projection_active.dtype == bool
    assert back.config == tiny_run.config and back.config.pinned_agents == (1,)
    assert back.status == tiny_run.status and back.message == tiny_run.message
    assert back.stats["n_steps"] == tiny_run.stats["n_steps"]
    with np.load(path) as raw:
        cfg = json.loads(str(raw["config"]))
    assert cfg["seed"] == 0 and cfg["gains"]["k1"] == 6.5 and "casadi" in cfg["versions"]
    # docs/conventions.md keys are all present
    keys = ("t", "q", "qd", "qhat0", "qhat0d", "u", "q0", "q0d", "theta1", "theta2", "adjacency", "b", "config")
    for key in (*keys, "t_weights", "theta_norm"):
        assert key in np.load(path).files
    # the default keeps the weights at 0 s and at the last sample (0.1 s), their norms at every sample
    np.testing.assert_allclose(back.t_weights, [0.0, 0.1])
    assert back.theta1.shape[0] == 2 and back.theta_norm.shape == (3, 3, 2)


def test_bad_shapes_and_files_raise(tiny_run, tmp_path):
    with pytest.raises(ValueError, match="q0"):
        SimResult(**{**tiny_run.__dict__, "q0": tiny_run.q0[:-1]})
    with pytest.raises(ValueError, match="status"):
        SimResult(**{**tiny_run.__dict__, "status": "done"})
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="path"):
        SimResult.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", t=np.zeros(3))
    with pytest.raises(ValueError, match="missing"):
        SimResult.load(tmp_path / "other.npz")


def test_tracking_error_property(tiny_run):
    assert np.allclose(tiny_run.e, tiny_run.q0[:, None, :] - tiny_run.q)
