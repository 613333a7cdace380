"""certify-theorem --compare-adaptation: the certified run against the same loop with θ̂ frozen."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

from lbgnn_sym.verdict import Verdict
from sims.model.config import SimConfig
from sims.solve.integrate import simulate
from sims.theorem import pipeline
from sims.theorem.pipeline import adaptation_effect, certify_theorem, theorem_config

COMPARISON_KEYS = {
    "note",
    "with_adaptation",
    "without_adaptation",
    "difference_m",
    "integration_error_m",
    "effect",
    "theta_hat_max_change",
    "off_norm_zeta_checks",
    "network_scale",
}
RUN_KEYS = {"e_rms_m", "e_mean_square_m2", "late_phi_windows_root", "metrics", "status", "wall_time_s"}
SCALE_KEYS = {"input_radius", "phi_sup", "target_sup", "eps_bar", "phi_sup_over_eps_bar", "run_phi_max"}


def test_adaptation_is_a_validated_bool_omitted_from_to_dict_when_on():
    assert "adaptation" not in SimConfig().to_dict()
    off = SimConfig(adaptation=False)
    assert off.to_dict()["adaptation"] is False and SimConfig.from_dict(off.to_dict()).adaptation is False
    for bad in ("no", 0, 1.0, None):
        with pytest.raises(ValueError, match="adaptation"):
            SimConfig(adaptation=bad)  # type: ignore[arg-type]


def test_the_adaptation_off_run_keeps_theta_hat_exactly_at_its_start():
    base = theorem_config("bounded", t_final=0.5, weight_std=0.05).with_(save_weights="all")
    on, off = simulate(base), simulate(base.with_(adaptation=False))
    assert on.completed and off.completed
    for name in ("theta1", "theta2"):
        frozen = np.asarray(getattr(off, name))
        assert frozen.shape[0] == off.t.size
        assert np.max(np.abs(frozen - frozen[:1])) == 0.0
    assert np.max(np.abs(on.theta2 - on.theta2[:1])) > 0.0  # the switch is what froze them


@pytest.mark.parametrize(
    ("e_on", "e_off", "error", "effect"),
    [
        (1.0, 1.5, 0.1, "adaptation lowers e_RMS"),
        (1.5, 1.0, 0.1, "adaptation raises e_RMS"),
        (1.0, 1.05, 0.1, "no measurable effect"),
        (1.05, 1.0, 0.1, "no measurable effect"),
    ],
)
def test_a_planted_difference_is_reported_with_its_sign(e_on, e_off, error, effect):
    diff, said = adaptation_effect(e_on, e_off, error)
    assert said == effect and diff == pytest.approx(e_off - e_on)


def test_a_non_finite_e_rms_is_no_measurable_effect():
    diff, said = adaptation_effect(1.0, math.nan, 0.1)
    assert math.isnan(diff) and said == "no measurable effect"


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("adapt")
    return out, certify_theorem("bounded", out=out, t_final=1.0, plots=False, compare_adaptation=True)


def test_the_comparison_is_in_the_json_and_the_markdown(compared):
    out, result = compared
    data = json.loads((out / "theorem.json").read_text())
    comp = data["adaptation_comparison"]
    assert set(comp) == COMPARISON_KEYS
    assert set(comp["with_adaptation"]) == RUN_KEYS == set(comp["without_adaptation"])
    assert set(comp["without_adaptation"]["late_phi_windows_root"]) == {"phi1_10_60", "phi2_10_60"}
    for name in ("phi1", "phi2"):
        row = comp["network_scale"][name]
        assert SCALE_KEYS <= set(row)
        assert row["phi_sup"] + row["target_sup"] <= row["eps_bar"] * (1 + 1e-12)  # ε̄ = √N sup‖target‖ + sup‖Φ‖
    assert comp["theta_hat_max_change"] == 0.0
    assert comp["effect"] in ("adaptation lowers e_RMS", "adaptation raises e_RMS", "no measurable effect")
    assert "--compare-adaptation" in data["replay"]
    md = (out / "theorem.md").read_text()
    assert "Does adaptation help?" in md and "sup‖Φ‖ against ε̄" in md


def test_the_comparison_never_enters_the_verdict(compared, tmp_path):
    _, result = compared
    plain = certify_theorem("bounded", out=tmp_path, t_final=1.0, plots=False)
    assert plain.adaptation is None and "adaptation_comparison" not in plain.to_dict()
    assert [c.name for c in result.checks] == [c.name for c in plain.checks]
    assert result.verdict is plain.verdict is Verdict.HOLDS


def _args(out, **kw) -> argparse.Namespace:
    base = dict(
        scenario="bounded", out=str(out), t_final=1.0, theta_bar=None, weight_std=None,
        frontier=False, no_plots=True, stop=None, compare_adaptation=True,
    )  # fmt: skip
    return argparse.Namespace(**{**base, **kw})


def test_the_exit_status_follows_the_certified_run_only(tmp_path, monkeypatch):
    """A violated (planted) adaptation-off check and a planted sign change neither the verdict nor the exit code."""
    from sims.cli import certify_theorem as ct

    real = pipeline._compare_adaptation

    def planted(*args, **kwargs):
        comp = real(*args, **kwargs)
        assert comp is not None
        bad = ({"name": "norm-zeta", "verdict_for_information": "violated", "reason": "planted"},)
        return dataclasses.replace(comp, off_norm_zeta_checks=bad, difference_m=-1.0, effect="adaptation raises e_RMS")

    monkeypatch.setattr(pipeline, "_compare_adaptation", planted)
    report = ct._run(_args(tmp_path / "c"))
    assert report.exit_code == 0 and report.data["verdict"] == "holds"
    assert report.data["adaptation_comparison"]["effect"] == "adaptation raises e_RMS"
    assert "adaptation raises e_RMS" in report.summary


def test_a_refused_scenario_has_no_comparison(tmp_path):
    from sims.cli import certify_theorem as ct

    report = ct._run(_args(tmp_path / "p", scenario="paper-size", t_final=None))
    assert report.exit_code == 1 and "adaptation_comparison" not in report.data


@pytest.mark.slow
def test_on_the_bounded_scenario_adaptation_has_no_measurable_effect(tmp_path):
    """The full 20-s bounded run: |e_RMS(off) − e_RMS(on)| within a few integration errors; sup‖Φ‖ ≪ ε̄."""
    result = certify_theorem("bounded", out=tmp_path, plots=False, compare_adaptation=True)
    comp = result.adaptation
    assert comp is not None and result.verdict is Verdict.HOLDS
    assert abs(comp.difference_m) <= 10 * comp.integration_error_m
    for name in ("phi1", "phi2"):
        assert comp.network_scale[name]["phi_sup_over_eps_bar"] < 0.05
