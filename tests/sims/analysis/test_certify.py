"""Certificates on planted violations (sims.analysis.certify): NaN or a broken bound is never 'holds'."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers import synthetic  # noqa: E402

import sims.analysis.certify as certify_mod  # noqa: E402
from lbgnn_sym.verdict import Check, Verdict  # noqa: E402
from sims.analysis.certify import CertifyOptions, certify  # noqa: E402
from sims.solve.result import ARRAY_FIELDS  # noqa: E402


def test_clean_run_items_and_overall_is_the_combination():
    q = np.zeros((121, 6, 3))
    q[:, :, 1] = np.arange(6) + 0.5  # distinct y, 1 m apart
    cert = certify(synthetic(q=q), rerun=False)
    assert cert.item("run-completed").holds
    assert cert.item("finite-states").holds
    assert cert.item("projection-bound").holds
    assert cert.item("singularity-distance").evidence["min_distance_m"] == pytest.approx(1.0)
    assert cert.item("numerical-convergence").verdict is Verdict.INCONCLUSIVE
    assert "not run" in cert.item("numerical-convergence").reason
    assert cert.verdict is not Verdict.HOLDS and not cert.certified
    d = cert.to_dict()
    # the paper's target, no bounds known: the target's item is target-growth
    growth_slot = [certify_mod.TARGET_GROWTH if n == "target-bound" else n for n in certify_mod.ITEM_NAMES]
    assert [i["name"] for i in d["items"]] == growth_slot
    assert "| projection-bound | `holds` |" in cert.markdown()


def test_theta_beyond_theta_bar_is_violated_with_time_and_agent():
    th = np.ones((121, 6, 4))
    th[80, 3] = 30.0  # norm 60 > θ̄ = 50
    chk = certify(synthetic(theta2=th), rerun=False).item("projection-bound")
    assert chk.verdict is Verdict.VIOLATED
    assert chk.counterexample["agent"] == 3 and chk.counterexample["t"] == pytest.approx(40.0)
    assert chk.counterexample["network"] == 2 and chk.counterexample["norm"] == pytest.approx(60.0)


def test_nan_state_is_never_holds():
    q = np.zeros((121, 6, 3))
    q[:, :, 1] = np.arange(6)
    q[100:, 1, 2] = np.nan
    th = np.ones((121, 6, 4))
    th[110, 0, 0] = np.nan
    cert = certify(synthetic(q=q, theta1=th), rerun=False)
    fin = cert.item("finite-states")
    assert fin.verdict is Verdict.VIOLATED and fin.counterexample["t"] == pytest.approx(50.0)
    assert cert.item("projection-bound").verdict is Verdict.INCONCLUSIVE
    assert cert.item("input-sets").verdict is Verdict.INCONCLUSIVE
    assert cert.verdict is Verdict.VIOLATED


def test_stopped_run_is_violated():
    res = synthetic(t_final=60.0)
    res = replace(
        res,
        t=res.t[:50],
        **{k: getattr(res, k)[:50] for k in ARRAY_FIELDS if k not in ("t", "adjacency", "b")},
        status="stopped",
        message="right-hand side non-finite",
    )
    chk = certify(res, rerun=False).item("run-completed")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["t_stop"] == pytest.approx(24.5)


def test_literal_interaction_at_level_neighbours_is_violated():
    cert = certify(synthetic(t_final=2.0, interaction="paper"), rerun=False)  # all agents level
    chk = cert.item("singularity-distance")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["distance_m"] == 0.0


def _fake_simulate(scale):
    def simulate(config):
        res = synthetic(q0=np.tile([1.0, 2.0, 2.0], (121, 1)))
        res = replace(res, config=config, q=res.q - (scale - 1.0))  # e changes by a factor
        return res

    return simulate


def test_convergence_holds_when_unchanged_and_violated_when_metrics_move():
    base = synthetic(q0=np.tile([1.0, 2.0, 2.0], (121, 1)))
    chk = certify(base, simulate=_fake_simulate(1.0)).item("numerical-convergence")
    assert chk.holds and chk.evidence["max_metric_relative_change"] == 0.0
    assert chk.evidence["rtol_tight"] == pytest.approx(base.config.rtol / 10)
    assert chk.evidence["not_measured"] == []
    chk = certify(base, simulate=_fake_simulate(1.01)).item("numerical-convergence")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["metric"] == "e"

    def broken(config):
        raise RuntimeError("CVODES failed")

    chk = certify(base, simulate=broken).item("numerical-convergence")
    assert chk.verdict is Verdict.INCONCLUSIVE and "CVODES" in chk.reason


def test_target_bound_with_and_without_bounds():
    t = np.linspace(0, 60, 121)
    growing = np.stack([t, 2 + t**2 / 10, 10 - t], 1)  # 36x and still growing
    chk = certify(synthetic(q0=growing), rerun=False).item("target-growth")
    assert chk.verdict is Verdict.VIOLATED and chk.evidence["final_norm_q0"] == pytest.approx(
        np.linalg.norm(growing[-1])
    )
    steady = np.tile([3.0, 4.0, 0.0], (121, 1))
    assert certify(synthetic(q0=steady), rerun=False).item("target-growth").verdict is Verdict.INCONCLUSIVE
    opt = CertifyOptions(q0_bar=5.0 + 1e-9, q0d_bar=1.0)
    assert certify(synthetic(q0=steady), rerun=False, options=opt).item("target-bound").holds
    opt = CertifyOptions(q0_bar=4.9, q0d_bar=1.0)
    chk = certify(synthetic(q0=steady), rerun=False, options=opt).item("target-bound")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["index"] == 0
    # one bound known: the other is missing, so the assumption is not confirmed
    opt = CertifyOptions(q0_bar=6.0)
    assert certify(synthetic(q0=steady), rerun=False, options=opt).item("target-bound").verdict is Verdict.INCONCLUSIVE


def test_lipschitz_estimate_at_the_origin_against_hand_jacobian():
    # f's Jacobian at Q0 = 0 written out by hand (sec:simulation), columns x, y, z, ẋ, ẏ, ż
    J = np.array([[0, 0, 0, 0, -1, 0], [0, 1, 0, 1, -1, 1], [0, 0, 0, 0, 1, 0]], float)
    norm = np.linalg.norm(J, 2)
    cert = certify(synthetic(), rerun=False, options=CertifyOptions(L=norm - 0.1))
    chk = cert.item("lipschitz")
    assert chk.evidence["max_jacobian_norm"] == pytest.approx(norm, rel=1e-6)
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["jacobian_norm"] == pytest.approx(norm, rel=1e-6)
    # a given L above the sampled lower bound is consistent, not proven (this was 'holds' before)
    above = certify(synthetic(), rerun=False, options=CertifyOptions(L=norm + 0.1)).item("lipschitz")
    assert above.verdict is Verdict.INCONCLUSIVE and above.evidence["estimate"] <= norm + 0.1
    assert certify(synthetic(), rerun=False).item("lipschitz").verdict is Verdict.INCONCLUSIVE


def test_input_sets_radius_and_implied_c_zeta():
    qhat0 = np.zeros((121, 6, 3))
    qhat0[:, :, 0] = 10.0  # ‖Q̂0,i‖ = 10
    opt = CertifyOptions(q0_bar=1.0, q0d_bar=1.0, c_zeta=1.0)  # radius 𝒴1 = 4 + 2.85 = 6.85 < 10
    chk = certify(synthetic(qhat0=qhat0), rerun=False, options=opt).item("input-sets")
    assert chk.verdict is Verdict.VIOLATED and chk.evidence["radius_Y1"] == pytest.approx(6.85)
    chk = certify(synthetic(qhat0=qhat0), rerun=False).item("input-sets")
    assert chk.verdict is Verdict.INCONCLUSIVE
    assert chk.evidence["c_zeta_min_Y1"] == pytest.approx(10 / 2.85)  # observed q̄0 = q̄̇0 = 0


def test_all_items_holding_certifies(monkeypatch):
    monkeypatch.setattr(
        certify_mod,
        "check_gain_conditions",
        lambda cfg, L=None, L_est=None, **_: Check("gain-conditions", Verdict.HOLDS, {}, "planted"),
    )
    q = np.zeros((121, 6, 3))
    q[:, :, 1] = np.arange(6) + 1.0
    q0 = np.tile([0.0, 3.0, 0.0], (121, 1))
    # a given L cannot hold on sampled lower bounds: the oscillator's proven L (and bounds) are used
    opt = CertifyOptions(c_zeta=10.0)
    res = _oscillator(synthetic(q=q, q0=q0, qhat0=np.tile([0.0, 3.0, 0.0], (121, 6, 1))))
    cert = certify(res, options=opt, simulate=lambda cfg: replace(res, config=cfg))
    assert [c.name for c in cert.items if not c.holds] == []
    assert cert.certified


def test_gain_conditions_from_verification():
    from sims.model.config import SimConfig

    pytest.importorskip("verification.theorem.gains")
    cfg = SimConfig()
    chk = certify_mod.check_gain_conditions(cfg, L=None, L_estimate=0.0)
    # inf k2 = 2α2 + (1 + α2²)²/(2α2) = 4.9 + 7.0025²/4.9 ≈ 14.9 > k2 = 3.85 whatever L is
    assert chk.verdict is Verdict.VIOLATED
    assert any("k2" in n for n in chk.counterexample["monotone_failures"]["decentralised"])
    chk = certify_mod.check_gain_conditions(cfg.with_(gains={"k1": 1e8, "k2": 1e3}), L=None, L_estimate=0.5)
    assert chk.verdict is Verdict.INCONCLUSIVE  # no L: holding at a lower bound proves nothing


def test_convergence_ignores_windows_empty_in_both_runs():
    short = synthetic(t_final=2.0)
    chk = certify(short, simulate=lambda cfg: replace(short, config=cfg)).item("numerical-convergence")
    assert chk.holds and set(chk.evidence["not_measured"]) == {"phi1_10_60", "phi2_10_60"}


def test_write_run_outputs_files_and_completeness(tmp_path):
    from sims.analysis.outputs import run_is_complete, write_run_outputs
    from sims.analysis.plots import available

    q = np.zeros((121, 6, 3))
    q[:, :, 1] = np.arange(6) + 0.5
    out = write_run_outputs(synthetic(q=q), tmp_path / "run", rerun=False, plots=True)
    names = {Path(p).name for p in out["files"].values()}
    assert {"result.npz", "metrics.json", "certificate.json", "certificate.md"} <= names
    if available():
        assert {
            f"{n}.{ext}" for n in ("trajectories_3d", "tracking_error", "network_output") for ext in ("png", "pdf")
        } <= names
        assert all((tmp_path / "run" / n).stat().st_size > 10_000 for n in names if n.endswith(".png"))
    else:
        assert out["figures"] == {"skipped": "matplotlib is not installed (pip install .[plot])"}
    assert run_is_complete(tmp_path / "run") and not run_is_complete(tmp_path / "missing")
    (tmp_path / "run" / "metrics.json").write_text('{"caption": {"e": 1}}')
    assert not run_is_complete(tmp_path / "run")


def test_a_run_written_to_a_relative_out_is_complete(tmp_path, monkeypatch):
    """The manifest names the files inside the folder; ``lbgnn simulate``'s default --out is relative."""
    from sims.analysis.outputs import run_is_complete, write_run_outputs

    monkeypatch.chdir(tmp_path)
    write_run_outputs(synthetic(), "runs/run", certify=False, plots=False)
    assert run_is_complete("runs/run") and run_is_complete(tmp_path / "runs" / "run")


