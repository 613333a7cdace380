"""certify-theorem's per-sample arrays: written, named in theorem.json and the manifest, and replayed alone.

One bounded run (0.5 s) writes ``theorem_arrays.npz``; the replay
(:func:`sims.theorem.check.verdict_from_arrays`) gives the run's verdict on the file as
written, ``violated`` at the planted sample when the stored K(t) is raised so that even the
best-case ‖ζ‖ is above the bound there, and ``inconclusive`` on NaN.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lbgnn_sym.files import read_manifest
from lbgnn_sym.verdict import Check, Verdict
from sims.theorem.check import THEOREM_ARRAYS, VERDICT_INPUTS, bound_margins, verdict_from_arrays
from sims.theorem.result import TheoremResult


@pytest.fixture(scope="module")
def bounded(tmp_path_factory: pytest.TempPathFactory) -> tuple[TheoremResult, Path]:
    from sims.theorem.pipeline import certify_theorem

    out = tmp_path_factory.mktemp("theorem-evidence")
    result = certify_theorem("bounded", out=out, t_final=0.5, plots=False)
    assert result.verdict is Verdict.HOLDS and result.completed
    return result, out


def _bound_check(result: TheoremResult) -> Check:
    (check,) = [c for c in result.run_checks if c.name.startswith("norm-zeta")]
    return check


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _planted(tmp_path: Path, source: Path, **changes: np.ndarray) -> Path:
    arrays = {**_arrays(source), **changes}
    path = tmp_path / "planted.npz"
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
    return path


def test_the_bounded_run_writes_its_arrays_and_theorem_json_names_them(bounded: tuple[TheoremResult, Path]) -> None:
    result, out = bounded
    path = out / "theorem_arrays.npz"
    on_disk = json.loads((out / "theorem.json").read_text())
    assert on_disk["files"]["theorem_arrays"] == str(path) == result.files["theorem_arrays"]
    arrays = _arrays(path)
    assert set(on_disk["arrays"]["names"]) == set(arrays) - {"doc"} == set(THEOREM_ARRAYS)
    assert json.loads(str(arrays["doc"])) == on_disk["arrays"]["names"]
    assert set(VERDICT_INPUTS) <= set(arrays) and on_disk["arrays"]["verdict_inputs"] == list(VERDICT_INPUTS)
    # the shapes agree with the run's samples: K = t_final / dt_out + 1, 2N network nodes
    K = int(round(result.config.t_final / result.config.dt_out)) + 1
    nodes = 2 * result.config.n_agents
    assert _bound_check(result).evidence["samples"] == K == on_disk["arrays"]["samples"]
    assert arrays["t"].shape == (K,) and arrays["t"][0] == 0.0 and arrays["t"][-1] == pytest.approx(0.5)
    shapes = {"(K,)": (K,), "(K, 2N)": (K, nodes), "()": ()}
    for name, text in THEOREM_ARRAYS.items():  # each entry starts with its shape
        (shape,) = [v for k, v in shapes.items() if text.startswith(k + " ")]
        assert arrays[name].shape == shape, name
    assert result.run is not None and arrays["slack"] == result.run.slack and str(arrays["replay"]) == result.replay
    # the worst case bounds the best case and the fitted θ* (inside the search space) lies between them
    assert np.all(arrays["zeta_best"] <= arrays["zeta_fitted"]) and np.all(
        arrays["zeta_fitted"] <= arrays["zeta_worst"]
    )
    assert np.all(arrays["bound_best"] <= arrays["bound_fitted"] * (1 + 1e-12))


def test_the_manifest_lists_the_arrays_with_their_digest(bounded: tuple[TheoremResult, Path]) -> None:
    result, out = bounded
    manifest = read_manifest(out)  # None unless every listed file matches its size and digest
    assert manifest is not None and manifest["command"] == "certify-theorem" and manifest["verdict"] == "holds"
    assert set(manifest["files"]) == {"theorem_arrays.npz", "theorem.json", "theorem.md"}
    assert manifest["complete"] is True and result.files["manifest"] == str(out / "manifest.json")


def test_the_untouched_file_gives_the_runs_verdict(bounded: tuple[TheoremResult, Path]) -> None:
    result, out = bounded
    run, replay = _bound_check(result), verdict_from_arrays(out / "theorem_arrays.npz")
    assert replay.verdict is run.verdict is Verdict.HOLDS
    assert (replay.name, replay.reason) == (run.name, run.reason)
    assert {k: replay.evidence[k] for k in run.evidence} == run.evidence  # the margins recomputed bit for bit
    assert replay.evidence["stored_margins_max_difference"] == 0.0
    assert replay.evidence["slack_from_rerun_margins"] == run.evidence["slack"]


def test_a_planted_crossing_is_violated_at_its_sample(bounded: tuple[TheoremResult, Path], tmp_path: Path) -> None:
    _, out = bounded
    source = out / "theorem_arrays.npz"
    a = _arrays(source)
    k = a["t"].size // 2
    # raise K(t_k) so that ||zeta||^2 - bound^2 >= 1 for every theta* at t_k (fail_margin grows by the same amount)
    known = a["zeta_known"].copy()
    known[k] = np.sqrt(known[k] ** 2 - a["fail_margin"][k] + 1.0)
    assert known[k] > a["bound_best"][k] and known[k] > a["zeta_best"][k]
    check = verdict_from_arrays(_planted(tmp_path, source, zeta_known=known))
    assert check.verdict is Verdict.VIOLATED
    assert check.counterexample is not None
    assert check.counterexample["sample"] == k and check.counterexample["t"] == a["t"][k]
    assert check.counterexample["fail_margin"] == pytest.approx(1.0, rel=1e-9)
    assert check.counterexample["replay"] == str(a["replay"])
    assert check.evidence["stored_margins_max_difference"] == pytest.approx(1.0 - a["fail_margin"][k], rel=1e-9)


def test_a_crossing_within_the_slack_is_inconclusive(bounded: tuple[TheoremResult, Path], tmp_path: Path) -> None:
    _, out = bounded
    source = out / "theorem_arrays.npz"
    a = _arrays(source)
    k = a["t"].size // 2
    known = a["zeta_known"].copy()
    known[k] = np.sqrt(known[k] ** 2 - a["fail_margin"][k] + 0.5 * float(a["slack"]))  # fail_margin = slack / 2
    check = verdict_from_arrays(_planted(tmp_path, source, zeta_known=known))
    assert check.verdict is Verdict.INCONCLUSIVE and f"t = {a['t'][k]:g} s" in check.reason


@pytest.mark.parametrize("name", ["zeta_known", "theta_hat_drift", "slack", "fail_margin"])
def test_nan_in_the_file_is_inconclusive(bounded: tuple[TheoremResult, Path], tmp_path: Path, name: str) -> None:
    _, out = bounded
    source = out / "theorem_arrays.npz"
    value = _arrays(source)[name].astype(float)
    if value.ndim:
        value[3] = np.nan
    else:
        value = np.asarray(np.nan)
    check = verdict_from_arrays(_planted(tmp_path, source, **{name: value}))
    assert check.verdict is Verdict.INCONCLUSIVE and check.evidence["non_finite"] == name
    assert check.evidence["sample"] == (3 if value.ndim else None) and name in check.reason


def test_a_file_without_the_verdict_inputs_is_refused(bounded: tuple[TheoremResult, Path], tmp_path: Path) -> None:
    _, out = bounded
    a = _arrays(out / "theorem_arrays.npz")
    del a["theta_hat_norm"]
    path = tmp_path / "partial.npz"
    np.savez(path, **a)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="missing theta_hat_norm"):
        verdict_from_arrays(path)


def test_bound_margins_by_hand_for_one_node() -> None:
    """One node, θ̂ fixed (δ = 0), c = λ2/λ1 e^{-λ4 t/λ2}: the margins of the module docstring in closed form."""
    t = np.array([0.0, 1.0])
    known = np.array([1.0, 0.5])
    norm, drift = np.full((2, 1), 0.3), np.zeros((2, 1))
    m = bound_margins(t, known, norm, drift, theta_star_bar=0.2, lambda1=0.5, lambda2=1.0, lambda4=2.0, upsilon=0.1)
    c = 2.0 * np.exp(-2.0 * t)
    D = 0.5  # θ̄* + ||θ̂(t0)||, and ||θ̃|| = d exactly (δ = 0, floor 0.1 <= d <= top 0.5)
    rhs_sq = 2.0 * 0.1 / 2.0 * (1 - np.exp(-2.0 * t)) + c * 1.0
    hi = np.maximum(0.0, (1 - c) * D**2)  # max over d in [0, D] of (1 - c) d^2
    lo = np.minimum(0.1**2 - c * 0.1**2, (1 - c) * D**2)  # min of max(d, 0.1)^2 - c d^2
    lo = np.minimum(lo, 0.1**2)
    assert np.allclose(m["rhs"], np.sqrt(rhs_sq))
    assert np.allclose(m["hold_margin"], rhs_sq - (known**2 + hi))
    assert np.allclose(m["fail_margin"], known**2 + lo - rhs_sq)
    assert np.allclose(m["zeta_upper"], np.sqrt(known**2 + D**2)) and np.allclose(
        m["zeta_lower"], np.sqrt(known**2 + 0.01)
    )


def test_a_stopped_rewrite_leaves_no_arrays_and_an_incomplete_manifest(
    bounded: tuple[TheoremResult, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Rewriting a folder whose earlier run wrote arrays: a stopped run removes them and says it is not complete."""
    import shutil
    import types

    from sims.theorem import pipeline

    _, out = bounded
    folder = tmp_path / "again"
    shutil.copytree(out, folder)
    stopped = types.SimpleNamespace(status="stopped", message="stopped at t = 0.1 s", stats={})
    monkeypatch.setattr(pipeline, "_runs", lambda loop, stop: (stopped, None))
    result = pipeline.certify_theorem("bounded", out=folder, t_final=0.5, plots=False)
    assert not result.completed and result.arrays_file is None and "theorem_arrays" not in result.files
    assert not (folder / "theorem_arrays.npz").exists() and "arrays" not in result.to_dict()
    manifest = read_manifest(folder)
    assert manifest is not None and manifest["complete"] is False
    assert set(manifest["files"]) == {"theorem.json", "theorem.md"}
