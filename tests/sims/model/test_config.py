"""Wrong types in a run's TOML: exit 2 with the setting's name, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sims.model.config import SimConfig

BAD = [
    ("pinned = 3", "pinned: expected a list"),
    ("hidden_gnn = 24", "hidden_gnn: expected a list"),
    ("q0 = 5", "q0: expected a list"),
    ('q0 = "abc"', "q0: expected a list"),
    ("q0 = [1, 2, true]", "q0: expected a finite number"),
    ('hexagon_phase_deg = "x"', "hexagon_phase_deg: expected a finite number"),
    ("hexagon_phase_deg = nan", "hexagon_phase_deg: expected a finite number"),
    ("n_agents = 2.5", "n_agents: expected an integer"),
    ('t_final = "60"', "t_final: expected a real number"),
    ("rtol = nan", "rtol: expected a finite number"),
    ("gains = 3", "gains: expected a table"),
    ('pinned = ["a"]', "pinned: expected an integer"),
]


@pytest.mark.parametrize("line, message", BAD)
def test_from_dict_names_the_setting(line, message):
    import tomllib

    with pytest.raises(ValueError, match=message.split(": ")[0]):
        SimConfig.from_dict(tomllib.loads(f"[run]\n{line}\n")["run"])


@pytest.mark.parametrize("line, message", BAD[:6])
def test_lbgnn_simulate_exits_2_on_a_bad_toml(tmp_path, line, message):
    spec = tmp_path / "run.toml"
    spec.write_text(f"[run]\n{line}\n")
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--config", str(spec), "--out", str(tmp_path / "o")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "o").exists()  # refused before anything was created


def test_parameter_counts_and_state_size_are_known_before_building():
    from sims.model.closed_loop import ClosedLoop

    for cfg in (SimConfig(), SimConfig(phi1="dnn", phi2="dnn"), SimConfig(phi1="gnn", phi2="gat", topology="ring")):
        layout = ClosedLoop(cfg).layout
        assert (cfg.n_params_for(1), cfg.n_params_for(2), cfg.state_size()) == (layout.p1, layout.p2, layout.size)


def test_an_oversized_run_is_refused_before_anything_is_built(tmp_path):
    cmd = [sys.executable, "-m", "lbgnn_sym.cli", "simulate", "--N", "100000", "--out", str(tmp_path / "o")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.startswith("lbgnn simulate: error: N: ") and "PiB" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "o").exists()


def test_the_output_estimate_bounds_the_written_result(tmp_path):
    from sims.analysis.outputs import estimated_run_bytes
    from sims.solve.integrate import simulate

    cfg = SimConfig(n_agents=4, hidden_gnn=(4, 3), phi1="gnn", t_final=1.0, save_weights="all")
    path = simulate(cfg, progress=False).save(tmp_path)
    assert path.stat().st_size <= estimated_run_bytes(cfg)


# ------------------------------------------------------------------ the target scenario (lbgnn_sym.targets)
def test_target_fields_round_trip_and_are_omitted_at_their_defaults():
    from lbgnn_sym.targets import OscillatorTarget, PaperTarget

    default = SimConfig()
    d = default.to_dict()
    assert "target" not in d and "target_omega" not in d  # stored configurations from before compare equal
    assert SimConfig.from_dict(d).to_dict() == d and isinstance(default.target_model(), PaperTarget)
    for cfg in (SimConfig(target="oscillator"), SimConfig(target="oscillator", target_omega=0.8)):
        d = cfg.to_dict()
        assert d["target"] == "oscillator" and ("target_omega" in d) == (cfg.target_omega != 0.5)
        back = SimConfig.from_dict(d)
        assert back.to_dict() == d and back.to_json() == cfg.to_json()
        assert back.target_model() == OscillatorTarget(omega=cfg.target_omega)
    assert SimConfig.from_dict({"target": "paper", "target_omega": 0.5}).to_dict() == default.to_dict()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"target": "foo"}, "target"),
        ({"target": 3}, "target"),
        ({"target_omega": -1.0}, "target_omega"),
        ({"target_omega": 0.0}, "target_omega"),
        ({"target_omega": float("nan")}, "target_omega"),
        ({"target_omega": "fast"}, "target_omega"),
        ({"target": "oscillator", "target_omega": float("inf")}, "target_omega"),
    ],
)
def test_bad_target_settings_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        SimConfig(**kwargs)


def test_the_loop_key_tells_the_targets_apart():
    from sims.batch.engine import loop_key

    keys = {loop_key(SimConfig(target=t, target_omega=w)) for t, w in (("paper", 0.5), ("oscillator", 0.5))}
    assert len(keys | {loop_key(SimConfig(target="oscillator", target_omega=0.9))}) == 3