# ------------------------------------------------------------------ the oscillator target's proven constants
def _oscillator(res, omega=0.5):
    return replace(res, config=res.config.with_(target="oscillator", target_omega=omega))


def test_oscillator_runs_are_held_to_the_proven_bounds_and_lipschitz_constant():
    res = _oscillator(synthetic(t_final=10.0))
    target = res.config.target_model()
    start = np.concatenate([res.config.q0, res.config.q0d])
    k = certify_mod.target_constants(res.config)
    assert (k["q0_bar"], k["q0d_bar"]) == target.proven_bounds(start) and k["L"] == target.lipschitz_constant()
    cert = certify(res, rerun=False)
    assert cert.item("target-bound").holds and cert.item("lipschitz").holds
    assert cert.item("gain-conditions").evidence["L_used"] == 0.25
    # given constants win over the proven ones; the paper's target proves none
    given = certify_mod.target_constants(res.config, CertifyOptions(q0_bar=1.0, L=2.0))
    assert (given["q0_bar"], given["q0d_bar"], given["L"], given["bounds_source"]) == (1.0, None, 2.0, "given")
    paper = certify_mod.target_constants(synthetic().config)
    assert (paper["q0_bar"], paper["q0d_bar"], paper["L"]) == (None, None, None)


def test_an_oscillator_state_beyond_its_proven_bound_is_violated():
    res = _oscillator(synthetic(t_final=10.0))
    q_bar = res.config.target_model().position_bound(np.concatenate([res.config.q0, res.config.q0d]))
    q0 = np.zeros_like(res.q0)
    q0[7] = [0.0, 0.0, 1.02 * q_bar]  # beyond the integration slack state_rtol = 1 %
    chk = certify(replace(res, q0=q0), rerun=False).item("target-bound")
    assert chk.verdict is Verdict.VIOLATED and chk.counterexample["t"] == pytest.approx(3.5)
    q0[7] = [0.0, 0.0, 1.005 * q_bar]  # within it
    assert certify(replace(res, q0=q0), rerun=False).item("target-bound").holds


def test_growth_without_bounds_is_judged_on_the_samples_by_one_rule():
    """target-growth: more than 10x and growing to the end; the same rule whatever target made the samples."""
    five = synthetic(q0=np.outer(np.linspace(1.0, 5.0, 121), [1.0, 0.0, 0.0]))  # fivefold, still growing
    twenty = synthetic(q0=np.outer(np.linspace(1.0, 20.0, 121), [1.0, 0.0, 0.0]))  # twentyfold, still growing
    for res in (five, _oscillator(five)):  # below 10x: inconclusive (it was 'violated' for the paper's target)
        assert certify_mod.check_target_bound(res).verdict is Verdict.INCONCLUSIVE
    for res in (twenty, _oscillator(twenty)):
        chk = certify_mod.check_target_bound(res)
        assert chk.name == "target-growth" and chk.verdict is Verdict.VIOLATED
        assert chk.counterexample["t"] == pytest.approx(60.0) and chk.counterexample["growth"] == pytest.approx(20.0)
